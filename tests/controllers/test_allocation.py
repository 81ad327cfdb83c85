import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssmr_mj.controllers.allocation import (
    AllocationSettings,
    ControlAllocation,
    closed_form_allocation,
)
from ssmr_mj.controllers.tyre import inverse_slip, normalized_force
from ssmr_mj.robot.params import CHI, GRAVITY_MPS2, SIGMA, RobotParams

ROBOT = RobotParams()
B, HALF_L = ROBOT.track_m, ROBOT.wheelbase_m / 2
N0 = ROBOT.mass_kg * GRAVITY_MPS2 / 4
MU = ROBOT.tyre_friction


def kkt_minimiser(u_x, v2, loads, weights):
    """Independent Lagrange solution of min F^T D F s.t. A F = c (D = diag(W / N^2))."""
    a = np.array([np.ones(4), B / 2 * np.array(SIGMA)])
    d_inv = np.diag(np.asarray(loads) ** 2 / np.asarray(weights))
    return d_inv @ a.T @ np.linalg.solve(a @ d_inv @ a.T, [u_x, v2])


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-200, 200),
    st.floats(-40, 40),
    st.lists(st.floats(5, 100), min_size=4, max_size=4),
    st.lists(st.floats(0.2, 5), min_size=4, max_size=4),
)
def test_closed_form_is_the_constrained_minimiser(u_x, v2, loads, weights):
    f = np.array(closed_form_allocation(u_x, v2, B, loads, weights))
    assert f.sum() == pytest.approx(u_x, abs=1e-9)
    assert B / 2 * (np.array(SIGMA) * f).sum() == pytest.approx(v2, abs=1e-9)
    np.testing.assert_allclose(f, kkt_minimiser(u_x, v2, loads, weights), atol=1e-8)


def test_equal_loads_give_the_corrected_41():
    f = closed_form_allocation(40.0, 6.0, B, [N0] * 4, [1.0] * 4)
    np.testing.assert_allclose(f, [40 / 4 + s * 6.0 / (2 * B) for s in SIGMA])


@pytest.mark.parametrize("f", [0.0, 0.3, -0.6, 0.89])
@pytest.mark.parametrize("s_y", [0.0, 0.004, -0.05, 0.4])
def test_inverse_slip_inverts_the_tyre_model(f, s_y):
    s_x, fy, dfy = inverse_slip(f, s_y, 90.0, tol_mps=1e-10)
    fx_back, fy_back = normalized_force(s_x, s_y, 90.0)
    assert fx_back == pytest.approx(f, abs=1e-8)
    assert fy == pytest.approx(fy_back, abs=1e-8)
    h = 1e-6
    _, fy2, _ = inverse_slip(f + h, s_y, 90.0, tol_mps=1e-12)
    _, fy1, _ = inverse_slip(f - h, s_y, 90.0, tol_mps=1e-12)
    assert dfy == pytest.approx((fy2 - fy1) / (2 * h), abs=1e-4)


def _check_solution(al, u_x, u_phi, v_y, omega, loads):
    f = np.array(al.force_n)
    bound = np.array(al.bound_n)
    assert np.all(np.abs(f) <= bound * (1 + 1e-9))  # every bound respected
    s_y = [-(v_y + CHI[i] * HALF_L * omega) for i in range(4)]
    fy = np.empty(4)
    for i in range(4):  # the reported slips reproduce the forces through the tyre model
        fx_n, fy_n = normalized_force(al.slip_mps[i], s_y[i], 90.0)
        # slip_tolerance_mps 1e-5 m/s times the tyre slope (up to ~1e3 N s/m) is ~1e-2 N
        assert fx_n * MU * loads[i] == pytest.approx(f[i], abs=5e-2)
        fy[i] = fy_n * MU * loads[i]
    yaw = B / 2 * (np.array(SIGMA) * f).sum() + HALF_L * (np.array(CHI) * fy).sum()
    if not al.yaw_saturated:
        assert yaw == pytest.approx(u_phi, abs=5e-2)
    if not (al.force_clipped or al.yaw_saturated):
        assert f.sum() == pytest.approx(u_x, abs=1e-6)
    return f, yaw


@settings(max_examples=80, deadline=None)
@given(
    st.floats(-150, 150),
    st.floats(-40, 40),
    st.floats(-0.3, 0.3),
    st.floats(-1.5, 1.5),
    st.lists(st.floats(10, 80), min_size=4, max_size=4),
)
def test_allocation_meets_both_constraints_and_every_bound(u_x, u_phi, v_y, omega, loads):
    al = ControlAllocation(AllocationSettings(), ROBOT)
    al.allocate(u_x, u_phi, 1.0, v_y, omega, loads)
    _check_solution(al, u_x, u_phi, v_y, omega, loads)


def test_exact_when_feasible_in_a_skid_turn():
    al = ControlAllocation(AllocationSettings(), ROBOT)
    loads = [N0] * 4
    al.allocate(4.0, 5.0, 1.0, 0.0, 0.05, loads)
    assert not (al.force_clipped or al.yaw_saturated)
    f, yaw = _check_solution(al, 4.0, 5.0, 0.0, 0.05, loads)
    assert f.sum() == pytest.approx(4.0, abs=1e-9)
    assert yaw == pytest.approx(5.0, abs=1e-2)
    # lateral friction resists the turn: the longitudinal forces must give more than 5 N m
    assert al.lateral_moment_nm < -5.0
    assert B / 2 * (np.array(SIGMA) * f).sum() == pytest.approx(
        5.0 - al.lateral_moment_nm, abs=1e-2
    )


def test_without_compensation_it_is_the_closed_form():
    al = ControlAllocation(AllocationSettings(compensate_lateral_friction=False), ROBOT)
    loads = [60.0, 40.0, 30.0, 50.0]
    f = al.allocate(20.0, 3.0, 1.0, 0.1, 0.4, loads)
    np.testing.assert_allclose(f, closed_form_allocation(20.0, 3.0, B, loads, [1.0] * 4), atol=1e-6)


def test_yaw_priority_cuts_the_forward_force():
    al = ControlAllocation(AllocationSettings(compensate_lateral_friction=False), ROBOT)
    loads = [N0] * 4
    fbar = AllocationSettings().friction_clip * MU * N0
    al.allocate(200.0, 8.0, 1.0, 0.0, 0.0, loads)  # far more than 4 Fbar forward
    f = np.array(al.force_n)
    assert al.force_clipped and not al.yaw_saturated
    assert B / 2 * (np.array(SIGMA) * f).sum() == pytest.approx(8.0, abs=1e-2)  # yaw kept
    assert f[1] == pytest.approx(fbar) and f[3] == pytest.approx(fbar)  # right side full
    assert f.sum() == pytest.approx(4 * fbar - 2 * 8.0 / B, abs=1e-6)
    # an impossible yaw moment: the largest one of that sign, reported
    al.allocate(0.0, 100.0, 1.0, 0.0, 0.0, loads)
    assert al.yaw_saturated
    np.testing.assert_allclose(al.force_n, [-fbar, fbar, -fbar, fbar])


def test_load_aware_split_and_same_side_transfer():
    al = ControlAllocation(AllocationSettings(compensate_lateral_friction=False), ROBOT)
    loads = [80.0, 80.0, 20.0, 20.0]  # heavy front
    f = al.allocate(40.0, 0.0, 1.0, 0.0, 0.0, loads)
    assert f[0] / f[2] == pytest.approx(16.0)  # p = N^2 / W
    # weights that favour the light front wheels overload them: the clip passes the excess on
    al = ControlAllocation(
        AllocationSettings(compensate_lateral_friction=False, weights=(0.01, 0.01, 1.0, 1.0)),
        ROBOT,
    )
    loads = [10.0, 10.0, 80.0, 80.0]
    f = al.allocate(60.0, 0.0, 1.0, 0.0, 0.0, loads)
    fbar_front = AllocationSettings().friction_clip * MU * 10.0
    assert f[0] == pytest.approx(fbar_front)  # the light wheel is clipped...
    assert f[0] + f[2] == pytest.approx(30.0)  # ...and its partner takes the excess
    assert al.wheel_saturated[0] and not al.wheel_saturated[2]
    assert not al.force_clipped


def test_measured_loads_are_used_when_valid():
    unfiltered = ControlAllocation(AllocationSettings(load_filter_s=0.0), ROBOT)
    assert unfiltered.loads(np.array([10.0, 20.0, 30.0, 40.0])) == [10.0, 20.0, 30.0, 40.0]
    assert unfiltered.loads(np.array([0.0, 20.0, 30.0, 40.0]))[0] == pytest.approx(0.1 * N0)
    al = ControlAllocation(AllocationSettings(), ROBOT)
    assert al.loads(np.array([1.0, math.nan, 3.0, 4.0])) == [N0] * 4
    assert al.loads(None) == [N0] * 4
    off = ControlAllocation(AllocationSettings(use_measured_loads=False), ROBOT)
    assert off.loads(np.array([1.0, 2.0, 3.0, 4.0])) == [N0] * 4


def test_measured_loads_are_low_pass_filtered():
    """A step in the measured load reaches 63% after one filter time constant."""
    settings = AllocationSettings(load_filter_s=0.2)
    al = ControlAllocation(settings, ROBOT, control_period_s=0.01)
    step = np.full(4, 2 * N0)
    for _ in range(20):  # 0.2 s
        loads = al.loads(step)
    assert loads[0] == pytest.approx(N0 * (2 - (1 - 0.01 / 0.21) ** 20), rel=1e-9)
    assert 1.55 * N0 < loads[0] < 1.70 * N0


def test_precise_solves_the_yaw_moment_100x_tighter():
    # a skid turn: the q solve stops below yaw_tolerance_nm (1e-2 N m; measured residual
    # 5.1e-3), or below precise_yaw_tolerance_nm (1e-4; measured 2.9e-7) while precise is set
    residuals = {}
    for precise in (False, True):
        al = ControlAllocation(AllocationSettings(), ROBOT)
        al.precise = precise
        al.allocate(10.0, -3.0, 1.0, 0.1, 0.4, [N0] * 4)
        residuals[precise] = abs(al.yaw_residual_nm)
        assert not al.yaw_saturated
    assert 1e-3 < residuals[False] < 1e-2
    assert residuals[True] < 1e-4
    assert ControlAllocation(AllocationSettings(), ROBOT).precise is False

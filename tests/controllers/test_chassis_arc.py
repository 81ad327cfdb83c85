import math

import numpy as np
import pytest

from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains, regressor
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import RobotParams

RNG = np.random.default_rng(7)
L = 0.3


def frames(phi):
    h = np.array([math.cos(phi), math.sin(phi)])
    return h, np.array([-h[1], h[0]])


def reduced_matrices(phi, omega, m, J):
    h, n = frames(phi)
    mbar = m * np.outer(h, h) + J / L**2 * np.outer(n, n)
    cbar = omega * (m * np.outer(h, n) - J / L**2 * np.outer(n, h))
    return mbar, cbar


@pytest.mark.parametrize("k", range(20))
def test_regressor_reproduces_the_reduced_models_right_hand_side(k):
    phi, omega = RNG.uniform(-4, 4), RNG.uniform(-2, 2)
    odr, oddr = RNG.normal(size=2), RNG.normal(size=2)
    theta = np.array([RNG.uniform(10, 30), RNG.uniform(1.8, 4.2), *RNG.uniform(-50, 50, 3), 7.0])
    m, J, dx, _, dphi, mr = theta
    h, n = frames(phi)
    mbar, cbar = reduced_matrices(phi, omega, m, J)
    rhs = mbar @ oddr + cbar @ odr - dx * h - dphi / L * n + mr * math.tanh(omega / 0.05) / L * n
    np.testing.assert_allclose(regressor(phi, omega, odr, oddr, L) @ theta, rhs, atol=1e-10)


@pytest.mark.parametrize("k", range(5))
def test_mbar_dot_minus_two_cbar_is_skew(k):
    phi, omega = RNG.uniform(-4, 4), RNG.uniform(-2, 2)
    dt = 1e-7
    m0, c0 = reduced_matrices(phi, omega, 18.0, 2.12)
    m1, _ = reduced_matrices(phi + omega * dt, omega, 18.0, 2.12)
    s = (m1 - m0) / dt - 2 * c0
    np.testing.assert_allclose(s + s.T, 0.0, atol=1e-5)


@pytest.mark.parametrize("k", range(10))
def test_control_with_true_parameters_makes_the_reduced_model_follow_oddot_r(k):
    """With s = 0 the ARC's F_z = Y theta must give oddot_z = oddot_r in the reduced model."""
    robot = RobotParams()
    m, J = robot.mass_kg, robot.yaw_inertia_kgm2
    d_x, d_phi = RNG.uniform(-20, 20, 2)
    gains = ChassisArcGains(
        theta_initial=(m, J, d_x, 0.0, d_phi, 0.0), gamma=(0.0,) * 6, k_h_nspm=0.0, k_n_nspm=0.0
    )
    arc = ChassisArc(gains, robot, L, 0.01)
    phi, v_x, w = RNG.uniform(-3, 3), RNG.uniform(0.2, 1.5), RNG.uniform(-1, 1)
    pose = np.array([RNG.normal(), RNG.normal(), phi])
    h, n = frames(phi)
    oz = pose[:2] + L * h
    odz = v_x * h + L * w * n
    acc = RNG.normal(size=2)
    u_x, u_phi = arc.step(pose, np.array([v_x, 0.0, w]), oz, odz, acc)
    # reduced model (v_y = 0): m vdot_x = u_x + d_x, J omegadot = u_phi + d_phi
    vdot, wdot = (u_x + d_x) / m, (u_phi + d_phi) / J
    oddz = vdot * h + v_x * w * n + L * wdot * n - L * w * w * h
    np.testing.assert_allclose(oddz, acc, atol=1e-9)
    assert arc.sliding_mps == pytest.approx((0.0, 0.0), abs=1e-12)


def test_feedback_and_adaptation_signs():
    robot = RobotParams()
    arc = ChassisArc(ChassisArcGains(), robot, L, 0.01)
    assert (arc.k_h, arc.k_n) == (200.0, 600.0)
    # robot 1 cm behind a reference that stands still ahead of it: push forward
    pose = np.zeros(3)
    u_x, u_phi = arc.step(pose, np.zeros(3), np.array([L + 0.01, 0.0]), np.zeros(2), np.zeros(2))
    assert u_x > 0 and abs(u_phi) < 1e-12
    # s_x = Lambda e_x = -0.05: the robot lags, as if pushed back: d_x estimate falls
    # (u_x contains -d_x_hat), by T_s Gamma h^T s = 0.01 * 46 * 0.05
    assert arc.adaptation.estimate[2] == pytest.approx(-0.023, rel=1e-9)
    # reference 1 cm to the left: turn left (positive yaw moment)
    arc.reset()
    _, u_phi = arc.step(pose, np.zeros(3), np.array([L, 0.01]), np.zeros(2), np.zeros(2))
    assert u_phi > 0


def test_presets():
    assert ChassisArcGains(preset="paper").feedback_gains(0.3) == pytest.approx((4.6, 4.6 / 0.09))
    assert ChassisArcGains(preset="tuned", k_h_nspm=1.0).feedback_gains(0.3) == (1.0, 600.0)
    with pytest.raises(ConfigError):
        ChassisArcGains(preset="fast")
    with pytest.raises(ConfigError):
        ChassisArc(ChassisArcGains(), RobotParams(), 0.0, 0.01)


def test_the_reference_yaw_rate_is_the_omega_that_moves_o_z_along_n_as_odot_r_asks():
    # n^T odot_z = v_y + L omega, so omega_r = (n^T odot_r - v_y) / L: equal to omega when
    # o_z moves as asked, and below it by n^T s / L when o_z moves too far along n
    L, phi, v_x, v_y, w = 0.3, 0.4, 0.8, 0.05, 0.6
    h, n = np.array([np.cos(phi), np.sin(phi)]), np.array([-np.sin(phi), np.cos(phi)])
    pose = np.array([1.0, 2.0, phi])
    o_z = pose[:2] + L * h
    odot_z = v_x * h + (v_y + L * w) * n
    for extra in (0.0, 0.06):  # o_z moving 6 cm/s faster along n than the reference
        arc = ChassisArc(ChassisArcGains(), RobotParams(), L, 0.01)
        arc.step(pose, np.array([v_x, v_y, w]), o_z, odot_z - extra * n, np.zeros(2), adapt=False)
        assert arc.reference_yaw_rate_radps == pytest.approx(w - extra / L, abs=1e-12)

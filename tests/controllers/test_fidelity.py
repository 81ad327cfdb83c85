"""Control fidelity: the proposed controller is the best on MuJoCo, with smoother torque.

Short runs of the scenario library (docs/results.md has the full paths). Each bound sits
between the figure measured at the commit that added it and the figure of the controller
before it (or the baseline), so a sign error or a lost factor of two fails.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ssmr_mj.controllers.belt_arc import BeltArc, BeltArcGains
from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains
from ssmr_mj.controllers.coordinated_arc import CoordinatedArc, CoordinatedArcGains
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario
from ssmr_mj.task.controller import ControlContext
from ssmr_mj.task.trajectories import make_trajectory


@functools.cache
def metrics(scenario: str, *sets: str) -> dict[str, float]:
    """Returns the metrics of one library scenario run with ``--set`` overrides."""
    outcome = run_scenario(load_scenario(scenario, sets))
    assert outcome.status == "completed", outcome.reason
    return outcome.result.metrics


def s_mujoco(controller: str) -> dict[str, float]:
    # 10 s of the S path: the first turn and the reversal, where the torque chattered
    return metrics("s-flat", f"controller.name={controller}", "duration_s=10")


@pytest.mark.slow
def test_proposed_beats_kinematics_on_mujoco_s_by_3x_with_less_chatter():
    # measured 10 s: proposed 6.0e-4 / 5.3e-4, TV 0.87, 0.55% at the limit; kinematics
    # 6.5e-3 / 1.4e-2, TV 1.41 (the controller before the fidelity change: TV ~3.7)
    prop, kin = s_mujoco("coordinated_arc"), s_mujoco("kinematic_pid")
    assert prop["e_x_rms"] < 1.5e-3 and prop["e_y_rms"] < 1.5e-3
    assert 3 * prop["e_x_rms"] < kin["e_x_rms"] and 3 * prop["e_y_rms"] < kin["e_y_rms"]
    assert prop["torque_tv_per_s"] < kin["torque_tv_per_s"]
    assert prop["torque_limit_fraction"] <= 0.01


@pytest.mark.slow
def test_proposed_beats_kinematics_on_the_mujoco_figure_eight():
    # 30 s of the slow figure-eight: proposed 1.1e-4 / 1.1e-4, TV 0.24; kinematics
    # 9.0e-4 / 1.0e-3, TV 0.53 (before the fidelity change the proposed was ~2e-3)
    run = functools.partial(metrics, "figure8-flat", "duration_s=30")
    prop, kin = run("controller.name=coordinated_arc"), run("controller.name=kinematic_pid")
    assert prop["e_x_rms"] < 4e-4 and prop["e_y_rms"] < 4e-4
    assert 3 * prop["e_x_rms"] < kin["e_x_rms"] and 3 * prop["e_y_rms"] < kin["e_y_rms"]
    assert prop["torque_tv_per_s"] < kin["torque_tv_per_s"]


@pytest.mark.slow
def test_low_grip_stays_on_the_path():
    # whole S on mu = 0.3: measured 0.020 m; without the anti-windup the path was lost (metres)
    m = metrics("s-low-mu", "controller.name=coordinated_arc")
    assert m["e_pos_rms"] < 0.05


@pytest.mark.slow
def test_a_push_is_rejected():
    # whole S with the lateral push: measured 0.017 m; without the anti-windup 0.4 m
    m = metrics("s-push", "controller.name=coordinated_arc")
    assert m["e_pos_rms"] < 0.03


def test_reference_plant_s_error_is_bounded():
    # 8 s on the reference plant: measured 3.0e-4 / 5.9e-4 (20 s: 2.7e-4 / 5.3e-4; the paper
    # 1.5e-4 / 1.4e-4; the controller before the fidelity change 7.8e-4 / 7.9e-4 over 20 s)
    m = metrics("s-flat", "plant=reference", "controller.name=coordinated_arc", "duration_s=8")
    assert m["e_x_rms"] < 4.5e-4 and m["e_y_rms"] < 9e-4


def test_paper_preset_keeps_the_papers_chassis():
    # preset "paper": the paper's weak gains and Gamma = 46, none of the proposed tuning
    ctl = CoordinatedArc(CoordinatedArcGains(chassis=ChassisArcGains(preset="paper")))
    tuned = CoordinatedArc()
    for c in (ctl, tuned):
        c.reset(_context())
    assert (ctl.chassis.k_h, ctl.chassis.k_n) == pytest.approx((4.6, 4.6 / 0.3**2))
    assert ctl.chassis.adaptation.gain[2] == 46.0 == ctl.chassis.adaptation.gain[4]
    assert (tuned.chassis.k_h, tuned.chassis.k_n) == (400.0, 1200.0)
    assert tuned.chassis.adaptation.gain[2] == 1380.0 == tuned.chassis.adaptation.gain[4]


def test_error_bound_moves_the_reference_point():
    robot = RobotParams()
    bounded = ChassisArc(ChassisArcGains(), robot, 0.3, 0.01, max_error_m=0.02)
    free = ChassisArc(ChassisArcGains(), robot, 0.3, 0.01)
    pose, vel = np.zeros(3), np.zeros(3)
    ref = np.array((0.3 + 0.5, 0.0))  # 0.5 m ahead of o_z
    u_b = bounded.step(pose, vel, ref, np.zeros(2), np.zeros(2), adapt=False)
    u_f = free.step(pose, vel, ref, np.zeros(2), np.zeros(2), adapt=False)
    assert bounded.error_bounded and not free.error_bounded
    assert bounded.error_m == pytest.approx((-0.02, 0.0))
    # the push forward is 25x smaller (lambda e term of s scaled by 0.02 / 0.5), same sign
    assert u_f[0] > 0 and u_b[0] == pytest.approx(u_f[0] * 0.04)


def test_coupling_feedforward_cancels_m_omega_vy():
    robot = RobotParams()
    arc = ChassisArc(ChassisArcGains(), robot, 0.3, 0.01)
    pose, vel = np.zeros(3), np.array((0.0, 0.1, 0.5))
    ref = np.array((0.3, 0.0))
    args = (pose, vel, ref, np.array((0.0, 0.3 * 0.5 + 0.1)), np.zeros(2))
    plain = arc.step(*args, adapt=False)[0]
    ff = arc.step(*args, adapt=False, coupling_feedforward=True)[0]
    assert ff - plain == pytest.approx(-robot.total_mass_kg * 0.5 * 0.1)


def test_command_acceleration_reference_and_slip_filter():
    robot = RobotParams()
    belt = BeltArc(BeltArcGains(), robot, 0.01)
    zero = [0.0] * 4
    belt.step(zero, zero, 0.0, 0.0, zero, zero, (0.0, 0.0))
    # a 1 m/s^2 forward command gives thetaddot_d = 1 / r on every wheel, whatever v_x does
    belt.step(zero, zero, 0.5, 0.0, zero, zero, (1.0, 0.0))
    assert belt.reference_accel_radps2 == pytest.approx([1.0 / robot.wheel_radius_m] * 4)
    # a slip-reference step moves the filtered slip by T_s / (tau + T_s) only
    belt.step(zero, [0.01] * 4, 0.5, 0.0, zero, zero, (0.0, 0.0))
    assert belt.slip_reference_mps == pytest.approx([0.01 * 0.01 / 0.06] * 4)


def _context() -> ControlContext:
    return ControlContext(
        robot=RobotParams(),
        control_period_s=0.01,
        trajectory=make_trajectory("s"),
        lookahead_m=0.3,
        rng=np.random.default_rng(0),
    )

"""The chassis ARC's lateral-dynamics feed-forward: its term, and its effect on both plants."""

import numpy as np
import pytest

from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

L = 0.3


def _u(lateral_force_n):
    arc = ChassisArc(ChassisArcGains(), RobotParams(), L, 0.01)
    return arc.step(
        np.array([0.1, -0.2, 0.4]),
        np.array([0.5, 0.03, 0.6]),
        np.array([0.4, 0.0]),
        np.array([0.5, 0.1]),
        np.array([0.0, 0.2]),
        adapt=False,
        lateral_force_n=lateral_force_n,
    ), arc


def test_the_term_is_minus_j_over_l_times_the_lateral_acceleration():
    (ux0, uphi0), arc = _u(None)
    (ux1, uphi1), _ = _u(12.0)
    m, j = arc.adaptation.estimate[0], arc.adaptation.estimate[1]
    # vdot_y = sum Fy / m - omega v_x (v_x 0.5, omega 0.6)
    assert ux1 == ux0
    assert uphi1 - uphi0 == pytest.approx(-(j / L) * (12.0 / m - 0.6 * 0.5), rel=1e-12)


def _s(plant: str, lateral: bool) -> dict:
    sets = [f"plant={plant}", "duration_s=8"]
    # true: always on; false: never (the default "trusted" follows the tyre-model check)
    sets += [f"controller.gains.fidelity.lateral_feedforward={str(lateral).lower()}"]
    sets += ["controller.gains.fidelity.model_trust.enabled=false"]
    return run_scenario(load_scenario("s-flat", sets)).result.metrics


def test_on_the_reference_plant_it_lowers_the_s_error():
    # measured e_y 5.88e-4 -> 3.44e-4 (its tyres are the controller's model)
    off, on = _s("reference", False), _s("reference", True)
    assert on["e_y_rms"] < 0.7 * off["e_y_rms"]
    assert on["e_x_rms"] < off["e_x_rms"]


def test_on_mujoco_it_raises_error_and_chatter_which_is_why_it_is_off_by_default():
    # measured e_x 6.1e-4 -> 3.2e-3 and TV 0.91 -> 4.2 (the tyre model's Fhat_y is wrong there)
    off, on = _s("mujoco", False), _s("mujoco", True)
    assert on["e_x_rms"] > 2 * off["e_x_rms"]
    assert on["torque_tv_per_s"] > 2 * off["torque_tv_per_s"]

"""The trusted front/rear split: what it does to the allocation and to the torque variation.

``fidelity.trusted_rear_weight`` (docs/controllers.md, "Fidelity"; 1.25 by default) moves each
side's force toward the front wheels once the tyre model is trusted. Bounds sit between the
figures measured with it and without it (or with the split reversed or doubled), so a sign
error or a factor of two fails.
"""

from __future__ import annotations

import functools

import pytest

from ssmr_mj.controllers.allocation import AllocationSettings, ControlAllocation
from ssmr_mj.controllers.coordinated_arc import FidelitySettings
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import GRAVITY_MPS2, RobotParams
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

ROBOT = RobotParams()
N0 = ROBOT.mass_kg * GRAVITY_MPS2 / 4


def test_the_sample_weights_are_the_settings_weights_for_that_sample():
    weights = (1.0, 1.0, 1.25, 1.25)
    fixed = ControlAllocation(AllocationSettings(weights=weights), ROBOT)
    passed = ControlAllocation(AllocationSettings(), ROBOT)
    args = (30.0, 4.0, 0.8, -0.05, 0.4, [N0, 1.1 * N0, 0.9 * N0, N0])
    for _ in range(3):  # the warm starts follow the same path too
        assert passed.allocate(*args, weights) == fixed.allocate(*args)


def test_a_heavier_rear_weight_moves_each_sides_force_to_the_front():
    plain = AllocationSettings(compensate_lateral_friction=False)
    f = ControlAllocation(plain, ROBOT).allocate(40.0, 6.0, 0.8, 0.0, 0.0, [N0] * 4)
    g = ControlAllocation(plain, ROBOT).allocate(
        40.0, 6.0, 0.8, 0.0, 0.0, [N0] * 4, (1.0, 1.0, 1.25, 1.25)
    )
    # equal loads: F_front / F_rear = W_rear / W_front, the side totals unchanged
    assert g[0] / g[2] == pytest.approx(1.25) and g[1] / g[3] == pytest.approx(1.25)
    assert f[0] == pytest.approx(f[2])
    assert g[0] + g[2] == pytest.approx(f[0] + f[2]) and g[1] + g[3] == pytest.approx(f[1] + f[3])


def test_bad_split_settings_are_one_line_errors():
    with pytest.raises(ConfigError, match="trusted_rear_weight"):
        FidelitySettings(trusted_rear_weight=0.0)
    with pytest.raises(ConfigError, match="split_trust"):
        FidelitySettings(split_trust=1.0)


@functools.cache
def _metrics(plant: str, trajectory: str, controller: str, *sets: str) -> dict[str, float]:
    scenario = load_scenario(
        "s-flat",
        [f"plant={plant}", f"trajectory.kind={trajectory}", f"controller.name={controller}", *sets],
    )
    outcome = run_scenario(scenario)
    assert outcome.status == "completed", outcome.reason
    return outcome.result.metrics


OFF = "controller.gains.fidelity.trusted_rear_weight=1.0"


def _reference_s(*sets: str) -> dict[str, float]:
    return _metrics("reference", "s", "coordinated_arc", *sets)


def test_on_the_reference_s_the_split_brings_the_torque_variation_below_kinematics():
    # measured: TV 0.057 (without the split 0.137, reversed 0.8: 1.4, doubled 1.5: 0.077),
    # kinematics 0.062; e_x / e_y 2.7e-5 / 2.4e-5 (without 3.2e-5 / 3.3e-5)
    on, off = _reference_s(), _reference_s(OFF)
    kinematics = _metrics("reference", "s", "kinematic_pid")
    assert on["torque_tv_per_s"] < kinematics["torque_tv_per_s"]
    assert on["torque_tv_per_s"] < 0.5 * off["torque_tv_per_s"]
    assert on["torque_limit_fraction"] <= 0.01
    assert on["e_x_rms"] < 1.47e-4 and on["e_y_rms"] < 1.41e-4
    assert on["v_y_max"] < 0.8 * off["v_y_max"]  # the body slides out less: 0.13 against 0.20
    for wrong in ("0.8", "1.5"):
        bad = _reference_s(f"controller.gains.fidelity.trusted_rear_weight={wrong}")
        assert bad["torque_tv_per_s"] > kinematics["torque_tv_per_s"]


def test_on_the_reference_figure_eight_the_torque_varies_less_than_kinematics():
    # measured over the full period: 0.00439 (without the split 0.00469), kinematics 0.00449
    on = _metrics("reference", "figure8", "coordinated_arc")
    off = _metrics("reference", "figure8", "coordinated_arc", OFF)
    kinematics = _metrics("reference", "figure8", "kinematic_pid")
    assert on["torque_tv_per_s"] < kinematics["torque_tv_per_s"] < off["torque_tv_per_s"]
    assert on["e_x_rms"] < 1.87e-3 and on["e_y_rms"] < 1.81e-3


@pytest.mark.slow
def test_on_mujoco_the_split_never_starts_so_nothing_changes():
    # MuJoCo's figure-eight trusts the tyre model at most w 0.77 for a moment (its S never):
    # below split_trust 0.8 the run is bit for bit the one without the split
    def figure8(*sets):
        return _metrics("mujoco", "figure8", "coordinated_arc", *sets)

    assert figure8(OFF) == figure8()
    # the check can fail: started at any trust, the split changes the run (within 12 s already,
    # so two short runs show it instead of a third whole one)
    assert figure8("duration_s=12", "controller.gains.fidelity.split_trust=0.0") != figure8(
        "duration_s=12"
    )

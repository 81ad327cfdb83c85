"""A wheel lost while the tyre model is trusted: the trust is held and the governor may slow more.

``fidelity.fault_trust_hold`` and ``governor.trusted_min_scale`` (docs/controllers.md, "Wheel
faults"). Bounds sit between the figures measured with the defaults and with the mechanism off
or its floor doubled (docs/results.md, the lost-wheel sweep), so a sign error or a factor of two
fails. Path error RMS in m, reference plant, S path.
"""

from __future__ import annotations

import functools

import pytest

from ssmr_mj.controllers.governor import GovernorSettings, ReferenceGovernor
from ssmr_mj.errors import ConfigError
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario
from ssmr_mj.task.trajectories import STrajectory

TS = 0.01
HOLD_OFF = "controller.gains.fidelity.fault_trust_hold=false"


@functools.cache
def _lost(plant: str, wheel: str, t_s: float, *sets: str) -> dict[str, float]:
    duration = ["duration_s=8"] if t_s == 2.0 else []
    scenario = load_scenario(
        "s-lost-wheel",
        [f"plant={plant}", f"events[0].wheel={wheel}", f"events[0].t_s={t_s}", *duration, *sets],
    )
    outcome = run_scenario(scenario)
    assert outcome.status == "completed", outcome.reason
    return outcome.result.metrics


def test_the_governor_floor_can_be_lowered_for_one_step_and_stays_the_settings_otherwise():
    st = GovernorSettings()
    low, plain = ReferenceGovernor(st), ReferenceGovernor(st)
    traj = STrajectory()
    for k in range(200):  # 2 s saturated: far past the floor at slow_rate 2/s
        low.sample(traj, k * TS, saturated=True, degraded=True, min_scale=st.trusted_min_scale)
        plain.sample(traj, k * TS, saturated=True, degraded=True)
    assert low.scale == st.trusted_min_scale and plain.scale == st.min_scale
    # the lowered floor lifted: rho does not jump back to min_scale, it recovers at its rate
    low.sample(traj, 200 * TS, saturated=True, degraded=True)
    assert low.scale == st.trusted_min_scale
    low.sample(traj, 201 * TS, saturated=False, degraded=True)
    expected = st.trusted_min_scale + st.recover_rate_1ps * TS
    assert low.scale == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ConfigError, match="trusted_min_scale"):
        GovernorSettings(trusted_min_scale=0.0)


def test_a_front_left_wheel_lost_at_2_s_is_ridden_through_with_the_trust_held():
    # measured 1.8 mm; 19.8 mm with the hold off (the check drops w to 0 at the fault);
    # main before the hold and the split: 5.6 mm
    held = _lost("reference", "fl", 2.0)
    dropped = _lost("reference", "fl", 2.0, HOLD_OFF)
    assert held["fault_detections"] == dropped["fault_detections"] == 1
    assert held["path_error_rms"] < 0.004
    assert dropped["path_error_rms"] > 3 * held["path_error_rms"]


def test_a_front_right_wheel_lost_at_2_s_costs_less_than_without_the_hold():
    # measured 22 mm; 105 mm with the hold off; main 76 mm
    assert _lost("reference", "fr", 2.0)["path_error_rms"] < 0.04
    assert _lost("reference", "fr", 2.0, HOLD_OFF)["path_error_rms"] > 0.08


def test_the_lower_floor_is_what_keeps_a_wheel_lost_at_the_turn_in():
    # front-left at 5 s, as the first left turn begins: measured 154 mm at the floor 0.02,
    # 209 mm at 0.04, 121 mm at 0.01; 451 mm with the hold off; main 165 mm
    default = _lost("reference", "fl", 5.0)["path_error_rms"]
    doubled = _lost("reference", "fl", 5.0, "controller.gains.governor.trusted_min_scale=0.04")
    assert default < 0.18 < doubled["path_error_rms"]


@pytest.mark.slow
def test_on_mujoco_the_hold_never_starts_so_nothing_changes():
    # MuJoCo never trusts the tyre model above w 0.77, so no fault is held there
    assert _lost("mujoco", "fl", 2.0) == _lost("mujoco", "fl", 2.0, HOLD_OFF)

"""The belt ARC's encoder plausibility check: detection, fallback, bumpless re-sync, logging."""

import json

import numpy as np
import pytest

from ssmr_mj.cli import main
from ssmr_mj.controllers.belt_arc import BeltArc, BeltArcGains
from ssmr_mj.controllers.encoder_check import EncoderCheck, EncoderCheckSettings
from ssmr_mj.log.mcap import open_log
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

TS = 0.01
K = RobotParams().drive_ratio
N_FROZEN = EncoderCheckSettings().frozen_periods

# Largest per-period change of the rear-left torque command allowed after the reading returns,
# N m. Measured on s-encoder-dropout: 0.0099 with the check, 0.0096 in the same window of the
# healthy s-flat run, 0.068 without the check (the held angle's return); 0.02 sits between.
MAX_RESYNC_STEP_NM = 0.02


def _check() -> EncoderCheck:
    return EncoderCheck(EncoderCheckSettings(), K, TS)


def _moving(check: EncoderCheck, periods: int, speed: float = 10.0, start: float = 0.0) -> float:
    angle = start
    for _ in range(periods):
        angle += speed * TS
        assert check.update(0, angle, speed)
    return angle


def test_the_jump_bound_is_the_motor_speed_limit_times_the_period():
    check = _check()
    assert check.jump_bound_rad == pytest.approx(3141.6 / K * TS)


def test_a_frozen_reading_is_detected_within_the_stated_periods():
    check = _check()
    angle = _moving(check, 50)
    goods = [check.update(0, angle, 10.0) for _ in range(N_FROZEN)]
    assert goods == [True] * (N_FROZEN - 1) + [False]
    [notice] = check.take_notices()
    assert notice.startswith("encoder fault: fl frozen")
    assert check.take_notices() == []


def test_a_frozen_reading_at_rest_is_not_a_fault():
    check = _check()
    for _ in range(100):
        assert check.update(1, 0.3, 0.0)
    assert check.detections == 0


def test_a_jump_is_detected_at_once_and_the_reading_recovers_after_live_moves():
    check = _check()
    angle = _moving(check, 50)
    assert not check.update(0, angle + 1.0, 10.0)
    assert "jump of +1.000 rad" in check.take_notices()[0]
    angle += 1.0
    assert not check.update(0, angle + 0.1, 10.0)  # one live move is not enough
    assert check.update(0, angle + 0.2, 10.0)  # the second is
    assert check.resynced[0]
    assert check.take_notices() == ["encoder recovered: fl plausible again, re-synchronised"]


def test_a_zeroed_reading_with_angle_noise_does_not_look_live():
    check = _check()
    _moving(check, 50)
    rng = np.random.default_rng(1)
    assert not check.update(0, 0.0, 10.0)
    for _ in range(300):
        assert not check.update(0, 0.01 * rng.standard_normal(), 10.0)


@pytest.mark.parametrize("speed", [0.0, 0.6, 10.9, 44.0, -10.9])
def test_no_detection_on_a_healthy_noisy_encoder(speed):
    # s-encoder-noise's 0.5 rad/s on the speed (integrated into the angle) plus the 0.01 rad
    # of angle noise of the baseline's all-events case, at rest, slow, nominal and spinning.
    check = _check()
    rng = np.random.default_rng(0)
    angle = 0.0
    for _ in range(5000):
        angle += (speed + 0.5 * rng.standard_normal()) * TS
        assert check.update(2, angle + 0.01 * rng.standard_normal(), speed)
    assert check.detections == 0


def test_the_fallback_is_feed_forward_only_and_the_error_restarts_from_the_first_good_reading():
    belt = BeltArc(BeltArcGains(), RobotParams(), TS)
    force, slip = [20.0] * 4, [0.01] * 4
    angle = 0.0
    for _ in range(50):
        angle += 10.0 * TS
        belt.step(force, slip, 1.5, 0.0, [angle] * 4, [10.0] * 4, (0.0, 0.0))
    frozen = angle
    for _ in range(N_FROZEN):  # the fl reading freezes; the others move on
        angle += 10.0 * TS
        belt.step(force, slip, 1.5, 0.0, [frozen, angle, angle, angle], [10.0] * 4)
    held = tuple(belt.adaptation[0].estimate)
    for _ in range(30):
        angle += 10.0 * TS
        belt.step(force, slip, 1.5, 0.0, [frozen, angle, angle, angle], [10.0] * 4)
    assert belt.encoder_check.bad == [True, False, False, False]
    assert belt.sliding_radps[0] == 0.0
    assert tuple(belt.adaptation[0].estimate) == held
    for _ in range(3):  # the reading returns: one jump back, then two live moves
        angle += 10.0 * TS
        belt.step(force, slip, 1.5, 0.0, [angle] * 4, [10.0] * 4)
    assert belt.encoder_check.bad == [False] * 4
    assert belt.reference_angle_rad[0] == angle


def test_dropout_tracks_and_the_detection_is_on_events_at_its_time(tmp_path, capsys):
    assert main(["run", "--scenario", "s-encoder-dropout", "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["e_pos_rms"] <= 0.05
    notices = [
        (t * 1e-9, m["message"])
        for t, m in open_log(out["log"]).messages("/events")
        if m["message"].startswith("controller: ")
    ]
    [(t_fault, fault), (t_back, back)] = notices
    assert fault.startswith("controller: encoder fault: rl frozen")
    # the hold starts at 8 s: the third unchanged reading is at 8.02 s
    assert 8.0 <= t_fault <= 8.0 + (N_FROZEN - 1) * TS + 1e-6
    assert back == "controller: encoder recovered: rl plausible again, re-synchronised"
    assert 8.5 < t_back <= 8.5 + 3 * TS + 1e-6


def _resync_step_nm(sets: list[str]) -> float:
    series = run_scenario(load_scenario("s-encoder-dropout", sets)).result.series
    t, tau = series["t_s"][1:], np.diff(series["motor_torque_cmd_nm"][:, 2])
    after = (t >= 8.5 - 1e-6) & (t <= 8.6)
    return float(np.abs(tau[after]).max())


def test_resync_is_bumpless():
    assert _resync_step_nm([]) <= MAX_RESYNC_STEP_NM
    # without the check the held angle's return is a torque step: the bound means something
    assert _resync_step_nm(["controller.gains.belt.encoder_check.enabled=false"]) > (
        MAX_RESYNC_STEP_NM
    )


def test_a_held_reading_with_noise_on_top_is_detected_as_stalled():
    # held angle and speed (10 rad/s), with 0.01 rad / 0.5 rad/s of noise: never exactly frozen
    rng = np.random.default_rng(3)
    check = _check()
    angle = _moving(check, 50)
    window = EncoderCheckSettings().stall_periods
    results = []
    for _ in range(window + 2):
        noisy = angle + 0.01 * rng.standard_normal()
        results.append(check.update(0, noisy, 10.0, 10.0 + 0.5 * rng.standard_normal()))
    assert False in results
    # the window still holds live moves at first; it is full of held ones by `window` periods
    assert results.index(False) <= window
    [notice] = check.take_notices()
    assert "stalled" in notice


def test_a_live_reading_slower_than_its_reference_is_not_stalled():
    # a wheel short of torque lags its reference: its angle still integrates its own speed
    check = _check()
    angle = 0.0
    for _ in range(300):
        angle += 2.0 * TS
        assert check.update(0, angle, 10.0, 2.0)
    assert check.detections == 0


def test_held_encoder_with_noise_is_ridden_through_on_both_plants():
    for plant in ("mujoco", "reference"):
        scenario = load_scenario(
            "s-encoder-held-noise",
            [f"plant={plant}", "duration_s=3", "events[0].t_s=1.5", "events[1].t_s=1.5"],
        )
        outcome = run_scenario(scenario)
        found = [t for t, m in outcome.events if "encoder fault: rl stalled" in m]
        assert len(found) == 1 and 1.5 < found[0] < 1.6, outcome.events
        assert outcome.result.metrics["e_pos_rms"] < 5e-3

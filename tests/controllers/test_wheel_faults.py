"""Lost-wheel handling: the torque-residual detector, re-allocation, the reference governor."""

import math

import numpy as np
import pytest

from ssmr_mj.controllers.allocation import AllocationSettings, ControlAllocation
from ssmr_mj.controllers.governor import GovernorSettings, ReferenceGovernor
from ssmr_mj.controllers.wheel_check import WheelCheck, WheelCheckSettings
from ssmr_mj.robot.params import SIGMA, RobotParams
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario
from ssmr_mj.task.trajectories import STrajectory

TS = 0.01
N_DETECT = WheelCheckSettings().detect_periods


def _fed(check: WheelCheck, command, applied, periods: int) -> list[list[bool]]:
    out = []
    for _ in range(periods):
        check.commanded(command)
        out.append(list(check.update(applied)))
    return out


def test_a_wheel_applying_nothing_is_lost_after_the_stated_periods():
    check = WheelCheck(WheelCheckSettings())
    cmd = [0.3, 0.3, -0.2, 0.3]
    _fed(check, cmd, cmd, 20)  # healthy: applied = commanded
    assert check.detections == 0
    lost = _fed(check, cmd, [0.3, 0.0, -0.2, 0.3], N_DETECT)
    assert [row[1] for row in lost] == [False] * (N_DETECT - 1) + [True]
    assert not any(row[i] for row in lost for i in (0, 2, 3))
    [notice] = check.take_notices()
    assert notice.startswith("wheel fault: fr gives no torque")


def test_a_lowered_torque_limit_or_a_small_command_is_not_a_lost_wheel():
    check = WheelCheck(WheelCheckSettings())
    # capped at 0.1 N m of 0.5 commanded: ratio 0.2, but 0.1 N m is applied
    _fed(check, [0.5, 0.5, 0.5, 0.5], [0.1, 0.1, 0.1, 0.1], 50)
    # too small a command to judge by, even if nothing is applied
    _fed(check, [0.01, -0.01, 0.0, 0.015], [0.0, 0.0, 0.0, 0.0], 50)
    assert check.detections == 0 and not any(check.lost)


def test_a_lost_wheel_recovers_after_the_stated_good_periods():
    check = WheelCheck(WheelCheckSettings())
    cmd = [0.3] * 4
    _fed(check, cmd, [0.0, 0.3, 0.3, 0.3], N_DETECT)
    assert check.lost[0]
    back = _fed(check, cmd, cmd, WheelCheckSettings().recover_periods)
    assert [row[0] for row in back][-2:] == [True, False]
    assert check.take_notices()[-1].startswith("wheel recovered: fl")


def test_reallocation_gives_the_lost_wheel_nothing_and_keeps_both_totals():
    robot = RobotParams()
    alloc = ControlAllocation(AllocationSettings(compensate_lateral_friction=False), robot)
    loads = [robot.total_mass_kg * 9.81 / 4] * 4
    healthy = list(alloc.allocate(10.0, 2.0, 0.3, 0.0, 0.0, loads))
    alloc.available = [False, True, True, True]
    forces = list(alloc.allocate(10.0, 2.0, 0.3, 0.0, 0.0, loads))
    assert forces[0] == 0.0
    assert not alloc.force_clipped and not alloc.yaw_saturated
    for f in (healthy, forces):
        assert sum(f) == pytest.approx(10.0, abs=1e-9)
        yaw = sum(SIGMA[i] * robot.track_m / 2 * f[i] for i in range(4))
        assert yaw == pytest.approx(2.0, abs=1e-2)
    # the left side's whole share moved to the rear-left wheel
    assert forces[2] == pytest.approx(healthy[0] + healthy[2], abs=1e-6)


def test_the_governor_keeps_the_timed_reference_bit_for_bit_until_it_acts():
    traj = STrajectory()
    gov = ReferenceGovernor(GovernorSettings())
    for k in range(200):
        t = k * TS
        got = gov.sample(traj, t, saturated=True, degraded=False)  # on_fault: not degraded
        want = traj.sample(t)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def test_the_governor_slows_at_the_stated_rate_and_its_reference_is_consistent():
    traj = STrajectory()
    st = GovernorSettings()
    gov = ReferenceGovernor(st)
    samples = [gov.sample(traj, k * TS, saturated=True, degraded=True) for k in range(120)]
    # rho falls by slow_rate * T_s per period down to its floor
    assert gov.scale == st.min_scale
    gov2 = ReferenceGovernor(st)
    for k in range(11):
        gov2.sample(traj, k * TS, saturated=True, degraded=True)
    assert gov2.scale == pytest.approx(1 - 10 * st.slow_rate_1ps * TS, rel=1e-12)
    # the returned velocity is the derivative of the returned position (catches rho vs 1/rho)
    pos = np.array([s[0] for s in samples])
    vel = np.array([s[1] for s in samples])
    fd = (pos[2:] - pos[:-2]) / (2 * TS)
    assert np.max(np.abs(fd - vel[1:-1])) < 0.02 * np.max(np.abs(vel))
    # and it recovers at the stated rate once the allocation no longer saturates
    for k in range(120, 130):
        gov.sample(traj, k * TS, saturated=False, degraded=True)
    assert gov.scale == pytest.approx(st.min_scale + 10 * st.recover_rate_1ps * TS, rel=1e-9)


def test_the_governor_back_at_rho_1_keeps_its_lag_and_the_timed_reference_behind_it():
    traj, st = STrajectory(), GovernorSettings()
    gov = ReferenceGovernor(st)
    for k in range(50):
        gov.sample(traj, k * TS, saturated=True, degraded=True)
    k = 50
    while gov.scale < 1.0:
        gov.sample(traj, k * TS, saturated=False, degraded=True)
        k += 1
    lag = gov.lag_s
    assert 0.1 < lag < 2.0  # it slowed for 0.5 s and came back over 3 s
    for j in range(k, k + 20):  # the lag grows by (1 - rho) dt = 0: t - lag, bit for bit
        got = gov.sample(traj, j * TS, saturated=False, degraded=True)
        assert gov.lag_s == lag and gov.scale == 1.0 and gov.scale_rate_1ps == 0.0
        want = traj.sample(j * TS - lag)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def test_the_governor_off_never_slows():
    gov = ReferenceGovernor(GovernorSettings(mode="off"))
    for k in range(50):
        gov.sample(STrajectory(), k * TS, saturated=True, degraded=True)
    assert gov.scale == 1.0 and gov.lag_s == 0.0


def _lost_wheel(plant: str, *sets: str) -> dict:
    scenario = load_scenario(
        "s-lost-wheel", [f"plant={plant}", "duration_s=8", "events[0].t_s=2.0", *sets]
    )
    outcome = run_scenario(scenario)
    assert outcome.status == "completed", outcome.reason
    return outcome.result.metrics


@pytest.mark.parametrize("plant", ["mujoco", "reference"])
def test_a_lost_wheel_is_detected_in_three_periods_and_the_path_is_kept(plant):
    m = _lost_wheel(plant)
    assert m["fault_detections"] == 1
    assert m["fault_detection_latency_s"] == pytest.approx(N_DETECT * TS, abs=1e-9)
    # measured 10.7 / 10.3 mm (mujoco / reference); 36 / 44 mm without detection and governor
    assert m["path_error_rms"] < 0.02
    off = _lost_wheel(
        plant, "controller.gains.wheel_check.enabled=false", "controller.gains.governor.mode=off"
    )
    assert math.isnan(off["fault_detection_latency_s"])
    assert off["path_error_rms"] > 2.5 * m["path_error_rms"]
    # the governor gives up timing: less of the path is driven in the same time
    assert m["path_coverage"] < off["path_coverage"]

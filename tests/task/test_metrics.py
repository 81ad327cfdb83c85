import math

import numpy as np
import pytest

from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.robot.params import SIGMA, RobotParams
from ssmr_mj.run.registry import create_controller
from ssmr_mj.run.runner import run_closed_loop
from ssmr_mj.task.metrics import PAPER_METRIC_KEYS, compute_metrics
from ssmr_mj.task.trajectories import Circle

ROBOT = RobotParams()
L = 0.3


def synthetic(n=1000, dt=0.01, e=(0.01, -0.02), wheel_offset=0.0):
    """A straight run along x at 1 m/s with a constant tracked-point error."""
    t = np.arange(n) * dt
    ref = np.stack((t, np.zeros(n)), axis=1)
    pose = np.stack((t - L + e[0], np.full(n, e[1]), np.zeros(n)), axis=1)
    vel = np.tile([1.0, 0.0, 0.0], (n, 1))
    wheel = np.full((n, 4), 1.0 / ROBOT.wheel_radius_m + wheel_offset)
    return dict(
        t_s=t,
        pose=pose,
        body_velocity=vel,
        wheel_speed_radps=wheel,
        motor_torque_nm=np.full((n, 4), 0.1),
        reference_pos_m=ref,
        reference_vel_mps=np.tile([1.0, 0.0], (n, 1)),
        reference_acc_mps2=np.zeros((n, 2)),
        robot=ROBOT,
        lookahead_m=L,
    )


def test_constant_errors_and_exact_kinematic_wheels():
    m = compute_metrics(**synthetic())
    assert m["e_x_rms"] == pytest.approx(0.01) and m["e_x_max"] == pytest.approx(0.01)
    assert m["e_y_rms"] == pytest.approx(0.02) and m["e_y_max"] == pytest.approx(0.02)
    assert m["lateral_error_rms"] == pytest.approx(0.02)
    assert m["along_track_error_rms"] == pytest.approx(0.01)
    assert m["e_r_rms"] == pytest.approx(0.0, abs=1e-12)
    assert m["slip_long_max"] == pytest.approx(0.0, abs=1e-12)
    assert m["torque_tv_per_s"] == 0.0
    assert m["duration_s"] == pytest.approx(10.0)
    # energy: 4 motors x 0.1 N m x (k / r) rad/s x 10 s
    assert m["energy_j"] == pytest.approx(4 * 0.1 * 40 / 0.15 * 10.0)
    assert m["torque_limit_fraction"] == 0.0


def test_wheel_speed_error_is_e_r_in_metres_per_second():
    m = compute_metrics(**synthetic(wheel_offset=0.2))
    assert m["e_r_rms"] == pytest.approx(0.15 * 0.2)
    assert m["slip_long_rms"] == pytest.approx(0.15 * 0.2)


def test_torque_chattering_and_limit_fraction():
    data = synthetic(n=101)
    tau = np.where(np.arange(101)[:, None] % 2 == 0, 0.25, -0.25) * np.ones((1, 4))
    data["motor_torque_nm"] = tau
    m = compute_metrics(**data)
    # 100 jumps of 0.5 N m over 101 samples x 0.01 s
    assert m["torque_tv_per_s"] == pytest.approx(100 * 0.5 / 1.01)
    assert m["torque_limit_fraction"] == 1.0 and m["torque_limit_any_fraction"] == 1.0
    assert m["net_work_j"] == pytest.approx(4 * 0.25 * 40 / 0.15 * 0.01 * 1.0, rel=1e-9)


def test_e_r_uses_curvature_times_speed():
    # a circle of radius 2 at 0.5 m/s: wheels exactly at (v + sigma b/2 v/R)/r give e_r = 0
    c = Circle(radius_m=2.0, speed_mps=0.5)
    n = 50
    t = np.arange(n) * 0.01
    s = [c.sample(x) for x in t]
    wheel = np.tile([(0.5 + sg * 0.2 * 0.25) / 0.15 for sg in SIGMA], (n, 1))
    m = compute_metrics(
        t_s=t,
        pose=np.zeros((n, 3)),
        body_velocity=np.zeros((n, 3)),
        wheel_speed_radps=wheel,
        motor_torque_nm=np.zeros((n, 4)),
        reference_pos_m=np.array([p for p, _, _ in s]),
        reference_vel_mps=np.array([v for _, v, _ in s]),
        reference_acc_mps2=np.array([a for _, _, a in s]),
        robot=ROBOT,
        lookahead_m=L,
    )
    assert m["e_r_rms"] == pytest.approx(0.0, abs=1e-9)


def test_a_run_can_be_rescored_from_its_series():
    res = run_closed_loop(
        ReferencePlant(),
        create_controller("coordinated_arc"),
        Circle(),
        duration_s=2.0,
        lookahead_m=L,
    )
    s = res.series
    again = compute_metrics(
        t_s=s["t_s"],
        pose=s["pose"],
        body_velocity=s["body_velocity"],
        wheel_speed_radps=s["wheel_speed_radps"],
        motor_torque_nm=s["motor_torque_nm"],
        reference_pos_m=s["reference_pos_m"],
        reference_vel_mps=s["reference_vel_mps"],
        reference_acc_mps2=s["reference_acc_mps2"],
        robot=ROBOT,
        lookahead_m=L,
        motor_speed_radps=s["motor_speed_radps"],
    )
    assert again == res.metrics
    for key in PAPER_METRIC_KEYS:
        assert math.isfinite(res.metrics[key])

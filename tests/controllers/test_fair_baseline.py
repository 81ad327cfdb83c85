"""The dynamics baseline with the proposed controller's model terms (a fair baseline).

``DynamicArcGains.model_feedforward`` adds the lateral-friction yaw moment, J_eq thetaddot and
the drive friction to (41) (docs/controllers.md, docs/results.md "A fair dynamics baseline").
The unit cases check each term's sign and size against the formula it stands for; the run
checks that on the reference plant the fair variant is not worse than the paper's plain one.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from ssmr_mj.controllers.dynamic_arc import DynamicArc, DynamicArcGains, ModelFeedforward
from ssmr_mj.controllers.tyre import normalized_force
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import CHI, SIGMA, RobotParams
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario
from ssmr_mj.task.controller import ControlContext
from ssmr_mj.task.trajectories import make_trajectory

# a motor limit no step below reaches, so the torque differences are the terms themselves
ROBOT = RobotParams().replace(motor_torque_limit_nm=10.0)


def _observation(v_x: float, v_y: float, omega: float, wheel_speed: float) -> Observation:
    zero = np.zeros(4)
    k = ROBOT.drive_ratio
    return Observation(
        t_s=1.0,
        pose=np.array((1.0 - 0.3, 1.2, 0.0)),  # o_z near the S reference at t = 1 s
        body_velocity=np.array((v_x, v_y, omega)),
        wheel_angle_rad=zero,
        wheel_speed_radps=np.full(4, wheel_speed),
        motor_angle_rad=zero,
        motor_speed_radps=np.full(4, wheel_speed * k),
        suspension_deflection_m=zero,
        imu_gyro_radps=np.zeros(3),
        imu_accel_mps2=np.zeros(3),
        imu_quat=np.array((1.0, 0.0, 0.0, 0.0)),
        wheel_normal_load_n=np.full(4, ROBOT.total_mass_kg * 9.81 / 4),
        motor_torque_nm=zero,
    )


def _step(
    obs: Observation, command: tuple[float, float] | None = None, **terms: bool
) -> tuple[np.ndarray, DynamicArc]:
    """One first step; ``command`` replaces the chassis ARC's (u_x N, u_phi N m)."""
    ctl = DynamicArc(DynamicArcGains(model_feedforward=ModelFeedforward(**terms)))
    ctl.reset(
        ControlContext(
            robot=ROBOT,
            control_period_s=0.01,
            trajectory=make_trajectory("s"),
            lookahead_m=0.3,
            rng=np.random.default_rng(0),
        )
    )
    if command is not None:
        ctl.chassis.step = lambda *args, **kwargs: command  # type: ignore[method-assign]
    return ctl.step(1.0, obs), ctl


def test_default_is_the_papers_baseline():
    ff = DynamicArcGains().model_feedforward
    assert not (ff.lateral_friction or ff.reflected_inertia or ff.drive_friction)
    obs = _observation(1.0, 0.0, 0.0, 1.0 / ROBOT.wheel_radius_m)
    tau, ctl = _step(obs)
    u_x, u_phi = ctl.chassis.force_n
    r, k, b = ROBOT.wheel_radius_m, ROBOT.drive_ratio, ROBOT.track_m
    expected = [r * (u_x / 4 + SIGMA[i] * u_phi / (2 * b)) / k for i in range(4)]
    assert tau == pytest.approx(expected, rel=1e-12)
    assert "drive_feedforward_nm" not in ctl.internals()  # the plain run's logs unchanged


def test_drive_friction_adds_damping_and_coulomb_at_the_measured_speed():
    w = 1.0 / ROBOT.wheel_radius_m  # 6.7 rad/s: c_eq w = 0.6 N m, A_f 0.085 N m at the wheel
    obs = _observation(1.0, 0.0, 0.0, w)
    plain, _ = _step(obs)
    fair, _ = _step(obs, drive_friction=True)
    wheel = ROBOT.drive_damping_nms * w + ROBOT.shaft_friction_nm * (2 / math.pi) * math.atan(
        w / 0.05
    )
    assert fair - plain == pytest.approx(np.full(4, wheel / ROBOT.drive_ratio), rel=1e-9)
    # and it opposes the speed: backwards it is the same torque, negative
    back, _ = _step(_observation(1.0, 0.0, 0.0, -w), drive_friction=True)
    plain_back, _ = _step(_observation(1.0, 0.0, 0.0, -w))
    assert back - plain_back == pytest.approx(np.full(4, -wheel / ROBOT.drive_ratio), rel=1e-9)


def test_reflected_inertia_adds_j_eq_times_the_commanded_wheel_acceleration():
    obs = _observation(0.9, 0.02, 0.3, 6.0)
    plain, _ = _step(obs)
    fair, ctl = _step(obs, reflected_inertia=True)
    u_x, u_phi = ctl.chassis.force_n
    m, j = ROBOT.total_mass_kg, ROBOT.yaw_inertia_kgm2
    r, k, hb = ROBOT.wheel_radius_m, ROBOT.drive_ratio, ROBOT.track_m / 2
    a_x, a_w = u_x / m + 0.3 * 0.02, u_phi / j
    expected = [
        ROBOT.reflected_inertia_kgm2 * (a_x + SIGMA[i] * hb * a_w) / (r * k) for i in range(4)
    ]
    assert abs(u_x) > 1.0 and abs(u_phi) > 0.5  # the case exercises both parts
    assert fair - plain == pytest.approx(expected, rel=1e-9)
    # the term amplifies the command along u: (J_eq / r^2) / (m / 4) = 1.65 at the nominal robot
    f = np.array(ctl.internals()["force_ref_n"])
    along = (fair - plain) * k / r
    assert np.sum(along) / np.sum(f) == pytest.approx(
        4 * ROBOT.reflected_inertia_kgm2 / (r * r * m) * (1 + m * 0.3 * 0.02 / u_x), rel=1e-9
    )


def test_lateral_friction_moment_resists_the_yaw_rate():
    # omega = 0.02 rad/s: lateral slips of -+6 mm/s at the axles, S_f(0.54) = 0.32 of f_k N;
    # no chassis demand, so the only longitudinal force is the one that cancels M_y
    obs = _observation(0.0, 0.0, 0.02, 0.0)
    plain, _ = _step(obs, (0.0, 0.0))
    fair, ctl = _step(obs, (0.0, 0.0), lateral_friction=True)
    m_y = ctl.lateral_moment_nm
    r, k, b = ROBOT.wheel_radius_m, ROBOT.drive_ratio, ROBOT.track_m
    assert fair - plain == pytest.approx([-SIGMA[i] * m_y * r / (2 * b * k) for i in range(4)])
    assert m_y < 0  # the front wheels slide right, the rear left: the moment opposes omega
    # pure-lateral bound: (l/2) sum |chi_i| f_k N S_f(k_s |s_y|); longitudinal slip only lowers it
    n = ROBOT.total_mass_kg * 9.81 / 4
    s_y = ROBOT.wheelbase_m / 2 * 0.02
    bound = ROBOT.wheelbase_m / 2 * sum(abs(c) for c in CHI) * ROBOT.tyre_friction * n
    bound *= (2 / math.pi) * math.atan(90.0 * s_y)
    assert 0.5 * bound < -m_y <= bound * (1 + 1e-9)
    # M_y is the tyre model (8) at the slip that gives the applied forces (docs/model.md (M10))
    al = ctl.allocation
    fy = [
        ROBOT.tyre_friction * n * normalized_force(al.slip_mps[i], -CHI[i] * s_y, 90.0)[1]
        for i in range(4)
    ]
    assert m_y == pytest.approx(ROBOT.wheelbase_m / 2 * sum(CHI[i] * fy[i] for i in range(4)))
    f_applied = ctl.internals()["force_ref_n"]
    for i in range(4):
        f_x = ROBOT.tyre_friction * n * normalized_force(al.slip_mps[i], -CHI[i] * s_y, 90.0)[0]
        assert f_x == pytest.approx(f_applied[i], abs=0.05)  # the yaw solve's 0.01 N m tolerance
    # the right wheels (sigma = +1) get the extra force that turns against the friction
    assert all((fair[i] - plain[i]) * SIGMA[i] > 0 for i in range(4))


@functools.cache
def _reference(trajectory: str, duration_s: float, fair: bool) -> dict[str, float]:
    sets = [
        "plant=reference",
        "controller.name=dynamic_arc",
        f"duration_s={duration_s}",
    ]
    if fair:
        sets += [
            f"controller.gains.model_feedforward.{term}=true"
            for term in ("lateral_friction", "reflected_inertia", "drive_friction")
        ]
    outcome = run_scenario(load_scenario(f"{trajectory}-flat", sets))
    assert outcome.status == "completed", outcome.reason
    return outcome.result.metrics


@pytest.mark.parametrize("trajectory, duration_s", [("s", 8.0), ("figure8", 30.0)])
def test_fair_variant_is_not_worse_on_the_reference_plant(trajectory, duration_s):
    # measured (plain -> fair): S 8 s e_x 1.2e-2 -> 1.1e-3, e_y 1.1e-2 -> 1.5e-3, TV 0.060 ->
    # 0.075; figure-eight 30 s e_x 1.9e-3 -> 2.7e-5, e_y 1.7e-3 -> 2.4e-5, TV 0.0057 -> 0.0063.
    # Position: at most half the plain error (measured 0.09-0.13 and 0.014 of it; without J_eq
    # the S e_x ratio is 0.64 over 20 s, so a lost or sign-flipped term fails). Torque TV: the
    # feed-forwards follow the command's acceleration, so it rises 11-24%; 1.5x is the margin.
    plain = _reference(trajectory, duration_s, False)
    fair = _reference(trajectory, duration_s, True)
    for key in ("e_x_rms", "e_y_rms"):
        assert fair[key] < 0.5 * plain[key], (key, fair[key], plain[key])
    assert fair["torque_tv_per_s"] < 1.5 * plain["torque_tv_per_s"]

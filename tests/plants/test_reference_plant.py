import math

import numpy as np
import pytest

from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.robot.params import GRAVITY_MPS2, SIGMA, RobotParams

ROBOT = RobotParams()


def drag_torque_nm(omega, w0=0.05):
    """c_eq omega + A_f (2/pi) atan(omega / w0): the drive's loss at the wheel, N m."""
    return ROBOT.drive_damping_nms * omega + ROBOT.shaft_friction_nm * 2 / math.pi * math.atan(
        omega / w0
    )


def test_observation_fields_static_loads_and_encoder_ratio():
    plant = ReferencePlant()
    obs = plant.reset(InitialState(x_m=1.0, y_m=-2.0, yaw_rad=0.4, v_x_mps=1.0, omega_radps=0.2))
    np.testing.assert_allclose(obs.wheel_normal_load_n, ROBOT.mass_kg * GRAVITY_MPS2 / 4)
    np.testing.assert_allclose(
        obs.wheel_speed_radps, [(1.0 + s * 0.2 * 0.2) / 0.15 for s in SIGMA]
    )  # kinematic wheel speeds of (40)
    for _ in range(10):
        obs = plant.step(np.full(4, 0.02))
    assert obs.t_s == pytest.approx(0.1)
    assert plant.time_s == pytest.approx(0.1)
    np.testing.assert_allclose(obs.motor_angle_rad, 40.0 * obs.wheel_angle_rad)
    np.testing.assert_allclose(obs.motor_speed_radps, 40.0 * obs.wheel_speed_radps)
    np.testing.assert_allclose(obs.suspension_deflection_m, 0.0)
    assert obs.imu_gyro_radps[2] == obs.body_velocity[2]
    assert obs.imu_accel_mps2[2] == pytest.approx(GRAVITY_MPS2)
    yaw = obs.pose[2]
    np.testing.assert_allclose(obs.imu_quat, [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])


def test_straight_travel_at_v_equal_omega_r_with_the_drag_torque():
    plant = ReferencePlant()
    v = 1.0
    omega = v / ROBOT.wheel_radius_m
    tau = drag_torque_nm(omega) / ROBOT.drive_ratio  # exactly balances the drive losses
    obs = plant.reset(InitialState(v_x_mps=v))
    for _ in range(300):
        obs = plant.step(np.full(4, tau))
    assert obs.body_velocity[0] == pytest.approx(v, abs=1e-6)
    np.testing.assert_allclose(obs.wheel_speed_radps, omega, atol=1e-5)
    assert obs.pose[0] == pytest.approx(3.0, abs=1e-5)
    assert abs(obs.pose[1]) < 1e-9 and abs(obs.pose[2]) < 1e-9


def test_steady_speed_under_constant_torque_is_the_drive_balance():
    # no body drag: steady state has F_x = 0, so k tau = c_eq omega + A_f S(omega) per wheel
    plant = ReferencePlant()
    tau = 0.05
    obs = plant.reset(InitialState())
    for _ in range(4000):  # time constant (m r^2 / 4 + J_eq) / c_eq ~ 3 s
        obs = plant.step(np.full(4, tau))
    omega = obs.wheel_speed_radps[0]
    assert ROBOT.drive_ratio * tau == pytest.approx(drag_torque_nm(omega), rel=1e-3)
    assert obs.body_velocity[0] == pytest.approx(omega * ROBOT.wheel_radius_m, rel=1e-3)


def test_torque_is_clipped_and_non_finite_state_raises():
    plant = ReferencePlant()
    plant.reset(InitialState())
    obs = plant.step(np.array([1.0, -1.0, 0.1, 0.0]))
    np.testing.assert_allclose(obs.motor_torque_nm, [0.25, -0.25, 0.1, 0.0])
    with pytest.raises(PhysicsError):
        plant.step(np.array([math.nan, 0.0, 0.0, 0.0]))


def test_settings_are_validated():
    with pytest.raises(ConfigError):
        ReferencePlant(physics_timestep_s=1e-3)  # above 0.5 ms
    with pytest.raises(ConfigError):
        ReferencePlant(physics_timestep_s=3e-4, control_period_s=0.01)  # not an integer ratio
    with pytest.raises(ConfigError):
        ReferencePlant(integrator="verlet")


def _turn(integrator, dt):
    plant = ReferencePlant(physics_timestep_s=dt, integrator=integrator)
    plant.reset(InitialState(v_x_mps=0.5))
    tau = np.array([-0.05, 0.2, -0.05, 0.2])  # left wheels brake, right drive: a left skid turn
    for _ in range(300):
        obs = plant.step(tau)
    return obs


def test_euler_at_half_a_millisecond_agrees_with_rk4_at_a_tenth():
    eu, rk = _turn("euler", 5e-4), _turn("rk4", 1e-4)
    assert rk.body_velocity[2] > 0.3  # it does turn left
    np.testing.assert_allclose(eu.pose[:2], rk.pose[:2], atol=5e-3)
    assert eu.pose[2] == pytest.approx(rk.pose[2], abs=5e-3)
    np.testing.assert_allclose(eu.body_velocity, rk.body_velocity, atol=5e-3)


def test_skid_turn_force_balance():
    # steady turn: sum F_y = m omega v_x (centripetal) and the yaw moment balances
    plant = ReferencePlant()
    plant.reset(InitialState(v_x_mps=0.5))
    tau = np.array([-0.05, 0.2, -0.05, 0.2])
    for _ in range(600):
        obs = plant.step(tau)
    v_x, v_y, w = obs.body_velocity
    f = plant.tyre_force_n
    assert f[:, 1].sum() == pytest.approx(ROBOT.mass_kg * w * v_x, rel=2e-2, abs=0.2)
    moment = 0.2 * (SIGMA * f[:, 0]).sum() + 0.3 * (f[0, 1] + f[1, 1] - f[2, 1] - f[3, 1])
    assert abs(moment) < 0.2  # N m, against ~20 N m from each of the two terms
    assert abs(0.2 * (SIGMA * f[:, 0]).sum()) > 5.0


def test_load_transfer_moves_load_rearward_when_accelerating():
    plant = ReferencePlant(load_transfer=True, cg_height_m=0.17)
    plant.reset(InitialState())
    obs = plant.step(np.full(4, 0.25))
    n = obs.wheel_normal_load_n
    assert n.sum() == pytest.approx(ROBOT.mass_kg * GRAVITY_MPS2)
    a_x = obs.imu_accel_mps2[0]
    assert a_x > 0.5
    expected = ROBOT.mass_kg * a_x * 0.17 / (2 * ROBOT.wheelbase_m)
    assert n[2] - n[0] == pytest.approx(2 * expected, rel=0.05)

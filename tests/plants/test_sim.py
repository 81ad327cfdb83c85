"""Closed-form physics of the MuJoCo plant (tiers a-c, docs/model.md §10)."""

import math

import mujoco
import numpy as np
import pytest

from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.robot import names
from ssmr_mj.robot.params import GRAVITY_MPS2, WHEELS, RobotParams
from ssmr_mj.terrain import PRESET_NAMES, make_terrain


@pytest.fixture(scope="module")
def flat():
    return Simulation(terrain="flat")


def settle(sim, seconds=1.5):
    obs = sim.reset(InitialState())
    for _ in range(round(seconds / sim.control_period_s)):
        obs = sim.step(np.zeros(4))
    return obs


def test_static_loads_are_a_quarter_of_the_weight(flat):
    obs = settle(flat)
    expected = 18.0 * GRAVITY_MPS2 / 4
    np.testing.assert_allclose(obs.wheel_normal_load_n, expected, rtol=0.10)
    assert obs.wheel_normal_load_n.sum() == pytest.approx(4 * expected, rel=0.01)


def test_static_sag_in_documented_range(flat):
    settle(flat)
    model, data = flat.model, flat.data
    robot = flat.robot
    ratio = robot.arm_length_m / robot.damper_lever_m
    for w in WHEELS:
        tendon = model.tendon(names.damper(w)).id
        free = model.tendon_lengthspring[tendon][0]
        sag = (free - data.ten_length[tendon]) * ratio
        assert 0.010 <= sag <= 0.020, (w, sag)
        assert sag == pytest.approx(robot.suspension_sag_m, rel=0.1)


def test_equal_torques_roll_straight_at_v_equals_omega_r():
    sim = Simulation(terrain="flat")
    obs = sim.reset(InitialState())
    torque = np.full(4, 0.03)
    x_start = None
    for k in range(1200):
        obs = sim.step(torque)
        if k == 200:
            x_start, yaw_start = obs.pose[0], obs.pose[2]
    v = obs.body_velocity[0]
    rolling = obs.wheel_speed_radps.mean() * sim.robot.wheel_radius_m
    assert v > 0.5
    assert v == pytest.approx(rolling, rel=0.03)
    assert obs.pose[0] - x_start > 5.0
    # Heading drift over the run, scaled to 10 m of travel.
    drift = abs(obs.pose[2] - yaw_start) * 10.0 / (obs.pose[0] - x_start)
    assert math.degrees(drift) < 1.0
    ratio = obs.motor_angle_rad / obs.wheel_angle_rad
    np.testing.assert_allclose(ratio, 40.0, rtol=0.01)


def test_opposite_torques_turn_counter_clockwise():
    sim = Simulation(terrain="flat")
    obs = sim.reset(InitialState())
    for _ in range(100):
        obs = sim.step(np.array([-0.2, 0.2, -0.2, 0.2]))
    assert obs.body_velocity[2] > 0.1  # right wheels forward: yaw left (CCW)
    assert obs.pose[2] > 0.02
    obs = sim.reset(InitialState())
    for _ in range(100):
        obs = sim.step(np.array([0.2, -0.2, 0.2, -0.2]))
    assert obs.body_velocity[2] < -0.1


def test_belt_resonance_matches_two_mass_formula():
    """Lifted wheel: ring the belt and compare the frequency with docs/model.md (M5)."""
    robot = RobotParams(belt_span_stiffness_npm=1e5)
    sim = Simulation(terrain="flat", robot=robot)
    model, data = sim.model, sim.data
    model.opt.gravity[:] = 0
    sim.reset(InitialState())
    data.qpos[2] += 1.0  # lift the robot clear of the ground
    hinges = [model.joint(names.hinge(w)).dofadr[0] for w in WHEELS]
    model.dof_armature[hinges] = 1e3  # hold the arms still: the formula has a fixed housing
    gear = model.joint(names.gearbox("fl")).dofadr[0]
    data.qvel[gear] = 1.0
    belt = model.tendon(names.belt("fl")).id
    samples = []
    for _ in range(4000):
        mujoco.mj_step(model, data)
        samples.append(data.ten_length[belt])
    signal = np.asarray(samples) - np.mean(samples)
    crossings = np.flatnonzero(np.diff(np.signbit(signal)))
    period = 2 * np.mean(np.diff(crossings)) * model.opt.timestep
    assert 1 / period == pytest.approx(robot.belt_resonance_hz, rel=0.10)
    assert robot.belt_resonance_hz == pytest.approx(21.3, rel=0.02)


def test_same_inputs_give_bit_identical_states():
    def run():
        sim = Simulation(terrain="iso-c")
        sim.reset(InitialState(v_x_mps=0.5))
        rng = np.random.default_rng(7)
        states = []
        for _ in range(150):
            sim.step(rng.uniform(-0.25, 0.25, 4))
            states.append(sim.get_state())
        return np.array(states)

    a, b = run(), run()
    assert np.array_equal(a, b)


def test_state_round_trip_replays_exactly(flat):
    flat.reset(InitialState(v_x_mps=1.0))
    for _ in range(20):
        flat.step(np.full(4, 0.1))
    saved = flat.get_state()
    first = [flat.step(np.full(4, 0.05)).pose.copy() for _ in range(20)]
    flat.set_state(saved)
    second = [flat.step(np.full(4, 0.05)).pose.copy() for _ in range(20)]
    assert np.array_equal(np.array(first), np.array(second))


def test_torques_are_clipped_to_the_motor_limit(flat):
    flat.reset(InitialState())
    obs = flat.step(np.array([5.0, -5.0, 0.1, 0.0]))
    np.testing.assert_allclose(obs.motor_torque_nm, [0.25, -0.25, 0.1, 0.0])


def test_non_finite_command_raises_physics_error(flat):
    flat.reset(InitialState())
    with pytest.raises(PhysicsError, match="diverged at t"):
        flat.step(np.array([np.nan, 0, 0, 0]))


def test_control_period_must_be_a_multiple_of_the_timestep():
    with pytest.raises(ConfigError, match="control_period_s"):
        Simulation(terrain="flat", control_period_s=0.0105)


def test_initial_state_on_the_move(flat):
    obs = flat.reset(InitialState(x_m=1.0, y_m=2.0, yaw_rad=0.5, v_x_mps=1.0, omega_radps=0.3))
    np.testing.assert_allclose(obs.pose, [1.0, 2.0, 0.5], atol=1e-9)
    np.testing.assert_allclose(obs.body_velocity, [1.0, 0.0, 0.3], atol=1e-9)
    expected = (1.0 + np.array([-1, 1, -1, 1]) * 0.2 * 0.3) / 0.15
    np.testing.assert_allclose(obs.wheel_speed_radps, expected, atol=1e-9)


def test_observation_units_at_rest(flat):
    obs = settle(flat, 1.0)
    np.testing.assert_allclose(obs.imu_accel_mps2, [0, 0, GRAVITY_MPS2], atol=0.05)
    np.testing.assert_allclose(obs.imu_gyro_radps, 0, atol=1e-3)
    np.testing.assert_allclose(np.abs(obs.imu_quat), [1, 0, 0, 0], atol=1e-3)
    np.testing.assert_allclose(obs.suspension_deflection_m, 0, atol=1e-3)


@pytest.mark.parametrize("terrain", PRESET_NAMES)
def test_every_terrain_steps_under_random_torques_without_warnings(terrain):
    sim = Simulation(terrain=make_terrain(terrain, seed=3))
    sim.reset(InitialState(v_x_mps=0.5))
    rng = np.random.default_rng(11)
    for _ in range(500):  # 5 s
        obs = sim.step(rng.uniform(-0.25, 0.25, 4))
    assert int(np.sum(sim.data.warning.number)) == 0
    assert np.isfinite(obs.pose).all()
    assert sim.data.qpos[2] > 0.05  # still on its wheels, not fallen through the ground

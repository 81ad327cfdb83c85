"""The tracking task as a ``dm_env.Environment``: for agents and tools of the dm_control world.

A step holds four motor torques for one control period on the MuJoCo plant. The observation
is the plant's ``Observation`` plus the tracked point's error to the reference. The reward is
minus the tracking error in metres. An episode ends after ``duration_s`` or when the
simulation diverges (a ``PhysicsError``); divergence gives discount 0.

| observation key | shape | unit |
|---|---|---|
| pose | (3,) | m, m, rad |
| body_velocity | (3,) | m/s, m/s, rad/s |
| wheel_speed_radps, motor_speed_radps | (4,) | rad/s |
| suspension_deflection_m | (4,) | m |
| wheel_normal_load_n | (4,) | N |
| imu_gyro_radps, imu_accel_mps2 | (3,) | rad/s, m/s^2 |
| tracking_error_m | (2,) | m (o_z - o_d) |
| reference_velocity_mps | (2,) | m/s |

The action is (4,) motor torques in N m, bounded by the motor limit, ordered fl, fr, rl, rr.
"""

from __future__ import annotations

import math

import dm_env
import numpy as np
from dm_env import specs

from ssmr_mj.errors import PhysicsError
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.task.trajectories import initial_state_on_trajectory, make_trajectory

_FIELDS = {
    "pose": 3,
    "body_velocity": 3,
    "wheel_speed_radps": 4,
    "motor_speed_radps": 4,
    "suspension_deflection_m": 4,
    "wheel_normal_load_n": 4,
    "imu_gyro_radps": 3,
    "imu_accel_mps2": 3,
}


class TrackingEnvironment(dm_env.Environment):
    """Follow a reference path with the tracked point o_z, L ahead of the CoM."""

    def __init__(
        self,
        *,
        trajectory: str = "s",
        terrain: object | None = "flat",
        duration_s: float | None = None,
        lookahead_m: float = 0.3,
        robot: RobotParams | None = None,
        control_period_s: float = 0.01,
    ) -> None:
        """Builds the simulation.

        Args:
            trajectory: a name of ``ssmr_mj.task.trajectories.make_trajectory``.
            terrain: a terrain name or ``TerrainParams``.
            duration_s: episode length, s; None: the trajectory's default.
            lookahead_m: L, m.
            robot: the robot's parameters.
            control_period_s: one environment step, s.
        """
        self._trajectory = make_trajectory(trajectory)
        self._sim = Simulation(robot=robot, terrain=terrain, control_period_s=control_period_s)
        self._lookahead = lookahead_m
        duration = duration_s if duration_s is not None else self._trajectory.default_duration_s
        self._steps = round(duration / control_period_s)
        self._count = 0
        self._needs_reset = True

    @property
    def simulation(self) -> Simulation:
        """Returns the MuJoCo plant (its ``model`` and ``data`` have named accessors)."""
        return self._sim

    def reset(self) -> dm_env.TimeStep:
        """Starts on the trajectory (docs/model.md (M19)) and returns the first time step."""
        start = initial_state_on_trajectory(self._trajectory, self._lookahead)
        obs = self._sim.reset(start)
        self._count = 0
        self._needs_reset = False
        return dm_env.restart(self._observation(obs))

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        """Holds ``action`` (4,) motor torques, N m, for one control period."""
        if self._needs_reset:
            return self.reset()
        try:
            obs = self._sim.step(np.asarray(action, dtype=float))
        except PhysicsError:
            self._needs_reset = True
            observation = {
                k: np.zeros(v.shape, v.dtype) for k, v in self.observation_spec().items()
            }
            return dm_env.termination(reward=-1.0, observation=observation)
        self._count += 1
        observation = self._observation(obs)
        reward = -float(np.linalg.norm(observation["tracking_error_m"]))
        if self._count >= self._steps:
            self._needs_reset = True
            return dm_env.truncation(reward, observation)
        return dm_env.transition(reward, observation)

    def _observation(self, obs: Observation) -> dict[str, np.ndarray]:
        out = {name: np.asarray(getattr(obs, name), dtype=float) for name in _FIELDS}
        x, y, phi = obs.pose
        pos, vel, _ = self._trajectory.sample(obs.t_s)
        tracked = np.array(
            [x + self._lookahead * math.cos(phi), y + self._lookahead * math.sin(phi)]
        )
        out["tracking_error_m"] = tracked - pos
        out["reference_velocity_mps"] = np.asarray(vel, dtype=float)
        return out

    def observation_spec(self) -> dict[str, specs.Array]:
        """Returns the shapes of the observation dictionary."""
        shapes = {**_FIELDS, "tracking_error_m": 2, "reference_velocity_mps": 2}
        return {k: specs.Array((n,), np.float64, name=k) for k, n in shapes.items()}

    def action_spec(self) -> specs.BoundedArray:
        """Returns four motor torques, N m, within the motor limit."""
        limit = self._sim.robot.motor_torque_limit_nm
        return specs.BoundedArray((4,), np.float64, -limit, limit, name="motor_torque_nm")

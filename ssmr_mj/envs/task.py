"""The tracking task, once: what an agent sees, what its action does, its reward, when it ends.

``TrackingTask`` runs a scenario (``ssmr_mj.scenario``) one control period per ``step``, built
by ``ssmr_mj.run.scenario_run.build_run`` like every ``ssmr run``: the same plant, faults,
trajectory, start and controller. The ``dm_env`` and ``gymnasium`` adapters beside it only
translate its results into their frameworks' types.

Action (4,) in [-1, 1], ordered fl, fr, rl, rr, held for one control period:

| ``action`` | the motor torque command, N m |
|---|---|
| ``"torque"`` | ``a * tau_max``: the agent is the controller |
| ``"residual"`` | the scenario controller's command ``+ a * residual_limit_nm`` |

In ``"residual"`` mode the controller sees what the agent sees (the same faulty sensors).

The plant clips the command to the motor limit, as in every run. With ``"residual"`` and
zero actions an episode is exactly the scenario's run (``episode_series`` equals
``run_scenario``'s series bit for bit).

Observation (float64 arrays, what the controller would see: sensor faults act on it):

| key | shape | unit |
|---|---|---|
| pose | (3,) | m, m, rad |
| body_velocity | (3,) | m/s, m/s, rad/s |
| wheel_speed_radps, motor_speed_radps | (4,) | rad/s |
| suspension_deflection_m | (4,) | m |
| wheel_normal_load_n | (4,) | N |
| imu_gyro_radps, imu_accel_mps2 | (3,) | rad/s, m/s^2 |
| tracking_error_m | (2,) | m, o_z - o_d of the observed pose |
| reference_velocity_mps | (2,) | m/s, the reference point's velocity |

Reward: minus the true tracking error ``|o_z - o_d|`` after the step, m. The episode ends
(``terminated``) when that error exceeds ``max_error_m`` (the path is lost) or the simulation
diverges (``PhysicsError``); that step and every control period the episode then does not run
cost ``max_error_m`` each, so ending early never pays. It is ``truncated`` after the
scenario's duration. The episode's seed replaces the scenario's ``seed``: it seeds the
controller and the encoder noise, so the same seed gives the same episode, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.faults import EventPlant
from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.observation import Observation
from ssmr_mj.run.scenario_run import EVENT_RNG_STREAM, build_run, record_notices
from ssmr_mj.scenario.core import Scenario, apply_sets, load_scenario, scenario_from_dict
from ssmr_mj.task.controller import ControlContext
from ssmr_mj.task.metrics import derived_series, event_metrics, metrics_of_series
from ssmr_mj.task.record import RECORD_WIDTH, fill_row, split
from ssmr_mj.task.trajectories import initial_state_on_trajectory

ACTION_MODES = ("torque", "residual")
"""What the action means (module docstring)."""

_PLANT_FIELDS = {
    "pose": 3,
    "body_velocity": 3,
    "wheel_speed_radps": 4,
    "motor_speed_radps": 4,
    "suspension_deflection_m": 4,
    "wheel_normal_load_n": 4,
    "imu_gyro_radps": 3,
    "imu_accel_mps2": 3,
}

OBSERVATION_SHAPES: dict[str, int] = {
    **_PLANT_FIELDS,
    "tracking_error_m": 2,
    "reference_velocity_mps": 2,
}
"""Observation key -> length of its (n,) float64 array."""


@dataclass
class StepResult:
    """One step of the task.

    Attributes:
        observation: arrays by ``OBSERVATION_SHAPES`` key (fresh arrays every call).
        reward: minus the tracking error, m (see the module docstring at the episode's end).
        terminated: the path was lost or the simulation diverged.
        truncated: the scenario's duration was reached.
        info: ``t_s`` (s), ``tracking_error_m`` (2,) true o_z - o_d, ``motor_torque_cmd_nm``
            (4,) the command sent, ``events`` [(t_s, message)] that started or ended in this
            step (the controller's detections among them, as ``controller: ...``); at the
            episode's end ``metrics`` (``ssmr_mj.task.metrics``, with ``event_metrics``) and,
            if it diverged, ``diverged`` (the reason).
    """

    observation: dict[str, np.ndarray]
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any] = field(default_factory=dict)


class TrackingTask:
    """A scenario's tracking task, stepped by an agent one control period at a time."""

    def __init__(
        self,
        scenario: Scenario | str = "s-flat",
        *,
        overrides: Sequence[str] = (),
        action: str = "torque",
        residual_limit_nm: float | None = None,
        max_error_m: float = 1.0,
    ) -> None:
        """Builds the scenario's plant, faults, trajectory and (for ``residual``) controller.

        Args:
            scenario: a ``Scenario``, a library name (``ssmr scenarios``) or a TOML file.
            overrides: ``key.path=value`` changes, as ``ssmr run --set``.
            action: ``"torque"`` or ``"residual"`` (module docstring).
            residual_limit_nm: the torque an action of 1 adds in ``residual`` mode, N m;
                None: the motor limit.
            max_error_m: the tracking error at which the path counts as lost, m.

        Raises:
            ConfigError: a bad scenario, override or option (one line).
        """
        if isinstance(scenario, Scenario):
            if overrides:
                scenario = scenario_from_dict(
                    apply_sets(scenario.to_dict(), overrides), source=scenario.name
                )
        else:
            scenario = load_scenario(scenario, overrides)
        if action not in ACTION_MODES:
            raise ConfigError(f"action: must be one of {', '.join(ACTION_MODES)}, got {action!r}")
        if not (math.isfinite(max_error_m) and max_error_m > 0):
            raise ConfigError(f"max_error_m: must be > 0, got {max_error_m!r}")
        built = build_run(scenario)
        self.scenario = scenario
        self.action_mode = action
        self.max_error_m = float(max_error_m)
        self._plant = built.plant
        self._bare_plant = built.plant.plant
        self._trajectory = built.trajectory
        self._lookahead = built.lookahead_m
        self._start = built.start
        self._controller_robot = built.controller_robot or self._plant.robot
        # The wrapped controller would read the sensors itself; the task reads them once per
        # period (for the agent too) and hands the same view to the bare controller.
        self._controller = built.controller.inner if action == "residual" else None  # type: ignore[attr-defined]
        limit = self._plant.robot.motor_torque_limit_nm
        if residual_limit_nm is None:
            residual_limit_nm = limit
        if not (math.isfinite(residual_limit_nm) and residual_limit_nm > 0):
            raise ConfigError(f"residual_limit_nm: must be > 0, got {residual_limit_nm!r}")
        self.action_scale_nm = float(residual_limit_nm if action == "residual" else limit)
        self.control_period_s = self._plant.control_period_s
        self.steps = max(1, round(built.duration_s / self.control_period_s))
        self._rows = np.empty((self.steps, RECORD_WIDTH))
        self._count = 0
        self._obs: Observation | None = None
        self._view: Observation | None = None
        self._done = True

    def mujoco_model_and_data(self) -> tuple[Any, Any]:
        """Returns the MuJoCo plant's (model, data) as they are now (to draw the robot).

        Raises:
            ConfigError: the plant is not MuJoCo.
        """
        model = getattr(self._bare_plant, "model", None)
        if model is None:
            raise ConfigError(f"plant {self.scenario.plant!r} has no MuJoCo model")
        return model, self._bare_plant.data

    # --- episode ---------------------------------------------------------------------------
    def reset(self, seed: int) -> dict[str, np.ndarray]:
        """Starts an episode seeded by ``seed`` (>= 0); returns its first observation."""
        if not (isinstance(seed, int | np.integer) and seed >= 0):
            raise ConfigError(f"seed: must be an integer >= 0, got {seed!r}")
        rng = np.random.default_rng([int(seed), EVENT_RNG_STREAM])  # as build_plant seeds it
        self._plant = EventPlant(
            self._bare_plant, self.scenario.events, rng=rng, plant_name=self.scenario.plant
        )
        obs = self._plant.reset(self._initial_state())
        if self._controller is not None:
            self._controller.reset(
                ControlContext(
                    robot=self._controller_robot,
                    control_period_s=self.control_period_s,
                    trajectory=self._trajectory,
                    lookahead_m=self._lookahead,
                    rng=np.random.default_rng(int(seed)),
                )
            )
        self._count = 0
        self._done = False
        self._obs = obs
        self._view = self._plant.sensor_view(obs)
        return self._observation(self._view)

    def step(self, action: Any) -> StepResult:
        """Holds ``action`` (4,) in [-1, 1] for one control period (module docstring).

        Raises:
            ConfigError: the action is not 4 numbers.
            RuntimeError: the episode has ended (call ``reset``).
        """
        if self._done or self._obs is None or self._view is None:
            raise RuntimeError("the episode has ended: call reset() first")
        a = np.asarray(action, dtype=float)
        if a.shape != (4,):
            raise ConfigError(f"action: must be 4 numbers (fl, fr, rl, rr), got shape {a.shape}")
        t = self._obs.t_s
        command = np.clip(a, -1.0, 1.0) * self.action_scale_nm
        if self._controller is not None:
            command = np.asarray(self._controller.step(t, self._view), dtype=float) + command
        fill_row(self._rows[self._count], self._obs, command, self._trajectory.sample(t))
        seen = len(self._plant.records)
        if self._controller is not None:  # what it detected joins the run's events, as in a run
            record_notices(self._controller, self._plant, t)
        info: dict[str, Any] = {"motor_torque_cmd_nm": command.copy()}
        try:
            obs = self._plant.step(command)
        except PhysicsError as error:
            self._done = True
            info.update(t_s=t, diverged=str(error), events=list(self._plant.records[seen:]))
            info["tracking_error_m"] = self._error(self._obs)
            info["metrics"] = self._metrics(self._count)
            reward = -self.max_error_m * (self.steps - self._count)
            return StepResult(self._observation(self._view), reward, True, False, info)
        self._count += 1
        self._obs = obs
        self._view = self._plant.sensor_view(obs)
        error = self._error(obs)
        distance = float(np.hypot(error[0], error[1]))
        lost = not distance <= self.max_error_m  # NaN counts as lost
        truncated = not lost and self._count >= self.steps
        reward = -distance
        if lost:
            reward = -self.max_error_m * (self.steps - self._count + 1)
        self._done = lost or truncated
        info.update(t_s=obs.t_s, tracking_error_m=error, events=list(self._plant.records[seen:]))
        if self._done:
            info["metrics"] = self._metrics(self._count)
        return StepResult(self._observation(self._view), reward, lost, truncated, info)

    def episode_series(self) -> dict[str, np.ndarray]:
        """Returns the episode's per-period record so far, as ``RunResult.series`` has it.

        The record's names (``ssmr_mj.task.record``) and what the metrics derive from them
        (``motor_torque_nm``, ``tracked_point_m``, ``error_m``); one row per finished step.
        """
        series = split(self._rows[: self._count].copy())
        series.update(derived_series(series, self._plant.robot, self._lookahead))
        return series

    # --- internals -------------------------------------------------------------------------
    def _initial_state(self) -> InitialState:
        # As ``run_closed_loop`` resolves ``start``.
        if isinstance(self._start, InitialState):
            return self._start
        return initial_state_on_trajectory(
            self._trajectory, self._lookahead, at_rest=self._start == "rest"
        )

    def _error(self, obs: Observation) -> np.ndarray:
        """Returns o_z - o_d, m, of ``obs``'s pose at its time."""
        x, y, phi = obs.pose
        position, _, _ = self._trajectory.sample(obs.t_s)
        tracked = (x + self._lookahead * math.cos(phi), y + self._lookahead * math.sin(phi))
        return np.array(tracked) - np.asarray(position, dtype=float)

    def _observation(self, view: Observation) -> dict[str, np.ndarray]:
        out = {name: np.array(getattr(view, name), dtype=float) for name in _PLANT_FIELDS}
        out["tracking_error_m"] = self._error(view)
        _, velocity, _ = self._trajectory.sample(view.t_s)
        out["reference_velocity_mps"] = np.array(velocity, dtype=float)
        return out

    def _metrics(self, count: int) -> dict[str, float]:
        if count == 0:
            return {}
        series = self.episode_series()
        metrics = metrics_of_series(series, self._plant.robot, self._lookahead)
        metrics.update(event_metrics(self._plant.records))
        return metrics

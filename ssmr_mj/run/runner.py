"""Closed-loop runs: a plant, a controller and a trajectory, recorded and scored.

``run_closed_loop`` steps ``controller.step`` -> ``plant.step`` once per control period and
keeps the time series in preallocated arrays (one record row per period). A logger attaches
through ``on_step(period)``, called once per control period after the controller and before
the plant advances, with a :class:`Period`: the period's index, time, observation, command,
reference sample and record row, and ``internals()``, which asks the controller only when a
logger wants them (the plotting channels take every 5th period).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.base import InitialState, Plant
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.task.controller import ControlContext, Controller, Trajectory
from ssmr_mj.task.metrics import derived_series, metrics_of_series
from ssmr_mj.task.record import RECORD_WIDTH, fill_row, split
from ssmr_mj.task.trajectories import initial_state_on_trajectory


class Period:
    """One control period as ``on_step`` sees it; valid during the call (the runner reuses it).

    Attributes:
        index: the period's number, from 0.
        t_s: its time, s (the observation's).
        obs: the observation at ``t_s``.
        command: (4,) motor torques the controller returned, N m (before the plant's limit).
        reference: the trajectory's (position (2,) m, velocity (2,) m/s, acceleration (2,)
            m/s^2) at ``t_s``, as the record holds them.
        row: the period's record row (``ssmr_mj.task.record``), filled; do not write it.
    """

    __slots__ = ("index", "t_s", "obs", "command", "reference", "row", "_controller", "_inner")
    index: int
    t_s: float
    obs: Observation
    command: np.ndarray
    reference: tuple[np.ndarray, np.ndarray, np.ndarray]
    row: np.ndarray

    def __init__(self, controller: Controller) -> None:
        self._controller = controller
        self._inner: dict[str, Any] | None = None

    def internals(self) -> dict[str, Any]:
        """Returns ``controller.internals()`` for this period (asked once, then kept)."""
        inner = self._inner
        if inner is None:
            inner = self._inner = self._controller.internals()
        return inner


StepCallback = Callable[[Period], None]
"""on_step(period) -> None."""


@dataclass
class RunResult:
    """What one closed-loop run produced.

    Attributes:
        series: numpy arrays by name, one row per control period (see ``run_closed_loop``).
        metrics: every metric of ``ssmr_mj.task.metrics.compute_metrics``.
        controller: the controller's registered name.
        info: run settings (lookahead, control period, start, seed, steps).
    """

    series: dict[str, np.ndarray]
    metrics: dict[str, float]
    controller: str
    info: dict[str, Any] = field(default_factory=dict)


def run_closed_loop(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    *,
    duration_s: float,
    lookahead_m: float = 0.3,
    start: str | InitialState = "trajectory",
    seed: int = 0,
    controller_robot: RobotParams | None = None,
    on_step: StepCallback | None = None,
    record_internals: bool = True,
) -> RunResult:
    """Runs ``controller`` on ``plant`` along ``trajectory`` and scores the run.

    Args:
        plant: implements ``ssmr_mj.plants.base.Plant``.
        controller: a ``Controller`` (reset here).
        trajectory: the reference for o_z.
        duration_s: run length, s (rounded to whole control periods).
        lookahead_m: L, m.
        start: "trajectory" (docs/model.md (M19): on the reference, moving with it), "rest"
            (same pose, zero speeds) or an explicit ``InitialState``.
        seed: seeds the controller's random generator.
        controller_robot: the parameters the controller is told (its nominal model); None:
            the plant's own.
        on_step: optional logger callback, ``on_step(period)`` (see :class:`Period`).
        record_internals: stack ``controller.internals()`` into ``series`` as
            ``internals.<name>``.

    Returns:
        A ``RunResult``. ``series`` holds the per-period record (``ssmr_mj.task.record``:
        ``PERIOD_RECORD``'s names, (n,) or (n, width)), what the metrics derive from it
        (``ssmr_mj.task.metrics.derived_series``: motor_torque_nm after the limit,
        tracked_point_m, error_m) and the internals.
    """
    if not duration_s > 0:
        raise ConfigError(f"duration_s: must be > 0, got {duration_s}")
    ts = plant.control_period_s
    n = max(1, round(duration_s / ts))
    if isinstance(start, InitialState):
        initial = start
    elif start in ("trajectory", "rest"):
        initial = initial_state_on_trajectory(trajectory, lookahead_m, at_rest=start == "rest")
    else:
        raise ConfigError(f"start: 'trajectory', 'rest' or an InitialState, got {start!r}")
    robot = controller_robot if controller_robot is not None else plant.robot
    obs = plant.reset(initial)
    controller.reset(
        ControlContext(
            robot=robot,
            control_period_s=ts,
            trajectory=trajectory,
            lookahead_m=lookahead_m,
            rng=np.random.default_rng(seed),
        )
    )
    rows = np.empty((n, RECORD_WIDTH))  # the per-period record (ssmr_mj.task.record), one row each
    internals: list[dict[str, Any]] = []
    period = Period(controller)
    sample, step, control = trajectory.sample, plant.step, controller.step
    for k, row in enumerate(rows):  # (the rows as the loop's own views: no index a period)
        t = obs.t_s
        command = control(t, obs)
        reference = sample(t)
        fill_row(row, obs, command, reference)
        if record_internals:
            internals.append(controller.internals())
        if on_step is not None:
            period.index, period.t_s, period.obs, period.command = k, t, obs, command
            period.reference, period.row = reference, row
            period._inner = internals[-1] if record_internals else None
            on_step(period)
        obs = step(command)
    series = split(rows)
    series.update(derived_series(series, plant.robot, lookahead_m))
    if internals:
        for name in internals[0]:
            series[f"internals.{name}"] = np.array([row[name] for row in internals], dtype=float)
    metrics = metrics_of_series(series, plant.robot, lookahead_m)
    info = {
        "lookahead_m": lookahead_m,
        "control_period_s": ts,
        "steps": n,
        "start": start if isinstance(start, str) else "custom",
        "seed": seed,
        "final_time_s": obs.t_s,
        "finite": bool(math.isfinite(metrics["e_x_max"])),
    }
    return RunResult(series=series, metrics=metrics, controller=controller.name, info=info)

"""A scenario run to one MCAP file: the ``logger_factory`` of ``run_scenario``.

:class:`ScenarioLog` is what ``ssmr run --scenario`` and every batch run write: the same log
as a plain ``ssmr run`` (``ssmr_mj.log.run``: the same topics, ``run.json``, the model),
plus the resolved scenario as the ``scenario.toml`` attachment, the ``run_id`` and scenario
name in the ``run`` metadata, the scenario's events in ``run.json`` (``events``, what
``ssmr replay --verify`` checks) and every event start and end on ``/events`` (a
``foxglove.Log`` warning at the simulation time the plant applied it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ssmr_mj.faults import event_to_dict
from ssmr_mj.log.mcap import LogLevel
from ssmr_mj.log.mcap.sink import MessageSink
from ssmr_mj.log.names import SCENARIO_ATTACHMENT
from ssmr_mj.log.run import (
    DEFAULT_PLOT_EVERY,
    RunLog,
    RunRecorder,
    open_run_log,
    run_settings,
)
from ssmr_mj.run.runner import Period, RunResult
from ssmr_mj.scenario.core import Scenario

if TYPE_CHECKING:  # scenario_run imports this module
    from ssmr_mj.run.scenario_run import BuiltRun, LoggerFactory


EVENT_LOG_NAME = "scenario"
"""``name`` of the ``/events`` messages of scenario events."""


class ScenarioLog:
    """Writes one scenario run to an ``.mcap`` file (a ``scenario_run.RunLog``).

    The file is opened on entering the ``with`` block and closed on leaving it, with status
    ``completed``, ``diverged at t=...`` (a ``PhysicsError``), ``interrupted`` or
    ``failed: ...``.

    Args:
        path: the ``.mcap`` file (folders created; an existing file is replaced).
        scenario: the scenario.
        built: the run built from it (``scenario_run.build_run``).
        plot_every: log the plotting channels every this many control periods.
        state_period_s: period of ``/state``, s (MuJoCo plant).
        metadata: more ``run`` metadata keys.
        sinks: where every message goes too (``ssmr_mj.log.live.LiveServer``).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        scenario: Scenario,
        built: BuiltRun,
        *,
        plot_every: int = DEFAULT_PLOT_EVERY,
        state_period_s: float = 1.0,
        metadata: Mapping[str, Any] | None = None,
        sinks: Sequence[MessageSink] = (),
    ) -> None:
        self.path = Path(path)
        self.sinks = tuple(sinks)
        self.scenario = scenario
        self.built = built
        self.plot_every = int(plot_every)
        self.state_every = max(1, round(state_period_s / built.plant.control_period_s))
        self.metadata = dict(metadata or {})
        self.log: RunLog | None = None
        self._recorder: RunRecorder | None = None

    def __enter__(self) -> ScenarioLog:
        """Opens the log: metadata, ``run.json``, the model and ``scenario.toml``."""
        b, s = self.built, self.scenario
        settings = run_settings(
            b.plant,
            b.controller,
            b.trajectory,
            duration_s=b.duration_s,
            lookahead_m=b.lookahead_m,
            start=b.start,
            seed=b.seed,
            controller_robot=b.controller_robot,
            plot_every=self.plot_every,
            state_every=self.state_every,
            extra={
                "run_id": b.run_id,
                "scenario": s.name,
                "events": [event_to_dict(e) for e in s.events],
            },
        )
        self.log = open_run_log(
            self.path,
            b.plant,
            b.controller,
            settings=settings,
            metadata={"run_id": b.run_id, "scenario": s.name, **self.metadata},
            attachments={SCENARIO_ATTACHMENT: s.to_toml()},
            sinks=self.sinks,
        )
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any
    ) -> None:
        """Closes the log with the run's status (the exception, if any, propagates)."""
        assert self.log is not None
        if exc is not None and self._recorder is not None:
            try:
                self._recorder.finish()
            except Exception:  # noqa: BLE001, S110 - the original error matters more
                pass
        self.log.__exit__(exc_type, exc, tb)

    def on_step(self, period: Period) -> None:
        """Logs one control period (see ``ssmr_mj.log.run.RunRecorder.on_step``)."""
        if self._recorder is None:
            # Built on the first period, after the runner's reset: the frames and the first
            # /state must see the reset state.
            assert self.log is not None
            self._recorder = RunRecorder(
                self.log,
                self.built.plant,
                self.built.trajectory,
                lookahead_m=self.built.lookahead_m,
                duration_s=self.built.duration_s,
                plot_every=self.plot_every,
                state_every=self.state_every,
            )
        self._recorder.on_step(period)

    def on_event(self, t_s: float, message: str) -> None:
        """Logs an event start or end on ``/events`` at simulation time ``t_s``, s."""
        assert self.log is not None
        self.log.log_event(round(t_s * 1e9), message, level=LogLevel.WARNING, name=EVENT_LOG_NAME)

    def on_finish(self, result: RunResult) -> None:
        """Logs the final ``/state`` and the run's metrics."""
        if self._recorder is not None:
            self._recorder.finish(result.metrics)


def scenario_logger(
    path: str | os.PathLike[str],
    *,
    plot_every: int = DEFAULT_PLOT_EVERY,
    sinks: Sequence[MessageSink] = (),
) -> LoggerFactory:
    """Returns a ``run_scenario`` ``logger_factory`` that writes the run to ``path``.

    Args:
        path: the ``.mcap`` file.
        plot_every: log the plotting channels every this many control periods.
        sinks: where every message goes too (``ssmr_mj.log.live.LiveServer``).
    """

    def factory(scenario: Scenario, built: BuiltRun) -> ScenarioLog:
        return ScenarioLog(path, scenario, built, plot_every=plot_every, sinks=sinks)

    return factory

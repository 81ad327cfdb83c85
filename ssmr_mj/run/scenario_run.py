"""Runs one scenario: resolves it into plant, controller, trajectory and start, and records it.

``run_scenario`` builds everything from a ``Scenario``, wraps the plant in an ``EventPlant``
(timed disturbances and faults) and the controller in a ``SensorFaultController`` (encoder
faults), calls ``ssmr_mj.run.runner.run_closed_loop`` and returns a ``ScenarioOutcome``: the
result (None if the run diverged or failed), the status, its reason and the event records.

Logging plugs in through ``logger_factory(scenario, built) -> RunLog``, called once the run is
built (``BuiltRun``: the plant, controller, trajectory...): a context manager with
``on_step(period)`` (``ssmr_mj.run.runner.Period``), ``on_event(t_s, message)`` and
``on_finish(result)``
(``ssmr_mj.log.scenario.ScenarioLog`` writes the run's ``.mcap`` file). A batch run's
record is the JSON file ``record_path(...)`` and its log ``log_path(...)``;
``is_run_complete`` (what ``--resume`` trusts) wants both, the log closed with a final status.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TextIO

import numpy as np

from ssmr_mj.errors import PhysicsError, SsmrError
from ssmr_mj.faults import EventPlant, SensorFaultController
from ssmr_mj.log.mcap import LogFileError, TruncatedLogWarning
from ssmr_mj.log.mcap.files import discard_if_empty
from ssmr_mj.log.run import default_log_path
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.factory import make_plant
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.run.runner import Period, RunResult, StepCallback, run_closed_loop
from ssmr_mj.scenario.core import Scenario
from ssmr_mj.task.controller import Controller, Trajectory
from ssmr_mj.task.metrics import METRIC_UNITS, event_metrics

if TYPE_CHECKING:  # an annotation only: the run layer does not import the log's sink
    from ssmr_mj.log.mcap.sink import MessageSink

STATUS_COMPLETED = "completed"
"""The run reached its duration."""
STATUS_DIVERGED = "diverged"
"""The plant raised ``PhysicsError`` (non-finite state, MuJoCo instability warning)."""
STATUS_FAILED = "failed"
"""Anything else went wrong (bad input found late, a controller error, a dead worker)."""

FINAL_STATUSES = (STATUS_COMPLETED, STATUS_DIVERGED)
"""Statuses ``--resume`` does not rerun: the run is deterministic, so rerunning changes nothing."""

EVENT_RNG_STREAM = 0xE7E4
"""Second word of the encoder-noise generator's seed: [scenario seed, this]."""


class RunLog(Protocol):
    """What a logger factory returns: a context manager fed during the run.

    Leaving the ``with`` block with an exception is how it learns the run diverged or failed
    (``ssmr_mj.log.mcap.RunLogger`` works that way).
    """

    def __enter__(self) -> RunLog:
        """Opens the log."""
        ...

    def __exit__(self, *exc: object) -> bool | None:
        """Closes the log with the run's status."""
        ...

    def on_step(self, period: Period) -> None:
        """Called once per control period (see ``ssmr_mj.run.runner.Period``)."""
        ...

    def on_event(self, t_s: float, message: str) -> None:
        """Called when a scenario event starts or ends, at simulation time ``t_s``, s."""
        ...

    def on_finish(self, result: RunResult) -> None:
        """Called once if the run reaches its duration, before the ``with`` block ends."""
        ...


LoggerFactory = Callable[[Scenario, "BuiltRun"], RunLog]
"""logger_factory(scenario, built) -> RunLog."""


@dataclass
class BuiltRun:
    """A scenario resolved into what ``run_closed_loop`` takes (what a logger needs to know).

    Attributes:
        run_id: the scenario's content hash.
        plant: the plant, wrapped in an ``EventPlant`` (its ``.plant`` is the bare plant).
        controller: the controller, wrapped in a ``SensorFaultController``.
        trajectory: the reference.
        duration_s: run length, s.
        lookahead_m: L, m.
        start: the runner's ``start``.
        seed: the run's seed.
        controller_robot: the parameters the controller is told.
    """

    run_id: str
    plant: EventPlant
    controller: Controller
    trajectory: Trajectory
    duration_s: float
    lookahead_m: float
    start: str | InitialState
    seed: int
    controller_robot: RobotParams | None


def build_run(scenario: Scenario, run_id: str | None = None) -> BuiltRun:
    """Builds the plant, controller, trajectory and start of a scenario.

    Args:
        scenario: the validated scenario.
        run_id: its id, if already known (else computed).

    Raises:
        ConfigError: a setting the plant or controller rejects.
    """
    plant = build_plant(scenario)
    return BuiltRun(
        run_id=run_id or scenario.run_id(),
        plant=plant,
        controller=SensorFaultController(scenario.controller.build(), plant),
        trajectory=scenario.trajectory.build(),
        duration_s=scenario.resolved_duration_s(),
        lookahead_m=scenario.lookahead_m,
        start=initial_state(scenario),
        seed=scenario.seed,
        controller_robot=scenario.controller_robot(),
    )


@dataclass
class ScenarioOutcome:
    """What one scenario run produced.

    Attributes:
        run_id: the scenario's content hash.
        status: completed, diverged or failed.
        reason: why it diverged or failed ("" when completed).
        result: the closed-loop result (None unless completed).
        events: (t_s, message) of every event start and end.
        wall_s: wall-clock time of the run, s.
    """

    run_id: str
    status: str
    reason: str = ""
    result: RunResult | None = None
    events: list[tuple[float, str]] = field(default_factory=list)
    wall_s: float = 0.0


def build_plant(scenario: Scenario, on_event: Callable[[float, str], None] | None = None) -> Any:
    """Returns the scenario's plant wrapped in an ``EventPlant``.

    Raises:
        ConfigError: a setting the plant rejects.
    """
    robot = scenario.true_robot()
    common = {
        "robot": robot,
        "physics_timestep_s": scenario.resolved_physics_timestep_s(),
        "control_period_s": scenario.control_period_s,
    }
    if scenario.plant == "mujoco":
        plant = make_plant("mujoco", terrain=scenario.terrain_params(), **common)
    else:
        plant = make_plant("reference", terrain=None, **common)
    rng = np.random.default_rng([scenario.seed, EVENT_RNG_STREAM])
    return EventPlant(plant, scenario.events, rng=rng, plant_name=scenario.plant, on_event=on_event)


def initial_state(scenario: Scenario) -> str | InitialState:
    """Returns the runner's ``start``: "trajectory", "rest" or an ``InitialState``."""
    start = scenario.start
    if start.kind != "pose":
        return start.kind
    return InitialState(
        x_m=start.x_m,
        y_m=start.y_m,
        yaw_rad=start.yaw_rad,
        v_x_mps=start.v_x_mps,
        v_y_mps=start.v_y_mps,
        omega_radps=start.omega_radps,
    )


def run_scenario(
    scenario: Scenario,
    *,
    on_step: StepCallback | None = None,
    logger_factory: LoggerFactory | None = None,
    record_internals: bool = False,
) -> ScenarioOutcome:
    """Runs a scenario to its end (or its divergence) and never raises for a bad run.

    Args:
        scenario: the validated scenario.
        on_step: optional callback of ``run_closed_loop`` (after the logger's, if any).
        logger_factory: optional, builds the run's log (see ``RunLog``).
        record_internals: keep the controller internals in ``result.series``.

    Returns:
        The outcome; its status is completed, diverged (``PhysicsError``) or failed (any other
        project or Python error, with ``Type: message`` as the reason).
    """
    run_id = scenario.run_id()
    start_wall = time.perf_counter()
    outcome = ScenarioOutcome(run_id=run_id, status=STATUS_FAILED)
    plant: EventPlant | None = None
    try:
        built = build_run(scenario, run_id)
        plant = built.plant
        log_cm = (
            logger_factory(scenario, built)
            if logger_factory is not None
            else contextlib.nullcontext(None)
        )
        with log_cm as log:
            if log is not None:
                plant.on_event = log.on_event
            outcome.result = run_closed_loop(
                plant,
                built.controller,
                built.trajectory,
                duration_s=built.duration_s,
                lookahead_m=built.lookahead_m,
                start=built.start,
                seed=built.seed,
                controller_robot=built.controller_robot,
                on_step=_chain(
                    log.on_step if log is not None else None,
                    _notices_to_events(built.controller, plant),
                    on_step,
                ),
                record_internals=record_internals,
            )
            outcome.result.metrics.update(event_metrics(plant.records))
            if log is not None:
                log.on_finish(outcome.result)
        outcome.status = STATUS_COMPLETED
    except PhysicsError as error:
        outcome.status, outcome.reason = STATUS_DIVERGED, str(error)
    except (SsmrError, ArithmeticError, ValueError, TypeError, LookupError, RuntimeError) as error:
        outcome.status, outcome.reason = STATUS_FAILED, f"{type(error).__name__}: {error}"
    if plant is not None:
        outcome.events = list(plant.records)
    outcome.wall_s = time.perf_counter() - start_wall
    return outcome


def record_notices(controller: Controller, plant: EventPlant, t_s: float) -> None:
    """Records what the controller detected since the last call as run events at ``t_s``.

    Notices become records here and in ``_notices_to_events``'s callback, both through
    ``_record_notices``: they join the faults' own records (the run's events, its log's
    /events through ``plant.on_event``, and ``event_metrics``).
    """
    _record_notices(plant, t_s, controller.notices())


def _record_notices(plant: EventPlant, t_s: float, messages: list[str]) -> None:
    for message in messages:
        plant.record(t_s, f"controller: {message}")


def _notices_to_events(controller: Controller, plant: EventPlant) -> StepCallback:
    """Returns a step callback that does ``record_notices`` every period."""
    notices = controller.notices  # (bound once: asked every period, mostly for nothing)

    def collect(period: Period) -> None:
        messages = notices()
        if messages:
            _record_notices(plant, period.t_s, messages)

    return collect


def _chain(*callbacks: StepCallback | None) -> StepCallback | None:
    present = [c for c in callbacks if c is not None]
    if not present:
        return None
    if len(present) == 1:
        return present[0]

    def both(period: Period) -> None:
        for callback in present:
            callback(period)

    return both


# --------------------------------------------------------------------------------------------
# records
# --------------------------------------------------------------------------------------------
def finite_or_none(value: float) -> float | None:
    """Returns ``value`` as a float, or None if it is not finite (JSON has no NaN)."""
    value = float(value)
    return value if math.isfinite(value) else None


def outcome_record(scenario: Scenario, outcome: ScenarioOutcome) -> dict[str, Any]:
    """Returns the JSON record of a run: identity, status, metrics, events, the scenario."""
    metrics = {}
    final_time = None
    if outcome.result is not None:
        metrics = {k: finite_or_none(v) for k, v in outcome.result.metrics.items()}
        final_time = float(outcome.result.info.get("final_time_s", math.nan))
    return {
        "run_id": outcome.run_id,
        "scenario": scenario.name,
        "controller": scenario.controller.name,
        "plant": scenario.plant,
        "seed": scenario.seed,
        "status": outcome.status,
        "reason": outcome.reason,
        "final_time_s": final_time,
        "metrics": metrics,
        "events": [[t, message] for t, message in outcome.events],
        "wall_s": outcome.wall_s,
        "scenario_toml": scenario.to_toml(),
    }


def record_path(out_dir: str | os.PathLike[str], run_id: str) -> Path:
    """Returns where a run's JSON record goes: ``<out>/runs/<run_id>.json``."""
    return Path(out_dir) / "runs" / f"{run_id}.json"


def log_path(out_dir: str | os.PathLike[str], run_id: str) -> Path:
    """Returns where a batch run's MCAP log goes: ``<out>/logs/<run_id>.mcap``."""
    return Path(out_dir) / "logs" / f"{run_id}.mcap"


def read_record(out_dir: str | os.PathLike[str], run_id: str) -> dict[str, Any] | None:
    """Returns a run's record, or None if it is missing or unreadable (a torn write)."""
    try:
        return json.loads(record_path(out_dir, run_id).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def log_final_status(path: str | os.PathLike[str]) -> str | None:
    """Returns the status a run log closed with, or None if it is missing, unreadable or torn.

    A log that opens, is not truncated and has its ``status`` metadata record (written when
    the logger closes) gives that record's status (``completed``, ``diverged at t=...``,
    ``interrupted``, ``failed: ...``).
    """
    import warnings

    # Only a batch's --resume reads a log: the reader's imports are 8-9 ms of every run.
    from ssmr_mj.log.mcap.reader import open_log

    path = Path(path)
    if not path.is_file():
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TruncatedLogWarning)
            log = open_log(path)
            if log.truncated:
                return None
            status = log.metadata().get("status", {}).get("status")
    except (LogFileError, OSError, ValueError, KeyError):
        return None
    return status if isinstance(status, str) else None


def is_final_log_status(status: str | None) -> bool:
    """Returns whether a log status is final: ``completed`` or ``diverged ...``."""
    return status is not None and (status == STATUS_COMPLETED or status.startswith(STATUS_DIVERGED))


def is_run_complete(out_dir: str | os.PathLike[str], run_id: str) -> bool:
    """Returns whether ``--resume`` may skip a run.

    The run's ``.mcap`` log (``log_path``) must exist, open, not be truncated and carry a
    final status (``completed`` or ``diverged ...``), and its JSON record (what the tables
    are built from) must exist with a final status too: a torn log or a missing record means
    the run is done again.
    """
    record = read_record(out_dir, run_id)
    if record is None or record.get("status") not in FINAL_STATUSES:
        return False
    return is_final_log_status(log_final_status(log_path(out_dir, run_id)))


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str], *, fsync: bool = True) -> Iterator[TextIO]:
    """Yields a text file that becomes ``path`` only when the block ends without an error.

    It is written as ``<path>.part`` and renamed, so ``path`` is never half-written (a kill
    leaves the old file or the new one). ``fsync`` also survives a power cut; without it the
    file is safe against kills only, as the run logs are (docs/logging.md).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")
    with open(part, "w", encoding="utf-8") as handle:
        yield handle
        handle.flush()
        if fsync:
            os.fsync(handle.fileno())
    os.replace(part, path)


def write_text_atomic(path: str | os.PathLike[str], text: str, *, fsync: bool = True) -> None:
    """Writes ``text`` to ``path`` via ``<path>.part`` and a rename: never a half-written file."""
    with atomic_file(path, fsync=fsync) as handle:
        handle.write(text)


def write_record(out_dir: str | os.PathLike[str], record: dict[str, Any]) -> Path:
    """Writes a run record atomically to ``record_path``; returns the path.

    No ``fsync``: a batch writes one record per run, and a sync each (~2.5 ms here) was the
    driver's largest cost in a batch of short runs. A record is safe against kills; one lost
    to a power cut reads as missing, and ``--resume`` runs it again.
    """
    path = record_path(out_dir, record["run_id"])
    write_text_atomic(path, json.dumps(record, indent=1, allow_nan=False) + "\n", fsync=False)
    return path


# --------------------------------------------------------------------------------------------
# `ssmr run --scenario`
# --------------------------------------------------------------------------------------------
def run_and_report(
    scenario: Scenario,
    *,
    as_json: bool = False,
    out_dir: str | os.PathLike[str] | None = "logs",
    log_rate: int = 5,
    sinks: Sequence[MessageSink] = (),
) -> int:
    """Runs one scenario for ``ssmr run`` and prints its outcome.

    Prints the metrics (a table, or one JSON object with ``as_json``), the events and the
    log's path (``log=...``, ``"log"`` in JSON).

    Args:
        scenario: the validated scenario.
        as_json: print one JSON object.
        out_dir: folder of the run's ``.mcap`` log; None: no log.
        log_rate: plotting channels every this many control periods.
        sinks: where every logged message goes too (``ssmr run --live``'s server).

    Returns:
        0 if the run completed, 1 if it diverged or failed (the reason goes to stderr).
    """
    import sys

    path: Path | None = None
    factory: LoggerFactory | None = None
    if out_dir is not None:
        path = default_log_path(scenario.controller.name, scenario.name, out_dir)
        factory = scenario_logger(path, plot_every=log_rate, sinks=sinks)
    try:
        outcome = run_scenario(scenario, logger_factory=factory)
    finally:
        if path is not None:  # the run failed before its log opened: drop the reservation
            discard_if_empty(path)
    record = outcome_record(scenario, outcome)
    logged = path is not None and path.exists()
    if as_json:
        out = {k: v for k, v in record.items() if k not in ("metrics", "scenario_toml")}
        if logged:
            out["log"] = str(path)
        out.update(record["metrics"])
        print(json.dumps(out))
    else:
        print(
            f"scenario={scenario.name}, run_id={outcome.run_id}, controller="
            f"{scenario.controller.name}, plant={scenario.plant}, status={outcome.status}"
            + (f", log={path}" if logged else "")
        )
        for t_s, message in outcome.events:
            print(f"  t={t_s:8.3f} s  {message}")
        for key, value in record["metrics"].items():
            shown = "n/a" if value is None else f"{value:12.4e}"
            print(f"  {key:<28} {shown:>12}  {METRIC_UNITS.get(key, '')}")
    if outcome.status != STATUS_COMPLETED:
        print(f"ssmr run: {outcome.status}: {outcome.reason}", file=sys.stderr)
        return 1
    return 0

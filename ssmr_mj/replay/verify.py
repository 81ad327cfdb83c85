"""Exact re-run of a logged scenario run (``ssmr replay --verify``).

Every scenario log (``ssmr_mj.log.scenario.ScenarioLog``) carries the resolved scenario
as its ``scenario.toml`` attachment and the scenario's ``run_id`` in its ``run`` metadata.
:func:`verify_run` parses that scenario, checks that it reads back to the logged id, and runs
it again through ``ssmr_mj.run.scenario_run.run_scenario``: the same plant, terrain, events and
faults, built by the same code, with one change: the controller is :class:`ReplayedCommands`,
which returns each period's logged command (the ``/replay`` row's ``motor_torque_cmd_nm``,
bit for bit) instead of computing one. Events and
drivetrain faults therefore act on the re-run as they did on the logged run; sensor faults
only corrupt what a controller sees, so with replayed commands they change nothing.

The re-run's logger (the ``logger_factory``, :class:`_Comparison`) compares as the run goes,
with ``np.array_equal`` (NaN equals NaN):

- every period: the plant's part of ``/replay`` (time, pose, body velocity, wheel and motor
  speeds, normal loads), on both plants;
- at every logged ``/state`` (1 Hz and at the end): the MuJoCo plant's
  ``mj_getState(mjSTATE_INTEGRATION)``; the reference plant logs no state;
- at the end: the re-run must end as the log does (completed, or diverged after the same
  period); a killed or interrupted log is re-run up to its last logged command.

After the first difference the re-run goes on to the next logged state, so the report names
both the first period that differs and which parts of the state differ there. The model the
re-run builds is compared with the logged ``model.mjb`` first; a difference is a note (the
states then say whether it matters). A log without ``scenario.toml`` predates scenario logs
and is refused: there is no scenario to re-run.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.faults import SensorFaultController
from ssmr_mj.log.run import MJB_ATTACHMENT, REPLAY_FIELDS, base_plant, plant_kind
from ssmr_mj.log.scenario import SCENARIO_ATTACHMENT
from ssmr_mj.plants.observation import Observation
from ssmr_mj.replay.data import RunData, load_run
from ssmr_mj.replay.fastread import read_topics
from ssmr_mj.run.runner import Period
from ssmr_mj.run.scenario_run import STATUS_COMPLETED, STATUS_DIVERGED, run_scenario
from ssmr_mj.scenario.core import parse_scenario
from ssmr_mj.task.controller import ControlContext, Controller

PLANT_FIELDS = (
    "t_s",
    "pose",
    "body_velocity",
    "wheel_speed_radps",
    "motor_speed_radps",
    "wheel_normal_load_n",
)
"""The ``/replay`` fields that come from the plant (the rest are the command and reference)."""

_PLANT_LAYOUT = [(name, length) for name, length, _ in REPLAY_FIELDS if name in PLANT_FIELDS]


@dataclass(frozen=True)
class VerifyResult:
    """The outcome of :func:`verify_run`.

    Attributes:
        identical: every compared value matched bit for bit and the re-run ended as the log.
        periods: control periods re-run.
        states_checked: logged ``/state`` vectors compared (0 on the reference plant).
        end_time_s: simulated time the re-run reached, s.
        first_mismatch_period: index of the first period that differs (None if identical).
        first_mismatch_s: its time, s (None if identical).
        detail: what differed there (which check, which part, how much).
        notes: caveats (truncated log, another MuJoCo version, states not reached...).
        plant: the logged scenario's plant, ``mujoco`` or ``reference``.
        scenario: the logged scenario's name.
        run_id: its run id.
    """

    identical: bool
    periods: int
    states_checked: int
    end_time_s: float
    first_mismatch_period: int | None = None
    first_mismatch_s: float | None = None
    detail: str = ""
    notes: tuple[str, ...] = ()
    plant: str = "mujoco"
    scenario: str = ""
    run_id: str = ""

    def summary(self) -> str:
        """Returns the verdict ``ssmr replay --verify`` prints (one line, then notes)."""
        if self.identical:
            compared = (
                f"{self.states_checked} logged states and every period's /replay plant values"
                if self.plant == "mujoco"
                else "every period's /replay plant values (time, pose, body velocity, wheel "
                "and motor speeds, normal loads; the reference plant logs no state)"
            )
            head = (
                f"bit-identical: scenario {self.scenario} (run_id {self.run_id}) re-run with "
                f"the logged commands for {self.periods} control periods to t = "
                f"{self.end_time_s:.3f} s; {compared} match exactly"
            )
        else:
            head = (
                f"DIFFERENT from period {self.first_mismatch_period} (t = "
                f"{self.first_mismatch_s:.3f} s): {self.detail}"
            )
        return "\n".join([head, *(f"note: {n}" for n in self.notes)])


# --------------------------------------------------------------------------------------------
# describing a difference
# --------------------------------------------------------------------------------------------
def _state_parts(model: object) -> list[tuple[str, int]]:
    """Returns (name, size) of each component of an mjSTATE_INTEGRATION vector, in order."""
    import mujoco

    parts = []
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    # A pybind11 enum is not iterable; its members in bit order are the vector's order.
    for name, bit in sorted(mujoco.mjtState.__members__.items(), key=lambda item: int(item[1])):
        value = int(bit)
        if value & (value - 1) or not value & spec:  # single bits of the spec only
            continue
        size = mujoco.mj_stateSize(model, value)
        if size:
            parts.append((name.removeprefix("mjSTATE_").lower(), size))
    return parts


def _first_difference(
    parts: list[tuple[str, int]], want: np.ndarray, got: np.ndarray, what: str
) -> str:
    """Names the first element where ``got`` differs from ``want`` by its part and index."""
    bad = np.flatnonzero(~((want == got) | (np.isnan(want) & np.isnan(got))))
    first = int(bad[0])
    start = 0
    where = f"element {first}"
    for name, size in parts:
        if first < start + size:
            where = f"{name}[{first - start}]" if size > 1 else name
            break
        start += size
    diff = float(np.nanmax(np.abs(want[bad] - got[bad]))) if bad.size else 0.0
    return (
        f"{what} differs in {bad.size} of {want.size} numbers, first at {where} "
        f"(logged {float(want[first])!r}, re-run {float(got[first])!r}); "
        f"max |difference| {diff:.3g}"
    )


def _describe(model: object, want: np.ndarray, got: np.ndarray) -> str:
    """Names the first part of the integration state (qpos, qvel, act...) that differs."""
    return _first_difference(_state_parts(model), want, got, "the logged /state")


def _plant_values(obs: Observation) -> np.ndarray:
    """Returns the ``PLANT_FIELDS`` of an observation, in ``/replay`` order."""
    return np.concatenate([np.ravel(getattr(obs, name)) for name in PLANT_FIELDS])


# --------------------------------------------------------------------------------------------
# the replaying controller
# --------------------------------------------------------------------------------------------
class LogEnded(Exception):
    """Raised by :class:`ReplayedCommands` for a period the log has no command for.

    Deliberately not a project or ``ValueError``-like error: ``run_scenario`` lets it
    propagate instead of recording the run as failed, and ``verify_run`` catches it.

    Attributes:
        t_s: the period's start time, s.
    """

    def __init__(self, t_s: float) -> None:
        super().__init__(f"no logged command at t = {t_s:.3f} s")
        self.t_s = t_s


class ReplayedCommands(Controller):
    """A controller that returns the logged command of each period instead of computing one.

    The period starting at time t gets the command logged at ``round(t * 1e9)`` ns (the log
    time of its ``/replay`` row). A period the log has none for raises :class:`LogEnded`.

    Attributes:
        commands: log time, ns -> (4,) logged command, N m.
        served: commands returned since the last reset.
        last: the array the last ``step`` returned (None before the first).
    """

    name = "replayed_commands"
    description = "returns the logged command of each period (ssmr replay --verify)"

    def __init__(self, commands: dict[int, np.ndarray]) -> None:
        """Takes the commands by log time, ns."""
        self.commands = commands
        self.served = 0
        self.last: np.ndarray | None = None

    def reset(self, context: ControlContext) -> None:
        """Starts again from the first command (the context is not needed)."""
        del context
        self.served = 0
        self.last = None

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns a copy of the command logged at ``t`` (the plant must not alter the log's)."""
        del obs
        command = self.commands.get(round(t * 1e9))
        if command is None:
            raise LogEnded(t)
        self.served += 1
        self.last = command.copy()
        return self.last


# --------------------------------------------------------------------------------------------
# what the log holds
# --------------------------------------------------------------------------------------------
@dataclass
class _Logged:
    """The logged series :class:`_Comparison` compares with, by log time in ns."""

    commands: dict[int, np.ndarray]
    rows: dict[int, np.ndarray]
    states: dict[int, np.ndarray]
    mjb: bytes | None


def _read_logged(run: RunData) -> _Logged:
    """Reads the ``/replay`` commands and plant values, ``/state`` and ``model.mjb``.

    Raises:
        ConfigError: no ``/replay`` row at all, or a ``/state`` of another kind.
    """
    import mujoco

    read = read_topics(run.path, ["/state"]).topics
    row_ns = np.round(run.t_s * 1e9).astype(np.int64).tolist()
    if not row_ns:
        raise ConfigError(f"{run.path}: no /replay rows: nothing to re-run")
    # every period's command, bit for bit, as the record row holds it
    commands = dict(zip(row_ns, run.motor_torque_cmd_nm.copy(), strict=True))
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    states = {}
    logged_states = read.get("/state")
    state_ns = [] if logged_states is None else logged_states.t_ns.tolist()
    state_messages = [] if logged_states is None else logged_states.messages
    for t_ns, message in zip(state_ns, state_messages, strict=True):
        if int(message["spec"]) != spec:
            raise ConfigError(f"{run.path}: /state at {t_ns} ns is not an mjSTATE_INTEGRATION")
        states[int(t_ns)] = np.array([np.nan if x is None else x for x in message["state"]], float)
    table = np.column_stack([getattr(run, name).reshape(run.n, -1) for name in PLANT_FIELDS])
    return _Logged(
        commands=commands,
        rows=dict(zip(row_ns, table, strict=True)),
        states=states,
        mjb=run.log.attachments().get(MJB_ATTACHMENT),
    )


# --------------------------------------------------------------------------------------------
# the comparison (the re-run's logger)
# --------------------------------------------------------------------------------------------
class _Stop(Exception):
    """Ends the re-run once the first difference has been followed to a logged state."""


@dataclass
class _Mismatch:
    period: int
    t_s: float
    detail: str


class _Comparison:
    """The re-run's ``RunLog``: swaps in the logged commands and compares every period.

    ``run_scenario`` calls its factory once the run is built and before it reads
    ``built.controller`` for ``run_closed_loop``; that is where the replayed commands go in
    (wrapped in a ``SensorFaultController`` like the original, so the encoder-noise draws
    happen as they did). ``on_step`` checks that the runner really used them.
    """

    def __init__(self, logged: _Logged, built: Any, notes: list[str]) -> None:

        self.logged = logged
        self.built = built
        self.notes = notes
        self.replayed = ReplayedCommands(logged.commands)
        built.controller = SensorFaultController(self.replayed, built.plant)
        self.sim = base_plant(built.plant) if plant_kind(built.plant) == "mujoco" else None
        self.periods = 0
        self.states_checked = 0
        self.first: _Mismatch | None = None
        self.end: _Mismatch | None = None

    # --- RunLog ----------------------------------------------------------------------------
    def __enter__(self) -> _Comparison:
        """Compares the re-run's compiled model with the logged ``model.mjb``."""
        if self.sim is not None:
            import mujoco

            model = self.sim.model
            buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
            mujoco.mj_saveModel(model, None, buffer)
            if self.logged.mjb is None:
                self.notes.append(f"the log has no {MJB_ATTACHMENT}: the models not compared")
            elif buffer.tobytes() != self.logged.mjb:
                self.notes.append(
                    f"the model built from scenario.toml differs from the logged "
                    f"{MJB_ATTACHMENT} (another ssmr-mj or MuJoCo version built the log)"
                )
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        """Compares the state the plant ended in (completed, diverged or end of the log)."""
        if exc is None or isinstance(exc, (LogEnded, PhysicsError)):
            self._check_state(self.periods, self.built.plant.time_s)

    def on_step(self, period: Period) -> None:
        """Compares the logged state (if any) and ``/replay`` plant values at period start."""
        t, obs = period.t_s, period.obs
        if period.command is not self.replayed.last:
            # Not an assert statement: python -O must not turn this into a silent pass.
            raise AssertionError("--verify: the runner did not use the replayed commands")
        k = self.periods
        self.periods += 1
        if self._check_state(k, t):
            raise _Stop
        want = self.logged.rows.get(round(t * 1e9))
        if want is None or self.first is not None:
            return
        got = _plant_values(obs)
        if not np.array_equal(want, got, equal_nan=True):
            detail = _first_difference(_PLANT_LAYOUT, want, got, "the /replay observation")
            self.first = _Mismatch(k, t, detail)

    def on_event(self, t_s: float, message: str) -> None:
        """Scenario events: nothing to log (the states show their effect)."""

    def on_finish(self, result: Any) -> None:
        """Nothing: the end state is compared on leaving the ``with`` block."""

    # --- checks ----------------------------------------------------------------------------
    def _check_state(self, k: int, t: float) -> bool:
        """Compares the logged state at ``t``, if any; returns whether to stop the re-run."""
        want = None if self.sim is None else self.logged.states.pop(round(t * 1e9), None)
        if want is None:
            return False
        got = self.sim.get_state()
        self.states_checked += 1
        if want.size != got.size:
            detail = (
                f"the logged /state has {want.size} numbers, the re-run's {got.size} "
                "(another model)"
            )
        elif np.array_equal(want, got, equal_nan=True):
            if self.first is not None:
                self.first.detail += f"; the logged /state at t = {t:.3f} s still matches"
            return self.first is not None
        else:
            detail = _describe(self.sim.model, want, got)
        if self.first is None:
            self.first = _Mismatch(k, t, detail)
        else:
            self.first.detail += f"; at the next logged state (t = {t:.3f} s) {detail}"
        return True


# --------------------------------------------------------------------------------------------
# the entry point
# --------------------------------------------------------------------------------------------
def logged_scenario(run: RunData) -> Any:
    """Returns the ``Scenario`` of the log's ``scenario.toml``, checked against its run id.

    Raises:
        ConfigError: no ``scenario.toml`` (a log from before scenario logs), a scenario that
            does not parse, or one whose run id is not the logged one.
    """
    text = run.log.attachments().get(SCENARIO_ATTACHMENT)
    if text is None:
        raise ConfigError(
            f"{run.path}: no {SCENARIO_ATTACHMENT} attachment: the log predates scenario logs, "
            "and --verify re-runs the logged scenario"
        )
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    scenario = parse_scenario(text, source=f"{run.path}: {SCENARIO_ATTACHMENT}")
    logged_id = run.metadata.get("run", {}).get("run_id")
    if scenario.run_id() != logged_id:
        raise ConfigError(
            f"{run.path}: {SCENARIO_ATTACHMENT} reads back to run id {scenario.run_id()}, the "
            f"log says {logged_id}: this code would not run the logged scenario"
        )
    return scenario


def verify_run(path: str | os.PathLike[str] | RunData) -> VerifyResult:
    """Re-runs a logged scenario with its logged commands and compares it with the log.

    Args:
        path: the log (or its :class:`RunData`); a truncated log is re-run as far as it goes.

    Returns:
        The :class:`VerifyResult`.

    Raises:
        ConfigError: the log has no scenario (see :func:`logged_scenario`) or no commands, or
            the scenario cannot be built here (e.g. a ``module:Class`` controller not named
            with ``ssmr --import-controller``).
    """
    import mujoco

    run = path if isinstance(path, RunData) else load_run(path)
    scenario = logged_scenario(run)
    notes: list[str] = []
    logged_version = run.metadata.get("run", {}).get("mujoco_version")
    if logged_version and logged_version != mujoco.__version__:
        notes.append(
            f"logged with MuJoCo {logged_version}, re-run with {mujoco.__version__}: "
            "bit-level results may differ between versions"
        )
    if run.truncated:
        notes.append(f"the log is truncated ({run.stop_reason}): checked its complete chunks")
    logged = _read_logged(run)
    if scenario.plant == "mujoco" and not logged.states:
        notes.append("the log has no /state: compared the /replay plant values only")
    comparisons: list[_Comparison] = []

    def factory(_scenario: Any, built: Any) -> _Comparison:
        comparisons.append(_Comparison(logged, built, notes))
        return comparisons[-1]

    ended, reason = "", ""
    try:
        outcome = run_scenario(scenario, logger_factory=factory)
        ended, reason = outcome.status, outcome.reason
    except LogEnded:
        ended = "log ended"
    except _Stop:
        ended = "stopped"
    if not comparisons or ended not in (STATUS_COMPLETED, STATUS_DIVERGED, "log ended", "stopped"):
        raise ConfigError(f"--verify: cannot re-run the logged scenario here: {reason}")
    c = comparisons[0]
    if c.replayed.served == 0:
        raise ConfigError(f"{run.path}: no command at t = 0: cannot re-run the logged scenario")
    end_s = float(c.built.plant.time_s)
    first = c.first or _end_mismatch(run, logged, c, ended, reason, end_s, notes)
    if first is None and logged.states:
        times = ", ".join(f"{t / 1e9:.3f}" for t in sorted(logged.states)[:5])
        notes.append(
            f"{len(logged.states)} logged states not compared (t = {times} s): the re-run "
            "reached no period start at their times"
        )
    return VerifyResult(
        identical=first is None,
        periods=c.periods,
        states_checked=c.states_checked,
        end_time_s=end_s,
        first_mismatch_period=None if first is None else first.period,
        first_mismatch_s=None if first is None else first.t_s,
        detail="" if first is None else first.detail,
        notes=tuple(notes),
        plant=scenario.plant,
        scenario=scenario.name,
        run_id=scenario.run_id(),
    )


def _end_mismatch(
    run: RunData,
    logged: _Logged,
    c: _Comparison,
    ended: str,
    reason: str,
    end_s: float,
    notes: list[str],
) -> _Mismatch | None:
    """Returns the difference between how the re-run ended and how the log did, if any."""
    status = run.metadata.get("status", {}).get("status") or ""
    final = status == "completed" or status.startswith("diverged")
    served, total = c.replayed.served, len(logged.commands)
    if ended == "log ended":
        if final and served == total:
            return _Mismatch(
                served, end_s, f"the logged run ended ({status}) here, the re-run goes on"
            )
        if served < total:
            notes.append(
                f"the log has no command at t = {end_s:.3f} s but {total - served} later ones "
                "(a chunk dropped by ssmr recover?): re-ran up to there"
            )
        else:
            notes.append(
                f"the logged run has no final status ({status or 'none recorded'}): re-ran its "
                f"{served} logged periods"
            )
        return None
    if served < total:
        return _Mismatch(
            served - 1,
            end_s,
            f"the re-run {ended} after {served} periods ({reason or 'the scenario ends'}), "
            f"the log has {total}",
        )
    if ended == "diverged" and not status.startswith("diverged"):
        return _Mismatch(served - 1, end_s, f"the re-run diverged ({reason}), the log did not")
    if ended == "completed" and status.startswith("diverged"):
        return _Mismatch(served - 1, end_s, f"the logged run {status}, the re-run completed")
    return None


def load_model(run: RunData) -> object:
    """Returns the ``MjModel`` in the log's ``model.mjb`` attachment (``--video`` poses it).

    Raises:
        ConfigError: the log has no compiled model.
    """
    import mujoco

    blob = run.log.attachments().get(MJB_ATTACHMENT)
    if blob is None:
        raise ConfigError(f"{run.path}: no {MJB_ATTACHMENT} attachment: cannot re-simulate")
    with tempfile.TemporaryDirectory() as folder:
        file = Path(folder) / MJB_ATTACHMENT
        file.write_bytes(blob)
        return mujoco.MjModel.from_binary_path(str(file))

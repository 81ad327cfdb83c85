"""Exact re-simulation of a logged MuJoCo run (``ssmr replay --verify``).

The model comes from the log's ``model.mjb`` attachment (the compiled model, bit for bit;
``model.xml`` is MuJoCo's MJCF text, whose numbers are rounded, so a model compiled from it
steps differently in the last digits). The first ``/state`` is restored with
``mj_setState``; then, for every logged ``/command``, the plant's arithmetic is repeated:
``np.clip(command, -tau_max, tau_max, out=data.ctrl)`` and ``n_substeps`` calls of
``mj_step``. Every period the re-simulated chassis x, y (``qpos``) are compared with the
logged ``/replay`` pose, and at every logged ``/state`` the whole integration state is compared,
all with ``==``: the first difference is reported with its time.

A scenario run's events (``run.json`` ``events``) that change the plant or the applied torque
(a payload, friction, a push, a belt or damper fault, a torque fault) are not in the logged
model or commands, so the re-simulation stops before the first of them and says so
(``stopped_at_event``) instead of reporting a divergence; encoder faults change only what the
controller saw, which the logged commands already include.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.events import SENSOR_EVENTS
from ssmr_mj.replay.data import RunData, load_run
from ssmr_mj.replay.fastread import read_topics
from ssmr_mj.run_logging import MJB_ATTACHMENT

EVENT_TIME_EPS_S = 1e-9
"""Slack of an event's start time, s (``ssmr_mj.events``: due when ``t_s <= t + 1e-9``)."""


@dataclass(frozen=True)
class VerifyResult:
    """The outcome of :func:`verify_run`.

    Attributes:
        identical: every compared value matched bit for bit.
        periods: control periods re-simulated.
        states_checked: logged ``/state`` vectors compared.
        end_time_s: simulated time reached, s.
        first_mismatch_s: time of the first difference, s (None if identical).
        detail: what differed there (which check, which component, how much).
        notes: caveats (truncated log, MuJoCo version differs...).
        stopped_at_event: the scenario event the re-simulation stopped before ("" if none).
    """

    identical: bool
    periods: int
    states_checked: int
    end_time_s: float
    first_mismatch_s: float | None = None
    detail: str = ""
    notes: tuple[str, ...] = ()
    stopped_at_event: str = ""

    def summary(self) -> str:
        """Returns the one-paragraph verdict ``ssmr replay --verify`` prints."""
        until = " until the first scenario event" if self.stopped_at_event else ""
        head = (
            f"bit-identical{until}: {self.periods} control periods re-simulated to t = "
            f"{self.end_time_s:.3f} s, {self.states_checked} logged states and every period's "
            "pose match exactly"
            if self.identical
            else f"DIVERGES at t = {self.first_mismatch_s:.3f} s: {self.detail}"
        )
        return "\n".join([head, *(f"note: {n}" for n in self.notes)])


def _state_parts(model: object) -> list[tuple[str, int]]:
    """Returns (name, size) of each component of an mjSTATE_INTEGRATION vector, in order."""
    import mujoco

    parts = []
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    for bit in mujoco.mjtState:
        value = int(bit)
        if value & (value - 1) or not value & spec:  # single bits of the spec only
            continue
        size = mujoco.mj_stateSize(model, value)
        if size:
            parts.append((bit.name.removeprefix("mjSTATE_").lower(), size))
    return parts


def _describe(model: object, want: np.ndarray, got: np.ndarray) -> str:
    bad = np.flatnonzero(~((want == got) | (np.isnan(want) & np.isnan(got))))
    first = int(bad[0])
    start = 0
    where = f"element {first}"
    for name, size in _state_parts(model):
        if first < start + size:
            where = f"{name}[{first - start}]"
            break
        start += size
    diff = float(np.nanmax(np.abs(want[bad] - got[bad]))) if bad.size else 0.0
    return (
        f"logged /state differs in {bad.size} of {want.size} numbers, first at {where} "
        f"(logged {want[first]!r}, re-simulated {got[first]!r}); max |difference| {diff:.3g}"
    )


REPLAYABLE_EVENT_KINDS = frozenset(cls.kind for cls in SENSOR_EVENTS)
"""Event kinds ``--verify`` re-simulates through: they change only what the controller sees."""


def first_plant_event(settings: dict) -> tuple[float, str] | None:
    """Returns (t_s, kind) of the first logged scenario event that changes the plant, or None.

    Args:
        settings: the log's ``run.json`` (its ``events``: ``event_to_dict`` tables).
    """
    events = [
        (float(e["t_s"]), str(e["kind"]))
        for e in settings.get("events") or []
        if isinstance(e, dict) and e.get("kind") not in REPLAYABLE_EVENT_KINDS
    ]
    return min(events) if events else None


def load_model(run: RunData) -> object:
    """Returns the ``MjModel`` in the log's ``model.mjb`` attachment.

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


def verify_run(path: str | os.PathLike[str] | RunData) -> VerifyResult:
    """Re-simulates a logged MuJoCo run with its logged commands and compares.

    Args:
        path: the log (or its :class:`RunData`); a truncated log is checked as far as it goes.

    Returns:
        The :class:`VerifyResult`.

    Raises:
        ConfigError: the log is of the reference plant, or lacks the model or states; a
            scenario event changes the plant from the first period on (nothing to compare).
    """
    import mujoco

    run = path if isinstance(path, RunData) else load_run(path)
    plant = run.settings.get("plant")
    if plant != "mujoco":
        raise ConfigError(
            f"--verify: not supported for the {plant or 'unknown'} plant "
            "(only MuJoCo runs log a model and integration states)"
        )
    notes = []
    logged_version = run.metadata.get("run", {}).get("mujoco_version")
    if logged_version and logged_version != mujoco.__version__:
        notes.append(
            f"logged with MuJoCo {logged_version}, re-simulated with {mujoco.__version__}: "
            "bit-level results may differ between versions"
        )
    if run.truncated:
        notes.append(f"the log is truncated ({run.stop_reason}): checked its complete chunks")
    read = read_topics(run.path, ["/state", "/command"]).topics
    states = read.get("/state")
    if states is None or not states.messages:
        raise ConfigError(f"{run.path}: no /state messages: cannot re-simulate")
    model = load_model(run)
    data = mujoco.MjData(model)
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    size = mujoco.mj_stateSize(model, spec)
    logged = []
    for t_ns, message in zip(states.t_ns.tolist(), states.messages, strict=True):
        vector = np.array([np.nan if x is None else x for x in message["state"]], dtype=float)
        if int(message["spec"]) != spec or vector.size != size:
            raise ConfigError(f"{run.path}: /state at {t_ns} ns is not this model's state")
        logged.append((t_ns, vector))
    period_s = float(run.settings["control_period_s"])
    n_sub = round(period_s / model.opt.timestep)
    lim = run.robot.motor_torque_limit_nm
    period_ns = round(period_s * 1e9)
    logged_commands = read.get("/command")
    if logged_commands is None or not logged_commands.messages:
        raise ConfigError(f"{run.path}: no /command messages: cannot re-simulate")
    cmd_ns = logged_commands.t_ns
    commands = np.array(
        [
            [np.nan if x is None else x for x in m["motor_torque_cmd_nm"]]
            for m in logged_commands.messages
        ],
        dtype=float,
    )
    pose_ns = np.round(run.t_s * 1e9).astype(np.int64)
    t0_ns, first = logged[0]
    if cmd_ns.size == 0 or cmd_ns[0] != t0_ns:
        raise ConfigError(f"{run.path}: the first /state is not at the first command's time")
    mujoco.mj_setState(model, data, first, spec)
    got = np.empty(size)
    pending = 1  # index into logged of the next state to compare
    # The per-period pose check uses /replay where it has the same period (all of it, unless
    # the log was torn between the two channels' messages of its last period).
    x_y = {int(t): xy for t, xy in zip(pose_ns.tolist(), run.pose[:, :2], strict=True)}
    root = int(model.jnt_qposadr[model.joint("root").id])
    checked = 1

    event = first_plant_event(run.settings)
    if event is not None and event[0] <= t0_ns / 1e9 + EVENT_TIME_EPS_S:
        raise ConfigError(
            f"--verify: cannot re-simulate this run: scenario event {event[1]} at t = "
            f"{event[0]:.3f} s changes the plant from the start, and the log holds only the "
            "nominal model and the controller's commands"
        )
    stopped = ""

    def result(k: int, mismatch_s: float | None = None, detail: str = "") -> VerifyResult:
        return VerifyResult(
            stopped_at_event=stopped,
            identical=mismatch_s is None,
            periods=k,
            states_checked=checked,
            end_time_s=float(data.time),
            first_mismatch_s=mismatch_s,
            detail=detail,
            notes=tuple(notes),
        )

    for k in range(cmd_ns.size):
        t_ns = int(cmd_ns[k])
        if event is not None and t_ns / 1e9 + EVENT_TIME_EPS_S >= event[0]:
            # The plant applies the event at the end of the period reaching its time: from
            # this command on, the logged model and commands are not what the plant ran.
            stopped = event[1]
            notes.append(
                f"stopped at t = {t_ns / 1e9:.3f} s: scenario event {event[1]} (t_s = "
                f"{event[0]:g}) changes the plant there, and --verify cannot re-simulate "
                "scenario events (the log holds the nominal model and the controller's commands)"
            )
            return result(k)
        if k and t_ns - int(cmd_ns[k - 1]) != period_ns:
            notes.append(f"commands missing before t = {t_ns / 1e9:.3f} s: stopped there")
            return result(k)
        while pending < len(logged) and logged[pending][0] <= t_ns:
            mujoco.mj_getState(model, data, got, spec)
            want = logged[pending][1]
            if not np.array_equal(want, got, equal_nan=True):
                return result(k, logged[pending][0] / 1e9, _describe(model, want, got))
            pending += 1
            checked += 1
        q = data.qpos[root : root + 2]
        want_xy = x_y.get(t_ns)
        if want_xy is not None and not (q[0] == want_xy[0] and q[1] == want_xy[1]):
            detail = (
                f"chassis x, y re-simulated ({q[0]!r}, {q[1]!r}) != logged ({want_xy[0]!r}, "
                f"{want_xy[1]!r}); max |difference| "
                f"{float(np.max(np.abs(q - want_xy))):.3g} m"
            )
            return result(k, t_ns / 1e9, detail)
        np.clip(commands[k], -lim, lim, out=data.ctrl)
        for _ in range(n_sub):
            mujoco.mj_step(model, data)
    end_ns = int(cmd_ns[-1]) + period_ns
    while pending < len(logged) and logged[pending][0] <= end_ns:
        mujoco.mj_getState(model, data, got, spec)
        want = logged[pending][1]
        if not np.array_equal(want, got, equal_nan=True):
            return result(int(cmd_ns.size), logged[pending][0] / 1e9, _describe(model, want, got))
        pending += 1
        checked += 1
    return result(int(cmd_ns.size))

"""A run log's per-period series as numpy arrays, its settings and recorded metrics.

``load_run(path)`` is the notebook entry point::

    from ssmr_mj.replay import load_run

    run = load_run("logs/run.mcap")
    run.t_s, run.pose, run.wheel_speed_radps  # (n,), (n, 3), (n, 4)
    run.settings["controller"], run.metadata["run"]["seed"], run.status
    run.series("/controller")  # any topic, through ssmr_mj.log.mcap.open_log

The arrays come from ``/replay``, which ``ssmr_mj.log.run`` writes bit-exact every control
period (the record of ``ssmr_mj.task.record.PERIOD_RECORD``), so they equal the arrays the run
itself scored, and hold the commands ``--verify`` replays.
"""

from __future__ import annotations

import binascii
import json
import os
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.log.mcap.errors import LogFileError, TruncatedLogWarning, decoding
from ssmr_mj.log.names import SETTINGS_ATTACHMENT
from ssmr_mj.replay.fastread import read_topics
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.task.metrics import derived_series
from ssmr_mj.task.record import RECORD_WIDTH, split

if TYPE_CHECKING:
    from ssmr_mj.log.mcap.reader import LogFile

EVENTS_TOPIC = "/events"
"""The topic of fault events and controller notices (``foxglove.Log``)."""

REPLAY_TOPIC = "/replay"
"""The bit-exact per-period channel the arrays come from."""


REPLAY_PREFIX = b'{"f64le_base64":"'
REPLAY_SUFFIX = b'"}'
"""What ``ssmr_mj.log.run`` writes around each ``/replay`` row's base64 text."""


def _columns(bodies: list[bytes]) -> dict[str, np.ndarray]:
    """Decodes ``/replay`` bodies into the record's series (``ssmr_mj.task.record.split``).

    The writer's own layout is cut out without a JSON parse (the base64 alphabet needs no
    escapes); any other JSON body with the same field is parsed.
    """
    start, end = len(REPLAY_PREFIX), -len(REPLAY_SUFFIX)
    if all(b.startswith(REPLAY_PREFIX) and b.endswith(REPLAY_SUFFIX) for b in bodies):
        texts: list[Any] = [b[start:end] for b in bodies]
    else:
        texts = [json.loads(b)["f64le_base64"] for b in bodies]
    # a2b_base64 is what base64.b64decode calls, without its per-call checks (12,600 calls
    # for the figure-eight run)
    raw = b"".join(map(binascii.a2b_base64, texts))
    table = np.frombuffer(raw, dtype="<f8").astype(float)
    return split(table.reshape(len(bodies), RECORD_WIDTH))


@dataclass
class RunData:
    """The per-period series of a logged run (n control periods).

    Attributes:
        path: the log file.
        truncated: the log was cut short (killed run); the series hold its complete chunks.
        stop_reason: why reading stopped ("" for a complete file).
        settings: the ``run.json`` attachment (``{}`` if absent).
        metadata: metadata records by name (``run``, ``status``, ``recovery``...).
        record: the per-period record by name (``ssmr_mj.task.record.PERIOD_RECORD``: ``t_s``,
            ``pose``, ...), each also an attribute (``run.pose``).
        events: (t_s, message) of every ``/events`` message (faults, controller notices).
        recorded_metrics: the metrics the run computed (``/metrics``), None if it did not
            complete.
    """

    path: Path
    truncated: bool
    stop_reason: str
    settings: dict[str, Any]
    metadata: dict[str, dict[str, str]]
    record: dict[str, np.ndarray]
    recorded_metrics: dict[str, float] | None
    events: list[tuple[float, str]] = field(default_factory=list)
    _log: LogFile | None = field(default=None, repr=False)

    def __getattr__(self, name: str) -> np.ndarray:
        """Returns the record's series ``name`` (``run.t_s``, ``run.pose``, ...)."""
        record = self.__dict__.get("record")
        if record is not None and name in record:
            return record[name]
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    @property
    def n(self) -> int:
        """Number of control periods."""
        return int(self.t_s.size)

    @property
    def status(self) -> str:
        """The run's final status, or a note that it has none (killed)."""
        status = self.metadata.get("status", {}).get("status")
        return status or "none recorded (the run was killed or is still running)"

    @cached_property
    def robot(self) -> RobotParams:
        """The plant's true robot parameters (``run.json``)."""
        data = self.settings.get("robot")
        if data is None:
            raise ConfigError(f"{self.path}: no robot parameters (run.json) in the log")
        return RobotParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    @property
    def lookahead_m(self) -> float:
        """L, m."""
        return float(self.settings["lookahead_m"])

    @property
    def motor_torque_nm(self) -> np.ndarray:
        """(n, 4) applied torques: the command clipped to the motor limit, as the plant does."""
        return derived_series(self.record, self.robot, self.lookahead_m)["motor_torque_nm"]

    @property
    def tracked_point_m(self) -> np.ndarray:
        """(n, 2) the tracked point o_z = CoM + L (cos phi, sin phi), m."""
        return derived_series(self.record, self.robot, self.lookahead_m)["tracked_point_m"]

    @property
    def log(self) -> LogFile:
        """The log opened with ``ssmr_mj.log.mcap.open_log`` (for any other topic)."""
        if self._log is None:
            from ssmr_mj.log.mcap.reader import open_log

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", TruncatedLogWarning)
                self._log = open_log(self.path)
        return self._log

    def series(self, topic: str, name: str | None = None) -> Any:
        """Returns ``open_log(path).series(topic, name)`` (e.g. ``/controller``, ``/tracking``)."""
        return self.log.series(topic, name)


def load_run(path: str | os.PathLike[str]) -> RunData:
    """Reads a run log written by ``ssmr_mj.log.run``.

    Args:
        path: the ``.mcap`` file; a truncated one gives its complete control periods.

    Returns:
        The :class:`RunData`.

    Raises:
        LogFileError: not an MCAP file, or it has none of the exact per-period channels.
        CorruptLogError: the file is damaged, or its content does not decode.
    """
    path = Path(path)
    # One pass: the file is checked and its summary read once for the topics, run.json and
    # the metadata; the whole log (open_log) is opened only when asked for (RunData.log).
    read = read_topics(
        path,
        (REPLAY_TOPIC, "/metrics", EVENTS_TOPIC),
        undecoded=(REPLAY_TOPIC,),
        attachments=(SETTINGS_ATTACHMENT,),
        metadata=True,
    )
    if REPLAY_TOPIC not in read.topics:
        raise LogFileError(f"{path}: not a run log of ssmr_mj.log.run (no {REPLAY_TOPIC})")
    topics = read.topics
    # The bytes passed their CRCs; what is left to fail is a log whose content is not what
    # this module wrote (another writer, another format version): one line, not a traceback.
    with decoding(path):
        columns = _columns(topics[REPLAY_TOPIC].messages)
        attachments = read.attachments
        settings = (
            json.loads(attachments[SETTINGS_ATTACHMENT])
            if SETTINGS_ATTACHMENT in attachments
            else {}
        )
        metrics_topic = topics.get("/metrics")
        recorded = None
        if metrics_topic is not None and metrics_topic.messages:
            recorded = {
                k: float("nan") if v is None else float(v)
                for k, v in metrics_topic.messages[-1].items()
            }
        metadata = read.metadata
        events_topic = topics.get(EVENTS_TOPIC)
        events = [
            (m["timestamp"]["sec"] + m["timestamp"]["nsec"] / 1e9, m["message"])
            for m in (events_topic.messages if events_topic is not None else [])
        ]
    return RunData(
        path=path,
        truncated=read.truncated,
        stop_reason=read.stop_reason,
        settings=settings,
        metadata=metadata,
        record=columns,
        recorded_metrics=recorded,
        events=events,
    )

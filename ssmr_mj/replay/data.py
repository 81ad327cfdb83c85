"""A run log's per-period series as numpy arrays, its settings and recorded metrics.

``load_run(path)`` is the notebook entry point::

    from ssmr_mj.replay import load_run

    run = load_run("logs/run.mcap")
    run.t_s, run.pose, run.wheel_speed_radps  # (n,), (n, 3), (n, 4)
    run.settings["controller"], run.metadata["run"]["seed"], run.status
    run.series("/controller")  # any topic, through ssmr_mj.mcaplog.open_log

The arrays come from ``/replay``, which ``ssmr_mj.run_logging`` writes bit-exact every control
period (``REPLAY_FIELDS``), so they equal the arrays the run itself scored; ``/command`` (also
exact) is what ``--verify`` replays.
"""

from __future__ import annotations

import base64
import json
import os
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.mcaplog import LogFile, TruncatedLogWarning, open_log
from ssmr_mj.mcaplog.errors import LogFileError, decoding
from ssmr_mj.params import RobotParams
from ssmr_mj.replay.fastread import read_topics
from ssmr_mj.run_logging import REPLAY_FIELDS, REPLAY_WIDTH, SETTINGS_ATTACHMENT

REPLAY_TOPIC = "/replay"
"""The bit-exact per-period channel the arrays come from."""


def _columns(messages: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Decodes ``/replay`` messages into (n,) or (n, k) arrays by ``REPLAY_FIELDS`` name."""
    raw = b"".join(base64.b64decode(m["f64le_base64"]) for m in messages)
    table = np.frombuffer(raw, dtype="<f8").astype(float).reshape(len(messages), REPLAY_WIDTH)
    out: dict[str, np.ndarray] = {}
    start = 0
    for name, length, _ in REPLAY_FIELDS:
        out[name] = table[:, start] if name == "t_s" else table[:, start : start + length]
        start += length
    return out


@dataclass
class RunData:
    """The per-period series of a logged run (n control periods).

    Attributes:
        path: the log file.
        truncated: the log was cut short (killed run); the series hold its complete chunks.
        stop_reason: why reading stopped ("" for a complete file).
        settings: the ``run.json`` attachment (``{}`` if absent).
        metadata: metadata records by name (``run``, ``status``, ``recovery``...).
        t_s: (n,) the plant's time at each period, s.
        pose: (n, 3) x m, y m, yaw rad.
        body_velocity: (n, 3) v_x m/s, v_y m/s, omega rad/s.
        wheel_speed_radps: (n, 4) wheel speeds, rad/s.
        motor_speed_radps: (n, 4) motor speeds, rad/s.
        wheel_normal_load_n: (n, 4) normal loads, N.
        motor_torque_cmd_nm: (n, 4) the controller's command, N m (before the limit).
        reference_pos_m: (n, 2) o_d, m.
        reference_vel_mps: (n, 2) its velocity, m/s.
        reference_acc_mps2: (n, 2) its acceleration, m/s^2.
        recorded_metrics: the metrics the run computed (``/metrics``), None if it did not
            complete.
    """

    path: Path
    truncated: bool
    stop_reason: str
    settings: dict[str, Any]
    metadata: dict[str, dict[str, str]]
    t_s: np.ndarray
    pose: np.ndarray
    body_velocity: np.ndarray
    wheel_speed_radps: np.ndarray
    motor_speed_radps: np.ndarray
    wheel_normal_load_n: np.ndarray
    motor_torque_cmd_nm: np.ndarray
    reference_pos_m: np.ndarray
    reference_vel_mps: np.ndarray
    reference_acc_mps2: np.ndarray
    recorded_metrics: dict[str, float] | None
    _log: LogFile | None = field(default=None, repr=False)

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
        lim = self.robot.motor_torque_limit_nm
        return np.clip(self.motor_torque_cmd_nm, -lim, lim)

    @property
    def tracked_point_m(self) -> np.ndarray:
        """(n, 2) the tracked point o_z = CoM + L (cos phi, sin phi), m."""
        phi = self.pose[:, 2]
        return self.pose[:, :2] + self.lookahead_m * np.stack((np.cos(phi), np.sin(phi)), 1)

    @property
    def log(self) -> LogFile:
        """The log opened with ``ssmr_mj.mcaplog.open_log`` (for any other topic)."""
        if self._log is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", TruncatedLogWarning)
                self._log = open_log(self.path)
        return self._log

    def series(self, topic: str, name: str | None = None) -> Any:
        """Returns ``open_log(path).series(topic, name)`` (e.g. ``/controller``, ``/tracking``)."""
        return self.log.series(topic, name)


def load_run(path: str | os.PathLike[str]) -> RunData:
    """Reads a run log written by ``ssmr_mj.run_logging``.

    Args:
        path: the ``.mcap`` file; a truncated one gives its complete control periods.

    Returns:
        The :class:`RunData`.

    Raises:
        LogFileError: not an MCAP file, or it has none of the exact per-period channels.
        CorruptLogError: the file is damaged, or its content does not decode.
    """
    path = Path(path)
    read = read_topics(path, (REPLAY_TOPIC, "/metrics"))
    if REPLAY_TOPIC not in read.topics:
        raise LogFileError(f"{path}: not a run log of ssmr_mj.run_logging (no {REPLAY_TOPIC})")
    topics = read.topics
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedLogWarning)
        log = open_log(path)
    # The bytes passed their CRCs; what is left to fail is a log whose content is not what
    # this module wrote (another writer, another format version): one line, not a traceback.
    with decoding(path):
        columns = _columns(topics[REPLAY_TOPIC].messages)
        attachments = log.attachments()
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
        metadata = log.metadata()
    return RunData(
        path=path,
        truncated=read.truncated,
        stop_reason=read.stop_reason,
        settings=settings,
        metadata=metadata,
        recorded_metrics=recorded,
        _log=log,
        **columns,
    )

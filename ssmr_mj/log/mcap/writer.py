"""``RunLogger``: one simulation run written to an MCAP file that a crash cannot spoil.

Every message's ``log_time`` is the simulation time in integer nanoseconds (``t_ns``); use
:func:`to_ns` on MuJoCo's ``data.time``. Channels are registered once when the logger opens,
each per-step message is one orjson call (see :mod:`ssmr_mj.log.mcap.encoding`) and one
``struct.pack`` into the open chunk (:mod:`ssmr_mj.log.mcap.filewriter`, the same file
``mcap.Writer`` writes), so a control step of about eight messages costs a few tens of
microseconds (``bench/logging_cost.py``).

Crash safety: chunks are zstd-compressed and closed every ``chunk_size`` bytes and at least
every ``flush_every_s`` seconds of wall time (``McapWriter.flush``), and handed to the OS; a
SIGKILLed run therefore leaves every complete chunk on disk, and :func:`~ssmr_mj.log.mcap.recover`
turns it into a valid file. The schemas and channels travel in the first chunk, which is
flushed as soon as the logger opens. No ``fsync``: that protects against power loss, not
process death, and costs milliseconds.

Integrity: every chunk carries the CRC of its uncompressed records, attachments and the
summary carry theirs, and the DataEnd record the CRC of the whole data section, so the readers
detect any changed byte of a closed file (``ssmr_mj.log.mcap.integrity``).
"""

from __future__ import annotations

import enum
import json
import math
import os
import platform
import subprocess
import time
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

import mcap
import mujoco
import numpy as np

import ssmr_mj
from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.log.mcap import encoding, files, jsonsafe, scene, schemas
from ssmr_mj.log.mcap.errors import LogFileError
from ssmr_mj.log.mcap.filewriter import McapWriter
from ssmr_mj.log.mcap.sink import MessageSink
from ssmr_mj.plants.observation import Observation

RUN_METADATA = "run"
"""Name of the metadata record written when the log opens."""

STATUS_METADATA = "status"
"""Name of the metadata record written when the log closes (absent if the run was killed)."""

ENVIRONMENT_KEYS = (
    "ssmr_mj_version",
    "mujoco_version",
    "python_version",
    "numpy_version",
    "mcap_version",
    "platform",
    "git_commit",
    "wall_start_utc",
)
"""Keys :func:`environment_metadata` fills in (they change from machine to machine)."""

CHUNK_ZSTD_LEVEL = 1
"""zstd level of a run log's chunks. Level 1 compresses a 512 KiB chunk of a run's messages
in 1.8 ms against 3.0 ms at zstandard's default 3, and 1% smaller (docs/performance.md, "Third
round"); any zstd reader reads either."""

_MEDIA_TYPES = {
    ".xml": "application/xml",
    ".mjcf": "application/xml",
    ".toml": "application/toml",
    ".json": "application/json",
    ".yaml": "application/yaml",
    ".csv": "text/csv",
    ".txt": "text/plain",
    ".md": "text/markdown",
    ".py": "text/x-python",
}


class LogLevel(enum.IntEnum):
    """``foxglove.LogLevel`` values."""

    UNKNOWN = 0
    DEBUG = 1
    INFO = 2
    WARNING = 3
    ERROR = 4
    FATAL = 5


class Transform(NamedTuple):
    """One parent-to-child frame transform for :meth:`RunLogger.log_transforms`.

    Attributes:
        parent: parent frame id, e.g. ``world``.
        child: child frame id, e.g. ``base_link``.
        translation_m: (3,) child origin in the parent frame, m.
        quat_wxyz: (4,) child orientation in the parent frame, w, x, y, z (MuJoCo's order).
    """

    parent: str
    child: str
    translation_m: Any
    quat_wxyz: Any


def to_ns(t_s: float) -> int:
    """Returns simulation time ``t_s`` (s) as integer nanoseconds, rounded to the nearest."""
    return round(t_s * 1e9)


def yaw_quat_wxyz(yaw_rad: float) -> tuple[float, float, float, float]:
    """Returns the quaternion (w, x, y, z) of a rotation by ``yaw_rad`` about +z."""
    return (math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad))


def diverged_status(time_s: float, cause: str = "") -> str:
    """Returns the status text of a run that diverged at ``time_s`` (s)."""
    return f"diverged at t={time_s:.4f} s" + (f": {cause}" if cause else "")


def _git_commit() -> str:
    """Returns the checkout's commit (``-dirty`` if modified), or ``unknown``."""
    root = Path(ssmr_mj.__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return "unknown"
    try:
        # One git call gives both the commit and whether tracked files changed (each git
        # process costs tens of milliseconds of every logged run's start).
        lines = subprocess.run(
            [
                "git",
                "-C",
                str(root),
                "status",
                "--porcelain=v2",
                "--branch",
                "--untracked-files=no",
            ],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.splitlines()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    head = next((ln.split()[2] for ln in lines if ln.startswith("# branch.oid ")), "unknown")
    if head == "(initial)":  # no commit yet
        return "unknown"
    dirty = any(not ln.startswith("#") for ln in lines)
    return head + ("-dirty" if dirty else "")


def environment_metadata() -> dict[str, str]:
    """Returns the versions, platform, git commit and wall-clock start of this process."""
    return {
        "ssmr_mj_version": ssmr_mj.__version__,
        "mujoco_version": mujoco.__version__,
        "python_version": platform.python_version(),
        "numpy_version": np.__version__,
        "mcap_version": getattr(mcap, "__version__", "unknown"),
        "platform": platform.platform(),
        "git_commit": _git_commit(),
        "wall_start_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def run_metadata(
    *,
    seed: int,
    controller: str,
    gains: Mapping[str, Any],
    plant: str,
    **extra: Any,
) -> dict[str, str]:
    """Returns the run description every log carries, as the strings MCAP metadata holds.

    Args:
        seed: the run's random seed.
        controller: registered controller name.
        gains: the controller's gains (written as sorted JSON).
        plant: plant name (``mujoco``, ``kinematic``, ...).
        **extra: more keys (scenario, control period...): strings as they are, anything else
            as JSON.

    Returns:
        ``{"seed", "controller", "gains", "plant", **extra}`` with string values.
    """
    out = {
        "seed": str(int(seed)),
        "controller": str(controller),
        "gains": json.dumps(dict(gains), sort_keys=True, default=float),
        "plant": str(plant),
    }
    for key, value in extra.items():
        out[key] = value if isinstance(value, str) else json.dumps(value, default=float)
    return out


def state_message(state: np.ndarray, spec: int | None = None) -> tuple[bytes, int]:
    """Returns the ``/state`` message of a MuJoCo state vector and its non-finite count.

    Args:
        state: the vector from ``mujoco.mj_getState(model, data, state, spec)``.
        spec: its ``mjtState`` bit mask (default ``mjSTATE_INTEGRATION``).
    """
    if spec is None:
        spec = _INTEGRATION_SPEC
    return jsonsafe.dumps({"spec": int(spec), "state": encoding.as_floats(state)})


_INTEGRATION_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)


class RunLogger:
    """Writes one run to an MCAP file; use it as a context manager.

    On leaving the ``with`` block the status record is written: ``completed``, ``interrupted``
    (KeyboardInterrupt), ``diverged at t=... s: cause`` (a :class:`~ssmr_mj.errors.PhysicsError`
    or :meth:`mark_diverged`), or ``failed: Type: message`` for any other exception, which then
    propagates.

    The file is created with ``O_CREAT | O_EXCL`` and locked (``flock``) until :meth:`close`:
    an existing file that holds data is never overwritten (unless ``replace``) and a second
    writer of the same file is refused. An existing *empty* file is taken over: that is how
    ``ssmr_mj.log.run.default_log_path`` reserves a unique name.

    Args:
        path: the ``.mcap`` file to write (its folder must exist).
        metadata: the run description (see :func:`run_metadata`); string keys and values. The
            environment (:data:`ENVIRONMENT_KEYS`) is added; a key given here wins.
        attachments: files to embed, name -> content (``robot.xml``: the compiled MJCF,
            ``scenario.toml``...). The media type follows the name's extension.
        chunk_size: uncompressed bytes after which a chunk is compressed and written.
        flush_every_s: wall-clock seconds after which the open chunk is written anyway, so a
            killed run loses at most this much (or ``chunk_size``) of its end.
        replace: put a new file in place of an existing one with data (renamed over it:
            readers of the old file are not disturbed); a batch rerun of a run id does.
        sinks: where every channel and message goes too, unchanged, after the file
            (:class:`~ssmr_mj.log.mcap.sink.MessageSink`; the live view of ``ssmr run --live``).

    Raises:
        ConfigError: a metadata or attachment entry is not a string (or bytes).
        LogFileError: the file exists with data (and not ``replace``), another process is
            writing it, it is not a regular file, or it cannot be created.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        metadata: Mapping[str, str],
        attachments: Mapping[str, bytes | str] | None = None,
        chunk_size: int = 512 * 1024,
        flush_every_s: float = 1.0,
        replace: bool = False,
        sinks: Sequence[MessageSink] = (),
    ) -> None:
        self.path = Path(path)
        self._sinks = tuple(sinks)
        for key, value in metadata.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise ConfigError(
                    f"log metadata {key!r}: keys and values must be strings, got "
                    f"{type(value).__name__} (use ssmr_mj.log.mcap.run_metadata)"
                )
        attachments = dict(attachments or {})
        for name, content in attachments.items():
            if not isinstance(content, bytes | str):
                raise ConfigError(
                    f"log attachment {name!r}: content must be bytes or str, "
                    f"got {type(content).__name__}"
                )
        if chunk_size <= 0 or flush_every_s <= 0:
            raise ConfigError(
                f"RunLogger: chunk_size ({chunk_size}) and flush_every_s ({flush_every_s}) "
                "must be positive"
            )
        # Exclusive create and a lock held until close(): never two writers in one file.
        self._file = files.create_exclusive(self.path, replace=replace)
        # zstd chunks with their CRCs, summary CRC, and one over the whole data section.
        self._writer = McapWriter(
            self._file,
            chunk_size=chunk_size,
            enable_data_crcs=True,
            compression_level=CHUNK_ZSTD_LEVEL,
        )
        self._writer.start(profile="", library=f"ssmr-mj/{ssmr_mj.__version__}")
        self._add_message = self._writer.add_message
        self._flush_every_s = float(flush_every_s)
        self._next_flush = time.monotonic() + self._flush_every_s
        self._closed = False
        self._status: str | None = None
        self._last_ns = 0
        self.message_count = 0
        """Messages written so far."""
        self.nonfinite_counts: dict[str, int] = {}
        """Per topic, how many non-finite numbers were written as ``null``."""

        self._writer.add_metadata(RUN_METADATA, {**environment_metadata(), **metadata})
        wall_ns = time.time_ns()
        for name, content in attachments.items():
            data = content.encode() if isinstance(content, str) else content
            default = "text/plain" if isinstance(content, str) else "application/octet-stream"
            media_type = _MEDIA_TYPES.get(Path(name).suffix.lower(), default)
            self._writer.add_attachment(wall_ns, 0, name, media_type, data)

        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._channel_schemas: dict[str, dict[str, Any]] = {}
        for spec in schemas.CHANNELS:
            self.register_json_channel(spec.topic, spec.schema)
        cid = self._channel_ids
        self._tf, self._pose, self._ref = cid["/tf"], cid["/pose"], cid["/reference_pose"]
        self._wheels, self._body, self._command = cid["/wheels"], cid["/body"], cid["/command"]
        self._controller, self._tracking, self._state = (
            cid["/controller"],
            cid["/tracking"],
            cid["/state"],
        )
        self._wheel_encoder = encoding.FlatEncoder([(n, k) for n, k, _ in schemas.WHEEL_FIELDS])
        self._body_encoder = encoding.FlatEncoder([(n, k) for n, k, _ in schemas.BODY_FIELDS])
        self._command_encoder = encoding.FlatEncoder(
            [(n, k) for n, k, _ in schemas.COMMAND_FIELDS], exact=True
        )
        controller = metadata.get("controller", "?")
        plant = metadata.get("plant", "?")
        self.log_event(0, f"run started: controller {controller}, plant {plant}")
        # Put the schemas and channels (which travel in the first chunk) on disk now.
        self.flush()

    # -- lifecycle ---------------------------------------------------------------------------

    def __enter__(self) -> RunLogger:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc is None:
            self.close()
        elif isinstance(exc, KeyboardInterrupt):
            self.close("interrupted")
        elif isinstance(exc, PhysicsError):
            self.close(diverged_status(exc.time_s, exc.cause))
        else:
            self.close(f"failed: {type(exc).__name__}: {exc}")

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    @property
    def status(self) -> str | None:
        """The status set so far (``None``: will be ``completed`` at close)."""
        return self._status

    def set_status(self, status: str) -> None:
        """Sets the status :meth:`close` writes, unless close is given another."""
        self._status = status

    def mark_diverged(self, time_s: float, cause: str = "") -> None:
        """Records that the simulation diverged at ``time_s`` (s) because of ``cause``."""
        self._status = diverged_status(time_s, cause)

    def flush(self) -> None:
        """Writes the open chunk and hands everything to the OS (not ``fsync``)."""
        self._writer.flush()
        self._next_flush = time.monotonic() + self._flush_every_s

    def close(self, status: str | None = None) -> None:
        """Writes the status record and the summary, and closes the file (idempotent).

        Args:
            status: final status; default: the one set earlier, else ``completed``.
        """
        if self._closed:
            return
        final = status or self._status or "completed"
        level = LogLevel.INFO if final == "completed" else LogLevel.ERROR
        self.log_event(self._last_ns, f"run {final}", level=level)
        self._closed = True
        try:
            record = {
                "status": final,
                "end_time_s": repr(self._last_ns / 1e9),
                "message_count": str(self.message_count),
                "nonfinite_replaced": json.dumps(self.nonfinite_counts, sort_keys=True),
                "wall_end_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            }
            self._writer.add_metadata(STATUS_METADATA, record)
            self._writer.finish()
        finally:
            self._file.close()

    # -- channels ----------------------------------------------------------------------------

    def register_json_channel(self, topic: str, schema: Mapping[str, Any]) -> None:
        """Adds a JSON channel; its schema's ``title`` is the schema name.

        The standard topics (:data:`ssmr_mj.log.mcap.schemas.CHANNELS`) are registered already;
        log on a new one with :meth:`log_json`.

        Raises:
            ConfigError: the topic exists or the schema has no title.
        """
        if topic in self._channel_ids:
            raise ConfigError(f"log channel {topic!r} is already registered")
        name = schema.get("title")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"log channel {topic!r}: the schema needs a 'title' (its name)")
        if name not in self._schema_ids:
            data = json.dumps(dict(schema), separators=(",", ":")).encode()
            self._schema_ids[name] = self._writer.register_schema(
                name, schemas.SCHEMA_ENCODING, data
            )
        self._channel_ids[topic] = self._writer.register_channel(
            topic, schemas.MESSAGE_ENCODING, self._schema_ids[name]
        )
        self._channel_schemas[topic] = dict(schema)
        for sink in self._sinks:
            sink.add_channel(topic, schema)

    def _put(self, channel_id: int, topic: str, t_ns: int, data: bytes, nonfinite: int) -> None:
        if self._closed:
            raise LogFileError(f"{self.path}: the log is closed (message on {topic})")
        if nonfinite:
            self._note_nonfinite(topic, t_ns, nonfinite)
        self._add_message(channel_id, t_ns, data, t_ns)
        self.message_count += 1
        if t_ns > self._last_ns:
            self._last_ns = t_ns
        if time.monotonic() >= self._next_flush:
            self.flush()
        for sink in self._sinks:  # last: a Ctrl-C in a pacing sink leaves the file's books right
            sink.write(topic, t_ns, data)

    def _put_period(
        self, t_ns: int, messages: Sequence[tuple[int, str, bytes, int]], nonfinite: int
    ) -> None:
        """``_put`` of each (channel id, topic, data, non-finite count), all at ``t_ns``.

        The same records in the same order as one ``_put`` each; the books (count, last
        time, flush timer) are kept once for all of them, and the sinks get them after the
        file. If any holds a non-finite value (``nonfinite``: their sum), each takes ``_put``,
        so the warning event comes just before its message everywhere.
        """
        if self._closed:
            raise LogFileError(f"{self.path}: the log is closed (message on {messages[0][1]})")
        if nonfinite:
            for channel_id, topic, data, bad in messages:
                self._put(channel_id, topic, t_ns, data, bad)
            return
        add = self._add_message
        for channel_id, _, data, _ in messages:
            add(channel_id, t_ns, data, t_ns)
        self.message_count += len(messages)
        if t_ns > self._last_ns:
            self._last_ns = t_ns
        if time.monotonic() >= self._next_flush:
            self.flush()
        for sink in self._sinks:
            for _, topic, data, _ in messages:
                sink.write(topic, t_ns, data)

    def _note_nonfinite(self, topic: str, t_ns: int, count: int) -> None:
        first = topic not in self.nonfinite_counts
        self.nonfinite_counts[topic] = self.nonfinite_counts.get(topic, 0) + count
        if first and topic != "/events":
            self.log_event(
                t_ns,
                f"non-finite values on {topic} written as null (first at t={t_ns / 1e9:.4f} s)",
                level=LogLevel.WARNING,
            )

    # -- Foxglove well-known messages --------------------------------------------------------

    def log_transforms(self, t_ns: int, transforms: Sequence[Transform]) -> None:
        """Logs ``foxglove.FrameTransforms`` on ``/tf``.

        Args:
            t_ns: simulation time, ns.
            transforms: :class:`Transform` tuples (parent, child, translation_m, quat_wxyz).
        """
        data, bad = encoding.encode_frame_transforms(t_ns, transforms)
        self._put(self._tf, "/tf", t_ns, data, bad)

    def log_pose(
        self,
        t_ns: int,
        position_m: Any,
        quat_wxyz: Any,
        *,
        reference: bool = False,
        frame_id: str = "world",
    ) -> None:
        """Logs a ``foxglove.PoseInFrame`` of the robot (``/pose``) or the reference.

        Args:
            t_ns: simulation time, ns.
            position_m: (3,) position, m.
            quat_wxyz: (4,) orientation, w, x, y, z (see :func:`yaw_quat_wxyz`).
            reference: log on ``/reference_pose`` instead of ``/pose``.
            frame_id: frame of the pose.
        """
        data, bad = encoding.encode_pose_in_frame(t_ns, frame_id, position_m, quat_wxyz)
        if reference:
            self._put(self._ref, "/reference_pose", t_ns, data, bad)
        else:
            self._put(self._pose, "/pose", t_ns, data, bad)

    def log_terrain(
        self,
        t_ns: int,
        xs: np.ndarray,
        ys: np.ndarray,
        z: np.ndarray,
        *,
        max_points: int = scene.TERRAIN_MAX_POINTS,
        frame_id: str = "world",
    ) -> int:
        """Logs a heightfield as a ``foxglove.SceneUpdate`` triangle mesh on ``/terrain``.

        Args:
            t_ns: simulation time, ns.
            xs: (nx,) grid x coordinates, m.
            ys: (ny,) grid y coordinates, m.
            z: (ny x nx) heights, m; ``z[i, j]`` is at ``(xs[j], ys[i])``.
            max_points: vertex budget; the grid is subsampled to fit.
            frame_id: frame of the coordinates.

        Returns:
            The decimation stride (1: every sample kept).
        """
        data, bad, stride = scene.terrain_update_json(
            t_ns, xs, ys, z, max_points=max_points, frame_id=frame_id
        )
        self._put(self._channel_ids["/terrain"], "/terrain", t_ns, data, bad)
        return stride

    def log_path(self, t_ns: int, points: np.ndarray, *, frame_id: str = "world") -> None:
        """Logs the reference path as a ``foxglove.SceneUpdate`` line strip.

        Args:
            t_ns: simulation time, ns.
            points: (n x 2) x, y or (n x 3) x, y, z points, m.
            frame_id: frame of the points.
        """
        data, bad = jsonsafe.dumps(scene.path_update(t_ns, points, frame_id=frame_id))
        self._put(self._channel_ids["/reference_path"], "/reference_path", t_ns, data, bad)

    def log_event(
        self,
        t_ns: int,
        message: str,
        *,
        level: LogLevel = LogLevel.INFO,
        name: str = "ssmr_mj",
        file: str = "",
        line: int = 0,
    ) -> None:
        """Logs a ``foxglove.Log`` message on ``/events``.

        Args:
            t_ns: simulation time, ns.
            message: the text.
            level: severity.
            name: who says it.
            file: source file, if relevant.
            line: source line, if relevant.
        """
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        payload = {
            "timestamp": {"sec": sec, "nsec": nsec},
            "level": int(level),
            "message": message,
            "name": name,
            "file": file,
            "line": int(line),
        }
        data, bad = jsonsafe.dumps(payload)
        self._put(self._channel_ids["/events"], "/events", t_ns, data, bad)

    # -- the project's channels --------------------------------------------------------------

    def log_observation(self, t_ns: int, obs: Observation) -> None:
        """Logs an observation's wheel fields on ``/wheels`` and its body fields on ``/body``.

        Args:
            t_ns: simulation time, ns (normally ``to_ns(obs.t_s)``).
            obs: the plant's observation.
        """
        for channel_id, topic, data, bad in self.observation_messages(obs):
            self._put(channel_id, topic, t_ns, data, bad)

    def observation_messages(self, obs: Observation) -> list[tuple[int, str, bytes, int]]:
        """Returns an observation's ``/wheels`` and ``/body`` messages, encoded.

        Each as (channel id, topic, JSON, non-finite count), for :meth:`log_observation` and
        a caller that logs a whole period at once.
        """
        wheels, bad_wheels = self._wheel_encoder.encode(
            (
                obs.wheel_angle_rad,
                obs.wheel_speed_radps,
                obs.motor_angle_rad,
                obs.motor_speed_radps,
                obs.suspension_deflection_m,
                obs.wheel_normal_load_n,
                obs.motor_torque_nm,
            )
        )
        body, bad_body = self._body_encoder.encode(
            (obs.pose, obs.body_velocity, obs.imu_gyro_radps, obs.imu_accel_mps2)
        )
        return [
            (self._wheels, "/wheels", wheels, bad_wheels),
            (self._body, "/body", body, bad_body),
        ]

    def log_command(self, t_ns: int, motor_torque_cmd_nm: Any) -> None:
        """Logs the controller's output on ``/command``, bit-exact.

        Args:
            t_ns: simulation time, ns.
            motor_torque_cmd_nm: (4,) motor torques asked for, N m, fl, fr, rl, rr.
        """
        data, bad = self._command_encoder.encode((motor_torque_cmd_nm,))
        self._put(self._command, "/command", t_ns, data, bad)

    def log_controller(self, t_ns: int, internals: Mapping[str, Any]) -> None:
        """Logs the controller's internals on ``/controller``.

        Args:
            t_ns: simulation time, ns.
            internals: name -> number or number array (names with a unit suffix).
        """
        data, bad = jsonsafe.dumps(internals)
        self._put(self._controller, "/controller", t_ns, data, bad)

    def log_tracking(self, t_ns: int, errors: Mapping[str, float]) -> None:
        """Logs tracking errors on ``/tracking``.

        Args:
            t_ns: simulation time, ns.
            errors: name -> value; the standard names are in
                :data:`ssmr_mj.log.mcap.schemas.TRACKING_FIELDS` (``cross_track_m``...).
        """
        data, bad = jsonsafe.dumps(errors)
        self._put(self._tracking, "/tracking", t_ns, data, bad)

    def log_state(self, t_ns: int, state: np.ndarray, spec: int | None = None) -> None:
        """Logs MuJoCo's integration state on ``/state``, bit-exact.

        Exact (orjson's shortest round-trip numbers, a few us for a 150-number state plus
        compression): log it at a low rate (1 Hz) and at the end; with the command of every
        step (``/replay`` in a run log) this re-simulates any stretch exactly.

        Args:
            t_ns: simulation time, ns.
            state: the vector from ``mujoco.mj_getState(model, data, state, spec)``.
            spec: its ``mjtState`` bit mask (default ``mjSTATE_INTEGRATION``).
        """
        data, bad = state_message(state, spec)
        self._put(self._state, "/state", t_ns, data, bad)

    def log_json(self, topic: str, t_ns: int, message: Mapping[str, Any]) -> None:
        """Logs a message on any registered JSON channel (see :meth:`register_json_channel`).

        Raises:
            ConfigError: the topic is not registered.
        """
        channel_id = self._channel_ids.get(topic)
        if channel_id is None:
            raise ConfigError(
                f"log channel {topic!r} is not registered; have: {', '.join(self._channel_ids)}"
            )
        data, bad = jsonsafe.dumps(message)
        self._put(channel_id, topic, t_ns, data, bad)

    def channel_schema(self, topic: str) -> dict[str, Any]:
        """Returns the JSON Schema registered for ``topic``."""
        return self._channel_schemas[topic]


__all__ = [
    "ENVIRONMENT_KEYS",
    "LogLevel",
    "RUN_METADATA",
    "RunLogger",
    "STATUS_METADATA",
    "Transform",
    "diverged_status",
    "environment_metadata",
    "run_metadata",
    "to_ns",
    "yaw_quat_wxyz",
]

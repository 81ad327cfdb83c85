"""Every closed-loop run to one MCAP file: the bridge between the runner and ``mcaplog``.

:func:`open_run_log` opens a :class:`RunLog` (a ``RunLogger`` with the run's metadata and
attachments); :class:`RunRecorder` logs the terrain and the reference path once, every control
period through ``run_closed_loop``'s ``on_step`` hook, the integration state at 1 Hz and at
the end, and the run's metrics when it completes. The status record says ``completed``,
``diverged at t=...``, ``interrupted`` or ``failed``. Every run reaches them through
``ssmr_mj.log.scenario.ScenarioLog`` (the one run path), so every log holds its scenario.

Per control period (docs/logging.md has the schemas and units):

| topic | every | precision | what |
|---|---|---|---|
| ``/replay`` | period | exact (float64 bytes) | the record row (metrics, ``--verify``'s commands) |
| ``/command`` | ``plot_every`` | exact | the torques, for plotting (and any non-finite one) |
| ``/tf`` | ``plot_every`` | exact | world -> chassis -> arms -> wheels |
| ``/robot`` | once | exact | the robot's geoms on those frames (``robot_scene``) |
| ``/pose``, ``/reference_pose`` | ``plot_every`` | exact | robot and reference poses |
| ``/wheels``, ``/body`` | ``plot_every`` | exact | the observation |
| ``/controller`` | ``plot_every`` | exact | the controller's internals |
| ``/tracking`` | ``plot_every`` | exact | tracking errors |

Every number is written as the shortest text that reads back to the same float64 (orjson).
``/replay`` is the runner's record row as one base64 string of little-endian float64: it is
what lets ``ssmr replay --metrics`` give the run's metrics bit for bit and re-score a run
without simulating it (about 27x faster, whole process: docs/performance.md);
``/state`` (exact, 1 Hz and at the end) restarts the simulation for ``--verify``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from binascii import b2a_base64
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.faults import EventPlant
from ssmr_mj.log.mcap import LogLevel, RunLogger, run_metadata
from ssmr_mj.log.mcap import encoding as _enc
from ssmr_mj.log.mcap import schemas as _schemas
from ssmr_mj.log.mcap.files import reserve_unique
from ssmr_mj.log.mcap.sink import MessageSink
from ssmr_mj.log.mcap.writer import state_message
from ssmr_mj.log.names import SETTINGS_ATTACHMENT
from ssmr_mj.log.plot_messages import PlotMessages, plant_frames
from ssmr_mj.log.robot_scene import ROBOT_TOPIC, robot_scene_update
from ssmr_mj.plants.base import InitialState, Plant
from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.robot.scene import build_spec, compile_spec, spec_to_xml
from ssmr_mj.run.runner import Period
from ssmr_mj.task.controller import Controller, Trajectory
from ssmr_mj.task.record import PERIOD_RECORD, RECORD_WIDTH
from ssmr_mj.task.trajectories import TRAJECTORIES
from ssmr_mj.terrain import ground_height, height_grid

LOG_FORMAT_VERSION = 1
"""Version of the run-log layout (topics, attachments); ``run.json`` carries it."""

DEFAULT_PLOT_EVERY = 5
"""Default period of the plotting channels, in control periods (20 Hz at 10 ms): at every
period they cost ~45% of the closed loop (``bench/logging_overhead.py``), at every 5th ~3%."""

PLANAR_GROUND_MARGIN_M = 1.0
"""How far the flat ground drawn for a planar plant reaches beyond the reference path, m."""

DEFAULT_LOG_DIR = Path("logs")
"""Where ``ssmr run`` writes its logs unless told otherwise."""

MJCF_ATTACHMENT = "model.xml"
"""Attachment: the compiled scene as MJCF (``MjSpec.to_xml``; numbers rounded by MuJoCo)."""
MJB_ATTACHMENT = "model.mjb"
"""Attachment: the compiled model, binary (``mj_saveModel``): bit-exact, used by ``--verify``."""
TERRAIN_ATTACHMENT = "terrain.json"
"""Attachment: the terrain's parameters (``TerrainParams.to_dict``)."""
HEIGHTS_ATTACHMENT = "terrain_heights.npz"
"""Attachment (heightfield terrains): ``xs`` (ncol,), ``ys`` (nrow,), ``z`` (nrow, ncol), m."""

REPLAY_FIELDS: tuple[tuple[str, int, str], ...] = tuple(
    (f.name, f.width, f"{f.doc}, {f.unit}") for f in PERIOD_RECORD
)
"""``/replay`` layout: the per-period record (``task.record``), (name, length, description)."""

REPLAY_WIDTH = RECORD_WIDTH
"""Numbers per ``/replay`` message."""

REPLAY_SCHEMA: dict[str, Any] = {
    "title": "ssmr_mj.ReplaySample",
    "description": (
        "One control period's series, bit-exact: base64 of little-endian float64 numbers in "
        "this order: " + ", ".join(f"{n} ({k}): {d}" for n, k, d in REPLAY_FIELDS)
    ),
    "type": "object",
    "properties": {
        "f64le_base64": {
            "type": "string",
            "contentEncoding": "base64",
            "description": f"{REPLAY_WIDTH} float64 numbers, little-endian",
        }
    },
    "required": ["f64le_base64"],
    "additionalProperties": False,
}
METRICS_SCHEMA: dict[str, Any] = {
    "title": "ssmr_mj.RunMetrics",
    "description": "The run's metrics as it computed them (ssmr_mj.task.metrics), once at the end",
    "type": "object",
    "additionalProperties": {"type": ["number", "null"]},
}
EXTRA_CHANNELS: tuple[tuple[str, dict[str, Any], str], ...] = (
    ("/replay", REPLAY_SCHEMA, "every control period"),
    ("/metrics", METRICS_SCHEMA, "once, when the run completes"),
    (ROBOT_TOPIC, _schemas.SCENE_UPDATE, "once, at the start"),
)
"""Channels this module adds to the ``mcaplog`` standard ones: (topic, schema, rate)."""


# --------------------------------------------------------------------------------------------
# the logger
# --------------------------------------------------------------------------------------------
class RunLog(RunLogger):
    """A ``RunLogger`` with the run channels registered and a pre-encoded message path.

    ``log_encoded`` hands ready-made JSON bytes to the logger's message path (used for the
    per-period messages, which this module formats with one ``%`` each). It goes through
    ``RunLogger._put``, so the flush timer, counts and non-finite bookkeeping stay the
    library's.
    """

    def __init__(self, path: str | Path, **kwargs: Any) -> None:
        super().__init__(path, **kwargs)
        for topic, schema, _ in EXTRA_CHANNELS:
            self.register_json_channel(topic, schema)
        self._ids = dict(self._channel_ids)

    def log_encoded(self, topic: str, t_ns: int, data: bytes, nonfinite: int = 0) -> None:
        """Logs an already encoded JSON message on a registered topic.

        Args:
            topic: a registered topic.
            t_ns: simulation time, ns.
            data: the message, valid JSON (use ``mcaplog.encoding``/``jsonsafe``).
            nonfinite: how many non-finite numbers the encoder wrote as ``null``.
        """
        self._put(self._ids[topic], topic, t_ns, data, nonfinite)

    def log_period(
        self, t_ns: int, messages: Sequence[tuple[int, str, bytes, int]], nonfinite: int
    ) -> None:
        """Logs a control period's encoded messages, in order, all at ``t_ns``.

        Args:
            t_ns: simulation time, ns.
            messages: (channel id (:meth:`channel_id`), topic, JSON, non-finite count) each.
            nonfinite: the sum of their non-finite counts.
        """
        self._put_period(t_ns, messages, nonfinite)

    def channel_id(self, topic: str) -> int:
        """Returns the channel id of a registered topic (for :meth:`log_period`)."""
        return self._ids[topic]


def base_plant(plant: Any) -> Any:
    """Returns the plant under any ``ssmr_mj.faults.EventPlant`` wrappers (their ``.plant``).

    The model, state, terrain and settings a log records are the wrapped plant's; stepping
    and the time still go through the wrapper.
    """
    while isinstance(plant, EventPlant):
        plant = plant.plant
    return plant


def plant_kind(plant: Any) -> str:
    """Returns ``mujoco`` for ``plants.mujoco.Simulation``, ``reference`` for the reference plant.

    An ``EventPlant`` is the kind of the plant it wraps.
    """
    plant = base_plant(plant)
    if isinstance(plant, ReferencePlant):
        return "reference"
    if hasattr(plant, "model") and hasattr(plant, "data") and hasattr(plant, "get_state"):
        return "mujoco"
    return type(plant).__name__


# --------------------------------------------------------------------------------------------
# settings, metadata and attachments
# --------------------------------------------------------------------------------------------
def _plain(value: Any) -> Any:
    """Turns dataclasses, tuples and numpy values into JSON-ready Python values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def trajectory_name(trajectory: Any) -> str:
    """Returns the registered name of ``trajectory``'s class (or the class name)."""
    for name, cls in TRAJECTORIES.items():
        if type(trajectory) is cls:
            return name
    return type(trajectory).__name__


def run_settings(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    *,
    duration_s: float,
    lookahead_m: float,
    start: str | InitialState,
    seed: int,
    controller_robot: RobotParams | None,
    plot_every: int,
    state_every: int,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Returns the ``run.json`` attachment: what a re-run or a re-scoring needs.

    Keys: ``format``, ``plant`` (kind), ``plant_options`` (physics or the reference plant's
    settings), ``control_period_s``, ``robot`` (the plant's true parameters),
    ``controller_robot`` (the nominal ones, None: the same), ``controller``, ``gains``,
    ``trajectory`` (name and parameters), ``terrain``, ``duration_s``, ``lookahead_m``,
    ``start``, ``seed``, ``log`` (rates), plus ``extra``.
    """
    kind = plant_kind(plant)
    inner: Any = base_plant(plant)
    options: dict[str, Any] = {}
    terrain = None
    if kind == "mujoco":
        options = {"physics": _plain(inner.physics), "n_substeps": inner.n_substeps}
        terrain = inner.terrain.to_dict()
    elif kind == "reference":
        names = (
            "physics_timestep_s",
            "integrator",
            "slip_speed_constant_spm",
            "shaft_speed_scale_radps",
            "disturbance",
            "wheel_bias_nm",
            "load_transfer",
            "cg_height_m",
            "tyre_friction",
        )
        options = {n: _plain(getattr(inner, n)) for n in names}
    return {
        "format": LOG_FORMAT_VERSION,
        "plant": kind,
        "plant_options": options,
        "control_period_s": plant.control_period_s,
        "robot": _plain(plant.robot),
        "controller_robot": None if controller_robot is None else _plain(controller_robot),
        "controller": controller.name,
        "gains": _plain(controller.gains) or {},
        "trajectory": {"name": trajectory_name(trajectory), "params": _plain(trajectory)},
        "terrain": terrain,
        "duration_s": duration_s,
        "lookahead_m": lookahead_m,
        "start": start if isinstance(start, str) else _plain(start),
        "seed": seed,
        "log": {"plot_every": plot_every, "state_every": state_every},
        **_plain(dict(extra or {})),
    }


_last_grid: list[tuple[Any, tuple[np.ndarray, np.ndarray, np.ndarray]]] = []


def _height_grid(terrain: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``height_grid(terrain)``, read-only, computed once for the last terrain seen.

    A logged run needs it twice (``terrain_heights.npz`` and ``/terrain``), 5-6 ms each on
    ISO C; ``TerrainParams`` is frozen, so the same object has the same grid.
    """
    if _last_grid and _last_grid[0][0] is terrain:
        return _last_grid[0][1]
    grid = height_grid(terrain)
    for array in grid:
        array.setflags(write=False)
    _last_grid[:] = [(terrain, grid)]
    return grid


def _model_attachments(sim: Any) -> dict[str, bytes | str]:
    import mujoco

    out: dict[str, bytes | str] = {}
    out[MJCF_ATTACHMENT] = spec_to_xml(sim.spec)
    buffer = np.zeros(mujoco.mj_sizeModel(sim.model), dtype=np.uint8)
    mujoco.mj_saveModel(sim.model, None, buffer)
    out[MJB_ATTACHMENT] = buffer.tobytes()
    out[TERRAIN_ATTACHMENT] = json.dumps(sim.terrain.to_dict(), indent=1)
    if sim.terrain.kind != "flat":
        import io

        xs, ys, z = _height_grid(sim.terrain)
        blob = io.BytesIO()
        # Stored, not deflated: 0.3 ms against 11-12 ms for a file 5% larger (the MCAP
        # attachment is not compressed either way); np.load reads both alike.
        np.savez(blob, xs=xs, ys=ys, z=z)
        out[HEIGHTS_ATTACHMENT] = blob.getvalue()
    return out


def default_log_path(
    controller: str, trajectory: str, out_dir: str | Path = DEFAULT_LOG_DIR
) -> Path:
    """Reserves and returns ``out_dir/<YYYYmmdd-HHMMSS>_<controller>_<trajectory>.mcap``.

    The name is taken by creating the (empty) file with ``O_CREAT | O_EXCL``; if it exists,
    ``-1``, ``-2``, ... are tried, so runs started in the same second each get their own file
    and no existing file is touched. The run's ``RunLog`` then writes into the reservation.

    Raises:
        LogFileError: ``out_dir`` cannot be created or written.
    """
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in f"{controller}_{trajectory}")
    return reserve_unique(out_dir, f"{stamp}_{safe}")


# --------------------------------------------------------------------------------------------
# the per-period recorder
# --------------------------------------------------------------------------------------------
_F8LE = np.dtype("<f8")
_REPLAY_HEAD = b'{"f64le_base64":"'
_REPLAY_TAIL = b'"}'


class RunRecorder:
    """Logs one run's control periods to a :class:`RunLog` (``on_step`` of the runner).

    Args:
        log: the open log.
        plant: the plant being run (frames and ``/state`` come from it).
        trajectory: the reference (its path is logged once; each period's sample is the
            runner's).
        lookahead_m: L, m (for the tracking errors).
        duration_s: the run's length, s (for the reference path).
        plot_every: log the plotting channels every this many periods (1: all).
        state_every: log ``/state`` every this many periods (and at the end).
    """

    def __init__(
        self,
        log: RunLog,
        plant: Plant,
        trajectory: Trajectory,
        *,
        lookahead_m: float,
        duration_s: float,
        plot_every: int = DEFAULT_PLOT_EVERY,
        state_every: int = 100,
    ) -> None:
        if plot_every < 1 or state_every < 1:
            raise ConfigError(f"log rates: plot_every ({plot_every}) and state_every must be >= 1")
        self.log = log
        self.plant = plant
        self.trajectory = trajectory
        self.lookahead_m = float(lookahead_m)
        self.plot_every = int(plot_every)
        self.state_every = int(state_every)
        self.steps = 0
        self.kind = plant_kind(plant)
        inner = base_plant(plant)
        self._get_state = getattr(inner, "get_state", None) if self.kind == "mujoco" else None
        self._command = _enc.FlatEncoder([(n, k) for n, k, _ in _schemas.COMMAND_FIELDS])
        channel = log.channel_id
        self._plot = PlotMessages(plant_frames(self.kind, inner), channel, self.lookahead_m)
        self._id_state, self._id_replay, self._id_command = (
            channel("/state"),
            channel("/replay"),
            channel("/command"),
        )
        self._log_static(duration_s)

    def _log_static(self, duration_s: float) -> None:
        """Logs the terrain, the reference path and the robot (once, at t = 0)."""
        period = self.plant.control_period_s
        n = max(2, min(2000, round(duration_s / period) + 1))
        times = np.linspace(0.0, duration_s, n)
        path = np.array([self.trajectory.sample(float(t))[0] for t in times])
        z = np.full(len(path), 0.02)
        terrain = getattr(base_plant(self.plant), "terrain", None)
        if terrain is not None:
            z = np.asarray(ground_height(terrain, path[:, 0], path[:, 1]), dtype=float) + 0.02
            if terrain.kind == "flat":
                (x0, x1), (y0, y1) = terrain.x_range_m, terrain.y_range_m
                xs, ys, heights = np.array([x0, x1]), np.array([y0, y1]), np.zeros((2, 2))
            else:
                xs, ys, heights = _height_grid(terrain)
        else:  # a planar plant drives on flat ground: draw it under the path, 1 m around
            margin = PLANAR_GROUND_MARGIN_M
            lo, hi = path.min(axis=0) - margin, path.max(axis=0) + margin
            xs, ys, heights = np.array([lo[0], hi[0]]), np.array([lo[1], hi[1]]), np.zeros((2, 2))
        self.log.log_terrain(0, xs, ys, heights)
        self.log.log_path(0, np.column_stack((path, z)))
        self._log_robot()

    def _log_robot(self) -> None:
        """Logs the robot's geoms on ``/robot``, on the ``/tf`` frames (``log.robot_scene``).

        The reference plant has no MJCF of its own: it shows the model its ``RobotParams``
        build, at static ride, moved by its planar frames.
        """
        if self.kind == "mujoco":
            model = base_plant(self.plant).model
        else:
            model = compile_spec(build_spec(self.plant.robot)[0])
        frames = [child for _, child in self._plot.frames.encoder.frames]
        update, skipped = robot_scene_update(model, frames)
        self.log.log_json(ROBOT_TOPIC, 0, update)
        if skipped:
            self.log.log_event(
                0, "robot scene: not drawn: " + ", ".join(skipped), level=LogLevel.WARNING
            )

    def on_step(self, period: Period) -> None:
        """Logs one control period (``run_closed_loop``'s ``on_step``; see the module table).

        ``/replay`` is the runner's own record row (bit for bit) and the reference is the
        runner's sample: nothing is sampled or filled twice. The controller's internals are
        asked for only in the periods the plotting channels are logged. The period's messages
        go to the log in one call (``RunLog.log_period``), in the order of the module table.
        """
        k = self.steps
        self.steps = k + 1
        t_ns = round(period.t_s * 1e9)
        messages = []
        bad = 0
        if self._get_state is not None and k % self.state_every == 0:
            data, n = state_message(self._get_state())
            messages.append((self._id_state, "/state", data, n))
            bad += n
        row = period.row if period.row.dtype == _F8LE else period.row.astype(_F8LE)
        # b2a_base64 is what base64.b64encode calls, without its wrapper (every period)
        replay = _REPLAY_HEAD + b2a_base64(row.data, newline=False) + _REPLAY_TAIL
        messages.append((self._id_replay, "/replay", replay, 0))
        plot = k % self.plot_every == 0
        if not plot and not math.isfinite(sum(period.command.tolist())):
            # every non-finite command, so that its warning event is never thinned away (the
            # exact command of every period is /replay's)
            data, n = self._command.encode((period.command,))
            messages.append((self._id_command, "/command", data, n))
            bad += n
        if plot:
            plotted, n = self._plot.messages(
                t_ns, period.obs, period.command, period.reference, period.internals()
            )
            messages += plotted
            bad += n
        self.log.log_period(t_ns, messages, bad)

    def finish(self, metrics: Mapping[str, float] | None = None) -> None:
        """Logs the final ``/state`` (and the run's metrics, if it completed)."""
        t_ns = round(self.plant.time_s * 1e9)
        if self._get_state is not None:
            self.log.log_state(t_ns, self._get_state())
        if metrics is not None:
            self.log.log_json("/metrics", t_ns, dict(metrics))


# --------------------------------------------------------------------------------------------
# one logged run
# --------------------------------------------------------------------------------------------
def open_run_log(
    path: str | Path,
    plant: Plant,
    controller: Controller,
    *,
    settings: Mapping[str, Any],
    metadata: Mapping[str, Any] | None = None,
    attachments: Mapping[str, bytes | str] | None = None,
    sinks: Sequence[MessageSink] = (),
) -> RunLog:
    """Opens the log of a run: metadata, attachments and channels (the batch code's entry).

    Args:
        path: the ``.mcap`` file (its folder is created).
        plant: the plant (its model goes into the attachments).
        controller: the controller (name and gains into the metadata).
        settings: the ``run.json`` attachment (see :func:`run_settings`).
        metadata: more ``run`` metadata keys (strings, or anything JSON).
        attachments: more attachments (``scenario.toml``...).
        sinks: where every message goes too (``ssmr_mj.log.live.LiveServer``).

    Returns:
        The open :class:`RunLog` (a context manager).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    gains = settings.get("gains") or {}
    extra = {
        "trajectory": settings["trajectory"]["name"],
        "terrain": (settings.get("terrain") or {}).get("kind", "flat")
        if settings.get("terrain")
        else "none",
        "duration_s": repr(float(settings["duration_s"])),
        "control_period_s": repr(float(settings["control_period_s"])),
        "lookahead_m": repr(float(settings["lookahead_m"])),
        "log_format": str(LOG_FORMAT_VERSION),
        "command_line": " ".join(sys.argv),
        **dict(metadata or {}),
    }
    meta = run_metadata(
        seed=int(settings["seed"]),
        controller=str(settings["controller"]),
        gains=gains,
        plant=str(settings["plant"]),
        **extra,
    )
    files: dict[str, bytes | str] = {SETTINGS_ATTACHMENT: json.dumps(settings, indent=1)}
    if plant_kind(plant) == "mujoco":
        files.update(_model_attachments(base_plant(plant)))
    files.update(attachments or {})
    # replace: a batch rerun writes its run id's log again (default_log_path names are new).
    return RunLog(path, metadata=meta, attachments=files, replace=True, sinks=sinks)

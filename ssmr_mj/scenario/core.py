"""Scenario files: TOML parsed into frozen dataclasses, validated strictly, written back unchanged.

A scenario says everything one run needs (docs/scenarios.md has the full schema)::

    name = "s-flat"                      # default: the file's stem
    description = "The paper's S path (42) on flat ground"
    duration_s = 20.0                    # default: the trajectory's own
    seed = 0                             # seeds the controller and the encoder noise
    plant = "mujoco"                     # or "reference"
    lookahead_m = 0.3
    physics_timestep_s = 0.001           # default: 1 ms (mujoco), 0.5 ms (reference)
    control_period_s = 0.01

    [trajectory]                         # kind + that trajectory's fields
    kind = "s"
    [start]                              # trajectory | rest | pose (+ x_m, y_m, yaw_rad, ...)
    kind = "trajectory"
    [terrain]                            # preset (make_terrain) and/or TerrainParams fields
    preset = "iso-b"
    seed = 3
    [robot]                              # overrides of RobotParams, within their bounds
    payload_mass_kg = 5.0
    [controller]
    name = "coordinated_arc"
    [controller.gains.chassis]
    preset = "tuned"
    [[events]]                           # ssmr_mj.faults
    kind = "wheel_torque_loss"
    t_s = 5.0
    wheel = "fl"

Every error is one ``ConfigError`` line: ``<file>: <key path>: <what is allowed>, got <value>``.
``--set key.path=value`` overrides any field before validation (``apply_set``).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import ssmr_mj.scenarios
from ssmr_mj.errors import ConfigError
from ssmr_mj.faults import Event, check_supported, event_from_dict, event_to_dict
from ssmr_mj.paths import check_input_file
from ssmr_mj.plants.reference import MAX_PHYSICS_TIMESTEP_S
from ssmr_mj.robot.params import RobotParams, bounds_of, override_fields, uncertain_bounds
from ssmr_mj.run.registry import create_controller, get_controller_class
from ssmr_mj.scenario.tomlio import (
    MAX_DEPTH,
    build_dataclass,
    check_bounds,
    check_depth,
    check_value,
    dumps,
    field_hints,
    key_text,
    one_line,
    to_plain,
)
from ssmr_mj.scenario.tomlio import short_repr as _short
from ssmr_mj.task.trajectories import TRAJECTORIES, make_trajectory

SCHEMA_VERSION = "ssmr-scenario-1"
"""Goes into every run id: bump it when the meaning of a scenario field changes."""

PLANT_NAMES = ("mujoco", "reference")
"""Plants a scenario can name."""

DEFAULT_PHYSICS_TIMESTEP_S = {"mujoco": 0.001, "reference": MAX_PHYSICS_TIMESTEP_S}
"""Physics step of each plant when the scenario gives none, s."""

START_KINDS = ("trajectory", "rest", "pose")
"""Allowed ``start.kind``."""

MAX_DURATION_S = 3600.0
"""Longest run, s (360 000 control periods at 10 ms: minutes of wall time on MuJoCo)."""

MAX_NAME_LENGTH = 64
"""Longest scenario name: it goes into log file names (with a stamp and the controller)."""

NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._+-]*"
"""A scenario name: safe in a file name on every system, no path separators."""


def library_dir() -> Path:
    """Returns the folder of the scenario library (``scenarios/``, installed as a package)."""
    return Path(ssmr_mj.scenarios.__file__).parent


def _f(default: Any, doc: str = "", **bounds: Any) -> Any:
    return field(default=default, metadata={"doc": doc, **bounds})


# --------------------------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrajectorySpec:
    """The reference path: a ``ssmr_mj.task.trajectories`` kind and that dataclass's fields.

    Attributes:
        kind: s, figure8, line, circle, lemniscate or spline (waypoints).
        params: field values of the trajectory's dataclass (e.g. ``waypoints_m``).
    """

    kind: str = "s"
    params: dict[str, Any] = field(default_factory=dict)

    def build(self) -> Any:
        """Returns the trajectory object (``ssmr_mj.task.controller.Trajectory``)."""
        return make_trajectory(self.kind, **self.params)

    def to_dict(self) -> dict[str, Any]:
        """Returns the TOML table (kind plus the parameters)."""
        return {"kind": self.kind, **self.params}


@dataclass(frozen=True)
class StartSpec:
    """Where the run starts.

    ``trajectory``: on the reference, moving with it (docs/model.md (M19)); ``rest``: same pose,
    at rest; ``pose``: the given pose and body velocities (wheels at their kinematic speeds).
    """

    kind: str = _f("trajectory", "trajectory, rest or pose", choices=START_KINDS)
    x_m: float = _f(0.0, "world x of the CoM, m")
    y_m: float = _f(0.0, "world y of the CoM, m")
    yaw_rad: float = _f(0.0, "heading, rad")
    v_x_mps: float = _f(0.0, "forward speed, m/s", ge=-5.0, le=5.0)
    v_y_mps: float = _f(0.0, "lateral speed, m/s", ge=-5.0, le=5.0)
    omega_radps: float = _f(0.0, "yaw rate, rad/s", ge=-10.0, le=10.0)

    def to_dict(self) -> dict[str, Any]:
        """Returns the TOML table (pose fields only for kind pose)."""
        if self.kind != "pose":
            return {"kind": self.kind}
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def _robot(name: str) -> Any:
    # Bounds, unit and doc are RobotParams' own (ssmr_mj.robot.params.param): written once.
    meta = {f.name: f.metadata for f in override_fields()}
    if name not in meta:
        raise ValueError(f"RobotParams.{name} has no bounds: not a scenario override")  # a bug
    return field(default=None, metadata=meta[name])


@dataclass(frozen=True)
class RobotOverrides:
    """Changes to the true robot (``RobotParams``), each within its bounds; None: nominal.

    The bounds are the metadata of ``RobotParams``' fields (``ssmr_mj.robot.params.param``);
    ``tests/robot/test_params_docs.py`` checks that these are exactly the fields with bounds.
    The controller is told the nominal robot (with the ground's friction unless
    ``controller.assumed_friction`` says otherwise): these are what it does not know.
    """

    payload_mass_kg: float | None = _robot("payload_mass_kg")
    payload_offset_m: tuple[float, float, float] | None = _robot("payload_offset_m")
    tyre_friction: float | None = _robot("tyre_friction")
    motor_inertia_kgm2: float | None = _robot("motor_inertia_kgm2")
    gearbox_inertia_kgm2: float | None = _robot("gearbox_inertia_kgm2")
    driven_pulley_inertia_kgm2: float | None = _robot("driven_pulley_inertia_kgm2")
    wheel_spin_inertia_kgm2: float | None = _robot("wheel_spin_inertia_kgm2")
    drive_damping_nms: float | None = _robot("drive_damping_nms")
    shaft_friction_nm: float | None = _robot("shaft_friction_nm")
    belt_span_stiffness_npm: float | None = _robot("belt_span_stiffness_npm")
    belt_damping_ratio: float | None = _robot("belt_damping_ratio")

    def apply(self, base: RobotParams) -> RobotParams:
        """Returns ``base`` with the overrides that are set."""
        changes = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if getattr(self, f.name) is not None
        }
        return base.replace(**changes) if changes else base

    def to_dict(self) -> dict[str, Any]:
        """Returns the TOML table of the overrides that are set."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        return out


UNCERTAIN_PARAMETERS = uncertain_bounds()
"""The drivetrain parameters (docs/model.md §2.2), bounds (low, high): Monte Carlo draws these."""


@dataclass(frozen=True)
class ControllerSpec:
    """The controller: a registry name (or ``module:Class``) and its gains.

    Attributes:
        name: registry name.
        gains: fields of the controller's gains dataclass (nested tables for nested blocks).
        assumed_friction: the tyre friction f_k the controller is told; None: the true friction
            of the base ground at the start (as ``ssmr run --friction`` does). Every other
            parameter it is told is nominal.
    """

    name: str = "coordinated_arc"
    gains: dict[str, Any] = field(default_factory=dict)
    assumed_friction: float | None = None

    def build(self) -> Any:
        """Returns a new controller instance."""
        return create_controller(self.name, copy.deepcopy(self.gains))

    def to_dict(self) -> dict[str, Any]:
        """Returns the TOML table."""
        out: dict[str, Any] = {"name": self.name}
        if self.assumed_friction is not None:
            out["assumed_friction"] = self.assumed_friction
        if self.gains:
            out["gains"] = _plain(self.gains)
        return out


@dataclass(frozen=True)
class TerrainSpec:
    """The terrain: an optional ``make_terrain`` preset and ``TerrainParams`` fields over it.

    Attributes:
        preset: flat, iso-a .. iso-e, bump, ramp, steps, split-mu, low-mu, or None.
        fields: ``TerrainParams`` fields as plain tables (they win over the preset's).
    """

    preset: str | None = None
    fields: dict[str, Any] = field(default_factory=dict)

    def params(self) -> Any:
        """Returns the ``TerrainParams`` (validated; built once per instance)."""
        return self._params

    @functools.cached_property
    def _params(self) -> Any:
        # cached_property writes the instance __dict__, which a frozen dataclass allows; it is
        # not a field, so equality and the TOML tables ignore it.
        from ssmr_mj.terrain import TerrainParams, make_terrain

        if self.preset is None:
            return TerrainParams.from_dict(self.fields)
        seed = self.fields.get("seed", 0)
        base = make_terrain(self.preset, seed=seed if isinstance(seed, int) and seed >= 0 else 0)
        if not self.fields:
            return base
        return TerrainParams.from_dict({**base.to_dict(), **self.fields})

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_params", None)  # rebuilt on demand; keeps pickles small
        return state

    def to_dict(self) -> dict[str, Any]:
        """Returns the TOML table (preset first)."""
        out: dict[str, Any] = {} if self.preset is None else {"preset": self.preset}
        out.update(_plain(self.fields))
        return out


# --------------------------------------------------------------------------------------------
# the scenario
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scenario:
    """One run, completely: what to drive, where, with which robot, controller and events."""

    name: str = _f(
        "scenario",
        "a short name (default: the file's stem); letters, digits, . _ + -",
        pattern=NAME_PATTERN,
        max_len=MAX_NAME_LENGTH,
    )
    description: str = _f("", "one line for ``ssmr scenarios``", max_len=500)
    duration_s: float | None = _f(
        None, "run length, s (default: the trajectory's)", gt=0, le=MAX_DURATION_S
    )
    seed: int = _f(0, "seeds the controller and the encoder noise", ge=0)
    plant: str = _f("mujoco", "mujoco or reference", choices=PLANT_NAMES)
    lookahead_m: float = _f(0.3, "L, offset of the tracked point, m", gt=0.0, le=2.0)
    physics_timestep_s: float | None = _f(None, "physics step, s", ge=1e-5, le=0.01)
    control_period_s: float = _f(0.01, "control period T_s, s", ge=1e-4, le=0.1)
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    start: StartSpec = field(default_factory=StartSpec)
    terrain: TerrainSpec = field(default_factory=TerrainSpec)
    robot: RobotOverrides = field(default_factory=RobotOverrides)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    events: tuple[Event, ...] = ()

    # --- resolved values -------------------------------------------------------------------
    def resolved_duration_s(self) -> float:
        """Returns the run length, s: the given one or the trajectory's default."""
        if self.duration_s is not None:
            return self.duration_s
        return float(self.trajectory.build().default_duration_s)

    def resolved_physics_timestep_s(self) -> float:
        """Returns the physics step, s: the given one or the plant's default."""
        if self.physics_timestep_s is not None:
            return self.physics_timestep_s
        return DEFAULT_PHYSICS_TIMESTEP_S[self.plant]

    def ground_friction(self) -> float:
        """Returns the friction of the base ground: ``robot.tyre_friction`` or the terrain's."""
        if self.robot.tyre_friction is not None:
            return self.robot.tyre_friction
        return float(self.terrain.params().friction_mu)

    def controller_robot(self) -> RobotParams:
        """Returns what the controller is told: nominal, with the assumed (or true) f_k."""
        assumed = self.controller.assumed_friction
        return RobotParams().replace(
            tyre_friction=assumed if assumed is not None else self.ground_friction()
        )

    def true_robot(self) -> RobotParams:
        """Returns the plant's robot: nominal with the overrides, f_k = the ground friction."""
        return self.robot.apply(RobotParams()).replace(tyre_friction=self.ground_friction())

    def terrain_params(self) -> Any:
        """Returns the ``TerrainParams``, with ``robot.tyre_friction`` on the base ground."""
        terrain = self.terrain.params()
        if self.robot.tyre_friction is not None:
            terrain = terrain.replace(friction_mu=self.robot.tyre_friction)
        return terrain

    # --- tables ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Returns the scenario as TOML tables (``from_dict`` gives back an equal scenario)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name in ("trajectory", "start", "terrain", "robot", "controller", "events"):
                continue
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = value
        out["trajectory"] = self.trajectory.to_dict()
        out["start"] = self.start.to_dict()
        out["terrain"] = self.terrain.to_dict()
        robot = self.robot.to_dict()
        if robot:
            out["robot"] = robot
        out["controller"] = self.controller.to_dict()
        if self.events:
            out["events"] = [event_to_dict(e) for e in self.events]
        return out

    def to_toml(self) -> str:
        """Returns the scenario as TOML text (reads back to an equal scenario)."""
        return dumps(self.to_dict())

    def canonical(self) -> dict[str, Any]:
        """Returns the resolved scenario that identifies a run (no name or description).

        Every default is filled in, the terrain is expanded to all its fields and the
        duration and physics step are resolved, so two files that mean the same run give the
        same dict.
        """
        out = self.to_dict()
        out.pop("name", None)
        out.pop("description", None)
        out["duration_s"] = self.resolved_duration_s()
        out["physics_timestep_s"] = self.resolved_physics_timestep_s()
        out["terrain"] = self.terrain_params().to_dict()
        out["robot"] = _plain(self.true_robot())
        out["schema"] = SCHEMA_VERSION
        return out

    def run_id(self) -> str:
        """Returns the content hash of ``canonical()``: 16 hex digits, the same in every process."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def replace(self, **changes: Any) -> Scenario:
        """Returns a copy with top-level fields changed (validated again)."""
        return scenario_from_dict({**self.to_dict(), **changes}, source=self.name)


def _plain(value: Any) -> Any:
    return to_plain(value)


# --------------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------------
_SECTION_NAMES = ("trajectory", "start", "terrain", "robot", "controller", "events")


def _parse_trajectory(raw: Any) -> TrajectorySpec:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"trajectory: must be a table, got {_short(raw)}")
    kind = raw.get("kind", "s")
    if not isinstance(kind, str) or kind not in TRAJECTORIES:
        raise ConfigError(
            f"trajectory.kind: must be one of {', '.join(TRAJECTORIES)}, got {_short(kind)}"
        )
    cls = TRAJECTORIES[kind]
    hints = field_hints(cls)
    params = {}
    for key, value in raw.items():
        if key == "kind":
            continue
        if key not in hints:
            raise ConfigError(
                f"trajectory.{key_text(key)}: unknown key for kind {kind}; "
                f"allowed: kind, {', '.join(hints)}"
            )
        params[key] = _plain(check_value(value, hints[key], f"trajectory.{key}"))
    spec = TrajectorySpec(kind=kind, params=params)
    try:
        trajectory = spec.build()
        trajectory.sample(0.0)
        duration = float(trajectory.default_duration_s)
    except ConfigError as error:
        raise ConfigError(f"trajectory: {error}") from None
    except (ArithmeticError, ValueError, TypeError, IndexError, AttributeError) as error:
        raise ConfigError(
            f"trajectory: cannot be built ({type(error).__name__}: {error})"
        ) from None
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"trajectory: default duration must be > 0 s, got {duration}")
    return spec


def _parse_start(raw: Any) -> StartSpec:
    spec = build_dataclass(StartSpec, raw, "start")
    if spec.kind != "pose":
        extra = sorted(key_text(k) for k in raw if k != "kind")
        if extra:
            raise ConfigError(f'start.{extra[0]}: only allowed with start.kind = "pose"')
    return spec


def _parse_terrain(raw: Any) -> TerrainSpec:
    from ssmr_mj.terrain import PRESET_NAMES

    if not isinstance(raw, Mapping):
        raise ConfigError(f"terrain: must be a table, got {_short(raw)}")
    fields = {k: v for k, v in raw.items() if k != "preset"}
    preset = raw.get("preset")
    if preset is not None and (not isinstance(preset, str) or preset not in PRESET_NAMES):
        raise ConfigError(
            f"terrain.preset: must be one of {', '.join(PRESET_NAMES)}, got {_short(preset)}"
        )
    spec = TerrainSpec(preset=preset, fields=_plain(fields))
    try:
        spec.params()  # validates (TerrainParams names the field: "terrain.<key>: ...")
    except ConfigError:
        raise
    except (ArithmeticError, ValueError, TypeError, LookupError) as error:
        # TerrainParams should name the field itself; this is the safety net (e.g. a cell so
        # small that the grid size overflows).
        raise ConfigError(f"terrain: rejected ({type(error).__name__}: {error})") from None
    return spec


def _check_gains(gains_type: type, values: Any, where: str) -> dict[str, Any]:
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where}: must be a table, got {_short(values)}")
    hints = field_hints(gains_type)
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key not in hints:
            raise ConfigError(f"{where}.{key_text(key)}: unknown gain; allowed: {', '.join(hints)}")
        hint = hints[key]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            out[key] = _check_gains(hint, value, f"{where}.{key}")
        else:
            out[key] = _plain(check_value(value, hint, f"{where}.{key}"))
    return out


def _parse_controller(raw: Any) -> ControllerSpec:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"controller: must be a table, got {_short(raw)}")
    unknown = sorted(key_text(k) for k in set(raw) - {"name", "gains", "assumed_friction"})
    if unknown:
        raise ConfigError(
            f"controller.{unknown[0]}: unknown key; allowed: name, gains, assumed_friction"
        )
    assumed = raw.get("assumed_friction")
    if assumed is not None:
        assumed = check_value(assumed, float, "controller.assumed_friction")
        # the same range as the true friction (robot.tyre_friction): one source, RobotParams
        check_bounds(assumed, bounds_of("tyre_friction"), "controller.assumed_friction")
    name = raw.get("name", "coordinated_arc")
    if not isinstance(name, str):
        raise ConfigError(f"controller.name: must be a string, got {_short(name)}")
    try:
        cls = get_controller_class(name)
    except ConfigError as error:
        raise ConfigError(f"controller.name: {error}") from None
    gains = raw.get("gains", {})
    gains_type = cls.gains_type  # the registry checked it: None or a frozen dataclass
    if gains_type is not None:
        gains = _check_gains(gains_type, gains, "controller.gains")
    elif not isinstance(gains, Mapping):
        raise ConfigError(f"controller.gains: must be a table, got {_short(gains)}")
    spec = ControllerSpec(name=name, gains=_plain(gains), assumed_friction=assumed)
    try:
        spec.build()
    except ConfigError as error:
        raise ConfigError(f"controller.gains: {error}") from None
    except (ArithmeticError, ValueError, TypeError, LookupError) as error:
        raise ConfigError(f"controller.gains: rejected ({type(error).__name__}: {error})") from None
    return spec


def scenario_from_dict(
    raw: Any, *, source: str = "<scenario>", name: str | None = None
) -> Scenario:
    """Builds a validated scenario from TOML tables.

    Args:
        raw: the parsed TOML (``tomllib.loads``).
        source: the file (or other origin) named in error messages.
        name: the default name (the file's stem) when the file gives none.

    Raises:
        ConfigError: one line, ``<source>: <key path>: <what is allowed>``.
    """
    try:
        return _scenario_from_dict(raw, name)
    except ConfigError as error:
        raise ConfigError(one_line(f"{source}: {error}")) from None
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply") from None


def _scenario_from_dict(raw: Any, name: str | None) -> Scenario:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"must be a table, got {_short(raw)}")
    if "batch" in raw:
        raise ConfigError("batch: this is a batch file; run it with `ssmr batch`")
    top = {k: v for k, v in raw.items() if k not in _SECTION_NAMES}
    if name is not None and "name" not in top:
        top["name"] = name
    scalars = build_dataclass(Scenario, top, "")
    trajectory = _parse_trajectory(raw.get("trajectory", {}))
    start = _parse_start(raw.get("start", {}))
    terrain = _parse_terrain(raw.get("terrain", {}))
    robot = build_dataclass(RobotOverrides, raw.get("robot", {}), "robot")
    if robot.tyre_friction is not None and "friction_mu" in raw.get("terrain", {}):
        raise ConfigError(
            "robot.tyre_friction: give either robot.tyre_friction or terrain.friction_mu "
            "(both set the base ground's friction)"
        )
    try:
        robot.apply(RobotParams())  # RobotParams' own checks
    except (ArithmeticError, TypeError) as error:
        raise ConfigError(f"robot: rejected ({type(error).__name__}: {error})") from None
    controller = _parse_controller(raw.get("controller", {}))
    raw_events = raw.get("events", [])
    if not isinstance(raw_events, list):
        raise ConfigError(
            f"events: must be an array of tables ([[events]]), got {_short(raw_events)}"
        )
    events = tuple(event_from_dict(e, f"events[{i}]") for i, e in enumerate(raw_events))
    scenario = dataclasses.replace(
        scalars,
        trajectory=trajectory,
        start=start,
        terrain=terrain,
        robot=robot,
        controller=controller,
        events=events,
    )
    _check_consistency(scenario)
    return scenario


def _check_consistency(s: Scenario) -> None:
    """Checks what needs several sections at once (plant vs terrain, times, events)."""
    dt = s.resolved_physics_timestep_s()
    ratio = s.control_period_s / dt
    if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
        raise ConfigError(
            f"control_period_s: must be a whole multiple of the physics step {dt:g} s, "
            f"got {s.control_period_s:g}"
        )
    if s.plant == "reference":
        if dt > MAX_PHYSICS_TIMESTEP_S:
            raise ConfigError(
                f"physics_timestep_s: the reference plant needs <= {MAX_PHYSICS_TIMESTEP_S:g} s, "
                f"got {dt:g}"
            )
        terrain = s.terrain.params()
        if terrain.kind != "flat" or terrain.patches:
            raise ConfigError(
                f"terrain: the reference plant is flat ground only (kind flat, no patches), "
                f"got kind {terrain.kind!r} with {len(terrain.patches)} patches"
            )
    check_supported(s.events, s.plant)
    duration = s.resolved_duration_s()
    if duration > MAX_DURATION_S:
        raise ConfigError(
            f"duration_s: the trajectory's own length is {duration:g} s; give duration_s "
            f"<= {MAX_DURATION_S:g}"
        )
    for i, event in enumerate(s.events):
        if event.t_s > duration:
            raise ConfigError(
                f"events[{i}].t_s: must be within the run (<= duration {duration:g} s), "
                f"got {event.t_s:g}"
            )


def parse_scenario(text: str, *, source: str = "<string>", name: str | None = None) -> Scenario:
    """Parses scenario TOML text.

    Raises:
        ConfigError: bad TOML or a bad scenario, one line naming ``source``.
    """
    raw = parse_toml(text, source)
    return scenario_from_dict(raw, source=source, name=name)


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Returns the tables of TOML ``text``; bad or too deeply nested TOML is a ConfigError."""
    import tomllib  # here and below: a run from flags parses no TOML (3 ms of its start-up)

    try:
        return check_depth(tomllib.loads(text), source)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not valid TOML ({str(error).splitlines()[0]})") from None
    except RecursionError:
        raise ConfigError(f"{source}: not valid TOML (nested too deeply)") from None


def read_toml(path: Path) -> dict[str, Any]:
    """Reads a TOML file; a missing, odd (FIFO, huge) or bad file is a one-line ConfigError."""
    check_input_file(path, "TOML file")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    return parse_toml(text, str(path))


# --------------------------------------------------------------------------------------------
# --set key.path=value
# --------------------------------------------------------------------------------------------
_PATH_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def split_key_path(path: str) -> list[str | int]:
    """Returns the parts of ``a.b[2].c``: ["a", "b", 2, "c"].

    Raises:
        ConfigError: an empty or malformed path.
    """
    parts: list[str | int] = []
    pos = 0
    text = path.strip()
    while pos < len(text):
        if text[pos] == "." and parts and pos + 1 < len(text):
            pos += 1
        match = _PATH_TOKEN.match(text, pos)
        if match is None:
            raise ConfigError(f"{path!r}: malformed key path (expected like a.b[0].c)")
        parts.append(match.group(1) if match.group(1) is not None else int(match.group(2)))
        pos = match.end()
    if not parts or not isinstance(parts[0], str):
        raise ConfigError(f"{path!r}: malformed key path (expected like a.b[0].c)")
    if len(parts) > MAX_DEPTH:
        raise ConfigError(f"{_short(path)}: key path of {len(parts)} parts; at most {MAX_DEPTH}")
    return parts


def parse_set_value(text: str) -> Any:
    """Returns a ``--set`` value: a TOML value (1.5, true, "x", [1, 2]) or else a bare string."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text


def set_key_path(raw: dict[str, Any], path: str, value: Any) -> None:
    """Sets ``value`` at key path ``path`` in nested TOML tables, creating tables on the way.

    Raises:
        ConfigError: the path runs through something that is not a table or list.
    """
    parts = split_key_path(path)
    node: Any = raw
    for index, part in enumerate(parts[:-1]):
        nxt = parts[index + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise ConfigError(f"{path}: index [{part}] is out of range")
            node = node[part]
            continue
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: {part!r} is not inside a table")
        if part not in node:
            node[part] = [] if isinstance(nxt, int) else {}
        node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last > len(node):
            raise ConfigError(f"{path}: index [{last}] is out of range")
        if last == len(node):
            node.append(value)
        else:
            node[last] = value
    else:
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: not inside a table")
        node[last] = value


def apply_sets(raw: dict[str, Any], sets: Iterable[str]) -> dict[str, Any]:
    """Returns a copy of ``raw`` with every ``key.path=value`` of ``sets`` applied."""
    out = copy.deepcopy(raw)
    for item in sets:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {item}: expected key.path=value")
        try:
            set_key_path(out, key.strip(), parse_set_value(text.strip()))
        except ConfigError as error:
            raise ConfigError(f"--set {error}") from None
    return out


# --------------------------------------------------------------------------------------------
# files and the library
# --------------------------------------------------------------------------------------------
def find_scenario_file(name_or_path: str) -> Path:
    """Returns the file for a library name (``s-flat``) or a path.

    Raises:
        ConfigError: neither a file nor a library name (the message lists the library).
    """
    path = Path(name_or_path)
    if path.exists() and not path.is_dir():
        return check_input_file(path, "scenario file")  # refuses a FIFO or device at once
    candidate = library_dir() / f"{name_or_path}.toml"
    if "/" not in name_or_path and candidate.is_file():
        return candidate
    names = ", ".join(entry[0] for entry in list_library())
    raise ConfigError(f"scenario {name_or_path!r}: no such file or library name; library: {names}")


def load_scenario(name_or_path: str, sets: Iterable[str] = ()) -> Scenario:
    """Reads, overrides (``--set``) and validates a scenario.

    Args:
        name_or_path: a library name (``ssmr scenarios``) or a TOML file.
        sets: ``key.path=value`` overrides, applied before validation.

    Raises:
        ConfigError: one line naming the file (and ``--set`` in the message), the key path and
            what is allowed.
    """
    path = find_scenario_file(name_or_path)
    raw = read_toml(path)
    sets = list(sets)
    source = str(path) if not sets else f"{path} (with --set)"
    try:
        raw = apply_sets(raw, sets)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
    return scenario_from_dict(raw, source=source, name=path.stem)


def list_library() -> list[tuple[str, str, str]]:
    """Returns (name, "scenario" or "batch", description) for every file of the library."""
    import tomllib

    out = []
    for path in sorted(library_dir().glob("*.toml")):
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError):
            out.append((path.stem, "invalid", "cannot be read"))
            continue
        if "batch" in raw:
            batch = raw["batch"] if isinstance(raw["batch"], dict) else {}
            out.append((path.stem, "batch", str(batch.get("description", ""))))
        else:
            out.append((path.stem, "scenario", str(raw.get("description", ""))))
    return out


def check_override_bounds(key: str, value: Any) -> None:
    """Checks one ``robot.*`` value against its bounds (for Monte Carlo ranges).

    Raises:
        ConfigError: the key is not a robot override or the value is outside its bounds.
    """
    names = {f.name: f for f in dataclasses.fields(RobotOverrides)}
    field_name = key.removeprefix("robot.")
    if not key.startswith("robot.") or field_name not in names:
        raise ConfigError(f"{key}: not a robot override; allowed: robot.{', robot.'.join(names)}")
    check_bounds(value, names[field_name].metadata, key)

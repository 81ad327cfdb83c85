"""The JSON Schemas written into every log: Foxglove's well-known ones and the project's own.

Foxglove and Lichtblick recognise ``foxglove.*`` schemas by name. The schema data we store for
them is the published JSON Schema itself (``foxglove/*.json`` beside this module, verbatim from
``@foxglove/schemas``), not a subset of our own, so a tool that reads the schema from the file
sees Foxglove's definition and there is nothing to keep in step by hand.
``tests/log/test_foxglove_schemas.py`` validates every message of real logs against them.

The project's own channels are named ``ssmr_mj.*``. Wheel-indexed arrays are ordered
fl, fr, rl, rr; every number may be ``null`` where the simulation produced NaN or inf.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"


FOXGLOVE_SCHEMA_DIR = Path(__file__).with_name("foxglove")
"""The published Foxglove JSON Schemas, verbatim (tests/data/foxglove/README.md: provenance)."""


def published_schema(name: str) -> dict[str, Any]:
    """Returns the published JSON Schema of ``foxglove.<name>`` (e.g. ``"SceneUpdate"``).

    Raises:
        FileNotFoundError: no published copy of that schema is vendored.
    """
    text = (FOXGLOVE_SCHEMA_DIR / f"{name}.json").read_text(encoding="utf-8")
    return json.loads(text)


FRAME_TRANSFORMS = published_schema("FrameTransforms")
POSE_IN_FRAME = published_schema("PoseInFrame")
LOG = published_schema("Log")
SCENE_UPDATE = published_schema("SceneUpdate")

# The project's own schemas. ``null`` stands for a non-finite value (see jsonsafe.py).
_NUMBER = {"type": ["number", "null"]}


def _vector(length: int, description: str) -> dict[str, Any]:
    return {
        "type": "array",
        "items": _NUMBER,
        "minItems": length,
        "maxItems": length,
        "description": description,
    }


WHEEL_FIELDS: tuple[tuple[str, int, str], ...] = (
    ("wheel_angle_rad", 4, "wheel encoder angles, rad (positive rolls forward)"),
    ("wheel_speed_radps", 4, "wheel encoder speeds, rad/s"),
    ("motor_angle_rad", 4, "motor encoder angles, rad"),
    ("motor_speed_radps", 4, "motor encoder speeds, rad/s"),
    ("suspension_deflection_m", 4, "damper compression from static ride, m (positive: bump)"),
    ("wheel_normal_load_n", 4, "ground normal force on each wheel, N"),
    ("motor_torque_nm", 4, "motor torques applied over the last period (after the limit), N m"),
)
"""``/wheels`` fields: (name, length, description); the names are Observation's."""

BODY_FIELDS: tuple[tuple[str, int, str], ...] = (
    ("pose", 3, "world x, m; world y, m; yaw, rad (counter-clockwise, unwrapped)"),
    ("body_velocity", 3, "v_x, m/s; v_y, m/s (body frame, at the CoM); yaw rate, rad/s"),
    ("imu_gyro_radps", 3, "body-frame angular velocity, rad/s"),
    ("imu_accel_mps2", 3, "body-frame specific force, m/s^2 (+g upwards at rest)"),
)
"""``/body`` fields: (name, length, description); the names are Observation's."""

COMMAND_FIELDS: tuple[tuple[str, int, str], ...] = (
    ("motor_torque_cmd_nm", 4, "motor torques the controller asked for (before the limit), N m"),
)
"""``/command`` fields, written bit-exact (the plant can be re-run from ``/state`` with them)."""


def _flat_schema(title: str, description: str, fields: tuple[tuple[str, int, str], ...]) -> dict:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {
            name: _vector(length, text) if length else {**_NUMBER, "description": text}
            for name, length, text in fields
        },
        "required": [name for name, _, _ in fields],
        "additionalProperties": False,
    }


WHEEL_STATES = _flat_schema(
    "ssmr_mj.WheelStates",
    "Wheel, motor and suspension states, ordered fl, fr, rl, rr",
    WHEEL_FIELDS,
)
BODY_STATE = _flat_schema(
    "ssmr_mj.BodyState", "Planar pose, body velocity and IMU of the chassis", BODY_FIELDS
)
MOTOR_COMMAND = _flat_schema(
    "ssmr_mj.MotorCommand", "The controller's output, ordered fl, fr, rl, rr", COMMAND_FIELDS
)

_NUMBERS_OR_VECTORS = {
    "anyOf": [_NUMBER, {"type": "array", "items": _NUMBER}],
}

CONTROLLER_INTERNALS: dict[str, Any] = {
    "title": "ssmr_mj.ControllerInternals",
    "description": (
        "What the controller returns for logging (estimates, sliding variables, ...): named "
        "numbers or number arrays; the names and units are the controller's (with a unit suffix)"
    ),
    "type": "object",
    "additionalProperties": _NUMBERS_OR_VECTORS,
}

TRACKING_FIELDS: tuple[tuple[str, str], ...] = (
    ("along_track_m", "error along the reference path's tangent, m (positive: ahead)"),
    ("cross_track_m", "error normal to the path, m (positive: left of the path)"),
    ("heading_rad", "yaw minus the reference yaw, rad, wrapped to (-pi, pi]"),
    ("distance_m", "distance to the reference point, m"),
    ("speed_mps", "forward speed minus the reference speed, m/s"),
    ("yaw_rate_radps", "yaw rate minus the reference yaw rate, rad/s"),
)
"""Standard ``/tracking`` names; all optional, extra numeric fields are allowed."""

TRACKING_ERROR: dict[str, Any] = {
    "title": "ssmr_mj.TrackingError",
    "description": "Path-tracking errors of the robot with respect to the reference",
    "type": "object",
    "properties": {name: {**_NUMBER, "description": text} for name, text in TRACKING_FIELDS},
    "additionalProperties": _NUMBER,
}

INTEGRATION_STATE: dict[str, Any] = {
    "title": "ssmr_mj.IntegrationState",
    "description": (
        "MuJoCo's full integration state (mj_getState with spec mjSTATE_INTEGRATION), "
        "written with repr so it round-trips bit for bit; mj_setState with the same model and "
        "MuJoCo version re-simulates exactly"
    ),
    "type": "object",
    "properties": {
        "spec": {"type": "integer", "minimum": 0, "description": "mjtState bit mask"},
        "state": {"type": "array", "items": _NUMBER, "description": "the state vector"},
    },
    "required": ["spec", "state"],
    "additionalProperties": False,
}


@dataclass(frozen=True)
class ChannelSpec:
    """A topic every :class:`~ssmr_mj.log.mcap.writer.RunLogger` registers.

    Attributes:
        topic: MCAP topic.
        schema: the JSON Schema (its ``title`` is the schema name).
        rate: when it is written, for the docs and ``ssmr inspect``.
    """

    topic: str
    schema: dict[str, Any]
    rate: str

    @property
    def schema_name(self) -> str:
        """Returns the schema's name (its title)."""
        return str(self.schema["title"])

    def schema_bytes(self) -> bytes:
        """Returns the schema as compact JSON bytes, as stored in the file."""
        return json.dumps(self.schema, separators=(",", ":")).encode()


CHANNELS: tuple[ChannelSpec, ...] = (
    ChannelSpec("/tf", FRAME_TRANSFORMS, "every control period"),
    ChannelSpec("/pose", POSE_IN_FRAME, "every control period"),
    ChannelSpec("/reference_pose", POSE_IN_FRAME, "every control period"),
    ChannelSpec("/terrain", SCENE_UPDATE, "once, at the start"),
    ChannelSpec("/reference_path", SCENE_UPDATE, "once, or when the path changes"),
    ChannelSpec("/events", LOG, "on events (start, warnings, status at close)"),
    ChannelSpec("/wheels", WHEEL_STATES, "every control period"),
    ChannelSpec("/body", BODY_STATE, "every control period"),
    ChannelSpec("/command", MOTOR_COMMAND, "every control period"),
    ChannelSpec("/controller", CONTROLLER_INTERNALS, "every control period"),
    ChannelSpec("/tracking", TRACKING_ERROR, "every control period"),
    ChannelSpec("/state", INTEGRATION_STATE, "the caller's choice (1 Hz recommended)"),
)
"""The topics of a run log, in registration order."""

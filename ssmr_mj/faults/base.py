"""The base of every fault and disturbance, the registry of kinds, and their TOML form.

A fault is a frozen dataclass (its scenario fields) with behaviour. While it is active, from
its ``t_s`` to its end, the schedule (``ssmr_mj.faults.schedule.EventPlant``) calls:

- ``start(target)`` once, and ``end(target)`` once if it ends: change the plant through the
  ``ssmr_mj.plants.base.FaultTarget`` operations (listed in ``requires``);
- ``shape_command(t, command)`` every period: the motor command the plant gets;
- ``chassis_wrench()`` every period: a force and torque on the chassis (forces superpose,
  so the schedule sums them);
- ``corrupt(obs, context)`` every period: what the controller's sensors report.

A subclass with a ``kind`` is registered by defining it (``EVENT_TYPES``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.base import PLANT_CLASSES, Capability, FaultTarget, plant_capabilities
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import WHEELS
from ssmr_mj.scenario.tomlio import build_dataclass, short_repr

WHEEL_CHOICES = WHEELS
"""Wheel names an event accepts."""

WHEEL_OR_ALL = (*WHEELS, "all")
"""Wheel names, or "all"."""

EVENT_TYPES: dict[str, type[Event]] = {}
"""Event classes by their ``kind``, in the order they were defined."""


def param(default: Any, doc: str = "", **bounds: Any) -> Any:
    """Returns a dataclass field with its doc and bounds (``scenario.tomlio`` checks them)."""
    return field(default=default, metadata={"doc": doc, **bounds})


def wheel_indices(wheel: str) -> range | tuple[int]:
    """Returns the indices of a wheel name, or of all four for "all"."""
    return range(4) if wheel == "all" else (WHEELS.index(wheel),)


@dataclass(frozen=True)
class MotorCommand:
    """The four motor torques on their way to the plant, and the limits they are clipped to.

    Attributes:
        torque_nm: (4,) torques, N m (fl, fr, rl, rr).
        limit_nm: (4,) torque limits, N m; the plant gets ``torque_nm`` clipped to them.
    """

    torque_nm: np.ndarray
    limit_nm: np.ndarray

    def applied(self) -> np.ndarray:
        """Returns the torques clipped to the limits."""
        return np.clip(self.torque_nm, -self.limit_nm, self.limit_nm)


@dataclass(frozen=True)
class SensorContext:
    """What a sensor fault may use besides the observation.

    Attributes:
        previous: what the controller saw the period before (None at the first period).
        rng: the run's seeded generator for sensor noise.
        drive_ratio: k, motor angle per wheel angle.
    """

    previous: Observation | None
    rng: np.random.Generator
    drive_ratio: float


@dataclass(frozen=True)
class Event:
    """Base of every fault and disturbance: when it starts, and hooks that do nothing.

    Class attributes:
        kind: the scenario's ``kind`` (registers the class when not empty).
        requires: the plant capabilities ``start``/``end`` use.
        field_requires: capabilities a field needs when it is set (not None).
    """

    kind: ClassVar[str] = ""
    requires: ClassVar[frozenset[Capability]] = frozenset()
    field_requires: ClassVar[Mapping[str, Capability]] = {}
    t_s: float = param(0.0, "start time, s", ge=0.0)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.kind:
            return
        if cls.kind in EVENT_TYPES:
            raise TypeError(f"event kind {cls.kind!r} is defined twice")
        EVENT_TYPES[cls.kind] = cls

    @classmethod
    def plants(cls) -> tuple[str, ...]:
        """Returns the names of the plants that model this kind."""
        return tuple(p for p in PLANT_CLASSES if cls.requires <= plant_capabilities(p))

    def end_s(self) -> float:
        """Returns the end time, s (inf: lasts to the end of the run)."""
        duration = getattr(self, "duration_s", None)
        return math.inf if duration is None else self.t_s + duration

    def describe(self) -> str:
        """Returns a one-line description for the log."""
        items = [
            f"{f.name}={getattr(self, f.name)}"
            for f in dataclasses.fields(self)
            if f.name != "t_s" and getattr(self, f.name) is not None
        ]
        return f"{self.kind} " + ", ".join(items)

    # --- behaviour (each a no-op unless overridden) ----------------------------------------
    def start(self, target: FaultTarget) -> None:
        """Changes the plant when the event starts."""

    def end(self, target: FaultTarget) -> None:
        """Undoes ``start`` when the event ends."""

    def shape_command(self, t_s: float, command: MotorCommand) -> MotorCommand:
        """Returns the motor command the plant gets while the event is active."""
        return command

    def chassis_wrench(self) -> tuple[tuple[float, float], float] | None:
        """Returns ((f_x, f_y) world-frame N, yaw N m) held on the chassis while active."""
        return None

    def corrupt(self, obs: Observation, context: SensorContext) -> Observation:
        """Returns ``obs`` as the controller's sensors report it while the event is active."""
        return obs


def event_from_dict(data: Any, where: str) -> Event:
    """Builds one event from a TOML table ``{kind = ..., t_s = ..., ...}``.

    Raises:
        ConfigError: unknown kind (the message lists them), unknown key, bad value.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: must be a table, got {short_repr(data)}")
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in EVENT_TYPES:
        raise ConfigError(
            f"{where}.kind: must be one of {', '.join(EVENT_TYPES)}, got {short_repr(kind)}"
        )
    return build_dataclass(EVENT_TYPES[kind], data, where, skip=("kind",))


def event_to_dict(event: Event) -> dict[str, Any]:
    """Returns the event as a TOML table (kind first, None fields left out)."""
    out: dict[str, Any] = {"kind": event.kind}
    for f in dataclasses.fields(event):
        value = getattr(event, f.name)
        if value is not None:
            out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def check_supported(events: Sequence[Event], plant: str, where: str = "events") -> None:
    """Raises ConfigError if the named plant cannot model one of ``events``."""
    if events:  # no events: no need to import the plant (MuJoCo's takes a while)
        check_capabilities(events, plant_capabilities(plant), plant, where)


def check_capabilities(
    events: Sequence[Event], capabilities: frozenset[Capability], plant: str, where: str
) -> None:
    """Raises ConfigError if a plant with ``capabilities`` cannot model one of ``events``."""
    for index, event in enumerate(events):
        if not event.requires <= capabilities:
            raise ConfigError(
                f"{where}[{index}].kind: {event.kind} needs plant {' or '.join(event.plants())}, "
                f"the scenario's plant is {plant!r}"
            )
        for name, capability in event.field_requires.items():
            if getattr(event, name) is not None and capability not in capabilities:
                raise ConfigError(f"{where}[{index}].{name}: the {plant} plant has no {capability}")

"""Timed events of a scenario: disturbances and drivetrain faults, as data and as a plant wrapper.

Each event is a frozen dataclass with the time ``t_s`` it starts; those with ``duration_s``
end after it (None: to the end of the run). ``EventPlant`` wraps any plant (``Plant``
protocol): before each control period that starts at or after an event's time it applies the
event, and it keeps ``records``, a list of ``(t_s, message)`` for the log. Event times are
rounded up to the next control period (events act between periods, like the commands).

| kind                  | what                                              | plants           |
|-----------------------|---------------------------------------------------|------------------|
| ``payload_step``      | payload mass (and position) changes               | both (ref: mass) |
| ``friction_change``   | the base ground's friction changes                | both             |
| ``push``              | horizontal force (and yaw torque) on the chassis  | both             |
| ``wheel_torque_loss`` | one motor gives only ``factor`` of its torque     | both             |
| ``torque_saturation`` | the motor torque limit drops to ``limit_nm``      | both             |
| ``belt_tooth_skip``   | a belt jumps ``teeth`` teeth (its stretch resets) | mujoco           |
| ``belt_slip``         | a belt's stiffness drops (a loose, slipping belt) | mujoco           |
| ``weak_damper``       | a damper loses damping                            | mujoco           |
| ``encoder_dropout``   | a wheel's encoder reading freezes (or reads 0)    | both             |
| ``encoder_noise``     | Gaussian noise on a wheel's encoder readings      | both             |

The reference plant has a rigid belt and no suspension, so belt and damper faults need MuJoCo;
a scenario that asks for them on the reference plant fails validation.

Encoder faults corrupt what the *controller* sees, not what the plant reports to the runner
(so the metrics score the true motion): ``EventPlant.sensor_view`` corrupts an observation and
``SensorFaultController`` wraps the controller to apply it. Noise comes from an injected,
seeded ``numpy.random.Generator``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ssmr_mj.controller import ControlContext, Controller
from ssmr_mj.errors import ConfigError
from ssmr_mj.observation import Observation
from ssmr_mj.params import WHEELS, RobotParams
from ssmr_mj.plant import InitialState, Plant
from ssmr_mj.tomlio import build_dataclass, short_repr

WHEEL_CHOICES = WHEELS
"""Wheel names an event accepts."""

WHEEL_OR_ALL = (*WHEELS, "all")
"""Wheel names, or "all"."""

_TIME_EPS_S = 1e-9


def _f(default: Any, doc: str = "", **bounds: Any) -> Any:
    return field(default=default, metadata={"doc": doc, **bounds})


@dataclass(frozen=True)
class Event:
    """Base of every event: when it starts."""

    kind: ClassVar[str] = ""
    plants: ClassVar[tuple[str, ...]] = ("mujoco", "reference")
    """Plants that can apply this event."""
    t_s: float = _f(0.0, "start time, s", ge=0.0)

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


@dataclass(frozen=True)
class PayloadStep(Event):
    """The payload changes: a load is put on or taken off the chassis."""

    kind: ClassVar[str] = "payload_step"
    mass_kg: float = _f(5.0, "payload mass after the step, kg", ge=0.0, le=18.0)
    offset_m: tuple[float, float, float] | None = _f(
        None,
        "payload position in the chassis frame after the step, m (MuJoCo only)",
        ge=-0.5,
        le=0.5,
    )


@dataclass(frozen=True)
class FrictionChange(Event):
    """The ground's friction changes (e.g. the robot drives onto a wet floor)."""

    kind: ClassVar[str] = "friction_change"
    friction_mu: float = _f(0.3, "ground sliding friction after the change", gt=0.0, le=2.0)


@dataclass(frozen=True)
class Push(Event):
    """A horizontal push on the chassis, held for ``duration_s``."""

    kind: ClassVar[str] = "push"
    force_n: tuple[float, float] = _f(
        (0.0, 50.0), "world-frame force (x, y), N", ge=-500.0, le=500.0
    )
    torque_nm: float = _f(0.0, "yaw torque, N m", ge=-200.0, le=200.0)
    duration_s: float = _f(0.2, "how long it is held, s", gt=0.0, le=60.0)


@dataclass(frozen=True)
class WheelTorqueLoss(Event):
    """One motor delivers only ``factor`` of the commanded torque (0: the wheel is lost)."""

    kind: ClassVar[str] = "wheel_torque_loss"
    wheel: str = _f("fl", "which wheel", choices=WHEEL_CHOICES)
    factor: float = _f(0.0, "fraction of the torque that remains", ge=0.0, lt=1.0)
    duration_s: float | None = _f(None, "how long, s (none: to the end)", gt=0.0)


@dataclass(frozen=True)
class TorqueSaturation(Event):
    """The motor torque limit drops (an overheated driver, a current limit)."""

    kind: ClassVar[str] = "torque_saturation"
    limit_nm: float = _f(0.1, "motor torque limit, N m", gt=0.0, le=0.25)
    wheel: str = _f("all", "which wheel, or all", choices=WHEEL_OR_ALL)
    duration_s: float | None = _f(None, "how long, s (none: to the end)", gt=0.0)


@dataclass(frozen=True)
class BeltToothSkip(Event):
    """A belt jumps ``teeth`` teeth on its pulley: its stretch is released by teeth x pitch."""

    kind: ClassVar[str] = "belt_tooth_skip"
    plants: ClassVar[tuple[str, ...]] = ("mujoco",)
    wheel: str = _f("fl", "which wheel", choices=WHEEL_CHOICES)
    teeth: int = _f(1, "number of teeth skipped", ge=1, le=10)
    pitch_m: float = _f(0.005, "belt tooth pitch, m (HTD 5M)", gt=0.0, le=0.02)


@dataclass(frozen=True)
class BeltSlip(Event):
    """A loose belt: its stiffness and damping drop to ``stiffness_scale`` of nominal."""

    kind: ClassVar[str] = "belt_slip"
    plants: ClassVar[tuple[str, ...]] = ("mujoco",)
    wheel: str = _f("fl", "which wheel", choices=WHEEL_CHOICES)
    stiffness_scale: float = _f(0.01, "fraction of the stiffness left", gt=0.0, lt=1.0)
    duration_s: float | None = _f(None, "how long, s (none: to the end)", gt=0.0)


@dataclass(frozen=True)
class WeakDamper(Event):
    """A leaking hydraulic damper: its damping drops to ``damping_scale`` of nominal."""

    kind: ClassVar[str] = "weak_damper"
    plants: ClassVar[tuple[str, ...]] = ("mujoco",)
    wheel: str = _f("fl", "which wheel", choices=WHEEL_CHOICES)
    damping_scale: float = _f(0.1, "fraction of the damping left", ge=0.0, lt=1.0)


@dataclass(frozen=True)
class EncoderDropout(Event):
    """A wheel's encoders stop updating: the controller sees a frozen (or zero) reading."""

    kind: ClassVar[str] = "encoder_dropout"
    wheel: str = _f("fl", "which wheel, or all", choices=WHEEL_OR_ALL)
    encoder: str = _f("both", "wheel, motor or both encoders", choices=("wheel", "motor", "both"))
    mode: str = _f("hold", "hold: the last reading; zero: reads 0", choices=("hold", "zero"))
    duration_s: float | None = _f(0.5, "how long, s (none: to the end)", gt=0.0)


@dataclass(frozen=True)
class EncoderNoise(Event):
    """Gaussian noise on a wheel's encoder readings (speed and angle, at the wheel)."""

    kind: ClassVar[str] = "encoder_noise"
    wheel: str = _f("all", "which wheel, or all", choices=WHEEL_OR_ALL)
    encoder: str = _f("both", "wheel, motor or both encoders", choices=("wheel", "motor", "both"))
    speed_std_radps: float = _f(0.5, "speed noise std at the wheel, rad/s", ge=0.0, le=100.0)
    angle_std_rad: float = _f(0.0, "angle noise std at the wheel, rad", ge=0.0, le=10.0)
    duration_s: float | None = _f(None, "how long, s (none: to the end)", gt=0.0)


EVENT_TYPES: dict[str, type[Event]] = {
    cls.kind: cls
    for cls in (
        PayloadStep,
        FrictionChange,
        Push,
        WheelTorqueLoss,
        TorqueSaturation,
        BeltToothSkip,
        BeltSlip,
        WeakDamper,
        EncoderDropout,
        EncoderNoise,
    )
}
"""Event classes by their ``kind``."""

SENSOR_EVENTS = (EncoderDropout, EncoderNoise)
"""Events that corrupt the controller's observation rather than the plant."""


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
    """Raises ConfigError if ``plant`` cannot apply one of ``events``."""
    for index, event in enumerate(events):
        if plant not in event.plants:
            raise ConfigError(
                f"{where}[{index}].kind: {event.kind} needs plant {' or '.join(event.plants)}, "
                f"the scenario's plant is {plant!r}"
            )
        if plant == "reference" and isinstance(event, PayloadStep) and event.offset_m is not None:
            raise ConfigError(
                f"{where}[{index}].offset_m: the reference plant has no payload position"
            )


# --------------------------------------------------------------------------------------------
# the plant wrapper
# --------------------------------------------------------------------------------------------
EventCallback = Callable[[float, str], None]
"""on_event(t_s, message) -> None: told every time an event starts or ends."""


class EventPlant:
    """Wraps a plant and applies timed events to it (implements ``ssmr_mj.plant.Plant``).

    The MuJoCo plant (``ssmr_mj.sim.Simulation``) is changed through its scenario-event
    methods; the reference plant through its public attributes (and, for the payload, its
    mass); torque faults are applied to the command before the plant sees it, so they work on
    any plant.

    Attributes:
        plant: the wrapped plant.
        events: the events, sorted by time.
        records: (t_s, message) for every event start and end, in order.
        robot: the wrapped plant's robot parameters.
        control_period_s: the wrapped plant's control period, s.
        on_event: called with (t_s, message) at every record (may be set after construction,
            e.g. once the run's log is open); None: nobody is told.
    """

    def __init__(
        self,
        plant: Plant,
        events: Sequence[Event],
        *,
        rng: np.random.Generator,
        plant_name: str,
        on_event: EventCallback | None = None,
    ) -> None:
        """Wraps ``plant``.

        Args:
            plant: the plant to drive.
            events: the scenario's events (any order).
            rng: random generator for encoder noise (seeded from the scenario).
            plant_name: "mujoco" or "reference" (which events are possible).
            on_event: optional callback, e.g. a logger's event channel.
        """
        check_supported(events, plant_name)
        self.plant = plant
        self.events = tuple(sorted(events, key=lambda e: e.t_s))
        self.robot: RobotParams = plant.robot
        self.control_period_s: float = plant.control_period_s
        self.records: list[tuple[float, str]] = []
        self._plant_name = plant_name
        self._rng = rng
        self.on_event: EventCallback | None = on_event
        self._started: list[bool] = []
        self._ended: list[bool] = []
        self._last_view: Observation | None = None
        self._yaw_rad = 0.0
        self._reference_defaults: dict[str, Any] = {}
        if plant_name == "reference":
            ref: Any = plant
            self._reference_defaults = {
                "tyre_friction": ref.tyre_friction,
                "disturbance": ref.disturbance,
                "mass": ref._m,
                "static_load": ref._static_load_n,
            }

    # --- Plant protocol --------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Returns the simulation time, s."""
        return self.plant.time_s

    def reset(self, initial: InitialState) -> Observation:
        """Restores the plant's nominal settings, resets it and applies events due at t = 0."""
        self._restore()
        self.records = []
        self._started = [False] * len(self.events)
        self._ended = [False] * len(self.events)
        self._last_view = None
        obs = self.plant.reset(initial)
        self._yaw_rad = float(obs.pose[2])
        self._advance(obs.t_s)
        return obs

    def step(self, motor_torque_nm: np.ndarray) -> Observation:
        """Shapes the command by the active torque faults and advances one control period."""
        command = np.array(motor_torque_nm, dtype=float)
        limit = np.full(4, self.robot.motor_torque_limit_nm)
        for event, started, ended in zip(self.events, self._started, self._ended, strict=True):
            if not started or ended:
                continue
            if isinstance(event, WheelTorqueLoss):
                command[WHEELS.index(event.wheel)] *= event.factor
            elif isinstance(event, TorqueSaturation):
                for i in _wheel_indices(event.wheel):
                    limit[i] = min(limit[i], event.limit_nm)
        np.clip(command, -limit, limit, out=command)
        obs = self.plant.step(command)
        self._yaw_rad = float(obs.pose[2])
        self._advance(obs.t_s)
        return obs

    # --- sensor faults ---------------------------------------------------------------------
    def sensor_view(self, obs: Observation) -> Observation:
        """Returns ``obs`` as the controller's encoders report it under the active faults."""
        active = [
            e
            for e, s, d in zip(self.events, self._started, self._ended, strict=True)
            if s and not d and isinstance(e, SENSOR_EVENTS)
        ]
        if not active:
            self._last_view = obs
            return obs
        k = self.robot.drive_ratio
        fields = {
            "wheel_angle_rad": obs.wheel_angle_rad.copy(),
            "wheel_speed_radps": obs.wheel_speed_radps.copy(),
            "motor_angle_rad": obs.motor_angle_rad.copy(),
            "motor_speed_radps": obs.motor_speed_radps.copy(),
        }
        last = self._last_view
        for event in active:
            names = _encoder_fields(event.encoder)
            for i in _wheel_indices(event.wheel):
                if isinstance(event, EncoderDropout):
                    for name in names:
                        held = (
                            0.0 if event.mode == "zero" or last is None else getattr(last, name)[i]
                        )
                        fields[name][i] = held
                else:
                    noise_v = event.speed_std_radps * self._rng.standard_normal()
                    noise_a = event.angle_std_rad * self._rng.standard_normal()
                    for name in names:
                        scale = k if name.startswith("motor") else 1.0
                        noise = noise_v if name.endswith("speed_radps") else noise_a
                        fields[name][i] += scale * noise
        view = dataclasses.replace(obs, **fields)
        self._last_view = view
        return view

    # --- internals -------------------------------------------------------------------------
    def _record(self, t: float, message: str) -> None:
        self.records.append((t, message))
        if self.on_event is not None:
            self.on_event(t, message)

    def _advance(self, t: float) -> None:
        """Starts and ends the events due at time ``t``."""
        for index, event in enumerate(self.events):
            if not self._started[index] and event.t_s <= t + _TIME_EPS_S:
                self._started[index] = True
                self._apply(event, start=True)
                self._record(t, f"event: {event.describe()}")
            if self._started[index] and not self._ended[index] and event.end_s() <= t + _TIME_EPS_S:
                self._ended[index] = True
                self._apply(event, start=False)
                self._record(t, f"event ended: {event.kind}")
        self._push_force()  # the force held over the next period (zero when no push is on)

    def _apply(self, event: Event, *, start: bool) -> None:
        """Changes the plant for an event's start (or undoes it at its end)."""
        if isinstance(event, (WheelTorqueLoss, TorqueSaturation, Push, *SENSOR_EVENTS)):
            return  # applied per step (command, force) or in sensor_view
        plant: Any = self.plant
        if self._plant_name == "mujoco":
            if isinstance(event, PayloadStep):
                plant.set_payload(event.mass_kg, event.offset_m)
            elif isinstance(event, FrictionChange):
                plant.set_ground_friction(event.friction_mu)
            elif isinstance(event, BeltToothSkip):
                plant.belt_tooth_skip(event.wheel, event.teeth * event.pitch_m)
            elif isinstance(event, BeltSlip):
                plant.scale_belt(event.wheel, event.stiffness_scale if start else 1.0)
            elif isinstance(event, WeakDamper):
                plant.scale_damper(event.wheel, event.damping_scale if start else 1.0)
            return
        if isinstance(event, PayloadStep):
            self._set_reference_mass(self.robot.mass_kg + event.mass_kg)
        elif isinstance(event, FrictionChange):
            plant.tyre_friction = (event.friction_mu,) * 4

    def _set_reference_mass(self, mass_kg: float) -> None:
        # ReferencePlant caches m and m g / 4 at construction and has no public setter; these
        # two private fields are all its equations read (see reference_plant.py _rates).
        from ssmr_mj.params import GRAVITY_MPS2

        plant: Any = self.plant
        plant._m = mass_kg
        plant._static_load_n = mass_kg * GRAVITY_MPS2 / 4
        if not plant.load_transfer:
            plant._loads = [plant._static_load_n] * 4

    def _push_force(self) -> None:
        force = np.zeros(2)
        torque = 0.0
        for event, started, ended in zip(self.events, self._started, self._ended, strict=True):
            if started and not ended and isinstance(event, Push):
                force += event.force_n
                torque += event.torque_nm
        plant: Any = self.plant
        if self._plant_name == "mujoco":
            plant.apply_push(float(force[0]), float(force[1]), torque)
        else:
            base = self._reference_defaults["disturbance"]
            if not force.any() and torque == 0.0:
                plant.disturbance = base
                return
            # The reference plant's disturbance acts in the body frame: rotate the world force
            # by the heading at the start of the period (held over it, like the command).
            c, s = math.cos(self._yaw_rad), math.sin(self._yaw_rad)
            plant.disturbance = (
                base[0] + c * force[0] + s * force[1],
                base[1] - s * force[0] + c * force[1],
                base[2] + torque,
            )

    def _restore(self) -> None:
        plant: Any = self.plant
        if self._plant_name == "mujoco":
            plant.restore_event_defaults()
        else:
            d = self._reference_defaults
            plant.tyre_friction = d["tyre_friction"]
            plant.disturbance = d["disturbance"]
            plant._m = d["mass"]
            plant._static_load_n = d["static_load"]


def _wheel_indices(wheel: str) -> range | tuple[int]:
    return range(4) if wheel == "all" else (WHEELS.index(wheel),)


def _encoder_fields(encoder: str) -> tuple[str, ...]:
    wheel = ("wheel_angle_rad", "wheel_speed_radps")
    motor = ("motor_angle_rad", "motor_speed_radps")
    return {"wheel": wheel, "motor": motor, "both": wheel + motor}[encoder]


class SensorFaultController(Controller):
    """Wraps a controller so that it sees the observation through ``EventPlant.sensor_view``.

    Its name, reset and internals are the wrapped controller's.
    """

    def __init__(self, inner: Controller, plant: EventPlant) -> None:
        self.inner = inner
        self.plant = plant
        self.name = inner.name  # type: ignore[misc]
        self.description = inner.description  # type: ignore[misc]

    @property
    def gains(self) -> Any:
        """Returns the wrapped controller's gains (if it has any)."""
        return getattr(self.inner, "gains", None)

    def reset(self, context: ControlContext) -> None:
        """Resets the wrapped controller."""
        self.inner.reset(context)

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns the wrapped controller's (4,) motor torques, N m, for the faulty reading."""
        return self.inner.step(t, self.plant.sensor_view(obs))

    def internals(self) -> dict[str, float | np.ndarray]:
        """Returns the wrapped controller's internals."""
        return self.inner.internals()

"""Runs a scenario's faults on a plant, and shows the controller the corrupted readings.

``EventPlant`` schedules the events; ``SensorFaultController`` wraps the controller.

Event times are rounded up to the next control period: events act between periods, like the
commands. The schedule knows no kind: it calls each active event's hooks
(``ssmr_mj.faults.base.Event``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ssmr_mj.faults.base import Event, MotorCommand, SensorContext, check_capabilities
from ssmr_mj.plants.base import Capability, FaultTarget, InitialState, Plant
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.task.controller import ControlContext, Controller

_TIME_EPS_S = 1e-9

EventCallback = Callable[[float, str], None]
"""on_event(t_s, message) -> None: told every time an event starts or ends."""


class EventPlant:
    """Wraps a plant and applies timed events to it (implements ``ssmr_mj.plants.base.Plant``).

    The wrapped plant is the events' ``ssmr_mj.plants.base.FaultTarget``; which events it can take
    is its ``fault_capabilities`` (none for a plant without them: then only command and
    sensor faults).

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
        plant_name: str | None = None,
        on_event: EventCallback | None = None,
    ) -> None:
        """Wraps ``plant``.

        Args:
            plant: the plant to drive.
            events: the scenario's events (any order).
            rng: random generator for sensor noise (seeded from the scenario).
            plant_name: the plant's name in error messages (default: its class name).
            on_event: optional callback, e.g. a logger's event channel.

        Raises:
            ConfigError: the plant cannot model one of the events.
        """
        capabilities = getattr(plant, "fault_capabilities", frozenset())
        check_capabilities(events, capabilities, plant_name or type(plant).__name__, "events")
        self.plant = plant
        self.events = tuple(sorted(events, key=lambda e: e.t_s))
        self.robot: RobotParams = plant.robot
        self.control_period_s: float = plant.control_period_s
        self.records: list[tuple[float, str]] = []
        self.on_event: EventCallback | None = on_event
        self._rng = rng
        self._target = plant if isinstance(plant, FaultTarget) else None
        # Only a wrench-capable event has a wrench: without one the plant's is left alone.
        self._has_wrench = any(Capability.CHASSIS_WRENCH in e.requires for e in self.events)
        self._started: list[bool] = []
        self._ended: list[bool] = []
        self._last_view: Observation | None = None
        if not self.events:
            # Nothing to shape or start, ever: the plant's own step (``step``'s first branch
            # without the call through it, a period's Python call fewer).
            self.step = plant.step  # type: ignore[method-assign]

    # --- Plant protocol --------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Returns the simulation time, s."""
        return self.plant.time_s

    def reset(self, initial: InitialState) -> Observation:
        """Restores the plant's nominal settings, resets it and applies events due at t = 0."""
        if self._target is not None:
            self._target.restore_fault_defaults()
        self.records = []
        self._started = [False] * len(self.events)
        self._ended = [False] * len(self.events)
        self._last_view = None
        obs = self.plant.reset(initial)
        self._advance(obs.t_s)
        return obs

    def step(self, motor_torque_nm: np.ndarray) -> Observation:
        """Shapes the command by the active events and advances one control period."""
        if not self.events:
            # Nothing to shape or start: the plant clips the command to the same limits
            # (the Plant protocol), so handing it over directly gives the same numbers.
            return self.plant.step(motor_torque_nm)
        command = MotorCommand(
            np.array(motor_torque_nm, dtype=float), np.full(4, self.robot.motor_torque_limit_nm)
        )
        t = self.plant.time_s
        for event in self.active():
            command = event.shape_command(t, command)
        obs = self.plant.step(command.applied())
        self._advance(obs.t_s)
        return obs

    # --- sensor faults ---------------------------------------------------------------------
    def sensor_view(self, obs: Observation) -> Observation:
        """Returns ``obs`` as the controller's sensors report it under the active events."""
        if not self.events:
            return obs  # no event can corrupt it, now or later
        context = SensorContext(self._last_view, self._rng, self.robot.drive_ratio)
        view = obs
        for event in self.active():
            view = event.corrupt(view, context)
        self._last_view = view
        return view

    def active(self) -> list[Event]:
        """Returns the events that have started and not ended, in time order."""
        flags = zip(self.events, self._started, self._ended, strict=True)
        return [event for event, started, ended in flags if started and not ended]

    def record(self, t: float, message: str) -> None:
        """Adds ``(t, message)`` to ``records`` and tells ``on_event`` (events, notices)."""
        self.records.append((t, message))
        if self.on_event is not None:
            self.on_event(t, message)

    # --- internals -------------------------------------------------------------------------
    def _advance(self, t: float) -> None:
        """Starts and ends the events due at time ``t``."""
        target: Any = self._target
        for index, event in enumerate(self.events):
            if not self._started[index] and event.t_s <= t + _TIME_EPS_S:
                self._started[index] = True
                event.start(target)
                self.record(t, f"event: {event.describe()}")
            if self._started[index] and not self._ended[index] and event.end_s() <= t + _TIME_EPS_S:
                self._ended[index] = True
                event.end(target)
                self.record(t, f"event ended: {event.kind}")
        if self._has_wrench:
            self._hold_wrench(target)

    def _hold_wrench(self, target: FaultTarget) -> None:
        # The wrench held over the next period: the sum of the active events' (zero if none).
        force = np.zeros(2)
        torque = 0.0
        for event in self.active():
            wrench = event.chassis_wrench()
            if wrench is not None:
                force += wrench[0]
                torque += wrench[1]
        target.apply_chassis_wrench(float(force[0]), float(force[1]), torque)


class SensorFaultController(Controller):
    """Wraps a controller so that it sees the observation through ``EventPlant.sensor_view``.

    Its name, reset, internals and notices are the wrapped controller's.
    """

    def __init__(self, inner: Controller, plant: EventPlant) -> None:
        self.inner = inner
        self.plant = plant
        self.name = inner.name  # type: ignore[misc]
        self.description = inner.description  # type: ignore[misc]
        self._inner_notices = getattr(inner, "notices", None)
        if self._inner_notices is not None:
            self.notices = self._inner_notices  # type: ignore[method-assign]  # (every period)

    @property
    def gains(self) -> Any:
        """Returns the wrapped controller's gains (if it has any)."""
        return getattr(self.inner, "gains", None)

    def reset(self, context: ControlContext) -> None:
        """Resets the wrapped controller."""
        self.inner.reset(context)
        if not self.plant.events:
            # No event can corrupt a reading (``sensor_view`` hands ``obs`` back): the
            # wrapped controller's own step, two Python calls fewer a period.
            self.step = self.inner.step  # type: ignore[method-assign]

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns the wrapped controller's (4,) motor torques, N m, for the faulty reading."""
        return self.inner.step(t, self.plant.sensor_view(obs))

    def internals(self) -> dict[str, float | np.ndarray]:
        """Returns the wrapped controller's internals."""
        return self.inner.internals()

    def notices(self) -> list[str]:
        """Returns the wrapped controller's notices (none if it predates ``notices``)."""
        notices = self._inner_notices
        return notices() if notices is not None else []

"""Disturbances from the world: a payload, the ground's friction, a push."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ssmr_mj.faults.base import Event, param
from ssmr_mj.plants.base import Capability, FaultTarget
from ssmr_mj.robot.params import bounds_of


@dataclass(frozen=True)
class PayloadStep(Event):
    """The payload changes: a load is put on or taken off the chassis."""

    kind: ClassVar[str] = "payload_step"
    requires: ClassVar[frozenset[Capability]] = frozenset({Capability.PAYLOAD_MASS})
    field_requires: ClassVar[dict[str, Capability]] = {"offset_m": Capability.PAYLOAD_POSITION}
    # The bounds are the robot's own payload bounds (RobotParams, the one source).
    mass_kg: float = param(5.0, "payload mass after the step, kg", **bounds_of("payload_mass_kg"))
    offset_m: tuple[float, float, float] | None = param(
        None,
        "payload position in the chassis frame after the step, m",
        **bounds_of("payload_offset_m"),
    )

    def start(self, target: FaultTarget) -> None:
        """Sets the payload mass (and position)."""
        target.set_payload(self.mass_kg, self.offset_m)


@dataclass(frozen=True)
class FrictionChange(Event):
    """The ground's friction changes (e.g. the robot drives onto a wet floor)."""

    kind: ClassVar[str] = "friction_change"
    requires: ClassVar[frozenset[Capability]] = frozenset({Capability.GROUND_FRICTION})
    friction_mu: float = param(0.3, "ground sliding friction after the change", gt=0.0, le=2.0)

    def start(self, target: FaultTarget) -> None:
        """Sets the base ground's friction (patches keep theirs)."""
        target.set_ground_friction(self.friction_mu)


@dataclass(frozen=True)
class Push(Event):
    """A horizontal push on the chassis, held for ``duration_s``."""

    kind: ClassVar[str] = "push"
    requires: ClassVar[frozenset[Capability]] = frozenset({Capability.CHASSIS_WRENCH})
    force_n: tuple[float, float] = param(
        (0.0, 50.0), "world-frame force (x, y), N", ge=-500.0, le=500.0
    )
    torque_nm: float = param(0.0, "yaw torque, N m", ge=-200.0, le=200.0)
    duration_s: float = param(0.2, "how long it is held, s", gt=0.0, le=60.0)

    def chassis_wrench(self) -> tuple[tuple[float, float], float]:
        """Returns the push's force and torque."""
        return self.force_n, self.torque_nm

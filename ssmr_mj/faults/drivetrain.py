"""Drivetrain faults: belts and dampers (the plant needs compliant belts and a suspension)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ssmr_mj.faults.base import WHEEL_CHOICES, Event, param
from ssmr_mj.plants.base import Capability, FaultTarget


@dataclass(frozen=True)
class BeltToothSkip(Event):
    """A belt jumps ``teeth`` teeth on its pulley: its stretch is released by teeth x pitch."""

    kind: ClassVar[str] = "belt_tooth_skip"
    requires: ClassVar[frozenset[Capability]] = frozenset({Capability.BELT})
    wheel: str = param("fl", "which wheel", choices=WHEEL_CHOICES)
    teeth: int = param(1, "number of teeth skipped", ge=1, le=10)
    pitch_m: float = param(0.005, "belt tooth pitch, m (HTD 5M)", gt=0.0, le=0.02)

    def start(self, target: FaultTarget) -> None:
        """Shifts the belt's rest length by teeth x pitch."""
        target.shift_belt(self.wheel, self.teeth * self.pitch_m)


@dataclass(frozen=True)
class BeltSlip(Event):
    """A loose belt: its stiffness and damping drop to ``stiffness_scale`` of nominal."""

    kind: ClassVar[str] = "belt_slip"
    requires: ClassVar[frozenset[Capability]] = frozenset({Capability.BELT})
    wheel: str = param("fl", "which wheel", choices=WHEEL_CHOICES)
    stiffness_scale: float = param(0.01, "fraction of the stiffness left", gt=0.0, lt=1.0)
    duration_s: float | None = param(None, "how long, s (none: to the end)", gt=0.0)

    def start(self, target: FaultTarget) -> None:
        """Scales the belt's stiffness and damping down."""
        target.scale_belt(self.wheel, self.stiffness_scale)

    def end(self, target: FaultTarget) -> None:
        """Gives the belt back its nominal stiffness and damping."""
        target.scale_belt(self.wheel, 1.0)


@dataclass(frozen=True)
class WeakDamper(Event):
    """A leaking hydraulic damper: its damping drops to ``damping_scale`` of nominal."""

    kind: ClassVar[str] = "weak_damper"
    requires: ClassVar[frozenset[Capability]] = frozenset({Capability.DAMPER})
    wheel: str = param("fl", "which wheel", choices=WHEEL_CHOICES)
    damping_scale: float = param(0.1, "fraction of the damping left", ge=0.0, lt=1.0)

    def start(self, target: FaultTarget) -> None:
        """Scales the damper's damping down."""
        target.scale_damper(self.wheel, self.damping_scale)

    def end(self, target: FaultTarget) -> None:
        """Gives the damper back its nominal damping."""
        target.scale_damper(self.wheel, 1.0)

"""Actuator faults: they shape the motor command, so every plant has them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

from ssmr_mj.faults.base import (
    WHEEL_CHOICES,
    WHEEL_OR_ALL,
    Event,
    MotorCommand,
    param,
    wheel_indices,
)
from ssmr_mj.robot.params import WHEELS, RobotParams


@dataclass(frozen=True)
class WheelTorqueLoss(Event):
    """One motor delivers only ``factor`` of the commanded torque (0: the wheel is lost)."""

    kind: ClassVar[str] = "wheel_torque_loss"
    wheel: str = param("fl", "which wheel", choices=WHEEL_CHOICES)
    factor: float = param(0.0, "fraction of the torque that remains", ge=0.0, lt=1.0)
    duration_s: float | None = param(None, "how long, s (none: to the end)", gt=0.0)

    def shape_command(self, t_s: float, command: MotorCommand) -> MotorCommand:
        """Scales the wheel's torque (before any limit clips it)."""
        torque = command.torque_nm.copy()
        torque[WHEELS.index(self.wheel)] *= self.factor
        return dataclasses.replace(command, torque_nm=torque)


@dataclass(frozen=True)
class TorqueSaturation(Event):
    """The motor torque limit drops (an overheated driver, a current limit)."""

    kind: ClassVar[str] = "torque_saturation"
    # At most the motor's own limit (RobotParams.motor_torque_limit_nm, the one source).
    limit_nm: float = param(
        0.1, "motor torque limit, N m", gt=0.0, le=RobotParams().motor_torque_limit_nm
    )
    wheel: str = param("all", "which wheel, or all", choices=WHEEL_OR_ALL)
    duration_s: float | None = param(None, "how long, s (none: to the end)", gt=0.0)

    def shape_command(self, t_s: float, command: MotorCommand) -> MotorCommand:
        """Lowers the wheel's (or every wheel's) torque limit."""
        limit = command.limit_nm.copy()
        for i in wheel_indices(self.wheel):
            limit[i] = min(limit[i], self.limit_nm)
        return dataclasses.replace(command, limit_nm=limit)

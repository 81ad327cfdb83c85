"""Sensor faults: they corrupt what the controller sees, not the plant (so every plant has them).

The metrics score the true motion: the runner records the plant's observation, the controller
gets ``corrupt``'s (through ``ssmr_mj.faults.schedule.SensorFaultController``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ssmr_mj.faults.base import WHEEL_OR_ALL, Event, SensorContext, param, wheel_indices
from ssmr_mj.plants.observation import Observation

ENCODER_CHOICES = ("wheel", "motor", "both")
"""Which encoders a sensor fault hits."""

_ENCODER_FIELDS = {
    "wheel": ("wheel_angle_rad", "wheel_speed_radps"),
    "motor": ("motor_angle_rad", "motor_speed_radps"),
}
_ENCODER_FIELDS["both"] = _ENCODER_FIELDS["wheel"] + _ENCODER_FIELDS["motor"]


def _encoder_copies(obs: Observation) -> dict[str, np.ndarray]:
    return {name: getattr(obs, name).copy() for name in _ENCODER_FIELDS["both"]}


@dataclass(frozen=True)
class EncoderDropout(Event):
    """A wheel's encoders stop updating: the controller sees a frozen (or zero) reading."""

    kind: ClassVar[str] = "encoder_dropout"
    wheel: str = param("fl", "which wheel, or all", choices=WHEEL_OR_ALL)
    encoder: str = param("both", "wheel, motor or both encoders", choices=ENCODER_CHOICES)
    mode: str = param(
        "hold", "what it reads: the last reading (hold) or 0 (zero)", choices=("hold", "zero")
    )
    duration_s: float | None = param(0.5, "how long, s (none: to the end)", gt=0.0)

    def corrupt(self, obs: Observation, context: SensorContext) -> Observation:
        """Holds the last reading the controller saw (or reads 0)."""
        fields = _encoder_copies(obs)
        last = context.previous
        for i in wheel_indices(self.wheel):
            for name in _ENCODER_FIELDS[self.encoder]:
                held = 0.0 if self.mode == "zero" or last is None else getattr(last, name)[i]
                fields[name][i] = held
        return dataclasses.replace(obs, **fields)


@dataclass(frozen=True)
class EncoderNoise(Event):
    """Gaussian noise on a wheel's encoder readings (speed and angle, at the wheel)."""

    kind: ClassVar[str] = "encoder_noise"
    wheel: str = param("all", "which wheel, or all", choices=WHEEL_OR_ALL)
    encoder: str = param("both", "wheel, motor or both encoders", choices=ENCODER_CHOICES)
    speed_std_radps: float = param(0.5, "speed noise std at the wheel, rad/s", ge=0.0, le=100.0)
    angle_std_rad: float = param(0.0, "angle noise std at the wheel, rad", ge=0.0, le=10.0)
    duration_s: float | None = param(None, "how long, s (none: to the end)", gt=0.0)

    def corrupt(self, obs: Observation, context: SensorContext) -> Observation:
        """Adds one draw per wheel, seen at the wheel and, times k, at the motor encoder."""
        fields = _encoder_copies(obs)
        k = context.drive_ratio
        for i in wheel_indices(self.wheel):
            # Two draws per wheel, whichever encoders are hit: the stream does not depend on it.
            noise_v = self.speed_std_radps * context.rng.standard_normal()
            noise_a = self.angle_std_rad * context.rng.standard_normal()
            for name in _ENCODER_FIELDS[self.encoder]:
                scale = k if name.startswith("motor") else 1.0
                noise = noise_v if name.endswith("speed_radps") else noise_a
                fields[name][i] += scale * noise
        return dataclasses.replace(obs, **fields)

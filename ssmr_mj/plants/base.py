"""The plant interfaces shared by the MuJoCo simulation and the reference plant.

``Plant`` is what a controller drives; ``FaultTarget`` is what faults and disturbances
(``ssmr_mj.faults``) act on. A plant says which fault operations it models with its
``fault_capabilities``; an operation it does not model raises ``ConfigError``.
"""

from __future__ import annotations

import enum
import importlib
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import RobotParams


@dataclass(frozen=True)
class InitialState:
    """Where and how a run starts.

    Attributes:
        x_m: world x of the CoM, m.
        y_m: world y of the CoM, m.
        yaw_rad: heading phi, rad.
        v_x_mps: body-frame forward speed, m/s.
        v_y_mps: body-frame lateral speed, m/s.
        omega_radps: yaw rate, rad/s.
        wheel_speed_radps: (4,) wheel speeds, rad/s; None means the kinematic speeds of (40),
            (v_x + sigma_i (b/2) omega) / r.
    """

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    v_x_mps: float = 0.0
    v_y_mps: float = 0.0
    omega_radps: float = 0.0
    wheel_speed_radps: tuple[float, float, float, float] | None = None


class Plant(Protocol):
    """Something a controller can drive: advance one control period under motor torques.

    Attributes:
        robot: the robot's true parameters.
        control_period_s: T_s, s (an integer multiple of the physics step).
    """

    robot: RobotParams
    control_period_s: float

    @property
    def time_s(self) -> float:
        """Returns the simulation time, s."""
        ...

    def reset(self, initial: InitialState) -> Observation:
        """Resets to ``initial`` and returns the first observation."""
        ...

    def step(self, motor_torque_nm: np.ndarray) -> Observation:
        """Holds (4,) motor torques, N m (clipped to the limit), for one control period."""
        ...


class Capability(enum.StrEnum):
    """What a plant can be changed in by a fault; the value reads "the plant has no <value>"."""

    PAYLOAD_MASS = "payload mass"
    PAYLOAD_POSITION = "payload position"
    GROUND_FRICTION = "ground friction"
    CHASSIS_WRENCH = "external chassis wrench"
    BELT = "compliant belt"
    DAMPER = "suspension damper"


@runtime_checkable
class FaultTarget(Protocol):
    """What a fault or disturbance may change in a plant, the same way on every plant.

    Every setter acts from the next control period on and holds until changed;
    ``restore_fault_defaults`` undoes them all (the values before the first change).

    Attributes:
        fault_capabilities: the operations this plant models; the others raise
            ``ConfigError``.
    """

    fault_capabilities: ClassVar[frozenset[Capability]]

    def set_payload(
        self, mass_kg: float, offset_m: tuple[float, float, float] | None = None
    ) -> None:
        """Sets the payload mass, kg, and optionally its chassis-frame position, m."""
        ...

    def set_ground_friction(self, friction_mu: float) -> None:
        """Sets the sliding friction between the tyres and the base ground."""
        ...

    def apply_chassis_wrench(
        self, force_x_n: float, force_y_n: float, torque_z_nm: float = 0.0
    ) -> None:
        """Holds a horizontal world-frame force, N, and a yaw torque, N m, on the chassis."""
        ...

    def shift_belt(self, wheel: str, shift_m: float) -> None:
        """Moves a belt's rest length by ``shift_m``, m, in the direction that relaxes it."""
        ...

    def scale_belt(self, wheel: str, scale: float) -> None:
        """Sets a belt's stiffness and damping to ``scale`` times nominal."""
        ...

    def scale_damper(self, wheel: str, scale: float) -> None:
        """Sets a suspension damper's damping to ``scale`` times nominal."""
        ...

    def restore_fault_defaults(self) -> None:
        """Undoes every fault change."""
        ...


def unsupported(plant: str, capability: Capability) -> ConfigError:
    """Returns the error a plant raises for a fault operation it does not model."""
    return ConfigError(f"the {plant} plant has no {capability}")


PLANT_CLASSES = {
    "mujoco": "ssmr_mj.plants.mujoco:Simulation",
    "reference": "ssmr_mj.plants.reference:ReferencePlant",
}
"""The plant names a scenario can ask for, with the class behind each (imported on demand)."""


def plant_capabilities(name: str) -> frozenset[Capability]:
    """Returns the fault capabilities the named plant declares.

    Raises:
        ConfigError: unknown plant name, or its module cannot be imported.
    """
    if name not in PLANT_CLASSES:
        raise ConfigError(f"unknown plant {name!r}; allowed: {', '.join(PLANT_CLASSES)}")
    module, _, cls = PLANT_CLASSES[name].partition(":")
    try:
        return getattr(importlib.import_module(module), cls).fault_capabilities
    except ImportError as error:
        raise ConfigError(f"plant {name!r} is not available: {error}") from None

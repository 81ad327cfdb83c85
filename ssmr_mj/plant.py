"""The plant interface shared by the MuJoCo simulation and the reference plant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ssmr_mj.observation import Observation
from ssmr_mj.params import RobotParams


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

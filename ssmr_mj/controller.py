"""The plug-in controller interface that every controller implements.

A controller is a small class: ``reset(context)`` once per run, then ``step(t, obs)`` every
control period, returning four motor torques. Gains are a frozen dataclass passed to the
constructor; randomness comes in through the context; nothing lives outside the instance.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from ssmr_mj.observation import Observation
from ssmr_mj.params import RobotParams


class Trajectory(Protocol):
    """A reference path for the tracked point o_z, given analytically."""

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 at t s."""
        ...


@dataclass(frozen=True)
class ControlContext:
    """What a controller is told at reset.

    Attributes:
        robot: the robot's nominal parameters (what the controller designer knows).
        control_period_s: T_s, s.
        trajectory: the reference for the tracked point o_z.
        lookahead_m: L, offset of the tracked point ahead of the CoM, m.
        rng: random generator for controllers that need randomness.
    """

    robot: RobotParams
    control_period_s: float
    trajectory: Trajectory
    lookahead_m: float
    rng: np.random.Generator


class Controller(abc.ABC):
    """Base class of all controllers.

    Subclasses set ``name`` and ``description`` and implement ``reset`` and ``step``.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""

    @abc.abstractmethod
    def reset(self, context: ControlContext) -> None:
        """Prepares for a new run; called before the first ``step``."""

    @abc.abstractmethod
    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Computes the command for one control period.

        Args:
            t: time, s.
            obs: the plant's observation at time t.

        Returns:
            (4,) motor torques, N m, ordered fl, fr, rl, rr. The plant clips them to the motor
            limit.
        """

    def internals(self) -> dict[str, float | np.ndarray]:
        """Returns named internal values of the last step (estimates, sliding variables...)."""
        return {}

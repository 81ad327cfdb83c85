"""The plug-in controller interface that every controller implements.

A controller is a small class: ``reset(context)`` once per run, then ``step(t, obs)`` every
control period, returning four motor torques. Gains are a frozen dataclass passed to the
constructor; randomness comes in through the context; nothing lives outside the instance.
What the registry and the tools read of a controller is declared on ``Controller`` (``name``,
``description``, ``gains_type``, ``gains``) and checked once, by ``interface_problems``, when
the registry loads a class.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import RobotParams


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

    Subclasses implement ``reset`` and ``step`` and declare the members below; the registry
    and the tools read them directly. ``interface_problems`` checks the class attributes when
    the registry loads a class, ``gains_problem`` the instance's gains when it builds one.

    Attributes:
        name: class attribute, the controller's name in results and logs (required, no
            default; the built-ins use their registry name).
        description: class attribute, one line for ``ssmr controllers`` ("" shows
            "(no description)").
        gains_type: class attribute, the frozen dataclass the constructor takes as its one
            positional argument (``create_controller`` builds it from a plain dict, named
            presets included), or None (the default): then the constructor takes keyword
            arguments and ``gains`` stays None.
        gains: instance attribute (or property), the ``gains_type`` instance this controller
            runs with; None when ``gains_type`` is None. Logged as the run's gains.
    """

    name: ClassVar[str]
    description: ClassVar[str] = ""
    gains_type: ClassVar[type | None] = None
    gains: Any = None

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

    def notices(self) -> list[str]:
        """Returns messages raised since the last call (e.g. a sensor fault found); [] here.

        A scenario log writes each on ``/events`` at the period's time.
        """
        return []


def interface_problems(cls: type) -> list[str]:
    """Returns what ``cls`` lacks of the declared ``Controller`` interface ([] if nothing).

    Each entry names one member, e.g. ``"name (a non-empty str class attribute)"``.
    """
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        return ["a subclass of ssmr_mj.task.controller.Controller"]
    problems = [f"{member}()" for member in sorted(cls.__abstractmethods__)]
    name = getattr(cls, "name", None)  # the one place that may find it missing
    if not isinstance(name, str) or not name:
        problems.append("name (a non-empty str class attribute)")
    if not isinstance(cls.description, str):
        problems.append("description (a str class attribute)")
    gains_type = cls.gains_type
    if gains_type is not None:
        if not (isinstance(gains_type, type) and dataclasses.is_dataclass(gains_type)):
            problems.append("gains_type (a frozen dataclass or None)")
        elif not gains_type.__dataclass_params__.frozen:  # type: ignore[attr-defined]
            problems.append("gains_type (a frozen dataclass or None; this one is not frozen)")
    return problems


def gains_problem(controller: Controller) -> str | None:
    """Returns why ``controller.gains`` does not fit its class's ``gains_type`` (None: it fits)."""
    gains_type, gains = type(controller).gains_type, controller.gains
    if gains_type is None:
        if gains is not None:
            return f"gains is a {type(gains).__name__} but gains_type is None"
        return None
    if gains is None:
        return f"gains is None; the instance must set it to a {gains_type.__name__}"
    if not isinstance(gains, gains_type):
        return f"gains is a {type(gains).__name__}, not its gains_type {gains_type.__name__}"
    return None

"""Builds a plant by name: the MuJoCo simulation or the reference plant."""

from __future__ import annotations

import importlib
from typing import Any

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.base import Plant
from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.robot.params import RobotParams

PLANTS = ("mujoco", "reference")
"""Plant names the CLI accepts."""


def make_plant(
    name: str,
    *,
    robot: RobotParams | None = None,
    terrain: Any = None,
    physics_timestep_s: float | None = None,
    control_period_s: float = 0.01,
    **options: Any,
) -> Plant:
    """Returns a new plant.

    Args:
        name: "mujoco" (``ssmr_mj.plants.mujoco.Simulation``, imported only when asked for) or
            "reference" (``ssmr_mj.plants.reference.ReferencePlant``: flat ground only).
        robot: true robot parameters; None: the defaults.
        terrain: terrain name or parameters (MuJoCo only; the reference plant accepts None or
            "flat").
        physics_timestep_s: physics step, s; None: the plant's default.
        control_period_s: T_s, s.
        **options: further keyword arguments of the plant's constructor.

    Raises:
        ConfigError: unknown name, a terrain the plant cannot do, or MuJoCo plant missing.
    """
    robot = robot if robot is not None else RobotParams()
    kwargs: dict[str, Any] = {"control_period_s": control_period_s, **options}
    if physics_timestep_s is not None:
        kwargs["physics_timestep_s"] = physics_timestep_s
    if name == "reference":
        if terrain not in (None, "flat"):
            raise ConfigError(f"terrain {terrain!r}: the reference plant is flat ground only")

        return ReferencePlant(robot, **kwargs)
    if name == "mujoco":
        try:
            sim = importlib.import_module("ssmr_mj.plants.mujoco")
        except ImportError as error:
            raise ConfigError(f"plant 'mujoco' is not available: {error}") from None
        return sim.Simulation(robot=robot, terrain=terrain or "flat", **kwargs)
    raise ConfigError(f"unknown plant {name!r}; allowed: {', '.join(PLANTS)}")

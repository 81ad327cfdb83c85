"""Builds a whole scene (physics options, ground, robot) as an ``MjSpec`` and compiles it."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.model import MassProperties, add_robot
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.terrain import TerrainParams, make_terrain


@dataclass(frozen=True)
class PhysicsOptions:
    """MuJoCo solver settings, chosen by the contact study (mjcf/README.md).

    Attributes:
        timestep_s: physics timestep, s.
        integrator: ``implicitfast`` (damping implicit: stiff dampers and belts stay stable),
            ``euler``, ``implicit`` or ``rk4``.
        cone: friction cone, ``elliptic`` (needed for combined slip) or ``pyramidal``.
    """

    timestep_s: float = 0.001
    integrator: str = "implicitfast"
    cone: str = "elliptic"

    def __post_init__(self) -> None:
        """Validates the option names and the timestep."""
        if not 1e-5 <= self.timestep_s <= 0.01:
            raise ConfigError(
                f"physics.timestep_s: must be in [1e-5, 0.01] s, got {self.timestep_s}"
            )
        if self.integrator not in _INTEGRATORS:
            raise ConfigError(
                f"physics.integrator: {self.integrator!r} not one of {sorted(_INTEGRATORS)}"
            )
        if self.cone not in _CONES:
            raise ConfigError(f"physics.cone: {self.cone!r} not one of {sorted(_CONES)}")


_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}


def build_spec(
    robot: RobotParams,
    terrain: TerrainParams | None = None,
    physics: PhysicsOptions | None = None,
) -> tuple[mujoco.MjSpec, MassProperties]:
    """Returns the scene's spec and the robot's derived mass properties.

    Args:
        robot: the robot's parameters.
        terrain: the ground (its kind builds itself into the spec); None means a flat plane.
        physics: solver settings; None means the defaults.
    """
    physics = physics or PhysicsOptions()
    spec = mujoco.MjSpec()
    spec.modelname = "ssmr"
    spec.option.timestep = physics.timestep_s
    spec.option.integrator = _INTEGRATORS[physics.integrator]
    spec.option.cone = _CONES[physics.cone]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.worldbody.add_light(
        name="sun", pos=[0, 0, 6], dir=[0.2, 0.3, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    (terrain if terrain is not None else make_terrain("flat")).build(spec)
    props = add_robot(spec, robot)
    return spec, props


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compiles ``spec``; a compiler error becomes a ConfigError naming the element."""
    try:
        return spec.compile()
    except ValueError as error:
        raise ConfigError(f"MJCF compile failed: {error}") from error

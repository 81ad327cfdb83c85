"""Builds a whole scene (physics options, ground, robot) as an ``MjSpec`` and compiles it."""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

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


def spec_to_xml(spec: mujoco.MjSpec) -> str:
    """Returns ``spec.to_xml()``, the same text, for about half its cost on a heightfield.

    The binding's ``to_xml`` compiles the spec and then calls ``mj_saveXMLString`` twice: once
    without a buffer, only to learn the text's length, and once to fill a buffer of that
    length. Each call formats the whole model, which on a heightfield is mostly its heights
    (ISO C: 47,241 of them, 18-24 ms a call). Here the spec is compiled as there and one call
    fills a buffer large enough for any model this project builds; if it was not (the call
    returns the length it needs) or the call reports an error, ``to_xml`` does it all again.
    """
    lib = _libmujoco()
    # The library file inside the mujoco package must be the copy the bindings use: the
    # warning handler that ssmr_mj.plants.mujoco sets through them shows in it (else to_xml).
    if lib is None or ctypes.c_void_p.in_dll(lib, "mju_user_warning").value is None:
        return spec.to_xml()
    spec.compile()  # what to_xml does first (it drops the model too)
    size = _buffer_size(spec)
    buffer = np.zeros(size, dtype=np.uint8)  # calloc: pages are touched only as written
    error = ctypes.create_string_buffer(1024)
    save = lib.mj_saveXMLString
    save.restype = ctypes.c_int
    save.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
    if save(spec._address, buffer.ctypes.data, size, error, len(error)) != 0 or error.value:
        return spec.to_xml()
    return ctypes.string_at(buffer.ctypes.data).decode("utf-8")


def _buffer_size(spec: mujoco.MjSpec) -> int:
    """Bytes enough for the spec's MJCF: 1 MiB and 16 a height (the text takes about 9)."""
    return (1 << 20) + 16 * sum(h.nrow * h.ncol for h in spec.hfields)


@functools.cache
def _libmujoco() -> ctypes.CDLL | None:
    """The libmujoco file inside the mujoco package (the loader gives the loaded copy), or None."""
    files = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so.*"))
    if len(files) != 1:  # pragma: no cover - another platform's wheel
        return None
    return ctypes.CDLL(str(files[0]))

"""Terrain arenas built from parameters: flat, ISO 8608 rough ground, steps/bumps, ramps, patches.

A ``TerrainParams`` describes one arena completely (the same parameters and seed give the same
heights, bit for bit). Its ``kind`` names a ``TerrainKind`` class that builds the ground into an
``mujoco.MjSpec`` and answers its height; friction patches combine with every kind.

| kind    | class (module)                       | ground geom ``ground``        | extras          |
|---------|--------------------------------------|-------------------------------|-----------------|
| flat    | ``FlatGround`` (kinds.flat)          | plane at z = 0                |                 |
| iso     | ``IsoGround`` (kinds.iso)            | heightfield ``ground_hfield`` |                 |
| steps   | ``StepsGround`` (kinds.steps)        | plane at z = 0                | ``bump_<i>``    |
| ramp    | ``RampGround`` (kinds.ramp)          | heightfield ``ground_hfield`` |                 |

Patches ``patch_<i>`` are thin boxes on a plane and heightfields on a heightfield. Every terrain
geom carries the contact settings (priority 1, condim, friction, solref) so that the tyres defer
to it. This package's ``__init__`` is the public face; docs/terrain.md has the whole story.

| module              | job                                                          |
|---------------------|--------------------------------------------------------------|
| ``params``          | ``TerrainParams``: the validated table                       |
| ``features``        | ``Bump``, ``Ramp``, ``Patch`` and their geometry             |
| ``kind``            | ``TerrainKind`` base, plane and heightfield bases, registry  |
| ``kinds/*``         | one module per kind                                          |
| ``patches``         | friction patches on any kind, ``patches_along_path``         |
| ``grid``            | the grid, MuJoCo's triangles, the shared MjSpec pieces       |
| ``presets``         | the presets as data, ``make_terrain``                        |
"""

from __future__ import annotations

import mujoco
import numpy as np

from ssmr_mj.terrain.features import BUMP_SHAPES, Bump, Patch, Ramp
from ssmr_mj.terrain.kind import HeightfieldKind, PlaneKind, TerrainKind, load_kinds
from ssmr_mj.terrain.kinds.steps import BUMP_SINK_M
from ssmr_mj.terrain.params import MIN_CELL_M, TerrainParams, s_path_arena
from ssmr_mj.terrain.patches import patches_along_path
from ssmr_mj.terrain.presets import PRESET_NAMES, PRESETS, make_terrain, on_s_path

__all__ = [
    "BUMP_SHAPES",
    "BUMP_SINK_M",
    "KINDS",
    "MIN_CELL_M",
    "PRESETS",
    "PRESET_NAMES",
    "Bump",
    "HeightfieldKind",
    "Patch",
    "PlaneKind",
    "Ramp",
    "TerrainKind",
    "TerrainParams",
    "add_terrain",
    "ground_height",
    "height_grid",
    "load_kinds",
    "make_terrain",
    "on_s_path",
    "patches_along_path",
    "s_path_arena",
]

KINDS = tuple(load_kinds())
"""Allowed values of ``TerrainParams.kind``: the kinds registered at import (``load_kinds``)."""


def add_terrain(spec: mujoco.MjSpec, terrain: TerrainParams) -> None:
    """Adds the terrain to ``spec``: ground, bumps and patches in the worldbody, hfield assets.

    Names: geom ``ground`` (plane or heightfield, asset ``ground_hfield``), geoms ``bump_<i>``,
    geoms ``patch_<i>`` (heightfield patches use asset ``patch_<i>_hfield``). Every geom gets the
    terrain's contact settings; a patch gets its own friction coefficient.

    Args:
        spec: the model being built (modified in place).
        terrain: the terrain to add.
    """
    terrain.build(spec)


def ground_height(
    terrain: TerrainParams, x: float | np.ndarray, y: float | np.ndarray
) -> float | np.ndarray:
    """Returns the height of the terrain's top surface at world (x, y), m.

    The top surface is what a wheel stands on: the ground (plane z = 0 or the heightfield,
    interpolated on MuJoCo's own triangles, so it matches MuJoCo to float32 rounding), a bump's
    top, or a patch's top (``patch_lift_m`` above the ground).

    Args:
        terrain: the terrain.
        x: world x, m (a float or an array).
        y: world y, m (same shape as ``x``, or broadcastable).

    Returns:
        A float for float inputs, else an array of the broadcast shape. NaN outside a
        heightfield's extent (a plane extends everywhere).
    """
    return terrain.height(x, y)


def height_grid(terrain: TerrainParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns the top surface on the terrain's grid, for logging and plotting.

    Returns:
        xs (ncol,) m, ys (nrow,) m and z (nrow, ncol) m with z[i, j] the height at
        (xs[j], ys[i]); on a heightfield these are exactly its nodes.
    """
    surface = terrain._surface
    gx, gy = np.meshgrid(surface.xs, surface.ys)
    return surface.xs.copy(), surface.ys.copy(), np.asarray(terrain.height(gx, gy))

"""The terrain's grid and the MjSpec pieces every kind shares: heightfields and contact settings.

Grid convention (MuJoCo's): node (i, j) sits at (x_min + j cell, y_min + i cell); heightfield
row i runs along x at fixed y, and each cell is split into two triangles by the diagonal from
node (i, j) to node (i + 1, j + 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

if TYPE_CHECKING:
    from ssmr_mj.terrain.params import TerrainParams

_HEIGHT_EPS_M = 1e-9


@dataclass(frozen=True)
class Surface:
    """The computed grid of one terrain."""

    xs: np.ndarray
    """(ncol,) node x, m."""
    ys: np.ndarray
    """(nrow,) node y, m."""
    nominal: np.ndarray | None
    """(nrow, ncol) heightfield ground heights, m (no pockets, no patches); None for a plane."""
    patch_nodes: tuple[tuple[int, int, int, int], ...]
    """Per patch on a heightfield: node index bounds (i0, i1, j0, j1), inclusive."""


def build_surface(terrain: TerrainParams) -> Surface:
    """Returns the terrain's grid: node coordinates, levelled heightfield, patch node bounds."""
    nrow, ncol = terrain.shape
    cell = terrain.cell_m
    xs = terrain.x_range_m[0] + cell * np.arange(ncol)
    ys = terrain.y_range_m[0] + cell * np.arange(nrow)
    if not terrain.is_heightfield:
        return Surface(xs, ys, None, ())
    z = terrain.ground.base_heights(xs, ys)
    near = (xs[None, :] ** 2 + ys[:, None] ** 2) <= terrain.origin_radius_m**2
    if np.any(near):
        z = z - z[near].mean()
    else:  # radius below the cell: use the node nearest to the origin
        z = z - z[int(np.argmin(np.abs(ys))), int(np.argmin(np.abs(xs)))]
    patch_nodes = []
    for patch in terrain.patches:
        j0, j1 = _snap(patch.center_xy_m[0], patch.length_m, terrain.x_range_m[0], cell, ncol)
        i0, i1 = _snap(patch.center_xy_m[1], patch.width_m, terrain.y_range_m[0], cell, nrow)
        patch_nodes.append((i0, i1, j0, j1))
    z.flags.writeable = False
    return Surface(xs, ys, z, tuple(patch_nodes))


def _snap(center: float, size: float, origin: float, cell: float, n: int) -> tuple[int, int]:
    """Node index bounds of [center - size/2, center + size/2] snapped to the grid (>= 1 cell)."""
    lo = int(np.clip(round((center - size / 2 - origin) / cell), 0, n - 1))
    hi = int(np.clip(round((center + size / 2 - origin) / cell), 0, n - 1))
    if hi <= lo:
        hi = min(lo + 1, n - 1)
        lo = hi - 1
    return lo, hi


def interp_triangles(surface: Surface, cell: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Returns the piecewise-linear height on MuJoCo's triangulation; NaN outside the grid, m."""
    z = surface.nominal
    assert z is not None
    nrow, ncol = z.shape
    fx = (x - surface.xs[0]) / cell
    fy = (y - surface.ys[0]) / cell
    eps = 1e-9
    outside = (fx < -eps) | (fx > ncol - 1 + eps) | (fy < -eps) | (fy > nrow - 1 + eps)
    j = np.clip(np.floor(fx).astype(int), 0, ncol - 2)
    i = np.clip(np.floor(fy).astype(int), 0, nrow - 2)
    u, v = fx - j, fy - i
    h00, h10 = z[i, j], z[i, j + 1]
    h01, h11 = z[i + 1, j], z[i + 1, j + 1]
    # MuJoCo splits each cell along the diagonal (i, j)-(i+1, j+1) (checked with mj_ray).
    lower = h00 + (h10 - h00) * u + (h11 - h10) * v
    upper = h00 + (h11 - h01) * u + (h01 - h00) * v
    out = np.where(u >= v, lower, upper)
    return np.where(outside, np.nan, out)


def set_contact(geom: Any, terrain: TerrainParams, mu: float) -> None:
    """Gives a terrain geom the terrain's contact settings and friction coefficient ``mu``."""
    geom.contype = terrain.contype
    geom.conaffinity = terrain.conaffinity
    geom.condim = terrain.condim
    geom.priority = terrain.priority
    geom.friction = [mu, terrain.torsional_friction_m, terrain.rolling_friction_m]
    geom.solref = list(terrain.solref)


def yaw_quat(yaw: float) -> list[float]:
    """Returns the quaternion (w, x, y, z) of a rotation by ``yaw`` about world z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def add_hfield(
    spec: mujoco.MjSpec,
    terrain: TerrainParams,
    name: str,
    heights: np.ndarray,
    x0: float,
    y0: float,
) -> Any:
    """Adds heightfield asset ``<name>_hfield`` and geom ``name`` with node (0, 0) at (x0, y0).

    MuJoCo normalises the data to [0, 1] itself, so the data is (z - z_min) / (z_max - z_min),
    the elevation z_max - z_min and the geom sits at z = z_min.
    """
    nrow, ncol = heights.shape
    zmin, zmax = float(heights.min()), float(heights.max())
    elevation = zmax - zmin
    if elevation > _HEIGHT_EPS_M:
        data = (heights - zmin) / elevation
    else:  # MuJoCo needs elevation > 0; all-zero data stays at the geom's z
        data = np.zeros_like(heights)
        elevation = terrain.cell_m
    rx = (ncol - 1) * terrain.cell_m / 2
    ry = (nrow - 1) * terrain.cell_m / 2
    spec.add_hfield(
        name=f"{name}_hfield",
        size=[rx, ry, elevation, terrain.hfield_base_m],
        nrow=nrow,
        ncol=ncol,
        # a list: the binding copies a list's floats faster than an array's (3.5 -> 2 ms on ISO
        # C's 47,241 heights); the same float32 values either way
        userdata=data.astype(np.float32).ravel().tolist(),
    )
    return spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=f"{name}_hfield",
        pos=[x0 + rx, y0 + ry, zmin],
    )

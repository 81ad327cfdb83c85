"""Friction patches (split-mu) on any terrain kind: their geoms, their tops, bands along a path.

On plane ground a patch is a thin box whose top is ``patch_lift_m`` above the plane; on
heightfield ground it is a heightfield of the same nodes ``patch_lift_m`` higher (the ground is
pocketed under it by the heightfield kinds). docs/terrain.md, "Friction patches", says why.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.terrain.features import Patch, to_local
from ssmr_mj.terrain.grid import add_hfield, set_contact, yaw_quat

if TYPE_CHECKING:
    from ssmr_mj.terrain.params import TerrainParams


def add_patches(spec: mujoco.MjSpec, terrain: TerrainParams) -> None:
    """Adds geoms ``patch_<i>`` (heightfield patches: asset ``patch_<i>_hfield``) to ``spec``."""
    surface = terrain._surface
    for index, patch in enumerate(terrain.patches):
        if terrain.is_heightfield:
            assert surface.nominal is not None
            i0, i1, j0, j1 = surface.patch_nodes[index]
            heights = surface.nominal[i0 : i1 + 1, j0 : j1 + 1] + terrain.patch_lift_m
            geom = add_hfield(
                spec, terrain, f"patch_{index}", heights, surface.xs[j0], surface.ys[i0]
            )
        else:
            half_t = terrain.patch_thickness_m / 2
            geom = spec.worldbody.add_geom(
                name=f"patch_{index}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[patch.center_xy_m[0], patch.center_xy_m[1], terrain.patch_lift_m - half_t],
                size=[patch.length_m / 2, patch.width_m / 2, half_t],
                quat=yaw_quat(patch.yaw_rad),
            )
        shade = min(patch.friction_mu / max(terrain.friction_mu, 1e-9), 1.0)
        geom.rgba = [0.2, 0.35 + 0.3 * shade, 0.8, 1.0]
        set_contact(geom, terrain, patch.friction_mu)


def with_patches(
    terrain: TerrainParams, ground: np.ndarray, top: np.ndarray, x: np.ndarray, y: np.ndarray
) -> np.ndarray:
    """Returns ``top`` raised to each patch's top (``ground`` + lift) where the patch is, m."""
    surface = terrain._surface
    for index, patch in enumerate(terrain.patches):
        if terrain.is_heightfield:
            i0, i1, j0, j1 = surface.patch_nodes[index]
            tol = 1e-9
            inside = (
                (x >= surface.xs[j0] - tol)
                & (x <= surface.xs[j1] + tol)
                & (y >= surface.ys[i0] - tol)
                & (y <= surface.ys[i1] + tol)
            )
        else:
            u, v = to_local(x, y, patch.center_xy_m, patch.yaw_rad)
            inside = (np.abs(u) <= patch.length_m / 2) & (np.abs(v) <= patch.width_m / 2)
        top = np.where(inside, np.maximum(top, ground + terrain.patch_lift_m), top)
    return top


def patches_along_path(
    points_xy: np.ndarray,
    *,
    friction_mu: float,
    width_m: float,
    side: str = "right",
    max_turn_rad: float = 0.1,
    max_segment_m: float = 1.0,
) -> tuple[Patch, ...]:
    """Returns rectangles covering a band beside a path (for split-mu along a curved path).

    The path is cut into chords turning at most ``max_turn_rad`` and at most ``max_segment_m``
    long; each chord gets a rectangle from the path out to ``width_m`` on ``side``. At a vertex
    turning by d_theta each rectangle is lengthened by width tan(d_theta / 2), which closes the
    wedge gap on the outside of the turn out to ``width_m``; neighbours then overlap slightly
    (same friction, so the friction limit is unchanged) and reach at most
    ~width d_theta^2 / 2 across the path.

    Args:
        points_xy: (N, 2) densely sampled path points, m, in driving order.
        friction_mu: friction coefficient of the band.
        width_m: band width beside the path, m.
        side: "right" or "left" of the driving direction.
        max_turn_rad: largest heading change within one chord, rad.
        max_segment_m: longest chord, m.
    """
    if side not in ("left", "right"):
        raise ConfigError(f"patches_along_path.side: must be left or right, got {side!r}")
    pts = np.asarray(points_xy, dtype=float)
    steps = np.diff(pts, axis=0)
    heading = np.unwrap(np.arctan2(steps[:, 1], steps[:, 0]))
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(steps[:, 0], steps[:, 1]))])
    breaks = [0]
    for n in range(1, len(pts)):
        last = breaks[-1]
        turned = np.ptp(heading[last:n]) if n > last else 0.0
        if arc[n] - arc[last] >= max_segment_m or turned >= max_turn_rad:
            breaks.append(n)
    if breaks[-1] != len(pts) - 1:
        breaks.append(len(pts) - 1)
    chords = [pts[b] - pts[a] for a, b in zip(breaks[:-1], breaks[1:], strict=True)]
    yaws = np.unwrap([math.atan2(c[1], c[0]) for c in chords])
    sign = -1.0 if side == "right" else 1.0
    patches = []
    for n, (a, chord) in enumerate(zip(breaks[:-1], chords, strict=True)):
        turn_in = abs(yaws[n] - yaws[n - 1]) if n > 0 else 0.0
        turn_out = abs(yaws[n + 1] - yaws[n]) if n + 1 < len(chords) else 0.0
        ext_in = width_m * math.tan(turn_in / 2)
        ext_out = width_m * math.tan(turn_out / 2)
        length = float(np.hypot(*chord))
        yaw = float(yaws[n])
        along = np.array([math.cos(yaw), math.sin(yaw)])
        left = np.array([-math.sin(yaw), math.cos(yaw)])
        mid = pts[a] + along * (length + ext_out - ext_in) / 2 + left * sign * width_m / 2
        patches.append(
            Patch(
                center_xy_m=(float(mid[0]), float(mid[1])),
                length_m=length + ext_in + ext_out,
                width_m=width_m,
                yaw_rad=yaw,
                friction_mu=friction_mu,
            )
        )
    return tuple(patches)

"""Terrain kind ``steps``: the plane z = 0 with bumps and steps (``Bump``) standing on it."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.terrain.grid import set_contact, yaw_quat
from ssmr_mj.terrain.kind import PlaneKind

BUMP_SINK_M = 0.01
"""How far a bump geom reaches below the plane, m (hides its bottom edge; no physical meaning)."""


class StepsGround(PlaneKind):
    """A plane with ``terrain.bumps``: geoms ``bump_<i>`` (boxes or cylinder humps)."""

    name = "steps"
    features = ("bumps",)

    def validate(self, where: str) -> None:
        """Requires at least one bump."""
        if not self.terrain.bumps:
            raise ConfigError(f"{where}.bumps: kind 'steps' needs at least one bump")

    def build(self, spec: mujoco.MjSpec) -> None:
        """Adds the plane, then ``bump_<i>`` carrying the ground's friction."""
        super().build(spec)
        terrain = self.terrain
        for index, bump in enumerate(terrain.bumps):
            cx, cy = bump.center_xy_m
            if bump.shape == "box":
                half_h = (bump.height_m + BUMP_SINK_M) / 2
                geom = spec.worldbody.add_geom(
                    name=f"bump_{index}",
                    type=mujoco.mjtGeom.mjGEOM_BOX,
                    pos=[cx, cy, bump.height_m - half_h],
                    size=[bump.length_m / 2, bump.width_m / 2, half_h],
                    quat=yaw_quat(bump.yaw_rad),
                )
            else:
                c, s = math.cos(bump.yaw_rad), math.sin(bump.yaw_rad)
                # geom x: the chord direction; geom z (the cylinder's axis): local y; y = z x x.
                rot = np.array([[c, 0.0, -s], [s, 0.0, c], [0.0, -1.0, 0.0]])
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, rot.ravel())
                radius = bump.hump_radius_m
                geom = spec.worldbody.add_geom(
                    name=f"bump_{index}",
                    type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    pos=[cx, cy, bump.height_m - radius],
                    size=[radius, bump.width_m / 2, 0.0],
                    quat=quat.tolist(),
                )
            geom.rgba = [0.8, 0.5, 0.2, 1.0]
            set_contact(geom, terrain, terrain.friction_mu)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Returns the plane or the highest bump top over (x, y), m."""
        top = super().height(x, y)
        for bump in self.terrain.bumps:
            top = np.maximum(top, bump.top(x, y))
        return top

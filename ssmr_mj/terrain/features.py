"""The features laid on a terrain: bumps and steps, a ramp, friction patches; their geometry.

Each feature is a frozen dataclass whose fields carry their bounds (``terrain_fields``) and
answers where its top is (``top``/``height``). How they enter the MjSpec is in the terrain kinds
(bumps: ``kinds.steps``, ramp: ``kinds.ramp``) and ``patches``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ssmr_mj.terrain.fields import bounded, check_fields

BUMP_SHAPES = ("box", "cylinder")
"""Allowed values of ``Bump.shape``."""


def rect_corners(
    center: tuple[float, float], length: float, width: float, yaw: float
) -> np.ndarray:
    """Returns the (4, 2) corners of a ``length`` x ``width`` rectangle at ``yaw``, m."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) * (length / 2, width / 2)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(center)


def to_local(
    x: np.ndarray, y: np.ndarray, center: tuple[float, float], yaw: float
) -> tuple[np.ndarray, np.ndarray]:
    """Returns world (x, y) in the frame at ``center`` whose x axis is at ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = x - center[0], y - center[1]
    return c * dx + s * dy, -s * dx + c * dy


@dataclass(frozen=True)
class Bump:
    """One bump or step on a ``steps`` terrain, standing on the plane z = 0.

    The bump's local frame has its x axis at ``yaw_rad`` from world x: drive along local x to
    cross it. Bumps carry the ground's friction.
    """

    shape: str = bounded("box", choices=BUMP_SHAPES)
    """"box": a flat-topped block with vertical faces (a step up, a plateau, a step down).
    "cylinder": a road hump whose cross-section along local x is a circular segment (a lying
    cylinder, axis along local y, cut by the ground)."""
    center_xy_m: tuple[float, float] = (0.0, 0.0)
    """Centre of the bump's footprint, world (x, y), m."""
    length_m: float = bounded(0.5, gt=0)
    """Footprint length along local x (box length, or the hump's chord), m."""
    width_m: float = bounded(0.5, gt=0)
    """Footprint width along local y (the hump's axis length), m."""
    height_m: float = bounded(0.05, gt=0)
    """Height of the top above the plane, m."""
    yaw_rad: float = 0.0
    """Rotation of the local x axis from world x, counter-clockwise, rad."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field)."""
        check_fields(self, "bump")

    @property
    def hump_radius_m(self) -> float:
        """Radius of a cylinder hump's profile, (h^2 + (length/2)^2) / (2 h), m."""
        half = self.length_m / 2
        return (self.height_m**2 + half**2) / (2 * self.height_m)

    def corners(self) -> np.ndarray:
        """Returns the (4, 2) corners of the footprint, m."""
        return rect_corners(self.center_xy_m, self.length_m, self.width_m, self.yaw_rad)

    def top(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Returns the height of the bump's top over (x, y); -inf outside its footprint, m."""
        u, v = to_local(x, y, self.center_xy_m, self.yaw_rad)
        inside = (np.abs(u) <= self.length_m / 2) & (np.abs(v) <= self.width_m / 2)
        if self.shape == "box":
            top = np.full(np.shape(u), self.height_m)
        else:
            radius = self.hump_radius_m
            z_axis = self.height_m - radius
            top = z_axis + np.sqrt(np.maximum(radius**2 - u**2, 0.0))
        return np.where(inside, top, -np.inf)


@dataclass(frozen=True)
class Ramp:
    """An inclined region on a ``ramp`` terrain: up at ``slope``, a plateau, down again.

    Along the uphill direction u (from the foot line) the height is slope * u for
    0 <= u <= run, slope * run on the plateau, then falls back at the same slope; across (v) the
    plateau is ``width_m`` wide and the sides fall at the same slope, so the region is a
    truncated pyramid with no vertical faces (a heightfield cannot hold a cliff).
    """

    foot_xy_m: tuple[float, float] = (0.0, 0.0)
    """Centre of the foot line where the climb starts, world (x, y), m."""
    heading_rad: float = 0.0
    """Uphill direction, counter-clockwise from world x, rad."""
    slope: float = bounded(0.1, gt=0, le=1)
    """Rise per horizontal run (tan of the incline angle), dimensionless, in (0, 1]."""
    run_m: float = bounded(1.5, gt=0)
    """Horizontal length of the climb (and of the descent), m."""
    plateau_m: float = bounded(1.0, ge=0)
    """Length of the flat top along the uphill direction, m (0: a ridge)."""
    width_m: float = bounded(2.0, gt=0)
    """Width of the flat top across the uphill direction, m."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field)."""
        check_fields(self, "ramp")

    @property
    def height_m(self) -> float:
        """Height of the plateau above the surrounding ground, m."""
        return self.slope * self.run_m

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Returns the ramp's height above the surrounding ground at (x, y), m (>= 0)."""
        u, v = to_local(x, y, self.foot_xy_m, self.heading_rad)
        length = 2 * self.run_m + self.plateau_m
        along = self.slope * np.minimum(u, length - u)
        across = self.height_m - self.slope * np.maximum(np.abs(v) - self.width_m / 2, 0.0)
        return np.clip(np.minimum(np.minimum(along, across), self.height_m), 0.0, None)


@dataclass(frozen=True)
class Patch:
    """A rectangle of another friction, laid on the ground (split-mu).

    Its top follows the local ground ``TerrainParams.patch_lift_m`` higher (docs/terrain.md).
    On heightfield ground (kinds iso and ramp) a patch must be axis-aligned (yaw 0) and its edges
    are snapped to the nearest grid nodes.
    """

    center_xy_m: tuple[float, float] = (0.0, 0.0)
    """Centre of the rectangle, world (x, y), m."""
    length_m: float = bounded(1.0, gt=0)
    """Extent along the patch's local x axis, m."""
    width_m: float = bounded(1.0, gt=0)
    """Extent along the patch's local y axis, m."""
    yaw_rad: float = 0.0
    """Rotation of the local x axis from world x, counter-clockwise, rad."""
    friction_mu: float = bounded(0.3, gt=0)
    """Sliding friction coefficient of the patch, dimensionless."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field)."""
        check_fields(self, "patch")

    def corners(self) -> np.ndarray:
        """Returns the (4, 2) corners of the rectangle, m."""
        return rect_corners(self.center_xy_m, self.length_m, self.width_m, self.yaw_rad)

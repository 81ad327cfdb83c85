"""Terrain arenas built from parameters: flat, ISO 8608 rough ground, steps/bumps, ramps, patches.

A ``TerrainParams`` describes one arena completely (the same parameters and seed give the same
heights, bit for bit). ``add_terrain`` puts it into an ``mujoco.MjSpec``; ``ground_height`` and
``height_grid`` give the surface to Python (robot placement, logging, plots).

| kind    | ground geom ``ground``                  | extras                               |
|---------|-----------------------------------------|--------------------------------------|
| flat    | plane at z = 0                          | patches: thin boxes                  |
| iso     | heightfield ``ground_hfield``           | patches: heightfields                |
| steps   | plane at z = 0                          | ``bump_<i>`` boxes / cylinder humps  |
| ramp    | heightfield ``ground_hfield``           | patches: heightfields                |

Friction patches (``patch_<i>``) combine with every kind. Every terrain geom carries the contact
settings (priority 1, condim, friction, solref) so that the tyres defer to it: a patch's friction
is what a wheel on it feels. How a patch avoids doubling the contact with the ground under it is
in docs/terrain.md ("Friction patches").

Grid convention (MuJoCo's): node (i, j) sits at (x_min + j cell, y_min + i cell); heightfield
row i runs along x at fixed y, and each cell is split into two triangles by the diagonal from
node (i, j) to node (i + 1, j + 1).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ssmr_mj import iso8608
from ssmr_mj.errors import ConfigError

KINDS = ("flat", "iso", "steps", "ramp")
"""Allowed values of ``TerrainParams.kind``."""

BUMP_SHAPES = ("box", "cylinder")
"""Allowed values of ``Bump.shape``."""

MIN_CELL_M = 0.005
"""Finest heightfield cell, m: below it even a small arena needs more grid nodes than allowed."""

BUMP_SINK_M = 0.01
"""How far a bump geom reaches below the plane, m (hides its bottom edge; no physical meaning)."""

_HEIGHT_EPS_M = 1e-9


# --------------------------------------------------------------------------------------------
# parameter dataclasses
# --------------------------------------------------------------------------------------------
def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_number(
    where: str, value: object, *, low: float | None = None, strict: bool = True
) -> float:
    """Returns ``value`` as a float or raises ConfigError naming ``where``."""
    if not _is_number(value) or not math.isfinite(float(value)):  # type: ignore[arg-type]
        raise ConfigError(f"{where}: must be a finite number, got {value!r}")
    number = float(value)  # type: ignore[arg-type]
    if low is not None:
        if strict and number <= low:
            raise ConfigError(f"{where}: must be > {low:g}, got {number:g}")
        if not strict and number < low:
            raise ConfigError(f"{where}: must be >= {low:g}, got {number:g}")
    return number


def _check_pair(where: str, value: object) -> tuple[float, float]:
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise ConfigError(f"{where}: must be a pair of numbers, got {value!r}")
    return (_check_number(f"{where}[0]", value[0]), _check_number(f"{where}[1]", value[1]))


def _check_int(where: str, value: object, allowed: tuple[int, ...] | None = None) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ConfigError(f"{where}: must be an integer, got {value!r}")
    if allowed is not None and value not in allowed:
        raise ConfigError(f"{where}: must be one of {list(allowed)}, got {value}")
    return value


def _from_mapping(cls: type, data: Mapping[str, Any], where: str) -> Any:
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: must be a table, got {data!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; allowed: {', '.join(names)}")
    try:
        return cls(**data)
    except ConfigError as err:
        # Feature classes name themselves ("patch.width_m"); say where in the terrain it was.
        prefix = cls.__name__.lower()
        message = str(err)
        if message.startswith(prefix + ".") and where != prefix:
            raise ConfigError(where + message[len(prefix) :]) from None
        raise


@dataclass(frozen=True)
class Bump:
    """One bump or step on a ``steps`` terrain, standing on the plane z = 0.

    The bump's local frame has its x axis at ``yaw_rad`` from world x: drive along local x to
    cross it. Bumps carry the ground's friction.
    """

    shape: str = "box"
    """"box": a flat-topped block with vertical faces (a step up, a plateau, a step down).
    "cylinder": a road hump whose cross-section along local x is a circular segment (a lying
    cylinder, axis along local y, cut by the ground)."""
    center_xy_m: tuple[float, float] = (0.0, 0.0)
    """Centre of the bump's footprint, world (x, y), m."""
    length_m: float = 0.5
    """Footprint length along local x (box length, or the hump's chord), m."""
    width_m: float = 0.5
    """Footprint width along local y (the hump's axis length), m."""
    height_m: float = 0.05
    """Height of the top above the plane, m."""
    yaw_rad: float = 0.0
    """Rotation of the local x axis from world x, counter-clockwise, rad."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field)."""
        self._validate("bump")

    def _validate(self, where: str) -> None:
        if self.shape not in BUMP_SHAPES:
            raise ConfigError(
                f"{where}.shape: must be one of {', '.join(BUMP_SHAPES)}, got {self.shape!r}"
            )
        object.__setattr__(
            self, "center_xy_m", _check_pair(f"{where}.center_xy_m", self.center_xy_m)
        )
        for name in ("length_m", "width_m", "height_m"):
            object.__setattr__(
                self, name, _check_number(f"{where}.{name}", getattr(self, name), low=0)
            )
        object.__setattr__(self, "yaw_rad", _check_number(f"{where}.yaw_rad", self.yaw_rad))

    @property
    def hump_radius_m(self) -> float:
        """Radius of a cylinder hump's profile, (h^2 + (length/2)^2) / (2 h), m."""
        half = self.length_m / 2
        return (self.height_m**2 + half**2) / (2 * self.height_m)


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
    slope: float = 0.1
    """Rise per horizontal run (tan of the incline angle), dimensionless, in (0, 1]."""
    run_m: float = 1.5
    """Horizontal length of the climb (and of the descent), m."""
    plateau_m: float = 1.0
    """Length of the flat top along the uphill direction, m (0: a ridge)."""
    width_m: float = 2.0
    """Width of the flat top across the uphill direction, m."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field)."""
        self._validate("ramp")

    def _validate(self, where: str) -> None:
        object.__setattr__(self, "foot_xy_m", _check_pair(f"{where}.foot_xy_m", self.foot_xy_m))
        object.__setattr__(
            self, "heading_rad", _check_number(f"{where}.heading_rad", self.heading_rad)
        )
        slope = _check_number(f"{where}.slope", self.slope, low=0)
        if slope > 1.0:
            raise ConfigError(f"{where}.slope: must be in (0, 1] (rise per run), got {slope:g}")
        object.__setattr__(self, "slope", slope)
        object.__setattr__(self, "run_m", _check_number(f"{where}.run_m", self.run_m, low=0))
        object.__setattr__(
            self,
            "plateau_m",
            _check_number(f"{where}.plateau_m", self.plateau_m, low=0, strict=False),
        )
        object.__setattr__(self, "width_m", _check_number(f"{where}.width_m", self.width_m, low=0))

    @property
    def height_m(self) -> float:
        """Height of the plateau above the surrounding ground, m."""
        return self.slope * self.run_m


@dataclass(frozen=True)
class Patch:
    """A rectangle of another friction, laid on the ground (split-mu).

    Its top follows the local ground ``TerrainParams.patch_lift_m`` higher (docs/terrain.md).
    On heightfield ground (kinds iso and ramp) a patch must be axis-aligned (yaw 0) and its edges
    are snapped to the nearest grid nodes.
    """

    center_xy_m: tuple[float, float] = (0.0, 0.0)
    """Centre of the rectangle, world (x, y), m."""
    length_m: float = 1.0
    """Extent along the patch's local x axis, m."""
    width_m: float = 1.0
    """Extent along the patch's local y axis, m."""
    yaw_rad: float = 0.0
    """Rotation of the local x axis from world x, counter-clockwise, rad."""
    friction_mu: float = 0.3
    """Sliding friction coefficient of the patch, dimensionless."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field)."""
        self._validate("patch")

    def _validate(self, where: str) -> None:
        object.__setattr__(
            self, "center_xy_m", _check_pair(f"{where}.center_xy_m", self.center_xy_m)
        )
        for name in ("length_m", "width_m", "friction_mu"):
            object.__setattr__(
                self, name, _check_number(f"{where}.{name}", getattr(self, name), low=0)
            )
        object.__setattr__(self, "yaw_rad", _check_number(f"{where}.yaw_rad", self.yaw_rad))


@dataclass(frozen=True)
class TerrainParams:
    """One terrain arena, completely: kind, extent, resolution, seed, features and contact.

    Frozen and validated on construction; ``to_dict``/``from_dict`` round-trip it through plain
    tables (TOML). The surface grid is computed on first use and kept on this instance only.
    """

    kind: str = "flat"
    """Base surface: "flat" (plane z = 0), "iso" (ISO 8608 rough heightfield), "steps" (plane
    with ``bumps``) or "ramp" (heightfield with ``ramp``)."""
    x_range_m: tuple[float, float] = (-3.0, 23.0)
    """Arena extent along world x, (min, max), m. Holds the S path (x to 20 m) with 3 m margin."""
    y_range_m: tuple[float, float] = (-4.0, 14.0)
    """Arena extent along world y, (min, max), m. Holds the S path (y to 11 m) and the
    figure-eight (y in [-2.5, 2.5]) with margin."""
    cell_m: float = 0.10
    """Grid spacing of the heightfield (and of ``height_grid``), m. Both extents must be whole
    multiples of it. 10 cm: the contact study (mjcf/README.md) found it ~30% faster than 5 cm
    with the same rolling ripple; a 0.3 m wheel bridges shorter wavelengths anyway."""
    seed: int = 0
    """Seed of the numpy Generator that draws the rough surface (kind iso), >= 0."""
    iso_class: str = "C"
    """ISO 8608 road class "A" .. "E" (kind iso)."""
    iso_max_wavelength_m: float | None = None
    """Longest wavelength kept in the rough surface, m; None: the arena's longer side."""
    iso_min_wavelength_m: float | None = None
    """Shortest wavelength kept, m, >= 2 cells; None: 2 cells (the grid's Nyquist limit)."""
    origin_radius_m: float = 0.5
    """Radius of the disc around (0, 0) whose mean heightfield height is set to 0, m, so a robot
    started at the origin stands at z ~ 0."""
    bumps: tuple[Bump, ...] = ()
    """Bumps and steps (kind steps only; at least one)."""
    ramp: Ramp | None = None
    """The inclined region (kind ramp only; required there)."""
    patches: tuple[Patch, ...] = ()
    """Friction patches, with any kind."""
    friction_mu: float = 0.6
    """Sliding friction coefficient f_k of the ground and the bumps (docs/model.md (8)), 1."""
    torsional_friction_m: float = 0.005
    """MuJoCo torsional friction of every terrain geom, m (used only with condim >= 4)."""
    rolling_friction_m: float = 0.0001
    """MuJoCo rolling friction of every terrain geom, m (used only with condim 6)."""
    contype: int = 0
    """contype bitmask of the terrain geoms (0: terrain geoms never collide with each other)."""
    conaffinity: int = 1
    """conaffinity bitmask of the terrain geoms (the tyres need contype bit 0)."""
    condim: int = 3
    """Contact dimensionality of the terrain geoms: 1, 3, 4 or 6."""
    priority: int = 1
    """Contact priority of the terrain geoms: above the tyres' (0), so the terrain's friction,
    condim and solref are used for a tyre contact."""
    solref: tuple[float, float] = (0.03, 1.0)
    """MuJoCo solref (time constant, s; damping ratio) of the terrain geoms. MuJoCo clamps the
    time constant below 2 timesteps. 0.03 s gives a wheel ~0.5 mm of static compression (a solid
    rubber tyre's ~85 kN/m) and halves the soft contact's sliding bounce (mjcf/README.md)."""
    patch_lift_m: float = 0.001
    """How far a patch's top lies above the ground under it, m (docs/terrain.md)."""
    patch_thickness_m: float = 0.01
    """Thickness of a patch box on plane ground, m (it reaches below the plane)."""
    patch_pocket_m: float = 0.02
    """On heightfield ground: how far the ground nodes strictly inside a patch are lowered, m,
    so that only the patch is reachable there (0: no pocket)."""
    hfield_base_m: float = 0.1
    """Depth of a heightfield's solid base below its lowest point, m (MuJoCo size[3])."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field and what is allowed)."""
        w = "terrain"
        if self.kind not in KINDS:
            raise ConfigError(f"{w}.kind: must be one of {', '.join(KINDS)}, got {self.kind!r}")
        set_ = functools.partial(object.__setattr__, self)
        for name in ("x_range_m", "y_range_m"):
            low, high = _check_pair(f"{w}.{name}", getattr(self, name))
            if high <= low:
                raise ConfigError(
                    f"{w}.{name}: must be (min, max) with max > min, got {(low, high)}"
                )
            if not low < 0.0 < high:
                raise ConfigError(
                    f"{w}.{name}: the arena must contain the origin, got {(low, high)}"
                )
            set_(name, (low, high))
        cell = _check_number(f"{w}.cell_m", self.cell_m, low=0)
        if cell < MIN_CELL_M:
            raise ConfigError(f"{w}.cell_m: must be >= {MIN_CELL_M} m, got {cell:g}")
        set_("cell_m", cell)
        for name in ("x_range_m", "y_range_m"):
            low, high = getattr(self, name)
            cells = (high - low) / cell
            if abs(cells - round(cells)) > 1e-6 * max(1.0, cells) or round(cells) < 2:
                raise ConfigError(
                    f"{w}.{name}: length {high - low:g} m must be a whole multiple (>= 2) of "
                    f"{w}.cell_m = {cell:g} m"
                )
        nodes = (round((self.x_range_m[1] - self.x_range_m[0]) / cell) + 1) * (
            round((self.y_range_m[1] - self.y_range_m[0]) / cell) + 1
        )
        if nodes > 1 << 23:
            raise ConfigError(f"{w}.cell_m: {nodes} grid nodes is too many (at most {1 << 23})")
        seed = _check_int(f"{w}.seed", self.seed)
        if seed < 0:
            raise ConfigError(f"{w}.seed: must be >= 0, got {seed}")
        if self.iso_class not in iso8608.ISO8608_CLASSES:
            allowed = ", ".join(iso8608.ISO8608_CLASSES)
            raise ConfigError(f"{w}.iso_class: must be one of {allowed}, got {self.iso_class!r}")
        for name in ("iso_max_wavelength_m", "iso_min_wavelength_m"):
            if getattr(self, name) is not None:
                set_(name, _check_number(f"{w}.{name}", getattr(self, name), low=0))
        if self.iso_short_wavelength_m < 2 * cell * (1 - 1e-9):
            raise ConfigError(
                f"{w}.iso_min_wavelength_m: must be >= 2 cells = {2 * cell:g} m (Nyquist), "
                f"got {self.iso_short_wavelength_m:g}"
            )
        if self.iso_long_wavelength_m <= self.iso_short_wavelength_m:
            raise ConfigError(
                f"{w}.iso_max_wavelength_m: must be > the shortest wavelength "
                f"{self.iso_short_wavelength_m:g} m, got {self.iso_long_wavelength_m:g}"
            )
        set_("origin_radius_m", _check_number(f"{w}.origin_radius_m", self.origin_radius_m, low=0))

        bumps = self.bumps if isinstance(self.bumps, tuple | list) else None
        if bumps is None:
            raise ConfigError(f"{w}.bumps: must be a list of bumps, got {self.bumps!r}")
        bumps = tuple(_from_mapping(Bump, b, f"{w}.bumps[{i}]") for i, b in enumerate(bumps))
        set_("bumps", bumps)
        if self.kind == "steps" and not bumps:
            raise ConfigError(f"{w}.bumps: kind 'steps' needs at least one bump")
        if self.kind != "steps" and bumps:
            raise ConfigError(f"{w}.bumps: only kind 'steps' has bumps (kind is {self.kind!r})")
        if self.ramp is not None:
            set_("ramp", _from_mapping(Ramp, self.ramp, f"{w}.ramp"))
        if self.kind == "ramp" and self.ramp is None:
            raise ConfigError(f"{w}.ramp: kind 'ramp' needs a ramp")
        if self.kind != "ramp" and self.ramp is not None:
            raise ConfigError(f"{w}.ramp: only kind 'ramp' has a ramp (kind is {self.kind!r})")
        patches = self.patches if isinstance(self.patches, tuple | list) else None
        if patches is None:
            raise ConfigError(f"{w}.patches: must be a list of patches, got {self.patches!r}")
        patches = tuple(_from_mapping(Patch, p, f"{w}.patches[{i}]") for i, p in enumerate(patches))
        set_("patches", patches)
        for i, patch in enumerate(patches):
            if self.is_heightfield and patch.yaw_rad != 0.0:
                raise ConfigError(
                    f"{w}.patches[{i}].yaw_rad: must be 0 on heightfield ground "
                    f"(kind {self.kind!r}), got {patch.yaw_rad:g}"
                )
            corners = _rect_corners(patch.center_xy_m, patch.length_m, patch.width_m, patch.yaw_rad)
            if not self._inside_arena(corners):
                raise ConfigError(f"{w}.patches[{i}]: must lie inside the arena")
        for i, bump in enumerate(bumps):
            corners = _rect_corners(bump.center_xy_m, bump.length_m, bump.width_m, bump.yaw_rad)
            if not self._inside_arena(corners):
                raise ConfigError(f"{w}.bumps[{i}]: must lie inside the arena")

        set_("friction_mu", _check_number(f"{w}.friction_mu", self.friction_mu, low=0))
        for name in ("torsional_friction_m", "rolling_friction_m", "patch_pocket_m"):
            set_(name, _check_number(f"{w}.{name}", getattr(self, name), low=0, strict=False))
        for name in ("patch_lift_m", "patch_thickness_m", "hfield_base_m"):
            set_(name, _check_number(f"{w}.{name}", getattr(self, name), low=0))
        if self.patch_thickness_m <= self.patch_lift_m:
            raise ConfigError(f"{w}.patch_thickness_m: must be > {w}.patch_lift_m")
        _check_int(f"{w}.contype", self.contype)
        _check_int(f"{w}.conaffinity", self.conaffinity)
        _check_int(f"{w}.condim", self.condim, (1, 3, 4, 6))
        _check_int(f"{w}.priority", self.priority)
        solref = _check_pair(f"{w}.solref", self.solref)
        if solref[0] <= 0 or solref[1] <= 0:
            raise ConfigError(
                f"{w}.solref: must be (time constant > 0 s, damping ratio > 0), got {solref}"
            )
        set_("solref", solref)

    # --- derived ---------------------------------------------------------------------------
    @property
    def is_heightfield(self) -> bool:
        """True when the ground is a heightfield (kinds iso and ramp), False for a plane."""
        return self.kind in ("iso", "ramp")

    @property
    def shape(self) -> tuple[int, int]:
        """Grid nodes (nrow along y, ncol along x)."""
        nrow = round((self.y_range_m[1] - self.y_range_m[0]) / self.cell_m) + 1
        ncol = round((self.x_range_m[1] - self.x_range_m[0]) / self.cell_m) + 1
        return nrow, ncol

    @property
    def iso_long_wavelength_m(self) -> float:
        """Longest wavelength of the rough surface actually used, m."""
        if self.iso_max_wavelength_m is not None:
            return self.iso_max_wavelength_m
        return max(self.x_range_m[1] - self.x_range_m[0], self.y_range_m[1] - self.y_range_m[0])

    @property
    def iso_short_wavelength_m(self) -> float:
        """Shortest wavelength of the rough surface actually used, m."""
        if self.iso_min_wavelength_m is not None:
            return self.iso_min_wavelength_m
        return 2.0 * self.cell_m

    def _inside_arena(self, points: np.ndarray) -> bool:
        tol = 1e-9
        return bool(
            np.all(points[:, 0] >= self.x_range_m[0] - tol)
            and np.all(points[:, 0] <= self.x_range_m[1] + tol)
            and np.all(points[:, 1] >= self.y_range_m[0] - tol)
            and np.all(points[:, 1] <= self.y_range_m[1] + tol)
        )

    @functools.cached_property
    def _surface(self) -> _Surface:
        # cached_property writes the instance __dict__ directly, so this works on a frozen
        # dataclass; the cache lives and dies with this instance (nothing global).
        return _build_surface(self)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_surface", None)  # recomputed on demand; keeps pickles small
        return state

    # --- tables ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Returns the parameters as plain tables (lists for tuples; None fields left out)."""

        def plain(value: Any) -> Any:
            if dataclasses.is_dataclass(value):
                return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
            if isinstance(value, tuple | list):
                return [plain(v) for v in value]
            return value

        out = plain(self)
        return {k: v for k, v in out.items() if v is not None}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TerrainParams:
        """Builds parameters from plain tables (the inverse of ``to_dict``), validated.

        Raises:
            ConfigError: on an unknown or bad field, naming it.
        """
        return _from_mapping(cls, data, "terrain")

    def replace(self, **changes: Any) -> TerrainParams:
        """Returns a copy with ``changes`` applied (validated again, with a fresh surface)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ConfigError(
                f"terrain: unknown field(s) {unknown}; allowed: {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------
def _rect_corners(
    center: tuple[float, float], length: float, width: float, yaw: float
) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) * (length / 2, width / 2)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(center)


def _to_local(
    x: np.ndarray, y: np.ndarray, center: tuple[float, float], yaw: float
) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = x - center[0], y - center[1]
    return c * dx + s * dy, -s * dx + c * dy


def _bump_top(bump: Bump, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of the bump's top over (x, y); -inf outside its footprint, m."""
    u, v = _to_local(x, y, bump.center_xy_m, bump.yaw_rad)
    half_l, half_w = bump.length_m / 2, bump.width_m / 2
    inside = (np.abs(u) <= half_l) & (np.abs(v) <= half_w)
    if bump.shape == "box":
        top = np.full(np.shape(u), bump.height_m)
    else:
        radius = bump.hump_radius_m
        z_axis = bump.height_m - radius
        top = z_axis + np.sqrt(np.maximum(radius**2 - u**2, 0.0))
    return np.where(inside, top, -np.inf)


def _ramp_height(ramp: Ramp, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    u, v = _to_local(x, y, ramp.foot_xy_m, ramp.heading_rad)
    length = 2 * ramp.run_m + ramp.plateau_m
    along = ramp.slope * np.minimum(u, length - u)
    across = ramp.height_m - ramp.slope * np.maximum(np.abs(v) - ramp.width_m / 2, 0.0)
    return np.clip(np.minimum(np.minimum(along, across), ramp.height_m), 0.0, None)


@dataclass(frozen=True)
class _Surface:
    """The computed grid of one terrain (internal)."""

    xs: np.ndarray
    """(ncol,) node x, m."""
    ys: np.ndarray
    """(nrow,) node y, m."""
    nominal: np.ndarray | None
    """(nrow, ncol) heightfield ground heights, m (no pockets, no patches); None for a plane."""
    patch_nodes: tuple[tuple[int, int, int, int], ...]
    """Per patch on a heightfield: node index bounds (i0, i1, j0, j1), inclusive."""


def _build_surface(terrain: TerrainParams) -> _Surface:
    nrow, ncol = terrain.shape
    cell = terrain.cell_m
    xs = terrain.x_range_m[0] + cell * np.arange(ncol)
    ys = terrain.y_range_m[0] + cell * np.arange(nrow)
    if not terrain.is_heightfield:
        return _Surface(xs, ys, None, ())
    if terrain.kind == "iso":
        rng = np.random.default_rng(terrain.seed)
        periodic = iso8608.synthesize_surface(
            terrain.iso_class,
            shape=(nrow - 1, ncol - 1),
            cell_m=cell,
            rng=rng,
            k_min_cpm=1.0 / terrain.iso_long_wavelength_m,
            k_max_cpm=1.0 / terrain.iso_short_wavelength_m,
        )
        # The synthesis is periodic: the last row/column repeats the first, so every node is
        # covered and the edges join up.
        z = np.pad(periodic, ((0, 1), (0, 1)), mode="wrap")
    else:
        assert terrain.ramp is not None
        gx, gy = np.meshgrid(xs, ys)
        z = _ramp_height(terrain.ramp, gx, gy)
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
    return _Surface(xs, ys, z, tuple(patch_nodes))


def _snap(center: float, size: float, origin: float, cell: float, n: int) -> tuple[int, int]:
    """Node index bounds of [center - size/2, center + size/2] snapped to the grid (>= 1 cell)."""
    lo = int(np.clip(round((center - size / 2 - origin) / cell), 0, n - 1))
    hi = int(np.clip(round((center + size / 2 - origin) / cell), 0, n - 1))
    if hi <= lo:
        hi = min(lo + 1, n - 1)
        lo = hi - 1
    return lo, hi


def _interp_triangles(surface: _Surface, cell: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Piecewise-linear height on MuJoCo's triangulation; NaN outside the grid, m."""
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


def _heights(terrain: TerrainParams, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    surface = terrain._surface
    if terrain.is_heightfield:
        ground = _interp_triangles(surface, terrain.cell_m, x, y)
    else:
        ground = np.zeros(np.broadcast(x, y).shape)
    top = ground
    for bump in terrain.bumps:
        top = np.maximum(top, _bump_top(bump, x, y))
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
            u, v = _to_local(x, y, patch.center_xy_m, patch.yaw_rad)
            inside = (np.abs(u) <= patch.length_m / 2) & (np.abs(v) <= patch.width_m / 2)
        top = np.where(inside, np.maximum(top, ground + terrain.patch_lift_m), top)
    return top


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
    xa = np.asarray(x, dtype=float)
    ya = np.asarray(y, dtype=float)
    z = _heights(terrain, xa, ya)
    if z.ndim == 0:
        return float(z)
    return z


def height_grid(terrain: TerrainParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns the top surface on the terrain's grid, for logging and plotting.

    Returns:
        xs (ncol,) m, ys (nrow,) m and z (nrow, ncol) m with z[i, j] the height at
        (xs[j], ys[i]); on a heightfield these are exactly its nodes.
    """
    surface = terrain._surface
    gx, gy = np.meshgrid(surface.xs, surface.ys)
    return surface.xs.copy(), surface.ys.copy(), _heights(terrain, gx, gy)


# --------------------------------------------------------------------------------------------
# MjSpec
# --------------------------------------------------------------------------------------------
def _set_contact(geom: Any, terrain: TerrainParams, mu: float) -> None:
    geom.contype = terrain.contype
    geom.conaffinity = terrain.conaffinity
    geom.condim = terrain.condim
    geom.priority = terrain.priority
    geom.friction = [mu, terrain.torsional_friction_m, terrain.rolling_friction_m]
    geom.solref = list(terrain.solref)


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def _add_hfield(
    spec: mujoco.MjSpec,
    terrain: TerrainParams,
    name: str,
    heights: np.ndarray,
    x0: float,
    y0: float,
) -> Any:
    """Adds heightfield asset ``<name>_hfield`` and geom ``name`` with node (0, 0) at (x0, y0)."""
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
        userdata=data.astype(np.float32).ravel(),
    )
    return spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=f"{name}_hfield",
        pos=[x0 + rx, y0 + ry, zmin],
    )


def add_terrain(spec: mujoco.MjSpec, terrain: TerrainParams) -> None:
    """Adds the terrain to ``spec``: ground, bumps and patches in the worldbody, hfield assets.

    Names: geom ``ground`` (plane or heightfield, asset ``ground_hfield``), geoms ``bump_<i>``,
    geoms ``patch_<i>`` (heightfield patches use asset ``patch_<i>_hfield``). Every geom gets the
    terrain's contact settings; a patch gets its own friction coefficient.

    Args:
        spec: the model being built (modified in place).
        terrain: the terrain to add.
    """
    surface = terrain._surface
    x0, x1 = terrain.x_range_m
    y0, y1 = terrain.y_range_m
    if terrain.is_heightfield:
        assert surface.nominal is not None
        ground_z = np.array(surface.nominal)
        if terrain.patch_pocket_m > 0:
            for i0, i1, j0, j1 in surface.patch_nodes:
                ground_z[i0 + 1 : i1, j0 + 1 : j1] -= terrain.patch_pocket_m
        ground = _add_hfield(spec, terrain, "ground", ground_z, x0, y0)
    else:
        ground = spec.worldbody.add_geom(
            name="ground",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0],
            size=[(x1 - x0) / 2, (y1 - y0) / 2, 0.5],  # collision is infinite; size is visual
        )
    ground.rgba = [0.55, 0.55, 0.5, 1.0]
    if not terrain.is_heightfield:
        # A 1 m checker makes motion visible in videos and viewers (a plain plane does not).
        spec.add_texture(
            name="ground_grid",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            width=256,
            height=256,
            rgb1=[0.58, 0.58, 0.54],
            rgb2=[0.48, 0.48, 0.45],
        )
        grid = spec.add_material(name="ground_grid", texrepeat=[0.5, 0.5], texuniform=True)
        grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground_grid"
        ground.material = "ground_grid"
        ground.rgba = [1.0, 1.0, 1.0, 1.0]
    _set_contact(ground, terrain, terrain.friction_mu)

    for index, bump in enumerate(terrain.bumps):
        cx, cy = bump.center_xy_m
        if bump.shape == "box":
            half_h = (bump.height_m + BUMP_SINK_M) / 2
            geom = spec.worldbody.add_geom(
                name=f"bump_{index}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[cx, cy, bump.height_m - half_h],
                size=[bump.length_m / 2, bump.width_m / 2, half_h],
                quat=_yaw_quat(bump.yaw_rad),
            )
        else:
            c, s = math.cos(bump.yaw_rad), math.sin(bump.yaw_rad)
            # geom x: the chord direction; geom z (the cylinder's axis): local y; y = z cross x.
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
        _set_contact(geom, terrain, terrain.friction_mu)

    for index, patch in enumerate(terrain.patches):
        if terrain.is_heightfield:
            assert surface.nominal is not None
            i0, i1, j0, j1 = surface.patch_nodes[index]
            heights = surface.nominal[i0 : i1 + 1, j0 : j1 + 1] + terrain.patch_lift_m
            geom = _add_hfield(
                spec, terrain, f"patch_{index}", heights, surface.xs[j0], surface.ys[i0]
            )
        else:
            half_t = terrain.patch_thickness_m / 2
            geom = spec.worldbody.add_geom(
                name=f"patch_{index}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[patch.center_xy_m[0], patch.center_xy_m[1], terrain.patch_lift_m - half_t],
                size=[patch.length_m / 2, patch.width_m / 2, half_t],
                quat=_yaw_quat(patch.yaw_rad),
            )
        shade = min(patch.friction_mu / max(terrain.friction_mu, 1e-9), 1.0)
        geom.rgba = [0.2, 0.35 + 0.3 * shade, 0.8, 1.0]
        _set_contact(geom, terrain, patch.friction_mu)


# --------------------------------------------------------------------------------------------
# presets
# --------------------------------------------------------------------------------------------
def _s_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's S path (42) and its heading: o_d = [t, sin(0.8 t) + 0.5 t]."""
    xy = np.stack([t, np.sin(0.8 * t) + 0.5 * t], axis=-1)
    heading = np.arctan2(0.8 * np.cos(0.8 * t) + 0.5, np.ones_like(t))
    return xy, heading


S_INFLECTION_T_S = math.pi / 0.8
"""Time between inflection points (straightest stretches) of the S path, s."""


def _on_s_path(k: int, lateral_m: float = 0.0) -> tuple[tuple[float, float], float]:
    """Point ``lateral_m`` left of the S path at its k-th inflection, and the heading there."""
    xy, heading = _s_path(np.array([k * S_INFLECTION_T_S]))
    h = float(heading[0])
    x = float(xy[0, 0]) - lateral_m * math.sin(h)
    y = float(xy[0, 1]) + lateral_m * math.cos(h)
    return (x, y), h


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


def _preset_bump(seed: int) -> TerrainParams:
    # S path: under the left wheels (0.2 m left of the path) at its second inflection point
    # (x = 7.85 m, clear of the figure-eight). Figure-eight: under the left wheels where it
    # passes (5, 0) heading +y (its left is -x).
    s_center, s_heading = _on_s_path(2, lateral_m=0.25)
    hump = dict(shape="cylinder", length_m=0.5, width_m=0.3, height_m=0.05)
    bumps = (
        Bump(center_xy_m=s_center, yaw_rad=s_heading, **hump),
        Bump(center_xy_m=(4.75, 0.0), yaw_rad=math.pi / 2, **hump),
    )
    return TerrainParams(kind="steps", bumps=bumps, seed=seed)


def _preset_steps(seed: int) -> TerrainParams:
    # Full-width blocks across the S path at its inflections 2..5 (x = 7.9, 11.8, 15.7, 19.6 m),
    # rising 2 to 5 cm, each 0.8 m long (longer than the wheelbase); one 3 cm block across the
    # figure-eight at (5, 0).
    bumps = []
    for k, height in zip((2, 3, 4, 5), (0.02, 0.03, 0.04, 0.05), strict=True):
        center, heading = _on_s_path(k)
        bumps.append(
            Bump(center_xy_m=center, yaw_rad=heading, length_m=0.8, width_m=1.2, height_m=height)
        )
    bumps.append(
        Bump(center_xy_m=(5.0, 0.0), yaw_rad=math.pi / 2, length_m=0.8, width_m=1.2, height_m=0.03)
    )
    return TerrainParams(kind="steps", bumps=tuple(bumps), seed=seed)


def _preset_ramp(seed: int) -> TerrainParams:
    # A 10 % (5.7 deg), 0.15 m high hill centred on the S path's second inflection point
    # (x = 7.85 m, heading 52 deg), 4 m long along the path: up 1.5 m, plateau 1 m, down 1.5 m.
    center, heading = _on_s_path(2)
    run, plateau = 1.5, 1.0
    back = run + plateau / 2
    foot = (center[0] - back * math.cos(heading), center[1] - back * math.sin(heading))
    ramp = Ramp(
        foot_xy_m=foot, heading_rad=heading, slope=0.1, run_m=run, plateau_m=plateau, width_m=2.0
    )
    return TerrainParams(kind="ramp", ramp=ramp, seed=seed)


def _preset_split_mu(seed: int) -> TerrainParams:
    # Left wheels on the ground (mu 0.6), right wheels on a 0.8 m band of mu 0.3 along the S path
    # from 1 s before its start to 1 s after its 20 s end.
    t = np.arange(-1.0, 21.0 + 1e-9, 0.01)
    xy, _ = _s_path(t)
    patches = patches_along_path(xy, friction_mu=0.3, width_m=0.8, side="right")
    return TerrainParams(kind="flat", patches=patches, seed=seed)


_PRESETS = {
    "flat": lambda seed: TerrainParams(kind="flat", seed=seed),
    **{
        f"iso-{c.lower()}": (lambda seed, c=c: TerrainParams(kind="iso", iso_class=c, seed=seed))
        for c in iso8608.ISO8608_CLASSES
    },
    "bump": _preset_bump,
    "ramp": _preset_ramp,
    "steps": _preset_steps,
    "split-mu": _preset_split_mu,
    "low-mu": lambda seed: TerrainParams(kind="flat", friction_mu=0.3, seed=seed),
}

PRESET_NAMES = tuple(_PRESETS)
"""Names ``make_terrain`` accepts."""


def make_terrain(name: str, *, seed: int = 0) -> TerrainParams:
    """Returns a named terrain preset (see docs/terrain.md for what each holds).

    Args:
        name: one of ``PRESET_NAMES``: flat, iso-a .. iso-e, bump, ramp, steps, split-mu, low-mu.
        seed: seed of the rough surface (only the iso presets use it; kept on all).

    Raises:
        ConfigError: for an unknown name (the message lists the allowed ones).
    """
    try:
        build = _PRESETS[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"terrain: unknown preset {name!r}; allowed: {', '.join(PRESET_NAMES)}"
        ) from None
    return build(seed)

"""``TerrainParams``: one terrain arena as a frozen, validated table of plain values.

The table is what scenario files, logs and ``to_dict``/``from_dict`` hold (``[terrain]`` keys).
Its ``kind`` names the class that builds the ground (``terrain_kind``); the features and
friction patches are dataclasses of ``terrain_features``.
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

from ssmr_mj.errors import ConfigError
from ssmr_mj.task.trajectories import STrajectory
from ssmr_mj.terrain import iso8608
from ssmr_mj.terrain.features import Bump, Patch, Ramp
from ssmr_mj.terrain.fields import bounded, check_fields, from_mapping
from ssmr_mj.terrain.grid import Surface, build_surface
from ssmr_mj.terrain.kind import TerrainKind, load_kinds
from ssmr_mj.terrain.patches import add_patches, with_patches

MIN_CELL_M = 0.005
"""Finest heightfield cell, m: below it even a small arena needs more grid nodes than allowed."""

MAX_NODES = 1 << 23
"""Most grid nodes an arena may have."""

_TABLE = {"table": True}  # a feature field: a table (or list of tables) of its own


def s_path_arena() -> tuple[tuple[float, float], tuple[float, float]]:
    """Returns the default arena (x_range_m, y_range_m), m: the S path's extent with margin.

    The extent is ``STrajectory().bounds()`` (x in [0, 20] m, y in [0, 10.04] m); the margin is
    3 m along x and above, and 4 m below its start so that the figure-eight (y >= -2.5 m) fits
    with 1.5 m; rounded out to whole metres: x in [-3, 23] m, y in [-4, 14] m.
    """
    (x0, x1), (y0, y1) = STrajectory().bounds()
    return (
        (float(math.floor(x0 - 3.0)), float(math.ceil(x1 + 3.0))),
        (float(math.floor(y0 - 4.0)), float(math.ceil(y1 + 3.0))),
    )


_ARENA = s_path_arena()


@dataclass(frozen=True)
class TerrainParams:
    """One terrain arena, completely: kind, extent, resolution, seed, features and contact.

    Frozen and validated on construction; ``to_dict``/``from_dict`` round-trip it through plain
    tables (TOML). The surface grid is computed on first use and kept on this instance only.
    """

    kind: str = "flat"
    """Base surface, a registered ``TerrainKind``: "flat" (plane z = 0), "iso" (ISO 8608 rough
    heightfield), "steps" (plane with ``bumps``) or "ramp" (heightfield with ``ramp``)."""
    x_range_m: tuple[float, float] = _ARENA[0]
    """Arena extent along world x, (min, max), m. Default (-3, 23): the S path (x to 20 m) with
    3 m margin (``s_path_arena``)."""
    y_range_m: tuple[float, float] = _ARENA[1]
    """Arena extent along world y, (min, max), m. Default (-4, 14): the S path (y to 10.04 m)
    and the figure-eight (y in [-2.5, 2.5]) with margin (``s_path_arena``)."""
    cell_m: float = bounded(0.10, ge=MIN_CELL_M)
    """Grid spacing of the heightfield (and of ``height_grid``), m. Both extents must be whole
    multiples of it. 10 cm: the contact study (mjcf/README.md) found it ~30% faster than 5 cm
    with the same rolling ripple; a 0.3 m wheel bridges shorter wavelengths anyway."""
    seed: int = bounded(0, ge=0)
    """Seed of the numpy Generator that draws the rough surface (kind iso), >= 0."""
    iso_class: str = bounded("C", choices=tuple(iso8608.ISO8608_CLASSES))
    """ISO 8608 road class "A" .. "E" (kind iso)."""
    iso_max_wavelength_m: float | None = bounded(None, gt=0)
    """Longest wavelength kept in the rough surface, m; None: the arena's longer side."""
    iso_min_wavelength_m: float | None = bounded(None, gt=0)
    """Shortest wavelength kept, m, >= 2 cells; None: 2 cells (the grid's Nyquist limit)."""
    origin_radius_m: float = bounded(0.5, gt=0)
    """Radius of the disc around (0, 0) whose mean heightfield height is set to 0, m, so a robot
    started at the origin stands at z ~ 0."""
    bumps: tuple[Bump, ...] = dataclasses.field(default=(), metadata=_TABLE)
    """Bumps and steps (kind steps only; at least one)."""
    ramp: Ramp | None = dataclasses.field(default=None, metadata=_TABLE)
    """The inclined region (kind ramp only; required there)."""
    patches: tuple[Patch, ...] = dataclasses.field(default=(), metadata=_TABLE)
    """Friction patches, with any kind."""
    friction_mu: float = bounded(0.6, gt=0)
    """Sliding friction coefficient of the ground and the bumps, dimensionless (f_k,
    docs/model.md §2.1)."""
    torsional_friction_m: float = bounded(0.005, ge=0)
    """MuJoCo torsional friction of every terrain geom, m (used only with condim >= 4)."""
    rolling_friction_m: float = bounded(0.0001, ge=0)
    """MuJoCo rolling friction of every terrain geom, m (used only with condim 6)."""
    contype: int = 0
    """contype bitmask of the terrain geoms (0: terrain geoms never collide with each other)."""
    conaffinity: int = 1
    """conaffinity bitmask of the terrain geoms (the tyres need contype bit 0)."""
    condim: int = bounded(3, choices=(1, 3, 4, 6))
    """Contact dimensionality of the terrain geoms: 1, 3, 4 or 6."""
    priority: int = 1
    """Contact priority of the terrain geoms: above the tyres' (0), so the terrain's friction,
    condim and solref are used for a tyre contact."""
    solref: tuple[float, float] = bounded((0.03, 1.0), gt=0)
    """MuJoCo solref (time constant, s; damping ratio) of the terrain geoms, both > 0. MuJoCo
    clamps the time constant below 2 timesteps. 0.03 s gives a wheel ~0.5 mm of static
    compression (a solid rubber tyre's ~85 kN/m) and halves the soft contact's sliding bounce
    (mjcf/README.md)."""
    patch_lift_m: float = bounded(0.001, gt=0)
    """How far a patch's top lies above the ground under it, m (docs/terrain.md)."""
    patch_thickness_m: float = bounded(0.01, gt=0)
    """Thickness of a patch box on plane ground, m (it reaches below the plane)."""
    patch_pocket_m: float = bounded(0.02, ge=0)
    """On heightfield ground: how far the ground nodes strictly inside a patch are lowered, m,
    so that only the patch is reachable there (0: no pocket)."""
    hfield_base_m: float = bounded(0.1, gt=0)
    """Depth of a heightfield's solid base below its lowest point, m (MuJoCo size[3])."""

    def __post_init__(self) -> None:
        """Validate every field (ConfigError names the field and what is allowed)."""
        w = "terrain"
        kinds = load_kinds()
        if not isinstance(self.kind, str) or self.kind not in kinds:
            raise ConfigError(f"{w}.kind: must be one of {', '.join(kinds)}, got {self.kind!r}")
        check_fields(self, w)
        self._check_arena(w)
        self._check_wavelengths(w)
        set_ = functools.partial(object.__setattr__, self)
        for name, cls in (("bumps", Bump), ("patches", Patch)):
            items = getattr(self, name)
            if not isinstance(items, tuple | list):
                raise ConfigError(f"{w}.{name}: must be a list of {name}, got {items!r}")
            set_(name, tuple(from_mapping(cls, v, f"{w}.{name}[{i}]") for i, v in enumerate(items)))
        if self.ramp is not None:
            set_("ramp", from_mapping(Ramp, self.ramp, f"{w}.ramp"))
        for other, cls in kinds.items():
            for name in cls.features:
                if other != self.kind and getattr(self, name) not in (None, ()):
                    raise ConfigError(
                        f"{w}.{name}: only kind {other!r} has {name} (kind is {self.kind!r})"
                    )
        self.ground.validate(w)
        for i, patch in enumerate(self.patches):
            if self.is_heightfield and patch.yaw_rad != 0.0:
                raise ConfigError(
                    f"{w}.patches[{i}].yaw_rad: must be 0 on heightfield ground "
                    f"(kind {self.kind!r}), got {patch.yaw_rad:g}"
                )
            if not self._inside_arena(patch.corners()):
                raise ConfigError(f"{w}.patches[{i}]: must lie inside the arena")
        for i, bump in enumerate(self.bumps):
            if not self._inside_arena(bump.corners()):
                raise ConfigError(f"{w}.bumps[{i}]: must lie inside the arena")
        if self.patch_thickness_m <= self.patch_lift_m:
            raise ConfigError(f"{w}.patch_thickness_m: must be > {w}.patch_lift_m")

    def _check_arena(self, w: str) -> None:
        for name in ("x_range_m", "y_range_m"):
            low, high = getattr(self, name)
            if high <= low:
                raise ConfigError(
                    f"{w}.{name}: must be (min, max) with max > min, got {(low, high)}"
                )
            if not low < 0.0 < high:
                raise ConfigError(
                    f"{w}.{name}: the arena must contain the origin, got {(low, high)}"
                )
            cells = (high - low) / self.cell_m
            if abs(cells - round(cells)) > 1e-6 * max(1.0, cells) or round(cells) < 2:
                raise ConfigError(
                    f"{w}.{name}: length {high - low:g} m must be a whole multiple (>= 2) of "
                    f"{w}.cell_m = {self.cell_m:g} m"
                )
        nodes = self.shape[0] * self.shape[1]
        if nodes > MAX_NODES:
            raise ConfigError(f"{w}.cell_m: {nodes} grid nodes is too many (at most {MAX_NODES})")

    def _check_wavelengths(self, w: str) -> None:
        if self.iso_short_wavelength_m < 2 * self.cell_m * (1 - 1e-9):
            raise ConfigError(
                f"{w}.iso_min_wavelength_m: must be >= 2 cells = {2 * self.cell_m:g} m (Nyquist), "
                f"got {self.iso_short_wavelength_m:g}"
            )
        if self.iso_long_wavelength_m <= self.iso_short_wavelength_m:
            raise ConfigError(
                f"{w}.iso_max_wavelength_m: must be > the shortest wavelength "
                f"{self.iso_short_wavelength_m:g} m, got {self.iso_long_wavelength_m:g}"
            )

    # --- derived ---------------------------------------------------------------------------
    @functools.cached_property
    def ground(self) -> TerrainKind:
        """The ground of this terrain: an instance of the class registered as ``kind``."""
        return load_kinds()[self.kind](self)

    @property
    def is_heightfield(self) -> bool:
        """True when the ground is a heightfield (kinds iso and ramp), False for a plane."""
        return load_kinds()[self.kind].heightfield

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
    def _surface(self) -> Surface:
        # cached_property writes the instance __dict__ directly, so this works on a frozen
        # dataclass; the cache lives and dies with this instance (nothing global).
        return build_surface(self)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        for cached in ("_surface", "ground"):
            state.pop(cached, None)  # recomputed on demand; keeps pickles small
        return state

    # --- the ground ------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        """Adds the terrain to ``spec``: the kind's ground and features, then the patches."""
        self.ground.build(spec)
        add_patches(spec, self)

    def height(self, x: float | np.ndarray, y: float | np.ndarray) -> float | np.ndarray:
        """Returns the height of the top surface at world (x, y), m (``terrain.ground_height``).

        Args:
            x: world x, m (a float or an array).
            y: world y, m (same shape as ``x``, or broadcastable).

        Returns:
            A float for float inputs, else an array of the broadcast shape; NaN outside a
            heightfield's extent (a plane extends everywhere).
        """
        xa = np.asarray(x, dtype=float)
        ya = np.asarray(y, dtype=float)
        z = self.ground.height(xa, ya)
        if self.patches:  # without one, with_patches returns z as it is: no bare ground needed
            z = with_patches(self, self.ground.surface_height(xa, ya), z, xa, ya)
        return float(z) if z.ndim == 0 else z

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
        return from_mapping(cls, data, "terrain")

    def replace(self, **changes: Any) -> TerrainParams:
        """Returns a copy with ``changes`` applied (validated again, with a fresh surface)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ConfigError(
                f"terrain: unknown field(s) {unknown}; allowed: {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)

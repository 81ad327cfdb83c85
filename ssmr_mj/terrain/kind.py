"""Terrain kinds: one class per kind, registered by its name; the plane and heightfield bases.

A kind is what the ground of a ``TerrainParams`` is (``terrain.kind``). Its class builds the
ground (and the kind's own features) into the ``MjSpec`` and answers the height of that ground;
friction patches, which combine with every kind, are added on top by ``terrain.patches``.

Adding a kind: write a module ``ssmr_mj/terrain/kinds/<name>.py`` with a subclass of
``PlaneKind`` or ``HeightfieldKind`` that sets ``name``. Subclasses register themselves
(``__init_subclass__``) and ``load_kinds`` imports every module of ``ssmr_mj.terrain.kinds``, so
nothing else lists the kinds.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import TYPE_CHECKING, Any, ClassVar

import mujoco
import numpy as np

from ssmr_mj.terrain.grid import add_hfield, interp_triangles, set_contact

if TYPE_CHECKING:
    from ssmr_mj.terrain.params import TerrainParams

_REGISTRY: dict[str, type[TerrainKind]] = {}
_KINDS_PACKAGE = "ssmr_mj.terrain.kinds"
_LOADED = False  # every kinds module imported (one may be imported before)


class TerrainKind:
    """The ground of one terrain: builds itself into an MjSpec and answers its height.

    Subclasses set ``name`` (the value of ``TerrainParams.kind``) and are registered by it.

    Attributes:
        terrain: the parameters this ground is built from.
    """

    name: ClassVar[str]
    """The kind's name in ``TerrainParams.kind`` and in scenario tables."""
    heightfield: ClassVar[bool] = False
    """True when the ground is a MuJoCo heightfield (patches are then heightfields too)."""
    features: ClassVar[tuple[str, ...]] = ()
    """``TerrainParams`` fields only this kind may fill (e.g. "bumps"); empty for other kinds."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        name = cls.__dict__.get("name")
        if name is None:  # an abstract base (PlaneKind, HeightfieldKind)
            return
        if name in _REGISTRY:
            raise TypeError(f"terrain kind {name!r} registered twice")
        _REGISTRY[name] = cls

    def __init__(self, terrain: TerrainParams) -> None:
        self.terrain = terrain

    def validate(self, where: str) -> None:
        """Checks what this kind needs of the parameters beyond their bounds.

        Raises:
            ConfigError: naming the field (``<where>.<field>: ...``).
        """

    def build(self, spec: mujoco.MjSpec) -> None:
        """Adds geom ``ground`` (and the kind's features) to ``spec``'s worldbody."""
        raise NotImplementedError

    def surface_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Returns the height of the bare ground at (x, y), m: what patches lie on."""
        raise NotImplementedError

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Returns the top of the ground and the kind's features at (x, y), m (no patches)."""
        return self.surface_height(x, y)

    def base_heights(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Returns the heightfield's (nrow, ncol) node heights before levelling, m."""
        raise NotImplementedError


class PlaneKind(TerrainKind):
    """Ground on the plane z = 0 (with a 1 m checker so that motion shows in videos)."""

    def build(self, spec: mujoco.MjSpec) -> None:
        """Adds the plane ``ground`` with the checker material and the contact settings."""
        terrain = self.terrain
        (x0, x1), (y0, y1) = terrain.x_range_m, terrain.y_range_m
        ground = spec.worldbody.add_geom(
            name="ground",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0],
            size=[(x1 - x0) / 2, (y1 - y0) / 2, 0.5],  # collision is infinite; size is visual
        )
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
        set_contact(ground, terrain, terrain.friction_mu)

    def surface_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Returns 0 everywhere (a plane extends beyond the arena), m."""
        return np.zeros(np.broadcast(x, y).shape)


class HeightfieldKind(TerrainKind):
    """Ground that is a heightfield over the arena; subclasses give ``base_heights``."""

    heightfield = True

    def build(self, spec: mujoco.MjSpec) -> None:
        """Adds heightfield ``ground`` (asset ``ground_hfield``), pocketed under the patches."""
        terrain = self.terrain
        surface = terrain._surface
        assert surface.nominal is not None
        ground_z = np.array(surface.nominal)
        if terrain.patch_pocket_m > 0:
            for i0, i1, j0, j1 in surface.patch_nodes:
                ground_z[i0 + 1 : i1, j0 + 1 : j1] -= terrain.patch_pocket_m
        x0, y0 = terrain.x_range_m[0], terrain.y_range_m[0]
        ground = add_hfield(spec, terrain, "ground", ground_z, x0, y0)
        ground.rgba = [0.55, 0.55, 0.5, 1.0]
        set_contact(ground, terrain, terrain.friction_mu)

    def surface_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Returns the height on MuJoCo's triangles; NaN outside the arena, m."""
        return interp_triangles(self.terrain._surface, self.terrain.cell_m, x, y)


def load_kinds() -> dict[str, type[TerrainKind]]:
    """Returns every terrain kind by name, importing the ``ssmr_mj.terrain.kinds`` modules once."""
    global _LOADED
    if not _LOADED:
        kinds = importlib.import_module(_KINDS_PACKAGE)
        for module in pkgutil.iter_modules(kinds.__path__):
            importlib.import_module(f"{_KINDS_PACKAGE}.{module.name}")
        _LOADED = True
    return _REGISTRY

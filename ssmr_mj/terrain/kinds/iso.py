"""Terrain kind ``iso``: ISO 8608 rough ground as a heightfield (``ssmr_mj.terrain.iso8608``)."""

from __future__ import annotations

import numpy as np

from ssmr_mj.terrain import iso8608
from ssmr_mj.terrain.kind import HeightfieldKind


class IsoGround(HeightfieldKind):
    """Isotropic rough ground of class ``iso_class``, drawn from ``seed`` (docs/terrain.md)."""

    name = "iso"

    def base_heights(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Returns the synthesised surface on the nodes, m (periodic: last row = first)."""
        terrain = self.terrain
        periodic = iso8608.synthesize_surface(
            terrain.iso_class,
            shape=(ys.size - 1, xs.size - 1),
            cell_m=terrain.cell_m,
            rng=np.random.default_rng(terrain.seed),
            k_min_cpm=1.0 / terrain.iso_long_wavelength_m,
            k_max_cpm=1.0 / terrain.iso_short_wavelength_m,
        )
        # The synthesis is periodic: the last row/column repeats the first, so every node is
        # covered and the edges join up.
        return np.pad(periodic, ((0, 1), (0, 1)), mode="wrap")

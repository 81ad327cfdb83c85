"""Terrain kind ``ramp``: a heightfield holding one ``Ramp`` (a truncated-pyramid hill)."""

from __future__ import annotations

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.terrain.kind import HeightfieldKind


class RampGround(HeightfieldKind):
    """Flat ground with the hill ``terrain.ramp`` on it, as one heightfield."""

    name = "ramp"
    features = ("ramp",)

    def validate(self, where: str) -> None:
        """Requires the ramp."""
        if self.terrain.ramp is None:
            raise ConfigError(f"{where}.ramp: kind 'ramp' needs a ramp")

    def base_heights(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Returns the ramp's height on the nodes, m."""
        assert self.terrain.ramp is not None
        gx, gy = np.meshgrid(xs, ys)
        return self.terrain.ramp.height(gx, gy)

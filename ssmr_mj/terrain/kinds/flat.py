"""Terrain kind ``flat``: the plane z = 0 and nothing else."""

from __future__ import annotations

from ssmr_mj.terrain.kind import PlaneKind


class FlatGround(PlaneKind):
    """A plane at z = 0 (friction patches may lie on it)."""

    name = "flat"

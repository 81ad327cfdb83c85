"""Named terrains (``make_terrain``): a table of plain values turned into ``TerrainParams``.

Each preset is a ``TerrainParams`` table. Features placed on the paper's S path (42) say where
instead of giving coordinates; ``make_terrain`` places them with ``ssmr_mj.task.trajectories``:

- a bump with ``s_inflection = k`` (and ``left_m``) is centred ``left_m`` left of the S path at
  its k-th inflection point t_k = k pi / w (its straightest stretches), turned to the heading;
- a ramp with ``s_inflection = k`` is centred there, uphill along the path;
- ``patches_beside_s_path`` becomes ``patches``: a band beside the S path from ``start_s``
  to ``end_after_s`` after its end (``patches_along_path``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.task.trajectories import STrajectory
from ssmr_mj.terrain import iso8608
from ssmr_mj.terrain.features import Bump, Ramp
from ssmr_mj.terrain.params import TerrainParams
from ssmr_mj.terrain.patches import patches_along_path

S_PATH = STrajectory()
"""The paper's S path (42), on which the presets place their features."""

_HUMP = {"shape": "cylinder", "length_m": 0.5, "width_m": 0.3, "height_m": 0.05}

PRESETS: dict[str, dict[str, Any]] = {
    "flat": {"kind": "flat"},
    **{f"iso-{c.lower()}": {"kind": "iso", "iso_class": c} for c in iso8608.ISO8608_CLASSES},
    # Two 5 cm humps under the left wheels only: on the S path at its second inflection point
    # (x = 7.85 m, clear of the figure-eight), and where the figure-eight passes (5, 0)
    # heading +y (its left is -x).
    "bump": {
        "kind": "steps",
        "bumps": [
            {**_HUMP, "s_inflection": 2, "left_m": 0.25},
            {**_HUMP, "center_xy_m": (4.75, 0.0), "yaw_rad": math.pi / 2},
        ],
    },
    # A 10 % (5.7 deg), 0.15 m high hill centred on the S path's second inflection point
    # (heading 52 deg), 4 m long along the path: up 1.5 m, plateau 1 m, down 1.5 m.
    "ramp": {
        "kind": "ramp",
        "ramp": {"s_inflection": 2, "slope": 0.1, "run_m": 1.5, "plateau_m": 1.0, "width_m": 2.0},
    },
    # Full-width blocks across the S path at its inflections 2..5 (x = 7.9, 11.8, 15.7, 19.6 m),
    # rising 2 to 5 cm, each 0.8 m long (longer than the wheelbase); one 3 cm block across the
    # figure-eight at (5, 0).
    "steps": {
        "kind": "steps",
        "bumps": [
            *(
                {"s_inflection": k, "length_m": 0.8, "width_m": 1.2, "height_m": h}
                for k, h in ((2, 0.02), (3, 0.03), (4, 0.04), (5, 0.05))
            ),
            {
                "center_xy_m": (5.0, 0.0),
                "yaw_rad": math.pi / 2,
                "length_m": 0.8,
                "width_m": 1.2,
                "height_m": 0.03,
            },
        ],
    },
    # Left wheels on the ground (mu 0.6), right wheels on a 0.8 m band of mu 0.3 along the S
    # path from 1 s before its start to 1 s after its 20 s end.
    "split-mu": {
        "kind": "flat",
        "patches_beside_s_path": {
            "start_s": -1.0,
            "end_after_s": 1.0,
            "step_s": 0.01,
            "friction_mu": 0.3,
            "width_m": 0.8,
            "side": "right",
        },
    },
    "low-mu": {"kind": "flat", "friction_mu": 0.3},
}
"""Every preset as a ``TerrainParams`` table plus the S-path placements above."""

PRESET_NAMES = tuple(PRESETS)
"""Names ``make_terrain`` accepts."""


def on_s_path(k: int, left_m: float = 0.0) -> tuple[tuple[float, float], float]:
    """Returns the point ``left_m`` left of the S path at its k-th inflection, and the heading.

    Inflection k is at t_k = k pi / w, where the path is straightest (S_PATH.sample).
    """
    pos, vel, _ = S_PATH.sample(k * (math.pi / S_PATH.frequency_radps))
    heading = math.atan2(float(vel[1]), float(vel[0]))
    x = float(pos[0]) - left_m * math.sin(heading)
    y = float(pos[1]) + left_m * math.cos(heading)
    return (x, y), heading


def _bump(table: dict[str, Any]) -> Bump:
    table = dict(table)
    if "s_inflection" in table:
        center, heading = on_s_path(table.pop("s_inflection"), table.pop("left_m", 0.0))
        table.update(center_xy_m=center, yaw_rad=heading)
    return Bump(**table)


def _ramp(table: dict[str, Any]) -> Ramp:
    table = dict(table)
    center, heading = on_s_path(table.pop("s_inflection"))
    back = table["run_m"] + table["plateau_m"] / 2
    foot = (center[0] - back * math.cos(heading), center[1] - back * math.sin(heading))
    return Ramp(foot_xy_m=foot, heading_rad=heading, **table)


def _band(table: dict[str, Any]) -> tuple:
    table = dict(table)
    end = S_PATH.default_duration_s + table.pop("end_after_s")
    t = np.arange(table.pop("start_s"), end + 1e-9, table.pop("step_s"))
    points = np.array([S_PATH.sample(float(ti))[0] for ti in t])
    return patches_along_path(points, **table)


def build_preset(table: dict[str, Any], *, seed: int = 0) -> TerrainParams:
    """Returns the terrain of one preset table (``PRESETS``), its features placed."""
    table = dict(table)
    if "bumps" in table:
        table["bumps"] = tuple(_bump(b) for b in table["bumps"])
    if "ramp" in table:
        table["ramp"] = _ramp(table["ramp"])
    if "patches_beside_s_path" in table:
        table["patches"] = _band(table.pop("patches_beside_s_path"))
    return TerrainParams(**table, seed=seed)


def make_terrain(name: str, *, seed: int = 0) -> TerrainParams:
    """Returns a named terrain preset (see docs/terrain.md for what each holds).

    Args:
        name: one of ``PRESET_NAMES``: flat, iso-a .. iso-e, bump, ramp, steps, split-mu, low-mu.
        seed: seed of the rough surface (only the iso presets use it; kept on all).

    Raises:
        ConfigError: for an unknown name (the message lists the allowed ones).
    """
    try:
        table = PRESETS[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"terrain: unknown preset {name!r}; allowed: {', '.join(PRESET_NAMES)}"
        ) from None
    return build_preset(table, seed=seed)

"""Every terrain preset still compiles to the same model and gives the same heights, bit for bit.

The fingerprints in ``tests/data/terrain_fingerprints.json`` were made by
``python tests/terrain/test_terrain_fingerprints.py`` with the terrain code of commit 7709acb
(before the terrain kinds became classes). Regenerate them only for an intended change of the
ground.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ssmr_mj.terrain import PRESET_NAMES, add_terrain, ground_height, height_grid, make_terrain

DATA = Path(__file__).parents[1] / "data" / "terrain_fingerprints.json"
SEEDS = (0, 3)


def _sha(*arrays: object) -> str:
    digest = hashlib.sha256()
    for item in arrays:
        if isinstance(item, str):
            digest.update(item.encode())
        else:
            array = np.ascontiguousarray(item)
            digest.update(str(array.dtype).encode() + str(array.shape).encode())
            digest.update(array.tobytes())
    return digest.hexdigest()


def fingerprint(name: str, seed: int) -> dict[str, str]:
    """Returns the sha256 of a preset's MJCF, compiled geoms and hfields, heights and table."""
    terrain = make_terrain(name, seed=seed)
    spec = mujoco.MjSpec()
    spec.modelname = "terrain"
    add_terrain(spec, terrain)
    model = spec.compile()
    xml = spec.to_xml()
    # Off-node points (and some outside the arena, NaN for heightfields).
    gx, gy = np.meshgrid(np.linspace(-3.5, 23.5, 271), np.linspace(-4.5, 14.5, 191))
    xs, ys, z = height_grid(terrain)
    return {
        "mjcf": _sha(xml),
        "geoms": _sha(
            model.geom_type,
            model.geom_pos,
            model.geom_quat,
            model.geom_size,
            model.geom_friction,
            model.geom_solref,
            model.geom_priority,
            model.geom_condim,
            model.geom_contype,
            model.geom_conaffinity,
            model.geom_rgba,
        ),
        "hfield": _sha(model.hfield_size, model.hfield_nrow, model.hfield_ncol, model.hfield_data),
        "height": _sha(np.asarray(ground_height(terrain, gx, gy), dtype=float)),
        "height_grid": _sha(xs, ys, z),
        "table": _sha(json.dumps(terrain.to_dict(), sort_keys=False)),
    }


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_preset_is_bit_identical_to_the_recorded_one(name: str, seed: int) -> None:
    expected = json.loads(DATA.read_text())["presets"][f"{name}@{seed}"]
    assert fingerprint(name, seed) == expected


def test_every_preset_is_recorded() -> None:
    recorded = json.loads(DATA.read_text())["presets"]
    assert sorted(recorded) == sorted(f"{n}@{s}" for n in PRESET_NAMES for s in SEEDS)


if __name__ == "__main__":
    table = {
        "_comment": (
            "sha256 fingerprints of every terrain preset (seeds 0 and 3): MJCF text of a spec "
            "holding only the terrain, compiled geom and hfield arrays, ground_height on a "
            "271 x 191 grid over [-3.5, 23.5] x [-4.5, 14.5] m, height_grid, to_dict JSON. Made "
            "by `python tests/terrain/test_terrain_fingerprints.py` at commit 7709acb (terrain.py "
            "before kinds became classes); rewritten with numpy's AVX-512 loops off "
            "(ssmr_mj/__init__.py), the iso presets' only change: the same numbers on every "
            "x86-64 machine."
        ),
        "presets": {f"{n}@{s}": fingerprint(n, s) for n in PRESET_NAMES for s in SEEDS},
    }
    DATA.write_text(json.dumps(table, indent=1) + "\n")
    sys.stdout.write(f"wrote {DATA}\n")

"""Terrain kinds are classes found by name; presets are data placed on the S path."""

from __future__ import annotations

import math
from collections.abc import Iterator

import mujoco
import numpy as np
import pytest

from ssmr_mj.errors import ConfigError
from ssmr_mj.task.trajectories import FigureEight, STrajectory
from ssmr_mj.terrain import (
    KINDS,
    PRESET_NAMES,
    PRESETS,
    HeightfieldKind,
    TerrainParams,
    add_terrain,
    ground_height,
    load_kinds,
    make_terrain,
    on_s_path,
    s_path_arena,
)
from ssmr_mj.terrain import kind as terrain_kind
from ssmr_mj.terrain.kinds.flat import FlatGround
from ssmr_mj.terrain.kinds.iso import IsoGround
from ssmr_mj.terrain.kinds.ramp import RampGround
from ssmr_mj.terrain.kinds.steps import StepsGround


def test_every_kind_module_registers_its_class_by_name() -> None:
    kinds = load_kinds()
    assert {n: kinds[n] for n in ("flat", "iso", "ramp", "steps")} == {
        "flat": FlatGround,
        "iso": IsoGround,
        "ramp": RampGround,
        "steps": StepsGround,
    }
    assert set(KINDS) == {"flat", "iso", "ramp", "steps"}
    for name in KINDS:
        terrain = next(make_terrain(p) for p in PRESET_NAMES if make_terrain(p).kind == name)
        assert isinstance(terrain.ground, kinds[name])
        assert terrain.is_heightfield == kinds[name].heightfield


@pytest.fixture
def tilt() -> Iterator[str]:
    """Registers a test kind (the ground rises 1 cm per metre along x) for one test."""

    class Tilt(HeightfieldKind):
        name = "test-tilt"

        def base_heights(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
            return np.broadcast_to(0.01 * xs[None, :], (ys.size, xs.size)).copy()

    try:
        yield Tilt.name
    finally:  # other tests see only the real kinds
        terrain_kind._REGISTRY.pop(Tilt.name)


def test_a_new_kind_is_one_class(tilt: str) -> None:
    terrain = TerrainParams(kind=tilt, x_range_m=(-1.0, 3.0), y_range_m=(-1.0, 1.0))
    again = TerrainParams.from_dict(terrain.to_dict())
    assert again == terrain
    spec = mujoco.MjSpec()
    add_terrain(spec, terrain)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom = np.zeros(1, np.int32)
    for x in (-0.5, 0.7, 2.2):
        dist = mujoco.mj_ray(
            model, data, np.array([x, 0.3, 1.0]), np.array([0, 0, -1.0]), None, 1, -1, geom
        )
        assert 1.0 - dist == pytest.approx(ground_height(terrain, x, 0.3), abs=1e-6)
    # levelled at the origin: the mean over the 0.5 m disc is 0
    assert ground_height(terrain, 2.0, 0.0) - ground_height(terrain, 1.0, 0.0) == pytest.approx(
        0.01
    )
    with pytest.raises(ConfigError, match="test-tilt"):
        TerrainParams(kind="moon")


def test_a_feature_belongs_to_its_kind() -> None:
    bumps = make_terrain("bump").bumps
    with pytest.raises(ConfigError, match=r"terrain\.bumps: only kind 'steps'"):
        TerrainParams(kind="iso", bumps=bumps)
    with pytest.raises(ConfigError, match=r"terrain\.ramp: only kind 'ramp'"):
        TerrainParams(kind="flat", ramp=make_terrain("ramp").ramp)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_height_is_vectorised_and_floats_stay_floats(name: str) -> None:
    terrain = make_terrain(name, seed=1)
    rng = np.random.default_rng(4)
    x = rng.uniform(-3.5, 23.5, size=(7, 9))
    y = rng.uniform(-4.5, 14.5, size=(7, 9))
    z = terrain.height(x, y)
    assert isinstance(z, np.ndarray) and z.shape == (7, 9)
    one = terrain.height(float(x[2, 3]), float(y[2, 3]))
    assert isinstance(one, float)
    np.testing.assert_array_equal(one, z[2, 3])


def _plain(value: object) -> bool:
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, list | tuple):
        return all(_plain(v) for v in value)
    return isinstance(value, str | int | float)


def test_presets_are_plain_data() -> None:
    assert tuple(PRESETS) == PRESET_NAMES
    assert all(_plain(table) for table in PRESETS.values())


def test_s_path_bounds_are_exact() -> None:
    for path in (STrajectory(), STrajectory(frequency_radps=-1.3, drift_mps=0.2)):
        for duration in (20.0, 7.3):
            (x0, x1), (y0, y1) = path.bounds(duration)
            t = np.linspace(0.0, duration, 200_001)
            pts = np.array([path.sample(float(ti))[0] for ti in t[::100]])
            ys = path.amplitude_m * np.sin(path.frequency_radps * t) + path.drift_mps * t
            assert (x0, x1) == (pytest.approx(pts[:, 0].min()), pytest.approx(pts[:, 0].max()))
            assert y0 <= ys.min() + 1e-12 and y1 >= ys.max() - 1e-12
            assert (y0, y1) == (
                pytest.approx(ys.min(), abs=1e-8),
                pytest.approx(ys.max(), abs=1e-8),
            )


def test_default_arena_holds_both_paths_with_margin() -> None:
    terrain = TerrainParams()
    assert (terrain.x_range_m, terrain.y_range_m) == s_path_arena() == ((-3, 23), (-4, 14))
    (sx0, sx1), (sy0, sy1) = STrajectory().bounds()
    eight = FigureEight()
    t8 = np.linspace(0.0, eight.default_duration_s, 4001)
    pts = np.array([eight.sample(float(t))[0] for t in t8])
    x0, x1 = min(sx0, pts[:, 0].min()), max(sx1, pts[:, 0].max())
    y0, y1 = min(sy0, pts[:, 1].min()), max(sy1, pts[:, 1].max())
    assert x0 - terrain.x_range_m[0] >= 1.0 and terrain.x_range_m[1] - x1 >= 1.0
    assert y0 - terrain.y_range_m[0] >= 1.0 and terrain.y_range_m[1] - y1 >= 1.0


def test_presets_sit_on_the_s_path_of_the_trajectory_module() -> None:
    path = STrajectory()
    for k in (2, 3, 4, 5):
        pos, vel, _ = path.sample(k * math.pi / path.frequency_radps)
        (x, y), heading = on_s_path(k)
        assert (x, y) == pytest.approx(tuple(pos), abs=1e-12)
        assert heading == pytest.approx(math.atan2(vel[1], vel[0]), abs=1e-12)
    bump = make_terrain("bump").bumps[0]
    (x, y), heading = on_s_path(2, left_m=0.25)
    assert bump.center_xy_m == (x, y) and bump.yaw_rad == heading
    steps = make_terrain("steps").bumps
    assert [b.center_xy_m for b in steps[:4]] == [on_s_path(k)[0] for k in (2, 3, 4, 5)]
    # the split-mu band runs from 1 s before the path's start to 1 s after its end
    band = make_terrain("split-mu").patches
    start = np.array(path.sample(-1.0)[0])
    end = np.array(path.sample(path.default_duration_s + 1.0)[0])
    corners = np.concatenate([p.corners() for p in band])
    assert np.min(np.hypot(*(corners - start).T)) < 0.81
    assert np.min(np.hypot(*(corners - end).T)) < 0.81

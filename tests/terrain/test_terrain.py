"""Terrain: determinism, ISO 8608 statistics, MuJoCo compile/step, patches, heights, config."""

from __future__ import annotations

import math
import pickle
import re

import mujoco
import numpy as np
import pytest

from ssmr_mj.errors import ConfigError
from ssmr_mj.terrain import (
    PRESET_NAMES,
    Bump,
    Patch,
    Ramp,
    TerrainParams,
    add_terrain,
    ground_height,
    height_grid,
    iso8608,
    make_terrain,
)

TIMESTEP_S = 0.001


def _spec(terrain: TerrainParams) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.timestep = TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    add_terrain(spec, terrain)
    return spec


def _add_free_box(
    spec: mujoco.MjSpec, name: str, xyz: tuple[float, float, float], half: tuple, mass_kg: float
) -> None:
    body = spec.worldbody.add_body(name=name, pos=list(xyz))
    body.add_freejoint()
    body.add_geom(
        name=f"{name}_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), mass=mass_kg
    )


def _add_probe_sphere(spec: mujoco.MjSpec, name: str, xyz: tuple, radius_m: float) -> None:
    """A sphere that can only move vertically (so it cannot roll off a slope)."""
    body = spec.worldbody.add_body(name=name, pos=list(xyz))
    body.add_joint(name=f"{name}_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    body.add_geom(
        name=f"{name}_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius_m, 0, 0], mass=0.05
    )


def _warnings(data: mujoco.MjData) -> list[int]:
    return [data.warning[i].number for i in range(len(data.warning))]


def _geom_name(model: mujoco.MjModel, geom_id: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom_id) or ""


def _contact_partners(model: mujoco.MjModel, data: mujoco.MjData, geom: str) -> set[str]:
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom)
    partners = set()
    for c in data.contact[: data.ncon]:
        if c.geom1 == gid:
            partners.add(_geom_name(model, c.geom2))
        elif c.geom2 == gid:
            partners.add(_geom_name(model, c.geom1))
    return partners


# --- determinism ------------------------------------------------------------------------------
def test_same_seed_bit_identical_and_seeds_differ() -> None:
    a = height_grid(make_terrain("iso-c", seed=7))[2]
    b = height_grid(make_terrain("iso-c", seed=7))[2]
    c = height_grid(make_terrain("iso-c", seed=8))[2]
    assert a.tobytes() == b.tobytes()
    assert not np.allclose(a, c)
    # ... and the compiled heightfields are bit-identical too
    m1 = _spec(make_terrain("iso-c", seed=7)).compile()
    m2 = _spec(make_terrain("iso-c", seed=7)).compile()
    assert m1.hfield_data.tobytes() == m2.hfield_data.tobytes()
    assert np.array_equal(m1.geom_pos, m2.geom_pos)


def test_cache_is_per_instance_and_not_pickled() -> None:
    terrain = make_terrain("iso-b", seed=3)
    z = height_grid(terrain)[2]
    assert terrain.ground.terrain is terrain
    clone = pickle.loads(pickle.dumps(terrain))
    assert "_surface" not in clone.__dict__ and "ground" not in clone.__dict__
    assert clone == terrain
    assert np.array_equal(height_grid(clone)[2], z)
    assert len(pickle.dumps(terrain)) < 100_000


# --- ISO 8608 statistics ----------------------------------------------------------------------
def _row_psd(terrain: TerrainParams) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD of the rows (along x), averaged over rows, m^3, at n cycles/m."""
    z = height_grid(terrain)[2][:-1, :-1]  # drop the repeated periodic edge
    nx, dx = z.shape[1], terrain.cell_m
    spectrum = 2.0 * np.abs(np.fft.rfft(z, axis=1)) ** 2 * dx / nx
    return np.fft.rfftfreq(nx, dx), spectrum.mean(axis=0)


def test_row_psd_matches_iso_class_c() -> None:
    # Averaged over the rows of 4 seeds (one seed alone leaves only ~10 degrees of freedom in
    # the lowest band), in 5 log-spaced bands over n = 0.1..2 cycles/m.
    psds = [_row_psd(make_terrain("iso-c", seed=s)) for s in range(4)]
    n = psds[0][0]
    measured = np.mean([p[1] for p in psds], axis=0)
    theory = iso8608.displacement_psd_m3("C", np.where(n > 0, n, 1.0))
    edges = np.geomspace(0.1, 2.0, 6)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        band = (n >= lo) & (n < hi)
        ratio = measured[band].mean() / theory[band].mean()
        assert 1 / 1.5 < ratio < 1.5, (lo, hi, ratio)
    band = (n >= 0.1) & (n <= 2.0)
    slope = np.polyfit(np.log(n[band]), np.log(measured[band]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.1)


def test_rms_doubles_per_class() -> None:
    rms = [height_grid(make_terrain(f"iso-{c}", seed=1))[2].std() for c in "abcde"]
    for lower, higher in zip(rms[:-1], rms[1:], strict=True):
        assert higher / lower == pytest.approx(2.0, rel=0.01)
    # across seeds the RMS scatters (the longest waves dominate) but centres on the theory
    terrain = make_terrain("iso-c")
    expected = iso8608.expected_rms_m(
        "C", 1 / terrain.iso_long_wavelength_m, 1 / terrain.iso_short_wavelength_m
    )
    mean_rms = np.mean([height_grid(make_terrain("iso-c", seed=s))[2].std() for s in range(6)])
    assert mean_rms == pytest.approx(expected, rel=0.2)


def test_psd_2d_formula_integrates_to_1d() -> None:
    # Line integral of S2 over k_y gives half the one-sided G_d (two-sided 1-D PSD).
    ky = np.linspace(-200.0, 200.0, 2_000_001)
    for n in (0.1, 0.5, 2.0):
        s1 = np.trapezoid(iso8608.isotropic_psd_2d_m4("D", np.hypot(n, ky)), ky)
        assert 2 * s1 == pytest.approx(float(iso8608.displacement_psd_m3("D", n)), rel=1e-3)


def test_origin_mean_is_zero() -> None:
    for name in ("iso-a", "iso-e", "ramp"):
        terrain = make_terrain(name, seed=2)
        xs, ys, z = height_grid(terrain)
        near = xs[None, :] ** 2 + ys[:, None] ** 2 <= terrain.origin_radius_m**2
        assert abs(z[near].mean()) < 1e-12
        assert abs(ground_height(terrain, 0.0, 0.0)) < max(z.std(), 1e-3)


# --- MuJoCo: every preset compiles and steps without warnings -------------------------------
def _feature_xy(terrain: TerrainParams) -> tuple[float, float]:
    if terrain.bumps:
        return terrain.bumps[0].center_xy_m
    if terrain.ramp is not None:
        r = terrain.ramp
        d = r.run_m + r.plateau_m / 2
        return (
            r.foot_xy_m[0] + d * math.cos(r.heading_rad),
            r.foot_xy_m[1] + d * math.sin(r.heading_rad),
        )
    if terrain.patches:
        return terrain.patches[len(terrain.patches) // 2].center_xy_m
    return (2.0, 1.0)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_preset_compiles_and_steps_without_warnings(name: str) -> None:
    terrain = make_terrain(name)
    spec = _spec(terrain)
    _add_free_box(spec, "box", (0.0, 0.0, 0.3), (0.2, 0.15, 0.05), 5.0)
    fx, fy = _feature_xy(terrain)
    body = spec.worldbody.add_body(name="ball", pos=[fx, fy, ground_height(terrain, fx, fy) + 0.2])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=1.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=round(2.0 / TIMESTEP_S))
    assert _warnings(data) == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos))
    box_z = data.body("box").xpos[2]
    assert box_z == pytest.approx(ground_height(terrain, 0.0, 0.0) + 0.05, abs=0.02)
    assert np.linalg.norm(data.qvel[:3]) < 0.05  # at rest


def test_names_and_contact_settings_match_params() -> None:
    for name, expected in (
        ("iso-c", {"ground"}),
        ("steps", {"ground", "bump_0", "bump_4"}),
        ("split-mu", {"ground", "patch_0"}),
    ):
        terrain = make_terrain(name)
        model = _spec(terrain).compile()
        names = {_geom_name(model, g) for g in range(model.ngeom)}
        assert expected <= names
        assert all(names), "every terrain geom is named"
        for g in range(model.ngeom):
            assert model.geom_priority[g] == terrain.priority
            assert model.geom_condim[g] == terrain.condim
            assert model.geom_contype[g] == terrain.contype
            assert model.geom_conaffinity[g] == terrain.conaffinity
            np.testing.assert_allclose(model.geom_solref[g], terrain.solref)
            assert model.geom_friction[g][1:] == pytest.approx(
                [terrain.torsional_friction_m, terrain.rolling_friction_m]
            )
        assert model.geom("ground").friction[0] == pytest.approx(terrain.friction_mu)
    model = _spec(make_terrain("iso-c")).compile()
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, "ground_hfield") >= 0
    split = make_terrain("split-mu")
    model = _spec(split).compile()
    assert model.geom("patch_0").friction[0] == pytest.approx(split.patches[0].friction_mu)


# --- heights ------------------------------------------------------------------------------------
def test_ground_height_matches_mujoco_ray_on_rough_ground() -> None:
    terrain = make_terrain("iso-e", seed=5)
    model = _spec(terrain).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    pts = rng.uniform((-2.9, -3.9), (22.9, 13.9), size=(300, 2))
    geom_id = np.zeros(1, np.int32)
    for x, y in pts:
        dist = mujoco.mj_ray(
            model, data, np.array([x, y, 2.0]), np.array([0, 0, -1.0]), None, 1, -1, geom_id
        )
        assert 2.0 - dist == pytest.approx(ground_height(terrain, x, y), abs=1e-6)
    assert math.isnan(ground_height(terrain, 30.0, 0.0))


def test_sphere_settles_at_ground_height_on_rough_ground() -> None:
    terrain = make_terrain("iso-d", seed=4)
    radius = 0.01
    rng = np.random.default_rng(1)
    pts = rng.uniform((-2.0, -3.0), (20.0, 12.0), size=(25, 2))
    spec = _spec(terrain)
    for k, (x, y) in enumerate(pts):
        _add_probe_sphere(spec, f"probe{k}", (x, y, ground_height(terrain, x, y) + 0.05), radius)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=1500)
    assert _warnings(data) == [0] * len(data.warning)
    errors = [
        data.body(f"probe{k}").xpos[2] - radius - ground_height(terrain, x, y)
        for k, (x, y) in enumerate(pts)
    ]
    assert np.max(np.abs(errors)) < 0.002, errors


def test_bump_and_ramp_heights() -> None:
    steps = make_terrain("steps")
    for bump in steps.bumps:
        assert ground_height(steps, *bump.center_xy_m) == pytest.approx(bump.height_m)
    hump = Bump(shape="cylinder", center_xy_m=(1.0, 0.0), length_m=0.5, width_m=0.3, height_m=0.05)
    terrain = TerrainParams(kind="steps", bumps=(hump,))
    assert ground_height(terrain, 1.0, 0.0) == pytest.approx(0.05)
    assert ground_height(terrain, 1.25, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert 0 < ground_height(terrain, 1.15, 0.0) < 0.05
    ramp = Ramp(foot_xy_m=(2.0, 0.0), slope=0.1, run_m=1.0, plateau_m=0.5, width_m=1.0)
    terrain = TerrainParams(kind="ramp", ramp=ramp)
    assert ground_height(terrain, 2.5, 0.0) == pytest.approx(0.05, abs=1e-9)
    assert ground_height(terrain, 3.25, 0.0) == pytest.approx(0.10, abs=1e-9)
    assert ground_height(terrain, 4.0, 0.0) == pytest.approx(0.05, abs=1e-9)
    assert ground_height(terrain, 1.0, 0.0) == pytest.approx(0.0, abs=1e-12)


def test_sphere_rests_on_bump_tops() -> None:
    terrain = make_terrain("bump")
    spec = _spec(terrain)
    for k, bump in enumerate(terrain.bumps):
        x, y = bump.center_xy_m
        _add_probe_sphere(spec, f"probe{k}", (x, y, bump.height_m + 0.05), 0.02)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=1000)
    for k, bump in enumerate(terrain.bumps):
        assert data.body(f"probe{k}").xpos[2] - 0.02 == pytest.approx(bump.height_m, abs=1e-3)
        assert _contact_partners(model, data, f"probe{k}_geom") == {f"bump_{k}"}


def _settle_box_on(terrain: TerrainParams, xy: tuple[float, float]) -> tuple:
    spec = _spec(terrain)
    half = (0.05, 0.05, 0.02)
    _add_free_box(spec, "box", (xy[0], xy[1], ground_height(terrain, *xy) + 0.03), half, 1.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=500)
    return model, data, half


@pytest.mark.parametrize("name", ["split-mu", "flat-patch", "ramp-patch"])
def test_box_rests_on_patch_top_without_ground_contact(name: str) -> None:
    if name == "split-mu":
        terrain = make_terrain("split-mu")
        indices = range(0, len(terrain.patches), 5)
    else:
        patch = Patch(center_xy_m=(2.0, -2.0), length_m=1.0, width_m=1.0, friction_mu=0.3)
        base = make_terrain("flat") if name == "flat-patch" else make_terrain("ramp")
        terrain = base.replace(patches=(patch,))
        indices = [0]
    for index in indices:
        patch = terrain.patches[index]
        model, data, half = _settle_box_on(terrain, patch.center_xy_m)
        assert data.body("box").xpos[2] == pytest.approx(terrain.patch_lift_m + half[2], abs=3e-4)
        partners = _contact_partners(model, data, "box_geom")
        assert partners and all(p.startswith("patch_") for p in partners), partners
        assert f"patch_{index}" in partners


def test_sphere_rests_on_patch_over_rough_ground() -> None:
    patch = Patch(center_xy_m=(3.0, 1.0), length_m=1.0, width_m=0.8, friction_mu=0.3)
    terrain = make_terrain("iso-d", seed=2).replace(patches=(patch,))
    rng = np.random.default_rng(3)
    pts = rng.uniform((2.6, 0.7), (3.4, 1.3), size=(10, 2))
    spec = _spec(terrain)
    for k, (x, y) in enumerate(pts):
        _add_probe_sphere(spec, f"probe{k}", (x, y, ground_height(terrain, x, y) + 0.03), 0.01)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=1000)
    for k, (x, y) in enumerate(pts):
        top = ground_height(terrain, x, y)
        assert data.body(f"probe{k}").xpos[2] - 0.01 == pytest.approx(top, abs=0.002)
        assert _contact_partners(model, data, f"probe{k}_geom") == {"patch_0"}


def _measured_mu(
    terrain: TerrainParams, xy: tuple[float, float], push_g: float, slider: str
) -> float:
    """Pushes a 1 kg slider with push_g * m g along +x; returns (F - m a) / (m g).

    slider "box": a free box (on planes and plane patches). "sphere": a sphere on three slide
    joints (no rotation, so it slides instead of rolling); used on heightfields, where a flat
    box face catches on the prism edges (see docs/terrain.md, open issues).
    """
    if slider == "box":
        model, data, _ = _settle_box_on(terrain, xy)
        body = "box"
    else:
        spec = _spec(terrain)
        z = ground_height(terrain, *xy) + 0.021
        body_spec = spec.worldbody.add_body(name="slider", pos=[xy[0], xy[1], z])
        for axis in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
            body_spec.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=list(axis))
        body_spec.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0], mass=1.0)
        model = spec.compile()
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data, nstep=500)
        body = "slider"
    gravity = -model.opt.gravity[2]
    mass = model.body(body).mass[0]
    force = push_g * mass * gravity
    data.body(body).xfrc_applied[0] = force
    mujoco.mj_step(model, data, nstep=50)  # sliding starts
    v0, t0 = data.qvel[0], data.time
    mujoco.mj_step(model, data, nstep=200)
    v1, t1 = data.qvel[0], data.time
    accel = (v1 - v0) / (t1 - t0)
    return (force - mass * accel) / (mass * gravity)


@pytest.mark.parametrize(
    ("ground", "slider"), [("flat", "box"), ("flat", "sphere"), ("ramp", "sphere")]
)
def test_slides_with_patch_friction(ground: str, slider: str) -> None:
    patch = Patch(center_xy_m=(2.0, -2.0), length_m=1.5, width_m=1.0, friction_mu=0.3)
    terrain = make_terrain(ground).replace(patches=(patch,))
    mu_patch = _measured_mu(terrain, (1.7, -2.0), push_g=0.45, slider=slider)
    assert mu_patch == pytest.approx(0.3, rel=0.05)
    mu_ground = _measured_mu(terrain, (-1.5, 1.0), push_g=0.8, slider=slider)
    assert mu_ground == pytest.approx(terrain.friction_mu, rel=0.05)
    # below the patch's friction nothing moves
    assert _measured_mu(terrain, (1.7, -2.0), push_g=0.2, slider=slider) == pytest.approx(
        0.2, abs=0.01
    )


def test_split_mu_band_is_right_of_the_s_path() -> None:
    terrain = make_terrain("split-mu")
    t = np.linspace(0.0, 20.0, 401)
    heading = np.arctan2(0.8 * np.cos(0.8 * t) + 0.5, 1.0)
    x, y = t, np.sin(0.8 * t) + 0.5 * t
    lift = terrain.patch_lift_m
    for side, expected in ((1.0, 0.0), (-1.0, lift)):  # left wheels: ground; right: patch
        wx = x - side * 0.2 * np.sin(heading)
        wy = y + side * 0.2 * np.cos(heading)
        np.testing.assert_allclose(ground_height(terrain, wx, wy), expected, atol=1e-12)
    # and every patch carries mu 0.3 on ground mu 0.6
    assert terrain.friction_mu == 0.6
    assert {p.friction_mu for p in terrain.patches} == {0.3}


# --- configuration ------------------------------------------------------------------------------
def test_unknown_preset_lists_names() -> None:
    with pytest.raises(ConfigError) as err:
        make_terrain("mud")
    message = str(err.value)
    assert "\n" not in message
    for name in PRESET_NAMES:
        assert name in message


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"cell_m": -0.05}, "cell_m"),
        ({"cell_m": 0.07}, "x_range_m"),
        ({"kind": "mud"}, "kind"),
        ({"iso_class": "F"}, "iso_class"),
        ({"x_range_m": (5.0, -3.0)}, "x_range_m"),
        ({"y_range_m": (1.0, 14.0)}, "y_range_m"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"condim": 2}, "condim"),
        ({"friction_mu": 0.0}, "friction_mu"),
        ({"solref": (0.01,)}, "solref"),
        ({"solref": (-1.0, 1.0)}, "solref"),
        ({"iso_min_wavelength_m": 0.05}, "iso_min_wavelength_m"),
        ({"iso_max_wavelength_m": 0.08}, "iso_max_wavelength_m"),
        ({"patch_lift_m": 0.0}, "patch_lift_m"),
        ({"bumps": (Bump(),)}, "bumps"),
        ({"kind": "steps"}, "bumps"),
        ({"kind": "ramp"}, "ramp"),
        (
            {"patches": ({"center_xy_m": (1.0, 1.0), "friction_mu": -0.3},)},
            "patches[0].friction_mu",
        ),
        ({"patches": ({"center_xy_m": (50.0, 1.0)},)}, "patches[0]"),
        ({"patches": ({"colour": "red"},)}, "patches[0]"),
        ({"kind": "iso", "patches": (Patch(yaw_rad=0.3),)}, "patches[0].yaw_rad"),
    ],
)
def test_bad_field_raises_config_error_naming_it(changes: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=rf"terrain\.{re.escape(field)}"):
        TerrainParams.from_dict({**TerrainParams().to_dict(), **changes})


@pytest.mark.parametrize(
    ("cls", "changes", "field"),
    [
        (Bump, {"shape": "cone"}, "shape"),
        (Bump, {"height_m": -0.05}, "height_m"),
        (Ramp, {"slope": 2.0}, "slope"),
        (Ramp, {"run_m": 0.0}, "run_m"),
        (Patch, {"length_m": -1.0}, "length_m"),
    ],
)
def test_bad_feature_field(cls: type, changes: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        cls(**changes)


def test_unknown_field_lists_allowed() -> None:
    with pytest.raises(ConfigError, match="allowed: .*cell_m"):
        TerrainParams.from_dict({"cell_size": 0.05})
    with pytest.raises(ConfigError, match="cell_m"):
        TerrainParams().replace(cell_size=0.05)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_dict_round_trip(name: str) -> None:
    terrain = make_terrain(name, seed=3)
    table = terrain.to_dict()
    again = TerrainParams.from_dict(table)
    assert again == terrain
    assert again.to_dict() == table

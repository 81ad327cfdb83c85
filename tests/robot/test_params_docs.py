"""Each robot number has one source, RobotParams' field metadata; docs and scenarios follow it."""

import dataclasses
import re
import shutil
import typing

import pytest

from ssmr_mj import docs_tables
from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.reference import MAX_PHYSICS_TIMESTEP_S
from ssmr_mj.robot.params import (
    SOURCES,
    RobotParams,
    override_fields,
    param_fields,
    uncertain_bounds,
)
from ssmr_mj.scenario.core import (
    DEFAULT_PHYSICS_TIMESTEP_S,
    PLANT_NAMES,
    UNCERTAIN_PARAMETERS,
    RobotOverrides,
    Scenario,
    check_override_bounds,
    parse_scenario,
)
from ssmr_mj.scenario.tomlio import to_plain

ROOT = docs_tables.REPO_ROOT

# The bounds `robot.<field>` had before they moved into RobotParams: they must not change.
OLD_BOUNDS = {
    "payload_mass_kg": {"ge": 0.0, "le": 18.0},
    "payload_offset_m": {"ge": -0.5, "le": 0.5},
    "tyre_friction": {"gt": 0.0, "le": 2.0},
    "motor_inertia_kgm2": {"ge": 0.1e-4, "le": 0.7e-4},
    "gearbox_inertia_kgm2": {"ge": 3.2e-4, "le": 9.6e-4},
    "driven_pulley_inertia_kgm2": {"ge": 2.8e-4, "le": 7.2e-4},
    "wheel_spin_inertia_kgm2": {"ge": 0.05, "le": 0.15},
    "drive_damping_nms": {"ge": 0.06, "le": 0.12},
    "shaft_friction_nm": {"ge": 0.02, "le": 0.15},
    "belt_span_stiffness_npm": {"ge": 1.0e4, "le": 1.0e6},
    "belt_damping_ratio": {"ge": 0.05, "le": 0.1},
}
NOT_DRAWN = ("payload_mass_kg", "payload_offset_m", "tyre_friction")
TABLE_1 = (
    "mass_kg",
    "yaw_inertia_kgm2",
    "wheelbase_m",
    "track_m",
    "wheel_radius_m",
    "driven_pulley_radius_m",
    "driving_pulley_radius_m",
    "gearbox_ratio",
)
# The nominal robot as run ids hash it (Scenario.canonical): the metadata must not change it.
NOMINAL = {
    "mass_kg": 18.0,
    "yaw_inertia_kgm2": 2.12,
    "wheelbase_m": 0.6,
    "track_m": 0.4,
    "wheel_radius_m": 0.15,
    "driven_pulley_radius_m": 0.06,
    "driving_pulley_radius_m": 0.03,
    "gearbox_ratio": 20.0,
    "wheel_mass_kg": 2.0,
    "wheel_width_m": 0.06,
    "arm_mass_kg": 1.5,
    "payload_mass_kg": 0.0,
    "payload_offset_m": [0.0, 0.0, 0.1],
    "motor_inertia_kgm2": 0.4e-4,
    "gearbox_inertia_kgm2": 6.4e-4,
    "driven_pulley_inertia_kgm2": 5.0e-4,
    "wheel_spin_inertia_kgm2": 0.10,
    "drive_damping_nms": 0.09,
    "shaft_friction_nm": 0.085,
    "motor_torque_limit_nm": 0.25,
    "belt_span_stiffness_npm": 1.0e6,
    "belt_damping_ratio": 0.07,
    "tyre_friction": 0.6,
    "tyre_shape": "sphere",
    "arm_length_m": 0.15,
    "hinge_height_m": 0.10,
    "arms_trailing": True,
    "damper_lever_m": 0.10,
    "damper_length_m": 0.20,
    "suspension_sag_m": 0.015,
    "suspension_damping_ratio": 0.8,
    "suspension_bump_travel_m": 0.04,
    "suspension_rebound_travel_m": 0.04,
}
MINIMAL = """
duration_s = 2.0
plant = "reference"
[trajectory]
kind = "s"
[controller]
name = "kinematic_pid"
"""


def _bounds(meta):
    return {k: meta[k] for k in ("ge", "gt", "le", "lt") if k in meta}


# --------------------------------------------------------------------------------------------
# the metadata
# --------------------------------------------------------------------------------------------
def test_every_field_has_doc_unit_and_source():
    for f in param_fields():
        meta = f.metadata
        assert meta["doc"] and "\n" not in meta["doc"], f.name
        assert isinstance(meta["unit"], str), f.name
        assert meta["source"].startswith(SOURCES), f.name
        assert meta["source"].startswith("Table 1") == (f.name in TABLE_1), f.name
        if meta["source"].startswith("assumed"):
            assert meta["source"].removeprefix("assumed: ").strip(), f"{f.name}: say why"


def test_nominal_robot_is_unchanged():
    assert to_plain(RobotParams()) == NOMINAL
    assert [f.name for f in param_fields()] == list(NOMINAL)


def test_nominal_values_lie_inside_their_bounds():
    robot = RobotParams()
    for f in override_fields():
        value = getattr(robot, f.name)
        check_override_bounds(f"robot.{f.name}", value)


def test_drive_damping_bounds_are_the_sum_of_the_papers_ranges():
    meta = {f.name: f.metadata for f in override_fields()}["drive_damping_nms"]
    pairs = re.findall(r"in \[([\d.]+), ([\d.]+)\]", meta["bounds_source"])
    assert len(pairs) == 2
    assert sum(float(low) for low, _ in pairs) == pytest.approx(meta["ge"])
    assert sum(float(high) for _, high in pairs) == pytest.approx(meta["le"])


# --------------------------------------------------------------------------------------------
# scenario overrides derive from it
# --------------------------------------------------------------------------------------------
def test_overrides_are_exactly_the_fields_with_bounds():
    params = {f.name: f for f in override_fields()}
    overrides = {f.name: f for f in dataclasses.fields(RobotOverrides)}
    assert set(overrides) == set(params) == set(OLD_BOUNDS)
    hints = typing.get_type_hints(RobotOverrides)
    param_hints = typing.get_type_hints(RobotParams)
    for name, f in overrides.items():
        assert f.default is None
        assert dict(f.metadata) == dict(params[name].metadata)
        assert hints[name] == param_hints[name] | None


def test_override_bounds_keep_their_numbers():
    for f in dataclasses.fields(RobotOverrides):
        assert _bounds(f.metadata) == OLD_BOUNDS[f.name], f.name
    drawn = {k: (v["ge"], v["le"]) for k, v in OLD_BOUNDS.items() if k not in NOT_DRAWN}
    assert UNCERTAIN_PARAMETERS == uncertain_bounds() == drawn
    assert list(UNCERTAIN_PARAMETERS) == list(drawn)  # the Monte Carlo key order


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            "drive_damping_nms = 0.5",
            "f: robot.drive_damping_nms: must be in [0.06, 0.12], got 0.5",
        ),
        ("tyre_friction = 0", "f: robot.tyre_friction: must be in (0, 2], got 0"),
        (
            "motor_inertia_kgm2 = 1.0",
            "f: robot.motor_inertia_kgm2: must be in [1e-05, 7e-05], got 1",
        ),
        (
            "payload_offset_m = [0, 0, 2]",
            "f: robot.payload_offset_m[2]: must be in [-0.5, 0.5], got 2",
        ),
        ("payload_mass_kg = -1", "f: robot.payload_mass_kg: must be in [0, 18], got -1"),
    ],
)
def test_override_errors_keep_their_format(table, message):
    with pytest.raises(ConfigError) as error:
        parse_scenario(f"{MINIMAL}\n[robot]\n{table}\n", source="f")
    assert str(error.value) == message


def test_set_bounds_and_monte_carlo_bounds_are_the_metadata():
    with pytest.raises(ConfigError) as error:
        check_override_bounds("robot.mass_kg", None)
    allowed = ", ".join(f"robot.{f.name}" for f in dataclasses.fields(RobotOverrides))
    assert str(error.value) == f"robot.mass_kg: not a robot override; allowed: {allowed}"
    for name, (low, high) in UNCERTAIN_PARAMETERS.items():
        check_override_bounds(f"robot.{name}", low)
        check_override_bounds(f"robot.{name}", high)
        with pytest.raises(ConfigError, match=rf"robot\.{name}: must be in"):
            check_override_bounds(f"robot.{name}", high * 1.01)


def test_assumed_friction_takes_the_tyre_frictions_bounds():
    # controller.assumed_friction repeats robot.tyre_friction's bounds: they must agree.
    meta = {f.name: f.metadata for f in override_fields()}["tyre_friction"]
    high = meta["le"]
    parse_scenario(f"{MINIMAL}assumed_friction = {high!r}\n", source="f")
    for bad in (meta["gt"], high * 1.001):
        with pytest.raises(ConfigError, match="controller.assumed_friction: must be in"):
            parse_scenario(f"{MINIMAL}assumed_friction = {bad!r}\n", source="f")


# --------------------------------------------------------------------------------------------
# the docs derive from it
# --------------------------------------------------------------------------------------------
def test_committed_tables_are_current():
    stale = docs_tables.stale_tables(ROOT)
    assert not stale, f"run `python -m ssmr_mj.docs_tables` to rewrite: {stale}"


def test_docs_tables_check_and_rewrite(tmp_path, capsys):
    for relative in {path for path, _ in docs_tables.TABLES.values()}:
        (tmp_path / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / relative, tmp_path / relative)
    readme = tmp_path / "mjcf/README.md"
    readme.write_text(readme.read_text().replace("| `mass_kg` | total mass m | 18 |", "| x |"))
    assert docs_tables.main(["--check", "--root", str(tmp_path)]) == 1
    assert "robot-params is stale" in capsys.readouterr().out
    assert docs_tables.main(["--root", str(tmp_path)]) == 0
    assert docs_tables.main(["--check", "--root", str(tmp_path)]) == 0
    assert readme.read_text() == (ROOT / "mjcf/README.md").read_text()


def test_derived_table_follows_the_parameters():
    table = docs_tables.derived_table(RobotParams(belt_span_stiffness_npm=1e5))
    assert "| belt tendon stiffness 2 k_span | 2e5 N/m |" in table
    assert "21.3 Hz" in table


def _interval(text):
    """Returns ({ge|gt: low, le|lt: high}) of an interval such as "(0, 2]" or ">= 0"."""
    match = re.match(r"\s*([\[(])([-\d.e]+), ([-\d.e]+)([\])])", text)
    if match:
        low = "ge" if match[1] == "[" else "gt"
        high = "le" if match[4] == "]" else "lt"
        return {low: float(match[2]), high: float(match[3])}
    match = re.match(r"\s*(>=|>) ([-\d.e]+)", text)
    if match:
        return {"ge" if match[1] == ">=" else "gt": float(match[2])}
    return {}


def test_scenarios_md_top_level_table_matches_the_fields():
    # Scenario's own fields carry their bounds; the Schema table repeats them: check it.
    text = (ROOT / "docs/scenarios.md").read_text()
    table = text.split("Top level (all optional):", 1)[1].split("\n\n", 2)[1]
    rows = {}
    for line in table.splitlines()[2:]:
        key, _, default, allowed = (cell.strip() for cell in line.strip("|").split("|"))
        rows[key.strip("`")] = (default, allowed)
    fields = {f.name: f for f in dataclasses.fields(Scenario) if f.init}
    checked = 0
    for key, (default, allowed) in rows.items():
        bounds = _bounds(fields[key].metadata)
        if bounds:
            assert _interval(allowed) == pytest.approx(bounds), key
            checked += 1
        choices = fields[key].metadata.get("choices")
        if choices:
            assert allowed == ", ".join(f"`{c}`" for c in choices), key
        if isinstance(fields[key].default, float):
            assert float(default) == fields[key].default, key
    assert checked == 5
    assert f"reference <= {MAX_PHYSICS_TIMESTEP_S:g}" in rows["physics_timestep_s"][1]
    steps = rows["physics_timestep_s"][0]
    assert steps == ", ".join(f"{v:g} ({k})" for k, v in DEFAULT_PHYSICS_TIMESTEP_S.items())
    assert rows["plant"][0] == f"`{PLANT_NAMES[0]}`"


# --------------------------------------------------------------------------------------------
# docs/model.md states the paper's numbers and bounds in prose tables: check them against it
# --------------------------------------------------------------------------------------------
def _model_md_rows(heading):
    text = (ROOT / "docs/model.md").read_text()
    section = text.split(heading, 1)[1].split("\n#", 1)[0]
    rows = [line.strip("|").split("|") for line in section.splitlines() if line.startswith("| ")]
    return [[cell.strip() for cell in row] for row in rows[1:]]


def _first_number(text):
    return float(re.match(r"\s*(-?[\d.]+(?:e-?\d+)?)", text)[1])


MODEL_SYMBOLS = {
    "m": "mass_kg",
    "J": "yaw_inertia_kgm2",
    "l": "wheelbase_m",
    "b": "track_m",
    "r": "wheel_radius_m",
    "R": "driven_pulley_radius_m",
    "R1": "driving_pulley_radius_m",
    "k_g": "gearbox_ratio",
    "tau_max": "motor_torque_limit_nm",
    "f_k": "tyre_friction",
    "k_span": "belt_span_stiffness_npm",
    "c_eq": "drive_damping_nms",
    "A_f": "shaft_friction_nm",
}


def test_model_md_numbers_are_the_parameters():
    robot = RobotParams()
    seen = set()
    for _, symbol, value, _ in _model_md_rows("### 2.1 Numbers"):
        if symbol in MODEL_SYMBOLS:
            name = MODEL_SYMBOLS[symbol]
            assert _first_number(value) == getattr(robot, name), symbol
            seen.add(symbol)
    assert seen == set(MODEL_SYMBOLS)


def test_model_md_drivetrain_bounds_are_the_override_bounds():
    meta = {f.name: f.metadata for f in override_fields()}
    by_symbol = {
        "J_m": "motor_inertia_kgm2",
        "J_g": "gearbox_inertia_kgm2",
        "J_R": "driven_pulley_inertia_kgm2",
        "J_r": "wheel_spin_inertia_kgm2",
        "A_f": "shaft_friction_nm",
    }
    damping = []
    for parameter, bounds, _ in _model_md_rows("### 2.2 Drivetrain bounds"):
        symbol = parameter.split()[-1]
        match = re.match(r"([\d.]+)-([\d.]+) (kg cm\^2|kg m\^2|N m s/rad|N m)$", bounds)
        if symbol in ("c_t", "c_r"):
            damping.append((float(match[1]), float(match[2])))
        if symbol not in by_symbol:
            continue
        field_meta = meta[by_symbol[symbol]]
        scale = field_meta["paper_unit"][1] if match[3] == "kg cm^2" else 1.0
        assert (float(match[1]) * scale, float(match[2]) * scale) == pytest.approx(
            (field_meta["ge"], field_meta["le"])
        ), symbol
        del by_symbol[symbol]
    assert not by_symbol
    drive = meta["drive_damping_nms"]
    assert [sum(pair) for pair in zip(*damping, strict=True)] == pytest.approx(
        [drive["ge"], drive["le"]]
    )


def _prose_numbers(robot):
    """Phrases of the READMEs' prose that repeat RobotParams numbers, built from them."""
    r = robot
    mm = 1000
    return {
        "README.md": [
            f"{r.suspension_sag_m * mm:g} mm static sag, damping ratio "
            f"{r.suspension_damping_ratio:g}, +-{r.suspension_bump_travel_m * mm:g} mm travel",
            f"a torque-limited motor ({r.motor_torque_limit_nm:g} N m)",
            f"(ratio {r.gearbox_ratio:g})",
            f"(ratio {r.belt_ratio:g}, both belt spans)",
            f"{r.mass_kg:g} kg, yaw inertia {r.yaw_inertia_kgm2:g} kg m^2, "
            f"l = {r.wheelbase_m:g} m, b = {r.track_m:g} m, r = {r.wheel_radius_m:g} m",
        ],
        "mjcf/README.md": [
            f"gear {r.gearbox_ratio:g} and a torque limit of +-{r.motor_torque_limit_nm:g} N m",
            f"With h = {r.hinge_height_m:.2f} m and a = {r.arm_length_m:.2f} m that is "
            f"{r.hinge_height_m / r.arm_length_m:.2f} F_x",
            f"theta_gearbox = {r.belt_ratio:g} theta_wheel",
        ],
    }


def test_readme_prose_repeats_the_parameters():
    # Prose cannot be generated; where it repeats a number, the number must be RobotParams'.
    for relative, phrases in _prose_numbers(RobotParams()).items():
        text = " ".join((ROOT / relative).read_text().split())
        for phrase in phrases:
            assert phrase in text, f"{relative}: {phrase!r} (from RobotParams) not found"

"""Scenario files: the library parses, round-trips, and bad input fails with one clear line."""

import copy
import json
import math
import subprocess
import sys
import tomllib

import pytest

from ssmr_mj.cli import main
from ssmr_mj.errors import ConfigError
from ssmr_mj.faults import EVENT_TYPES
from ssmr_mj.scenario.core import (
    UNCERTAIN_PARAMETERS,
    apply_sets,
    library_dir,
    list_library,
    load_scenario,
    parse_scenario,
    set_key_path,
    split_key_path,
)
from ssmr_mj.scenario.tomlio import dumps

LIBRARY = [name for name, kind, _ in list_library() if kind == "scenario"]

MINIMAL = """
description = "minimal"
duration_s = 2.0
plant = "reference"
[trajectory]
kind = "s"
[controller]
name = "kinematic_pid"
"""


def test_library_has_the_issue_scenarios():
    names = {name for name, _, _ in list_library()}
    required = {
        "s-flat",
        "figure8-flat",
        "s-iso-b",
        "s-iso-d",
        "figure8-iso-b",
        "figure8-iso-d",
        "s-split-mu",
        "s-bump",
        "s-payload-step",
        "s-lost-wheel",
        "s-low-mu",
        "paper",
    }
    assert required <= names
    assert dict((n, k) for n, k, _ in list_library())["paper"] == "batch"
    assert all(kind != "invalid" for _, kind, _ in list_library())


@pytest.mark.parametrize("name", LIBRARY)
def test_library_scenario_round_trips(name):
    scenario = load_scenario(name)
    assert scenario.name == name and scenario.description
    text = scenario.to_toml()
    again = parse_scenario(text, source="round-trip")
    assert again == scenario
    assert again.to_toml() == text  # written back unchanged
    assert again.run_id() == scenario.run_id()


def test_round_trip_keeps_every_section():
    text = """
name = "all"
description = "every section"
duration_s = 3.5
seed = 7
plant = "mujoco"
lookahead_m = 0.25
physics_timestep_s = 0.002
control_period_s = 0.01
[trajectory]
kind = "spline"
waypoints_m = [[0, 0], [2, 1], [4, -1], [6, 0]]
speed_mps = 0.6
[start]
kind = "pose"
x_m = 0.1
yaw_rad = 0.2
v_x_mps = 0.5
[terrain]
preset = "iso-b"
seed = 4
[[terrain.patches]]
center_xy_m = [2.0, 0.0]
length_m = 1.0
width_m = 1.0
friction_mu = 0.2
[robot]
payload_mass_kg = 3
payload_offset_m = [0.1, 0.0, 0.1]
drive_damping_nms = 0.1
[controller]
name = "coordinated_arc"
[controller.gains.chassis]
preset = "paper"
[[events]]
kind = "push"
t_s = 1
force_n = [10, 20]
[[events]]
kind = "encoder_noise"
t_s = 2.0
wheel = "fl"
"""
    scenario = parse_scenario(text, source="x.toml")
    assert scenario.robot.payload_mass_kg == 3.0 and isinstance(
        scenario.robot.payload_mass_kg, float
    )
    assert scenario.trajectory.params["waypoints_m"] == [
        [0.0, 0.0],
        [2.0, 1.0],
        [4.0, -1.0],
        [6.0, 0.0],
    ]
    assert scenario.start.kind == "pose" and scenario.start.yaw_rad == 0.2
    assert scenario.terrain_params().patches[0].friction_mu == 0.2
    assert scenario.controller.gains == {"chassis": {"preset": "paper"}}
    assert [e.kind for e in scenario.events] == ["push", "encoder_noise"]
    assert parse_scenario(scenario.to_toml(), source="y") == scenario
    assert tomllib.loads(scenario.to_toml())["events"][0]["force_n"] == [10.0, 20.0]


def _error(text, source="bad.toml"):
    with pytest.raises(ConfigError) as info:
        parse_scenario(text, source=source)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{source}: ")
    return message


BASE = {
    "description": "minimal",
    "duration_s": 2.0,
    "plant": "reference",
    "trajectory": {"kind": "s"},
    "controller": {"name": "kinematic_pid"},
}

PUSH = {"kind": "push", "t_s": 1.0}


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"colour": "red"}, "colour: unknown key; allowed in the top level: name,"),
        ({"duration_s": -1.0}, "duration_s: must be in (0, 3600]"),
        ({"duration_s": "long"}, "duration_s: must be a finite number, got 'long'"),
        ({"duration_s": math.nan}, "duration_s: must be a finite number, got nan"),
        ({"plant": "gazebo"}, "plant: must be one of mujoco, reference"),
        ({"seed": 1.5}, "seed: must be an integer"),
        ({"control_period_s": 0.0013}, "control_period_s: must be a whole multiple"),
        ({"trajectory.kind": "zigzag"}, "trajectory.kind: must be one of s, figure8"),
        ({"trajectory.amplitude": 2.0}, "trajectory.amplitude: unknown key for kind s"),
        ({"trajectory.amplitude_m": "big"}, "trajectory.amplitude_m: must be a finite number"),
        (
            {"start.kind": "rest", "start.x_m": 1.0},
            'start.x_m: only allowed with start.kind = "pose"',
        ),
        ({"terrain.kind": "iso"}, "terrain: the reference plant is flat ground only"),
        ({"terrain.preset": "moon"}, "terrain.preset: must be one of flat,"),
        ({"terrain.friction_mu": -0.1}, "terrain.friction_mu: must be > 0"),
        ({"terrain.width": 3}, "terrain: unknown field(s) ['width']"),
        ({"robot.mass_kg": 20.0}, "robot.mass_kg: unknown key; allowed in robot: payload_mass_kg"),
        ({"robot.drive_damping_nms": 0.5}, "robot.drive_damping_nms: must be in [0.06, 0.12]"),
        ({"robot.payload_offset_m": [0, 0]}, "robot.payload_offset_m: must be a list of 3"),
        (
            {"robot.payload_offset_m": [0, 0, 2]},
            "robot.payload_offset_m[2]: must be in [-0.5, 0.5]",
        ),
        ({"controller.name": "nobody"}, "controller.name: unknown controller 'nobody'"),
        ({"controller.gains.k_p": 3}, "controller.gains.k_p: unknown gain; allowed: k_p_1ps"),
        ({"controller.gains.k_p_1ps": "x"}, "controller.gains.k_p_1ps: must be a finite number"),
        (
            {"controller.gains.encoder": "gps"},
            "controller.gains: gains.encoder: 'motor' or 'wheel'",
        ),
        ({"events": [{"kind": "meteor"}]}, "events[0].kind: must be one of payload_step,"),
        ({"events": [{**PUSH, "t_s": 9.0}]}, "events[0].t_s: must be within the run"),
        ({"events": [{**PUSH, "wheel": "fl"}]}, "events[0].wheel: unknown key; allowed"),
        (
            {"events": [{"kind": "belt_tooth_skip"}]},
            "events[0].kind: belt_tooth_skip needs plant mujoco",
        ),
        ({"events": [{"kind": "weak_damper"}]}, "events[0].kind: weak_damper needs plant mujoco"),
        (
            {"events": [{"kind": "wheel_torque_loss", "wheel": "left"}]},
            "events[0].wheel: must be one of fl, fr, rl, rr",
        ),
        (
            {"events": [{"kind": "torque_saturation", "limit_nm": 1.0}]},
            "events[0].limit_nm: must be in (0, 0.25]",
        ),
        (
            {"events": [PUSH, {**PUSH, "force_n": [1, "x"]}]},
            "events[1].force_n[1]: must be a finite",
        ),
        ({"events": 3}, "events: must be an array of tables"),
        (
            {"robot.tyre_friction": 0.4, "terrain.friction_mu": 0.5},
            "robot.tyre_friction: give either",
        ),
        ({"batch.scenarios": []}, "batch: this is a batch file"),
        ({"trajectory": 5}, "trajectory: must be a table, got 5"),
    ],
)
def test_bad_input_is_one_line_naming_file_key_and_allowed(changes, expected):
    raw = copy.deepcopy(BASE)
    for path, value in changes.items():
        set_key_path(raw, path, value)
    message = _error(dumps(raw))
    assert expected in message, message


def test_bad_toml_is_one_line():
    message = _error("x = [1,\n" + MINIMAL)
    assert "bad.toml: not valid TOML (" in message


def test_unknown_top_level_key_lists_what_is_allowed():
    message = _error("speed = 3\n" + MINIMAL)
    for allowed in ("duration_s", "plant", "trajectory", "events"):
        assert allowed in message


def test_every_event_kind_has_defaults_that_parse_on_mujoco():
    for kind in EVENT_TYPES:
        text = (
            MINIMAL.replace('"reference"', '"mujoco"')
            + f'\n[[events]]\nkind = "{kind}"\nt_s = 1.0\n'
        )
        scenario = parse_scenario(text, source=kind)
        assert scenario.events[0].kind == kind


def test_set_overrides_any_field(tmp_path):
    path = tmp_path / "mini.toml"
    path.write_text(MINIMAL + '\n[[events]]\nkind = "push"\nt_s = 1.0\n')
    scenario = load_scenario(
        str(path),
        [
            "duration_s=1.5",
            "robot.payload_mass_kg=2",
            "controller.gains.k_p_1ps=12.5",
            "events[0].force_n=[0, 30]",
            "trajectory.amplitude_m=0.5",
            "terrain.friction_mu=0.5",
            'description="with sets"',
        ],
    )
    assert scenario.duration_s == 1.5 and scenario.robot.payload_mass_kg == 2.0
    assert scenario.controller.gains == {"k_p_1ps": 12.5}
    assert scenario.events[0].force_n == (0.0, 30.0)
    assert scenario.trajectory.params == {"amplitude_m": 0.5}
    assert scenario.ground_friction() == 0.5
    assert scenario.description == "with sets"
    with pytest.raises(
        ConfigError, match=r"mini.toml \(with --set\): robot.payload_mass_kg: must be in"
    ):
        load_scenario(str(path), ["robot.payload_mass_kg=100"])
    with pytest.raises(ConfigError, match=r"mini.toml: --set duration_s: expected key.path=value"):
        load_scenario(str(path), ["duration_s"])
    with pytest.raises(
        ConfigError, match=r"mini.toml: --set events\[3\].t_s: index \[3\] is out of range"
    ):
        load_scenario(str(path), ["events[3].t_s=1"])


def test_key_paths_and_set_values():
    assert split_key_path("a.b[2].c") == ["a", "b", 2, "c"]
    assert split_key_path("events[0]") == ["events", 0]
    for bad in ("", "[0]", "a..b", "a.[x]"):
        with pytest.raises(ConfigError):
            split_key_path(bad)
    raw = apply_sets({}, ["x=1", "y=true", "z=B", "w=[1, 2]", 'v="q"'])
    assert raw == {"x": 1, "y": True, "z": "B", "w": [1, 2], "v": "q"}


def test_library_lookup_errors_name_the_library():
    with pytest.raises(ConfigError, match="no such file or library name; library: .*figure8-flat"):
        load_scenario("s-nowhere")


def test_uncertain_parameters_are_spec_bounds():
    assert UNCERTAIN_PARAMETERS["motor_inertia_kgm2"] == (0.1e-4, 0.7e-4)
    assert UNCERTAIN_PARAMETERS["shaft_friction_nm"] == (0.02, 0.15)
    assert UNCERTAIN_PARAMETERS["wheel_spin_inertia_kgm2"] == (0.05, 0.15)
    assert "payload_mass_kg" not in UNCERTAIN_PARAMETERS


def test_friction_reaches_both_plants():
    s = parse_scenario(MINIMAL + "\n[robot]\ntyre_friction = 0.35\n", source="f")
    assert s.true_robot().tyre_friction == 0.35
    m = s.replace(plant="mujoco")
    assert m.terrain_params().friction_mu == 0.35
    low = parse_scenario(MINIMAL + '\n[terrain]\npreset = "low-mu"\n', source="g")
    assert low.true_robot().tyre_friction == 0.3
    assert low.controller_robot().tyre_friction == 0.3  # told the true ground by default
    assert low.controller_robot().payload_mass_kg == 0.0
    told = parse_scenario(
        MINIMAL.replace('"kinematic_pid"', '"kinematic_pid"\nassumed_friction = 0.6')
        + '\n[terrain]\npreset = "low-mu"\n',
        source="h",
    )
    assert told.controller_robot().tyre_friction == 0.6 and told.true_robot().tyre_friction == 0.3
    assert parse_scenario(told.to_toml(), source="i") == told


def test_run_ids_are_content_hashes():
    a = parse_scenario(MINIMAL, source="a", name="one")
    b = parse_scenario(MINIMAL.replace('"minimal"', '"other words"'), source="b", name="two")
    assert a.run_id() == b.run_id()  # name and description are not content
    c = parse_scenario(MINIMAL.replace("duration_s = 2.0", "duration_s = 2"), source="c")
    assert c.run_id() == a.run_id()  # 2 and 2.0 are the same value
    d = parse_scenario(MINIMAL.replace("duration_s = 2.0", "duration_s = 2.5"), source="d")
    assert d.run_id() != a.run_id()
    default = parse_scenario(MINIMAL.replace("duration_s = 2.0", ""), source="e")
    explicit = parse_scenario(MINIMAL.replace("duration_s = 2.0", "duration_s = 20.0"), source="f")
    assert default.run_id() == explicit.run_id()  # the S path's own duration is 20 s


def test_run_ids_are_the_same_in_another_process():
    ids = {name: load_scenario(name).run_id() for name in LIBRARY}
    code = (
        "import json; from ssmr_mj.scenario.core import load_scenario, list_library; "
        "print(json.dumps({n: load_scenario(n).run_id() for n, k, _ in list_library() "
        "if k == 'scenario'}))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONHASHSEED": "123", "PATH": ""},
    )
    assert json.loads(out.stdout) == ids


def test_cli_scenarios_lists_one_line_each(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(list(library_dir().glob("*.toml")))
    assert any(line.startswith("paper ") and line.endswith("[batch]") for line in lines)
    assert any(line.startswith("s-lost-wheel ") for line in lines)


def test_cli_run_scenario_prints_events_and_metrics(capsys):
    argv = ["run", "--scenario", "s-lost-wheel", "--set", "duration_s=1.5", "--no-log"]
    argv += ["--set", "events[0].t_s=0.5", "--set", "plant=reference", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "completed" and out["scenario"] == "s-lost-wheel"
    assert "log" not in out
    # the fault, then the controller's detection of it three periods later
    assert out["events"][0] == [pytest.approx(0.5), "event: wheel_torque_loss wheel=fl, factor=0.0"]
    assert out["events"][1][0] == pytest.approx(0.53)
    assert out["events"][1][1].startswith("controller: wheel fault: fl gives no torque")
    assert (
        out["e_x_rms"] > 0
        and out["run_id"]
        == load_scenario(
            "s-lost-wheel", ["duration_s=1.5", "events[0].t_s=0.5", "plant=reference"]
        ).run_id()
    )


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--scenario", "s-flat", "--controller", "x"], "--controller: unknown controller 'x'"),
        (
            ["--scenario", "s-flat", "--set", "seed=-2"],
            "s-flat.toml (with --set): seed: must be >= 0",
        ),
        (["--scenario", "nowhere"], "scenario 'nowhere': no such file or library name"),
        (["--trajectory", "s", "--set", "a=1"], "command line (with --set): a: unknown key"),
        (["--scenario", "s-flat", "--plant", "moon"], "--plant: must be one of mujoco, reference"),
    ],
)
def test_cli_run_scenario_errors_are_one_line(capsys, argv, expected):
    assert main(["run", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ssmr run: error: ") and "\n" not in err and expected in err, err


def test_cli_flags_override_the_scenario_they_are_given_with(capsys):
    argv = ["run", "--scenario", "s-flat", "--plant", "reference", "--duration", "0.3"]
    assert main([*argv, "--controller", "kinematic_pid", "--no-log", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = load_scenario(
        "s-flat", ["plant=reference", "duration_s=0.3", "controller.name=kinematic_pid"]
    )
    # s-flat's own gains are its controller's: a flag that changes the controller drops them
    assert out["run_id"] == expected.run_id() and out["controller"] == "kinematic_pid"

"""docs/foxglove-layout.json: a Foxglove/Lichtblick layout whose every path exists in a run log.

The format is the one Foxglove exports and imports ("Import from file...") and Lichtblick
reads: ``configById`` (panel id ``Type!name`` -> config), ``layout`` (a react-mosaic tree of
those ids), ``globalVariables``, ``userNodes``, ``playbackConfig``.
"""

import json
import re
from pathlib import Path

import pytest

from ssmr_mj.log.mcap import open_log
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"
PATH = re.compile(r"^(/[a-z_]+)\.([a-z_]+)(?:\[(\d+)\])?$")


@pytest.fixture(scope="module")
def layout():
    return json.loads(LAYOUT.read_text())


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("layout") / "run.mcap"
    scenario = load_scenario("s-flat", ["duration_s=0.3", "plant='reference'"])
    assert run_scenario(scenario, logger_factory=scenario_logger(path)).status == "completed"
    return open_log(path)


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_the_layout_has_the_exported_shape_and_every_panel_is_placed(layout):
    assert set(layout) == {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    placed = _leaves(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"])
    types = sorted(panel.split("!")[0] for panel in placed)
    assert types == ["3D", "Plot", "Plot", "Plot", "RosOut"]


def test_every_plot_path_is_a_number_in_the_logs_messages(layout, log):
    values = []
    for panel, config in layout["configById"].items():
        if not panel.startswith("Plot!"):
            continue
        for series in config["paths"]:
            match = PATH.match(series["value"])
            assert match, series["value"]
            topic, field, index = match.groups()
            *_, (_, message) = list(log.messages(topic))
            value = message[field] if index is None else message[field][int(index)]
            assert isinstance(value, int | float) and not isinstance(value, bool), series["value"]
            values.append(series["value"])
    assert {"/tracking.e_x_m", "/tracking.e_y_m"} <= set(values)
    assert {f"/wheels.motor_torque_nm[{i}]" for i in range(4)} <= set(values)
    assert {f"/wheels.wheel_normal_load_n[{i}]" for i in range(4)} <= set(values)


def test_the_3d_panel_shows_the_scene_topics_and_follows_a_tf_frame(layout, log):
    config = layout["configById"]["3D!robot"]
    topics = log.topics()
    visible = {t for t, s in config["topics"].items() if s.get("visible")}
    assert {"/robot", "/terrain", "/reference_path"} <= visible
    assert set(config["topics"]) <= set(topics)
    (_, tf), *_ = list(log.messages("/tf"))
    frames = {t["child_frame_id"] for t in tf["transforms"]}
    assert config["followTf"] in frames
    hidden = {key.removeprefix("frame:") for key in config["transforms"]}
    assert hidden - frames <= {f"{w}_arm" for w in ("fl", "fr", "rl", "rr")}  # MuJoCo's arms


def test_the_log_panel_reads_events(layout, log):
    config = layout["configById"]["RosOut!events"]
    assert config["topicToRender"] == "/events" and "/events" in log.topics()

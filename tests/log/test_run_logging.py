"""Every run writes one valid .mcap: topics, schemas, metadata, attachments and statuses."""

import io
import json
import math

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader

from ssmr_mj import cli
from ssmr_mj.log.mcap import open_log
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.run.registry import allow_import
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import scenario_from_dict
from ssmr_mj.task.controller import Controller

PER_PERIOD = ("/tf", "/pose", "/reference_pose", "/wheels", "/body", "/command")
PER_PERIOD += ("/controller", "/tracking", "/replay")


def _strict_json(data: bytes):
    def reject(name):
        raise ValueError(f"invalid JSON constant {name}")

    return json.loads(data, parse_constant=reject)


def _run_cli(tmp_path, *extra):
    argv = ["run", "--controller", "coordinated_arc", "--trajectory", "figure8", "--json"]
    out = tmp_path / "logs"
    rc = cli.main([*argv, "--out", str(out), *extra])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def mujoco_log(tmp_path_factory):
    """A 2 s logged MuJoCo run through the CLI: (log path, the JSON the run printed)."""
    tmp = tmp_path_factory.mktemp("run")
    import contextlib

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        out = _run_cli(tmp, "--duration", "2", "--log-rate", "1")
    printed = json.loads(buffer.getvalue())
    (path,) = out.glob("*.mcap")
    assert printed["log"] == str(path)
    return path, printed


def test_the_default_name_and_every_topic_at_its_rate(mujoco_log):
    path, _ = mujoco_log
    assert path.name.endswith("_coordinated_arc_figure8.mcap")
    log = open_log(path)
    stats = log.topic_stats()
    for topic in PER_PERIOD:
        assert stats[topic].message_count == 200, topic
        assert stats[topic].rate_hz == pytest.approx(100.0)
    assert [t for t, _ in log.messages("/state")] == [0, 1_000_000_000, 2_000_000_000]
    assert stats["/terrain"].message_count == stats["/reference_path"].message_count == 1
    assert stats["/metrics"].message_count == 1
    # log_time is simulation time in ns; the Foxglove timestamps hold the same time.
    t_ns, tf = next(iter(log.messages("/tf")))
    assert t_ns == 0 and tf["transforms"][0]["timestamp"] == {"sec": 0, "nsec": 0}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_frames_are_world_chassis_arms_wheels(mujoco_log):
    path, _ = mujoco_log
    log = open_log(path)
    _, tf = next(iter(log.messages("/tf")))
    pairs = [(t["parent_frame_id"], t["child_frame_id"]) for t in tf["transforms"]]
    assert pairs[0] == ("world", "chassis")
    for w in ("fl", "fr", "rl", "rr"):
        assert ("chassis", f"{w}_arm") in pairs and (f"{w}_arm", f"{w}_wheel") in pairs
    # The chassis transform is the robot's pose; the arm offset is the MJCF body offset.
    _, pose = next(iter(log.messages("/pose")))
    base = tf["transforms"][0]["translation"]
    assert [base[k] for k in "xyz"] == [pose["pose"]["position"][k] for k in "xyz"]
    arm = next(t for t in tf["transforms"] if t["child_frame_id"] == "fl_arm")
    # exact numbers: the compiled offsets as MuJoCo holds them (0.44999999999999996...)
    assert arm["translation"] == pytest.approx({"x": 0.45, "y": 0.15, "z": -0.05}, abs=1e-15)


def test_metadata_and_attachments(mujoco_log):
    path, printed = mujoco_log
    log = open_log(path)
    run = log.metadata()["run"]
    for key in ("ssmr_mj_version", "mujoco_version", "python_version", "git_commit"):
        assert run[key]
    assert run["mujoco_version"] == mujoco.__version__
    assert run["seed"] == "0" and run["controller"] == "coordinated_arc"
    assert run["plant"] == "mujoco" and run["trajectory"] == "figure8"
    assert json.loads(run["gains"])["chassis"]["preset"] == "tuned"
    assert log.metadata()["status"]["status"] == "completed"
    files = log.attachments()
    assert set(files) >= {"run.json", "model.xml", "model.mjb", "terrain.json"}
    settings = json.loads(files["run.json"])
    assert settings["controller"] == "coordinated_arc" and settings["duration_s"] == 2.0
    assert settings["trajectory"]["name"] == "figure8"
    assert json.loads(files["terrain.json"])["kind"] == "flat"
    # The attached MJCF is a loadable scene of the same size as the compiled model.
    model = mujoco.MjModel.from_xml_string(files["model.xml"].decode())
    assert model.nq == 19 and model.nu == 4
    # The recorded metrics are the printed ones.
    (_, recorded), *_ = list(log.messages("/metrics"))
    assert recorded["e_x_rms"] == printed["e_x_rms"]


def test_no_log_writes_nothing(tmp_path, capsys):
    out = _run_cli(tmp_path, "--duration", "0.2", "--plant", "reference", "--no-log")
    assert not out.exists()
    assert "log" not in json.loads(capsys.readouterr().out)


def test_log_rate_thins_the_plotting_channels_only(tmp_path, capsys):
    out = _run_cli(tmp_path, "--duration", "0.5", "--plant", "reference")  # default: 5
    capsys.readouterr()
    stats = open_log(next(out.glob("*.mcap"))).topic_stats()
    plotted = ("/tf", "/pose", "/reference_pose", "/controller", "/tracking", "/wheels", "/command")
    for topic in plotted:
        assert stats[topic].message_count == 10, topic
    assert stats["/replay"].message_count == 50  # the exact record, commands included


def test_reference_plant_logs_planar_frames_and_no_state(tmp_path, capsys):
    out = _run_cli(tmp_path, "--duration", "0.3", "--plant", "reference")
    capsys.readouterr()
    log = open_log(next(out.glob("*.mcap")))
    _, tf = next(iter(log.messages("/tf")))
    assert [t["child_frame_id"] for t in tf["transforms"]] == [
        "chassis",
        "fl_wheel",
        "fr_wheel",
        "rl_wheel",
        "rr_wheel",
    ]
    assert "/state" not in log.topics()
    assert set(log.attachments()) == {"run.json", "scenario.toml"}  # every log holds its scenario
    assert log.metadata()["status"]["status"] == "completed"


class _Explodes(Controller):
    """Returns a NaN torque at t >= 0.3 s (or raises KeyboardInterrupt: Ctrl-C)."""

    name = "explodes"

    def __init__(self, interrupt=False):
        self.interrupt = interrupt

    def reset(self, context):
        pass

    def step(self, t, obs):
        if t >= 0.3 - 1e-9:
            if self.interrupt:
                raise KeyboardInterrupt
            return np.array([math.nan, 0.0, math.inf, 0.0])
        return np.zeros(4)

    def internals(self):
        return {"gain_hat": math.nan, "u_nm": np.array([1.0, math.inf])}


def _explode(tmp_path, interrupt):
    path = tmp_path / "x.mcap"
    allow_import("test_run_logging:_Explodes")
    scenario = scenario_from_dict(
        {
            "plant": "reference",
            "duration_s": 1.0,
            "trajectory": {"kind": "line"},
            "controller": {"name": "test_run_logging:_Explodes", "gains": {"interrupt": interrupt}},
        }
    )
    if interrupt:
        with pytest.raises(KeyboardInterrupt):
            run_scenario(scenario, logger_factory=scenario_logger(path))
    else:
        assert run_scenario(scenario, logger_factory=scenario_logger(path)).status == "diverged"
    return path


def test_a_diverged_run_says_when_and_writes_only_valid_json(tmp_path):
    path = _explode(tmp_path, interrupt=False)
    log = open_log(path)
    status = log.metadata()["status"]
    assert status["status"].startswith("diverged at t=0.3")  # t = 0.31 s: after the step
    assert json.loads(status["nonfinite_replaced"])["/command"] == 2
    with open(path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages():
            _strict_json(message.data)
    assert np.isnan(log.series("/command", "motor_torque_cmd_nm")[-1, 0])
    events = [m["message"] for _, m in log.messages("/events")]
    assert any("non-finite values on /command" in e for e in events)
    # A period's messages go to the file in one call; the warning still comes just before
    # the first message holding a non-finite number, on every topic (file order).
    with open(path, "rb") as f:
        order = [(c.topic, m) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    for topic in ("/command", "/controller"):
        first = next(i for i, (t, m) in enumerate(order) if t == topic and b"null" in m.data)
        warning = json.loads(order[first - 1][1].data)["message"]
        assert order[first - 1][0] == "/events" and f"non-finite values on {topic}" in warning


def test_ctrl_c_closes_the_log_as_interrupted(tmp_path):
    path = _explode(tmp_path, interrupt=True)
    with open(path, "rb") as f:
        assert make_reader(f).get_summary() is not None  # closed properly: indexed
    assert open_log(path).metadata()["status"]["status"] == "interrupted"


def test_heightfield_terrain_is_attached_and_drawn(tmp_path):
    out = _run_cli(tmp_path, "--terrain", "iso-c", "--duration", "0.2")
    (path,) = out.glob("*.mcap")
    log = open_log(path)
    files = log.attachments()
    heights = np.load(io.BytesIO(files["terrain_heights.npz"]))
    assert heights["z"].shape == (heights["ys"].size, heights["xs"].size)
    assert np.ptp(heights["z"]) > 0.01  # rough
    (_, terrain), *_ = list(log.messages("/terrain"))
    points = terrain["entities"][0]["triangles"][0]["points"]
    assert 1000 < len(points) <= 16_384
    assert json.loads(files["terrain.json"])["kind"] == "iso"
    # The MJCF keeps the heightfield (as MuJoCo's rounded text).
    model = mujoco.MjModel.from_xml_string(files["model.xml"].decode())
    assert model.nhfield == 1 and model.hfield_nrow[0] == heights["ys"].size

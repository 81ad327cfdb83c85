"""A flag run and the same scenario written as a file are one run: same id, metrics and log.

Flag combinations are generated; each is run once as flags and once as the scenario file that
``resolve_scenario`` makes of them, and the two logs must hold the same messages on every
channel, bit for bit (only wall-clock metadata and the scenario's name may differ).
"""

import itertools
import json

import pytest
from fuzzing import run_cli, scratch_folder
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ssmr_mj.log.mcap import open_log
from ssmr_mj.scenario.core import parse_scenario

WORK = scratch_folder("ssmr-flags-")
_COUNTER = itertools.count()

FLAGS = {
    "--controller": ["kinematic_pid", "dynamic_arc", "coordinated_arc"],
    "--trajectory": ["s", "figure8", "circle", "line"],
    "--traj-param": ["forward_speed_mps=0.8"],
    "--plant": ["reference", "mujoco"],
    "--terrain": ["flat", "low-mu"],
    "--lookahead": ["0.25", "0.4"],
    "--preset": ["tuned", "paper"],
    "--gains": ['{"chassis": {"preset": "paper"}}'],
    "--start": ["trajectory", "rest"],
    "--friction": ["0.5", "0.8"],
    "--assumed-friction": ["0.4", "0.7"],
    "--physics-timestep": ["0.0005"],
    "--control-period": ["0.01", "0.005"],
    "--seed": ["0", "3"],
}


def _run(argv, out):
    return run_cli([*argv, "--duration", "0.2", "--json", "--out", str(out)])


def _channels(path):
    log = open_log(path)
    return {topic: list(log.messages(topic)) for topic in log.topics()}


@st.composite
def flag_sets(draw):
    names = draw(st.lists(st.sampled_from(sorted(FLAGS)), unique=True, max_size=6))
    argv = []
    for name in names:
        argv += [name, draw(st.sampled_from(FLAGS[name]))]
    return argv


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(flag_sets())
def test_flag_run_equals_its_scenario_file(argv):
    if "--plant" not in argv:
        argv = [*argv, "--plant", "reference"]
    case = WORK / f"case-{next(_COUNTER)}"
    code, out, err = _run(["run", *argv], case / "flags")
    event(f"exit {code}")
    if code == 2:  # a combination the schema refuses (e.g. a terrain on the reference plant)
        assert err.count("\n") == 1, err
        return
    flagged = json.loads(out)
    (flag_log,) = (case / "flags").glob("*.mcap")
    text = open_log(flag_log).attachments()["scenario.toml"].decode()
    scenario_file = case / "same.toml"
    scenario_file.write_text(text)
    file_code, file_out, _ = _run(["run", "--scenario", str(scenario_file)], case / "file")
    assert file_code == code
    from_file = json.loads(file_out)
    (file_log,) = (case / "file").glob("*.mcap")
    assert from_file["run_id"] == flagged["run_id"]
    metrics = {k: v for k, v in flagged.items() if k not in ("scenario", "log", "wall_s")}
    assert {k: v for k, v in from_file.items() if k in metrics} == metrics
    assert _channels(flag_log) == _channels(file_log)
    assert parse_scenario(text).run_id() == flagged["run_id"]

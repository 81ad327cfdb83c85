"""Scenario and batch runs write one .mcap log each; --resume trusts the log."""

import csv
import json
import shutil
from pathlib import Path

import pytest

from ssmr_mj.batch import load_batch, run_batch
from ssmr_mj.cli import main
from ssmr_mj.log.mcap import open_log
from ssmr_mj.log.run import plant_kind
from ssmr_mj.run.scenario_run import build_plant, is_run_complete, log_path
from ssmr_mj.scenario.core import load_scenario, parse_scenario

BATCH = """
[batch]
name = "logged"
scenarios = ["s-encoder-noise", "s-lost-wheel"]
controllers = ["kinematic_pid", "coordinated_arc"]

[batch.set]
duration_s = 1.0
plant = "reference"
"events[0].t_s" = 0.5
"""


def _scenario_events(path):
    return [
        (t, m["message"]) for t, m in open_log(path).messages("/events") if m["name"] == "scenario"
    ]


@pytest.fixture(scope="module")
def batch_out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("batch")
    (folder / "batch.toml").write_text(BATCH)
    batch = load_batch(folder / "batch.toml")
    return batch, run_batch(batch, out_dir=folder / "out", backend="inline")


def test_plant_kind_unwraps_the_event_plant():
    assert plant_kind(build_plant(load_scenario("s-flat", ["plant=reference"]))) == "reference"
    assert plant_kind(build_plant(load_scenario("s-flat"))) == "mujoco"


def test_scenario_run_logs_its_fault_on_events_at_its_time(tmp_path, capsys):
    sets = ["duration_s=1.0", "events[0].t_s=0.5", "plant=reference"]
    argv = ["run", "--scenario", "s-lost-wheel", "--out", str(tmp_path), "--log-rate", "2"]
    assert main([*argv, *[a for s in sets for a in ("--set", s)], "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    log = open_log(out["log"])
    assert Path(out["log"]).parent == tmp_path and not log.truncated
    # the fault, then the controller's detection of it (three periods later)
    (t_ns, message), (t_found_ns, found) = _scenario_events(out["log"])
    assert message == "event: wheel_torque_loss wheel=fl, factor=0.0"
    assert found.startswith("controller: wheel fault: fl") and t_found_ns - t_ns == 30_000_000
    assert t_ns == round(out["events"][0][0] * 1e9) and abs(t_ns - 500_000_000) < 10
    meta = log.metadata()
    assert meta["run"]["run_id"] == out["run_id"] and meta["status"]["status"] == "completed"
    toml = log.attachments()["scenario.toml"].decode()
    assert parse_scenario(toml).run_id() == load_scenario("s-lost-wheel", sets).run_id()
    assert log.topic_stats()["/tf"].message_count == 50  # every 2nd of 100 periods


def test_batch_logs_replay_to_the_tables_metrics_exactly(batch_out, capsys):
    _, report = batch_out
    rows = {r["run_id"]: r for r in csv.DictReader(open(report.files["csv"]))}
    for record in report.records:
        path = log_path(report.out_dir, record["run_id"])
        assert main(["replay", str(path), "--metrics", "--json"]) == 0
        replayed = json.loads(capsys.readouterr().out)
        assert replayed["equal_to_recorded"] is True
        row = rows[record["run_id"]]
        for key in record["metrics"]:
            if row[key] == "":  # NaN: no value (e.g. no fault detected, no latency)
                assert record["metrics"][key] is None and replayed[key] is None, key
            else:
                assert replayed[key] == float(row[key]), key
        events = [(round(t * 1e9), m) for t, m in record["events"]]
        assert _scenario_events(path) == events
    assert all(r["events"] for r in report.records)


def test_resume_reruns_exactly_the_run_whose_log_is_torn(batch_out, tmp_path):
    batch, report = batch_out
    out = tmp_path / "out"
    shutil.copytree(report.out_dir, out)
    torn = report.records[1]["run_id"]
    data = log_path(out, torn).read_bytes()
    log_path(out, torn).write_bytes(data[: len(data) // 2])
    assert not is_run_complete(out, torn)
    assert all(is_run_complete(out, r["run_id"]) for r in report.records if r["run_id"] != torn)
    ran = []
    resumed = run_batch(
        batch,
        out_dir=out,
        backend="inline",
        resume=True,
        on_record=lambda t, r: ran.append(t.run_id),
    )
    assert ran == [torn] and is_run_complete(out, torn)
    assert Path(resumed.files["csv"]).read_text() == Path(report.files["csv"]).read_text()

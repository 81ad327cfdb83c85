"""Batches that scale: the journal is appended, never rewritten; runs are built when there is
room for them; the manifest is written per pass, not per run; the code a batch's results
come from is part of its identity. Small batches only (bench/batch_scale.py measures the
large ones)."""

import concurrent.futures
import json
import threading
import time
from pathlib import Path

import pytest

from ssmr_mj.batch import engine, load_batch, run_batch
from ssmr_mj.batch.engine import in_flight_limit
from ssmr_mj.batch.expand import BatchPlan, expand_batch
from ssmr_mj.batch.identity import code_identity, sources_sha256
from ssmr_mj.batch.journal import JOURNAL_NAME, read_journal
from ssmr_mj.batch.worker import run_task
from ssmr_mj.cli import main
from ssmr_mj.errors import ConfigError
from ssmr_mj.run.scenario_run import record_path

BATCH = """
[batch]
name = "scale"
scenarios = ["s-flat"]
controllers = ["kinematic_pid"]

[batch.set]
duration_s = 0.3
plant = "reference"

[sweep]
seed = [0, 1, 2, 3, 4]
"""


def _batch(tmp_path, text=BATCH):
    path = tmp_path / "scale.toml"
    path.write_text(text)
    return load_batch(path)


def _run_lines(out):
    return [e for e in read_journal(out / JOURNAL_NAME) if "run_id" in e]


def test_the_plan_builds_the_same_runs_as_the_expansion(tmp_path):
    text = BATCH.replace("seed = [0, 1, 2, 3, 4]", "seed = [0, 1]\nlookahead_m = [0.3, 0.4]")
    text += "\n[monte_carlo]\ndraws = 2\nseed = 3\n"
    batch = _batch(tmp_path, text)
    plan = BatchPlan(batch)
    tasks = expand_batch(batch)
    assert plan.count == len(tasks) == 8
    for index, task in plan.tasks():
        assert task == tasks[index]
        assert plan.labels(index) == task.labels  # labels without building the run
    # the last sweep key varies fastest, then the draws
    assert [(t.labels["seed"], t.labels["lookahead_m"], t.labels["draw"]) for t in tasks][:3] == [
        (0, 0.3, 0),
        (0, 0.3, 1),
        (0, 0.4, 0),
    ]


def test_the_journal_is_appended_and_the_manifest_written_per_pass_not_per_run(
    tmp_path, monkeypatch
):
    batch = _batch(tmp_path)
    out = tmp_path / "out"
    manifests = []
    real = engine.write_manifest
    monkeypatch.setattr(
        engine, "write_manifest", lambda *a, **k: (manifests.append(a[0]), real(*a, **k))
    )
    report = run_batch(batch, out_dir=out, backend="inline")
    assert report.counts == {"completed": 5}
    assert len(manifests) == 2  # when the pass starts and when it ends, for five runs
    journal = (out / JOURNAL_NAME).read_bytes()
    entries = list(read_journal(out / JOURNAL_NAME))
    assert [e.get("event") for e in entries] == ["start", None, None, None, None, None, "end"]
    assert sorted(e["run_id"] for e in entries[1:-1]) == sorted(report.runs.run_ids)
    assert all(e["status"] == "completed" for e in entries[1:-1])
    assert entries[0]["todo"] == 5 and entries[-1]["counts"] == {"completed": 5}

    # A resume appends its own pass after the first, byte for byte unchanged.
    record_path(out, report.runs.run_ids[2]).unlink()
    resumed = run_batch(batch, out_dir=out, backend="inline", resume=True)
    assert resumed.ran == [report.runs.run_ids[2]]
    grown = (out / JOURNAL_NAME).read_bytes()
    assert grown.startswith(journal) and len(grown) > len(journal)
    later = list(read_journal(out / JOURNAL_NAME))[len(entries) :]
    assert [e.get("event") for e in later] == ["start", None, "end"]
    assert later[1]["run_id"] == report.runs.run_ids[2] and later[0]["todo"] == 1


def test_resume_after_a_torn_journal_line(tmp_path):
    batch = _batch(tmp_path)
    out = tmp_path / "out"
    report = run_batch(batch, out_dir=out, backend="inline")
    whole = (out / "results.csv").read_bytes()
    # A kill (or a power cut) mid-line: the last line is cut short, and its run's record lost.
    lost = report.runs.run_ids[4]
    record_path(out, lost).unlink()
    with open(out / JOURNAL_NAME, "ab") as journal:
        journal.write(b'{"run_id":"' + lost.encode() + b'","status":"compl')
    assert main(["batch", str(batch.source), "--out", str(out), "--resume", "--workers", "1"]) == 0
    assert (out / "results.csv").read_bytes() == whole
    entries = list(read_journal(out / JOURNAL_NAME))  # the torn line is skipped, no other
    assert [e.get("event") for e in entries].count("start") == 2
    assert [e["run_id"] for e in entries if "run_id" in e].count(lost) == 2
    raw = (out / JOURNAL_NAME).read_bytes().split(b"\n")
    torn = [line for line in raw if line.endswith(b'"status":"compl')]
    assert len(torn) == 1  # kept as it was, on its own line: the next pass began a new one


def test_runs_are_built_only_when_there_is_room_in_flight(tmp_path, monkeypatch):
    batch = _batch(tmp_path, BATCH.replace("seed = [0, 1, 2, 3, 4]", f"seed = {list(range(12))}"))
    plan = BatchPlan(batch)
    tasks = [plan.task(i) for i in range(plan.count)]
    lock = threading.Lock()
    state = {"built": 0, "finished": 0, "running": 0, "most_ahead": 0, "most_running": 0}

    def pending():
        for task in tasks:
            with lock:
                state["built"] += 1
                ahead = state["built"] - state["finished"]
                state["most_ahead"] = max(state["most_ahead"], ahead)
            yield task

    def fake_run_task(payload):
        with lock:
            state["running"] += 1
            state["most_running"] = max(state["most_running"], state["running"])
        time.sleep(0.02)
        with lock:
            state["running"] -= 1
        return {"run_id": payload["run_id"], "status": "completed", "reason": "", "metrics": {}}

    def finish(task, record):
        with lock:
            state["finished"] += 1

    monkeypatch.setattr(engine, "run_task", fake_run_task)
    with concurrent.futures.ThreadPoolExecutor(3) as executor:
        broken = engine._run_all(pending(), tmp_path, executor, finish, workers=3)
    limit = in_flight_limit(executor, 3)
    assert broken == [] and state["finished"] == 12 and limit == 6
    assert state["most_ahead"] <= limit + 1  # the one being built, and those in flight
    assert state["most_running"] == 3  # and yet every worker was kept busy


def test_a_rerun_gives_the_same_table_bit_for_bit(tmp_path):
    batch = _batch(tmp_path)
    first = run_batch(batch, out_dir=tmp_path / "a", backend="process", workers=2)
    again = run_batch(batch, out_dir=tmp_path / "a", backend="process", workers=2, force=True)
    serial = run_batch(batch, out_dir=tmp_path / "b", backend="inline")
    assert first.counts == {"completed": 5}
    table = (tmp_path / "a" / "results.csv").read_bytes()
    assert table == (tmp_path / "b" / "results.csv").read_bytes()
    for a, b in zip(again.records, serial.records, strict=True):
        assert a["metrics"] == b["metrics"]
    assert len(table.splitlines()) == 6


# --- the code is part of the batch's identity ----------------------------------------------
def test_the_code_fingerprint_covers_the_sources_and_nothing_else(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("x = 1\n")
    (root / "sub" / "b.py").write_text("y = 2\n")
    before = sources_sha256({"pkg": root})
    (root / "notes.md").write_text("not code\n")
    (root / "sub" / "__pycache__").mkdir()
    (root / "sub" / "__pycache__" / "b.py").write_text("stale\n")
    (root / "k.cpython-311-x86_64-linux-gnu.so").write_bytes(b"\0built")  # not a source
    assert sources_sha256({"pkg": root}) == before
    (root / "sub" / "b.py").write_text("y = 3\n")  # a changed default
    assert sources_sha256({"pkg": root}) != before
    changed = sources_sha256({"pkg": root})
    (root / "sub" / "k.c").write_text("double k = 1.0;\n")  # a compiled kernel's source
    assert sources_sha256({"pkg": root}) != changed
    identity = code_identity()
    assert len(identity["sha256"]) == 64 and {"mujoco", "numpy", "python"} <= set(identity)


def test_resume_over_results_of_other_code_is_refused_unless_force(tmp_path, capsys):
    batch = _batch(tmp_path)
    out = tmp_path / "out"
    run_batch(batch, out_dir=out, backend="inline")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["code_sha256"] == code_identity()["sha256"]
    # The same folder as an older checkout (another controller default, say) left it.
    manifest["code_sha256"] = "0" * 64
    manifest["code"]["ssmr_mj"] = "0.0.9"
    (out / "manifest.json").write_text(json.dumps(manifest))
    before = {p: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    argv = ["batch", str(batch.source), "--out", str(out), "--workers", "1"]
    assert main([*argv, "--resume"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert f"--out {out}: holds runs made by other code (code sha256 000000000000" in line
    assert "ssmr_mj 0.0.9" in line and "--force to rerun every run there" in line
    assert {p: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()} == before
    with pytest.raises(ConfigError, match="other code"):
        run_batch(batch, out_dir=out, backend="inline", resume=True)
    assert main([*argv, "--force"]) == 0
    assert "ran 5, skipped 0" in capsys.readouterr().out
    assert json.loads((out / "manifest.json").read_text())["code_sha256"] != "0" * 64


def test_a_worker_running_other_code_fails_its_run(tmp_path):
    task = expand_batch(_batch(tmp_path))[0]
    payload = {**task.payload(), "code_sha256": "f" * 64}
    record = run_task(payload)
    assert record["status"] == "failed" and record["metrics"] == {}
    assert "code mismatch on the worker" in record["reason"]
    assert run_task({**payload, "code_sha256": code_identity()["sha256"]})["status"] == (
        "completed"
    )


def test_the_outputs_are_written_from_the_records_on_disk(tmp_path):
    batch = _batch(tmp_path)
    out = tmp_path / "out"
    report = run_batch(batch, out_dir=out, backend="inline")
    rows = (out / "results.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == report.runs.run_ids  # table order
    manifest = json.loads((out / "manifest.json").read_text())
    assert [e["run_id"] for e in manifest["runs"]] == report.runs.run_ids
    assert all(e["status"] == "completed" and e["scheduled"] for e in manifest["runs"])
    assert manifest["status"] == "finished" and manifest["journal"] == JOURNAL_NAME
    assert Path(report.files["journal"]) == out / JOURNAL_NAME

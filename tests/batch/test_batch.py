"""Batches: expansion, content-hash ids, backends agree, failures are recorded, resume."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ssmr_mj.batch import expand_batch, load_batch, run_batch
from ssmr_mj.batch.expand import monte_carlo_draw
from ssmr_mj.cli import main
from ssmr_mj.errors import ConfigError
from ssmr_mj.run.registry import allow_import
from ssmr_mj.run.scenario_run import is_run_complete, read_record, record_path
from ssmr_mj.scenario.core import UNCERTAIN_PARAMETERS
from ssmr_mj.task.controller import Controller

HERE = Path(__file__).resolve().parents[1]
REPO = HERE.parent


class ExplodingController(Controller):
    """Raises in the middle of the run (a controller bug)."""

    name = "exploding"

    def reset(self, context):
        pass

    def step(self, t, obs):
        if t > 0.3:
            raise RuntimeError("boom at the controller")
        return np.zeros(4)


class NanTorqueController(Controller):
    """Returns NaN torques after 0.3 s: the plant diverges."""

    name = "nan_torque"

    def reset(self, context):
        pass

    def step(self, t, obs):
        return np.full(4, np.nan) if t > 0.3 else np.full(4, 0.05)


class KillerController(Controller):
    """Kills its own process (a crash in native code, as far as the pool can tell)."""

    name = "killer"

    def reset(self, context):
        pass

    def step(self, t, obs):
        if t > 0.2:
            os.kill(os.getpid(), signal.SIGKILL)
        return np.zeros(4)


@pytest.fixture(autouse=True)
def _allow_test_controllers():
    # module:Class names resolve only once allowed (ssmr --import-controller in a shell).
    for name in ("ExplodingController", "NanTorqueController", "KillerController"):
        allow_import(f"test_batch:{name}")


SMALL = """
[batch]
name = "small"
scenarios = ["s-flat", "s-low-mu"]
controllers = ["kinematic_pid", "coordinated_arc"]

[batch.set]
duration_s = 1.0
plant = "reference"

[sweep]
seed = [0, 1]
"""

MIXED = """
[batch]
name = "mixed"
scenarios = ["s-encoder-noise", "s-lost-wheel"]
controllers = ["dynamic_arc", "coordinated_arc"]

[batch.set]
duration_s = 1.2
"events[0].t_s" = 0.5

[sweep]
plant = ["reference", "mujoco"]
"""


def _batch(tmp_path, text, name="batch.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_batch(path)


def _csv(path):
    return Path(path).read_text()


def test_sweep_expansion_order_labels_and_ids(tmp_path):
    batch = _batch(
        tmp_path,
        SMALL.replace("seed = [0, 1]", 'seed = [0, 1]\n"robot.payload_mass_kg" = [0.0, 2.5]'),
    )
    tasks = expand_batch(batch)
    assert len(tasks) == 2 * 2 * 2 * 2
    first = tasks[0].labels
    assert first == {
        "scenario": "s-flat",
        "controller": "kinematic_pid",
        "seed": 0,
        "robot.payload_mass_kg": 0.0,
    }
    assert [t.labels["robot.payload_mass_kg"] for t in tasks[:4]] == [0.0, 2.5, 0.0, 2.5]
    assert [t.labels["seed"] for t in tasks[:4]] == [0, 0, 1, 1]
    assert len({t.run_id for t in tasks}) == len(tasks)
    assert tasks[1].scenario.robot.payload_mass_kg == 2.5 and tasks[2].scenario.seed == 1
    assert all(t.scenario.duration_s == 1.0 and t.scenario.plant == "reference" for t in tasks)
    assert tasks[0].run_id == tasks[0].scenario.run_id()


def test_bare_dotted_keys_mean_the_same_key_paths(tmp_path):
    quoted = _batch(tmp_path, SMALL.replace("seed = [0, 1]", '"terrain.seed" = [0, 1]'), "a.toml")
    bare = _batch(tmp_path, SMALL.replace("seed = [0, 1]", "terrain.seed = [0, 1]"), "b.toml")
    assert [t.run_id for t in expand_batch(quoted)] == [t.run_id for t in expand_batch(bare)]


def test_duplicate_runs_collapse(tmp_path):
    batch = _batch(
        tmp_path,
        SMALL.replace('scenarios = ["s-flat", "s-low-mu"]', 'scenarios = ["s-flat", "s-flat"]'),
    )
    assert len(expand_batch(batch)) == 4


def test_monte_carlo_draws_within_spec_bounds_reproducibly(tmp_path):
    text = SMALL + "\n[monte_carlo]\ndraws = 5\nseed = 3\n"
    text = text.replace('scenarios = ["s-flat", "s-low-mu"]', 'scenarios = ["s-flat"]')
    tasks = expand_batch(_batch(tmp_path, text))
    assert len(tasks) == 2 * 2 * 5
    for task in tasks:
        for name, (low, high) in UNCERTAIN_PARAMETERS.items():
            value = getattr(task.scenario.robot, name)
            assert low <= value <= high
            assert task.labels[f"robot.{name}"] == value
    # Common random numbers: draw k is the same for every controller and seed.
    by_draw = {}
    for task in tasks:
        by_draw.setdefault(task.labels["draw"], set()).add(task.scenario.robot.drive_damping_nms)
    assert all(len(v) == 1 for v in by_draw.values()) and len(by_draw) == 5
    again = monte_carlo_draw(3, 2, {"robot.drive_damping_nms": (0.06, 0.12)})
    assert again == monte_carlo_draw(3, 2, {"robot.drive_damping_nms": (0.06, 0.12)})


def test_monte_carlo_custom_ranges(tmp_path):
    text = SMALL + (
        '\n[monte_carlo]\ndraws = 2\nparameters = ["robot.tyre_friction"]\n'
        '[monte_carlo.ranges]\n"robot.tyre_friction" = [0.4, 0.5]\n'
    )
    tasks = expand_batch(_batch(tmp_path, text))
    assert all(0.4 <= t.scenario.true_robot().tyre_friction <= 0.5 for t in tasks)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (("[batch]", "[batch]\nworkers = 2"), "batch.workers: unknown key; allowed: name,"),
        (("[sweep]", "[sweeps]"), "sweeps: unknown table; allowed: batch, sweep, monte_carlo"),
        (("seed = [0, 1]", "seed = 1"), "sweep.seed: must be a non-empty list of values"),
        (("seed = [0, 1]", "seed = [0, -1]"), "seed=-1): seed: must be >= 0, got -1"),
        (("seed = [0, 1]", "colour = [1]"), "colour: unknown key; allowed in the top level"),
        (
            ('"s-flat", ', '"s-flat", "nowhere", '),
            "batch.scenarios[1]: scenario 'nowhere': no such",
        ),
        (("duration_s = 1.0", "duration_s = -1.0"), "duration_s: must be in (0, 3600]"),
        (
            ('controllers = ["kinematic_pid", ', 'controllers = ["gone", '),
            "controller.name: unknown controller 'gone'",
        ),
        (
            ("[sweep]", "[batch.gains.dynamic_arc]\nx = 1\n[sweep]"),
            "batch.gains.dynamic_arc: not one of batch.controllers",
        ),
        (
            ("[sweep]", '[monte_carlo]\nparameters = ["robot.mass_kg"]\n[sweep]'),
            "monte_carlo: robot.mass_kg: not a robot override",
        ),
        (
            (
                "[sweep]",
                "[monte_carlo]\nparameters = []\n"
                'ranges = {"robot.shaft_friction_nm" = [0.0, 0.1]}\n[sweep]',
            ),
            "robot.shaft_friction_nm: must be in [0.02, 0.15], got 0",
        ),
    ],
)
def test_bad_batch_files_fail_in_one_line(tmp_path, change, expected):
    old, new = change
    assert old in SMALL
    with pytest.raises(ConfigError) as info:
        expand_batch(_batch(tmp_path, SMALL.replace(old, new, 1)))
    message = str(info.value)
    assert "\n" not in message and str(tmp_path / "batch.toml") in message
    assert expected in message, message


def test_ids_are_the_same_in_another_process(tmp_path):
    batch_file = tmp_path / "batch.toml"
    batch_file.write_text(MIXED + "\n[monte_carlo]\ndraws = 2\n")
    ids = [t.run_id for t in expand_batch(load_batch(batch_file))]
    code = (
        "import json, sys; from ssmr_mj.batch import expand_batch, load_batch; "
        "print(json.dumps([t.run_id for t in expand_batch(load_batch(sys.argv[1]))]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(batch_file)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONHASHSEED": "7"},
    )
    assert json.loads(out.stdout) == ids


def test_serial_and_process_pool_give_identical_tables(tmp_path):
    batch = _batch(tmp_path, MIXED)
    serial = run_batch(batch, out_dir=tmp_path / "serial", backend="inline")
    pool = run_batch(batch, out_dir=tmp_path / "pool", backend="process", workers=2)
    assert serial.counts == {"completed": 8}, serial.records
    assert _csv(serial.files["csv"]) == _csv(pool.files["csv"])
    for a, b in zip(serial.records, pool.records, strict=True):
        assert a["metrics"] == b["metrics"] and a["events"] == b["events"]
    rows = list(csv.DictReader(open(serial.files["csv"])))
    assert len(rows) == 8 and rows[0]["status"] == "completed" and float(rows[0]["e_x_rms"]) > 0


def test_a_failing_and_a_diverging_run_never_stop_the_batch(tmp_path):
    text = SMALL.replace(
        'controllers = ["kinematic_pid", "coordinated_arc"]',
        'controllers = ["kinematic_pid", "test_batch:ExplodingController", '
        '"test_batch:NanTorqueController"]',
    ).replace("seed = [0, 1]", "seed = [0]")
    text = text.replace('scenarios = ["s-flat", "s-low-mu"]', 'scenarios = ["s-flat"]')
    report = run_batch(_batch(tmp_path, text), out_dir=tmp_path / "out", workers=2)
    status = {r["labels"]["controller"]: (r["status"], r["reason"]) for r in report.records}
    exploding, nan = "test_batch:ExplodingController", "test_batch:NanTorqueController"
    assert status["kinematic_pid"] == ("completed", "")
    assert status[exploding][0] == "failed"
    assert "RuntimeError: boom at the controller" in status[exploding][1]
    assert status[nan][0] == "diverged"
    assert "simulation diverged at t = 0.3" in status[nan][1]
    table = Path(report.files["markdown"]).read_text()
    assert "| failed: RuntimeError: boom at the controller" in table
    assert "Runs: 1 completed, 1 diverged, 1 failed" in table
    manifest = json.loads(report.files["manifest"].read_text())
    assert manifest["status"] == "finished"
    assert manifest["counts"] == {"completed": 1, "diverged": 1, "failed": 1}
    # Diverged runs are final (deterministic); failed ones are retried by --resume.
    ids = {r["labels"]["controller"]: r["run_id"] for r in report.records}
    assert is_run_complete(tmp_path / "out", ids[nan])
    assert not is_run_complete(tmp_path / "out", ids[exploding])


def test_a_dead_worker_process_fails_only_its_own_run(tmp_path):
    text = SMALL.replace(
        'controllers = ["kinematic_pid", "coordinated_arc"]',
        'controllers = ["kinematic_pid", "test_batch:KillerController"]',
    )
    report = run_batch(_batch(tmp_path, text), out_dir=tmp_path / "out", workers=2)
    by_controller = {}
    for record in report.records:
        by_controller.setdefault(record["labels"]["controller"], set()).add(record["status"])
    assert by_controller == {
        "kinematic_pid": {"completed"},
        "test_batch:KillerController": {"failed"},
    }
    reasons = {r["reason"] for r in report.records if r["status"] == "failed"}
    assert reasons == {"the worker process died (a crash in native code?)"}


def test_outputs_manifest_tables_and_plots(tmp_path):
    report = run_batch(_batch(tmp_path, SMALL), out_dir=tmp_path / "out", backend="inline")
    out = tmp_path / "out"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["batch"] == "small" and manifest["backend"] == "inline"
    assert len(manifest["runs"]) == 8 and manifest["outputs"]["csv"] == "results.csv"
    entry = manifest["runs"][0]
    assert entry["status"] == "completed" and (out / entry["record"]).is_file()
    assert entry["log"].endswith(".mcap")
    record = read_record(out, entry["run_id"])
    assert record["labels"]["scenario"] == "s-flat" and "scenario_toml" in record
    md = (out / "results.md").read_text().splitlines()
    assert md[0] == "# Batch small" and sum(line.startswith("| s-") for line in md) == 8
    assert sorted(p.name for p in report.files["plots"]) == [
        "e_pos_rms.png",
        "e_r_rms.png",
        "e_x_rms.png",
        "e_y_rms.png",
        "scenario-s-flat.png",
        "scenario-s-low-mu.png",
    ]  # what they draw: tests/batch/test_figures.py
    assert not list(out.rglob("*.part"))


def test_existing_results_need_resume_or_force(tmp_path, capsys):
    batch_file = tmp_path / "batch.toml"
    batch_file.write_text(SMALL.replace("seed = [0, 1]", "seed = [0]"))
    out = str(tmp_path / "out")
    assert main(["batch", str(batch_file), "--out", out, "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "ran 4, skipped 0" in printed and "results.md" in printed
    assert main(["batch", str(batch_file), "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ssmr batch: error: --out") and "--resume" in err and "\n" not in err
    assert main(["batch", str(batch_file), "--out", out, "--resume"]) == 0
    assert "ran 0, skipped 4" in capsys.readouterr().out
    assert main(["batch", str(batch_file), "--out", out, "--force", "--workers", "1"]) == 0
    assert "ran 4, skipped 0" in capsys.readouterr().out


def test_resume_after_a_kill_runs_only_the_missing_runs(tmp_path):
    text = SMALL.replace("duration_s = 1.0", "duration_s = 3.0")
    batch_file = tmp_path / "batch.toml"
    batch_file.write_text(text)
    batch = load_batch(batch_file)
    tasks = expand_batch(batch)
    out = tmp_path / "killed"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ssmr_mj.cli",
            "batch",
            str(batch_file),
            "--out",
            str(out),
            "--workers",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            done = [t for t in tasks if record_path(out, t.run_id).exists()]
            if len(done) >= 3:
                break
            assert process.poll() is None, "the batch finished before it could be killed"
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert not (out / "results.csv").exists()
    kept = {
        t.run_id: record_path(out, t.run_id).stat().st_mtime_ns
        for t in tasks
        if is_run_complete(out, t.run_id)
    }
    assert 3 <= len(kept) < len(tasks)
    ran = []
    resumed = run_batch(
        batch,
        out_dir=out,
        backend="inline",
        resume=True,
        on_record=lambda task, record: ran.append(task.run_id),
    )
    assert sorted(ran) == sorted(t.run_id for t in tasks if t.run_id not in kept)
    assert sorted(resumed.skipped) == sorted(kept)
    for run_id, mtime in kept.items():
        assert record_path(out, run_id).stat().st_mtime_ns == mtime
    whole = run_batch(batch, out_dir=tmp_path / "whole", backend="inline")
    assert _csv(resumed.files["csv"]) == _csv(whole.files["csv"])


def test_progress_bar_is_quiet_when_not_a_terminal(tmp_path):
    batch_file = tmp_path / "batch.toml"
    batch_file.write_text(SMALL.replace("seed = [0, 1]", "seed = [0]"))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "ssmr_mj.cli",
            "batch",
            str(batch_file),
            "--out",
            str(tmp_path / "out"),
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stderr == ""
    assert result.stdout.startswith("batch small: 4 runs (4 completed)")


def test_paper_batch_is_the_papers_comparison():
    tasks = expand_batch(load_batch("paper"))
    assert len(tasks) == 2 * 3 * 2
    cells = {(t.labels["scenario"], t.labels["controller"], t.scenario.plant) for t in tasks}
    for path in ("s-flat", "figure8-flat"):
        for controller in ("kinematic_pid", "dynamic_arc", "coordinated_arc"):
            for plant in ("reference", "mujoco"):
                assert (path, controller, plant) in cells
    durations = {t.labels["scenario"]: t.scenario.resolved_duration_s() for t in tasks}
    assert durations == {"s-flat": 20.0, "figure8-flat": pytest.approx(125.66, abs=0.01)}

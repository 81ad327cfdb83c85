"""Batches under stress: another batch's folder, two batches at once, signals, bounds.

The signal tests run a real ``ssmr batch`` in a subprocess and follow its process tree through
/proc (driver -> forkserver and resource tracker -> pool workers): every process seen while
the batch ran must be gone afterwards. Runs are slow only where the test needs them in
flight: ``SleepyController`` sleeps each control period when ``SSMR_TEST_STEP_SLEEP_S`` is set
(in the subprocess), and is instant in this process, so a resume here finishes at once.
"""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from proctools import alive, descendants, proc_stat, processes

from ssmr_mj.batch import engine, expand, load_batch, run_batch
from ssmr_mj.batch.executors import max_workers, pool_size
from ssmr_mj.batch.outdir import LOCK_NAME, claim_out_dir, lock_holder
from ssmr_mj.cli import main
from ssmr_mj.errors import ConfigError
from ssmr_mj.run.registry import allow_import
from ssmr_mj.run.scenario_run import record_path
from ssmr_mj.task.controller import Controller

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

HERE = Path(__file__).resolve().parent
SLEEPY = "test_batch_reliability:SleepyController"
EXPLODING = "test_batch_reliability:ExplodingController"
WAIT_S = 60.0
"""Upper bound on any wait of these tests (a timeout, not a speed assertion)."""


class SleepyController(Controller):
    """Stands still; sleeps each period if SSMR_TEST_STEP_SLEEP_S is set (a run in flight)."""

    name = "sleepy"

    def reset(self, context):
        self.sleep_s = float(os.environ.get("SSMR_TEST_STEP_SLEEP_S", "0"))

    def step(self, t, obs):
        if self.sleep_s:
            time.sleep(self.sleep_s)
        return np.zeros(4)


class ExplodingController(Controller):
    """Raises in the middle of the run (a controller bug)."""

    name = "exploding"

    def reset(self, context):
        pass

    def step(self, t, obs):
        if t > 0.2:
            raise RuntimeError("boom")
        return np.zeros(4)


@pytest.fixture(autouse=True)
def _allow_test_controllers():
    allow_import(SLEEPY)
    allow_import(EXPLODING)


def batch_text(name, controllers=("kinematic_pid",), seeds=(0,), duration_s=0.5):
    names = ", ".join(f'"{c}"' for c in controllers)
    return (
        f'[batch]\nname = "{name}"\nscenarios = ["s-flat"]\ncontrollers = [{names}]\n'
        f'[batch.set]\nduration_s = {duration_s}\nplant = "reference"\n'
        f"[sweep]\nseed = {list(seeds)}\n"
    )


# Two quick runs (kinematic_pid) and two that stay in flight (SleepyController, 20 s of
# simulation at 0.05 s of sleep per 0.01 s period): with 2 workers the quick ones end first.
SLOW = batch_text("slow", ("kinematic_pid", SLEEPY), seeds=(0, 1), duration_s=20.0)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def read_manifest(out):
    return json.loads((Path(out) / "manifest.json").read_text())


def snapshot(out):
    return {p: p.read_bytes() for p in sorted(Path(out).rglob("*")) if p.is_file()}


def one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# --- /proc ----------------------------------------------------------------------------------
def wait_gone(processes, timeout_s=WAIT_S):
    """Waits for every (pid, start) to end; returns those still alive at the timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        left = {p: s for p, s in processes.items() if alive(p, s)}
        if not left:
            return {}
        time.sleep(0.1)
    return left


def kill_leftovers(processes):
    for pid, start in processes.items():
        if alive(pid, start):
            os.kill(pid, signal.SIGKILL)


def start_batch(batch_file, out, *args, step_sleep_s="0.05"):
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            [str(HERE), str(HERE.parent), os.environ.get("PYTHONPATH", "")]
        ),
        "SSMR_TEST_STEP_SLEEP_S": step_sleep_s,
    }
    command = [sys.executable, "-m", "ssmr_mj.cli", "--import-controller", SLEEPY, "batch"]
    return subprocess.Popen(
        [*command, str(batch_file), "--out", str(out), *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def wait_for(condition, process, seen):
    """Polls ``condition()`` while recording the batch's process tree into ``seen``."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        seen.update(descendants(process.pid))
        if condition():
            return
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError("the batch never got there")


def workers_in_flight(process, out, tasks):
    """Both quick runs recorded, and two pool workers (grandchildren of the driver) alive."""

    def condition():
        done = sum(record_path(out, t.run_id).exists() for t in tasks)
        children = {pid for pid, (_, ppid, _) in processes().items() if ppid == process.pid}
        workers = [p for p, (_, ppid, _) in processes().items() if ppid in children]
        return done == 2 and len(workers) >= 2

    return condition


# --- another batch's folder ---------------------------------------------------------------
def test_resume_into_another_batchs_folder_is_refused_unless_force(tmp_path, capsys):
    alpha = write(tmp_path, "alpha.toml", batch_text("alpha"))
    beta = write(tmp_path, "beta.toml", batch_text("beta", seeds=(1,)))
    out = tmp_path / "out"
    assert main(["batch", str(alpha), "--out", str(out), "--workers", "1"]) == 0
    capsys.readouterr()
    before = snapshot(out)

    assert main(["batch", str(beta), "--out", str(out), "--resume"]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"ssmr batch: error: --out {out}: holds batch 'alpha'")
    assert "not batch 'beta'" in line and "--force" in line
    # The same batch from an edited file is another batch too.
    alpha.write_text("# edited\n" + alpha.read_text())
    assert main(["batch", str(alpha), "--out", str(out), "--resume"]) == 2
    assert "batch 'alpha' from another version of its file" in one_line(capsys.readouterr().err)
    assert snapshot(out) == before  # nothing of alpha was touched

    assert main(["batch", str(beta), "--out", str(out), "--force", "--workers", "1"]) == 0
    assert "ran 1, skipped 0" in capsys.readouterr().out
    manifest = read_manifest(out)
    assert manifest["batch"] == "beta" and manifest["status"] == "finished"
    alpha_records = [p for p in before if p.parent.name == "runs"]
    assert alpha_records and all(p.exists() for p in alpha_records)  # kept, not deleted


def test_a_folder_that_is_not_a_batchs_is_refused_unless_force(tmp_path, capsys):
    batch = write(tmp_path, "b.toml", batch_text("b"))
    out = tmp_path / "home"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["batch", str(batch), "--out", str(out), "--workers", "1"]) == 2
    assert "is not a batch folder" in one_line(capsys.readouterr().err)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert main(["batch", str(batch), "--out", str(out), "--force", "--workers", "1"]) == 0
    assert (out / "notes.txt").read_text() == "mine"


# --- two batches on one --out -----------------------------------------------------------------
def test_a_second_batch_on_the_same_out_is_refused_while_the_first_runs(tmp_path, capsys):
    slow = write(tmp_path, "slow.toml", SLOW)
    other = write(tmp_path, "other.toml", batch_text("other"))
    out = tmp_path / "out"
    first = start_batch(slow, out, "--workers", "1")  # inline: runs in the driver
    seen = {}
    try:
        wait_for(lambda: (out / "manifest.json").exists(), first, seen)
        running = read_manifest(out)
        assert running["status"] == "running" and running["pid"] == first.pid
        for argv in ([str(slow)], [str(slow), "--resume"], [str(slow), "--force"], [str(other)]):
            assert main(["batch", *argv, "--out", str(out), "--workers", "1"]) == 2
            line = one_line(capsys.readouterr().err)
            assert f"--out {out}: batch 'slow' (pid {first.pid}" in line, line
            assert "is running there" in line
        assert read_manifest(out)["status"] == "running"  # the first batch is undisturbed
        assert lock_holder(out) is not None
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=WAIT_S)
    assert first.returncode == 130
    assert lock_holder(out) is None  # released with the process
    assert wait_gone(seen) == {}


# --- signals ----------------------------------------------------------------------------------
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_stops_the_batch_marks_it_interrupted_and_leaves_no_process(tmp_path, signum):
    slow = write(tmp_path, "slow.toml", SLOW)
    batch = load_batch(slow)
    tasks = expand.expand_batch(batch)
    out = tmp_path / "out"
    process = start_batch(slow, out, "--workers", "2")
    seen = {}
    try:
        wait_for(workers_in_flight(process, out, tasks), process, seen)
        os.kill(process.pid, signum)  # the driver alone: it must stop its pool itself
        _, err = process.communicate(timeout=WAIT_S)
        left = wait_gone(seen)
    finally:
        if process.poll() is None:
            process.kill()
        kill_leftovers(seen)
    assert process.returncode == 130, err
    name = signal.Signals(signum).name
    assert one_line(err) == (
        f"ssmr batch: interrupted by {name}: {out / 'manifest.json'} says interrupted; "
        "--resume continues the batch"
    )
    assert len(seen) >= 4, seen  # forkserver, resource tracker, two workers
    assert left == {}, f"left behind: {left}"
    manifest = read_manifest(out)
    assert manifest["status"] == "interrupted" and manifest["signal"] == name
    assert manifest["counts"] == {"completed": 2}
    assert sorted(str(e["status"]) for e in manifest["runs"]) == [
        "None",
        "None",
        "completed",
        "completed",
    ]
    assert not (out / "results.csv").exists() and not list(out.rglob("*.part"))
    if signum == signal.SIGTERM:  # what finished is kept: a resume runs only the rest
        ran = []
        resumed = run_batch(
            batch, out_dir=out, backend="inline", resume=True, on_record=lambda t, r: ran.append(t)
        )
        assert sorted(t.labels["controller"] for t in ran) == [SLEEPY, SLEEPY]
        assert resumed.counts == {"completed": 4} and read_manifest(out)["status"] == "finished"


def test_a_killed_drivers_workers_end_by_themselves(tmp_path):
    slow = write(tmp_path, "slow.toml", SLOW)
    batch = load_batch(slow)
    tasks = expand.expand_batch(batch)
    out = tmp_path / "out"
    process = start_batch(slow, out, "--workers", "2")
    seen = {}
    try:
        wait_for(workers_in_flight(process, out, tasks), process, seen)
        os.kill(process.pid, signal.SIGKILL)  # no cleanup at all: the workers are on their own
        process.communicate(timeout=WAIT_S)
        left = wait_gone(seen)
    finally:
        kill_leftovers(seen)
    assert process.returncode == -signal.SIGKILL
    assert left == {}, f"left behind: {left}"
    assert read_manifest(out)["status"] == "running"  # SIGKILL cannot be caught: resume knows
    assert lock_holder(out) is None  # the kernel dropped the lock: no stale lock
    assert main(["batch", str(slow), "--out", str(out), "--resume", "--workers", "1"]) == 0


def test_an_orphaned_worker_ends_even_without_prctl(tmp_path):
    # The watchdog alone (no PR_SET_PDEATHSIG): a grandchild whose parent is SIGKILLed.
    grandchild = (
        "import os, time; from ssmr_mj.batch.lifeline import ProcessRef, start_watchdog; "
        "start_watchdog(os.getppid(), ProcessRef.of(os.getppid()), poll_s=0.05); "
        "print('armed', flush=True); time.sleep(60)"
    )
    parent = (
        "import subprocess, sys, time; "
        f"p = subprocess.Popen([sys.executable, '-c', {grandchild!r}]); "
        "print(p.pid, flush=True); time.sleep(60)"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", parent], stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    child = int(process.stdout.readline())
    start = proc_stat(child)[2]
    try:
        assert process.stdout.readline() == "armed\n"  # the grandchild shares the pipe
        process.kill()
        process.wait(timeout=WAIT_S)
        left = wait_gone({child: start})
    finally:
        process.kill()
        kill_leftovers({child: start})
    assert left == {}


# --- bounds -----------------------------------------------------------------------------------
def _refuse_building(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("a run was built before the batch was counted")

    monkeypatch.setattr(expand, "scenario_from_dict", fail)
    monkeypatch.setattr(expand, "read_toml", fail)


@pytest.mark.parametrize(
    ("tables", "count"),
    [
        ("[sweep]\n" + "".join(f'"k{i}" = {list(range(10))}\n' for i in range(9)), 10**9),
        ("[monte_carlo]\ndraws = 1000000000\n", 10**9),
        (
            '[sweep]\nseed = [0, 1]\n[monte_carlo]\ndraws = 50001\nparameters = "drivetrain"\n',
            100002,
        ),
    ],
)
def test_a_huge_batch_is_counted_and_refused_before_anything_is_built(
    tmp_path, capsys, monkeypatch, tables, count
):
    text = '[batch]\nname = "huge"\nscenarios = ["s-flat"]\n' + tables
    batch = write(tmp_path, "huge.toml", text)
    _refuse_building(monkeypatch)
    out = tmp_path / "out"
    assert main(["batch", str(batch), "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert f"huge.toml: {count} runs (1 scenarios x 1 controllers x" in line
    assert "at most 100000 per batch" in line
    assert not out.exists()


@pytest.mark.parametrize("workers", ["0", "-3", "1000", str(max_workers() + 1)])
def test_workers_out_of_range_are_refused_before_the_folder_exists(tmp_path, capsys, workers):
    batch = write(tmp_path, "b.toml", batch_text("b"))
    out = tmp_path / "out"
    assert main(["batch", str(batch), "--out", str(out), "--workers", workers]) == 2
    line = one_line(capsys.readouterr().err)
    assert line == (
        f"ssmr batch: error: --workers: must be an integer in 1..{max_workers()} "
        f"(4 per CPU of this machine), got {workers}"
    )
    assert not out.exists()


def test_the_pool_has_no_more_workers_than_runs(tmp_path):
    assert pool_size("process", 8, 3) == 3 and pool_size("process", 2, 30) == 2
    assert pool_size("process", 1, 30) == 1 and pool_size("inline", 8, 30) == 1
    batch = load_batch(write(tmp_path, "b.toml", batch_text("b", seeds=(0, 1))))
    report = run_batch(batch, out_dir=tmp_path / "out", workers=max_workers())
    assert report.counts == {"completed": 2}
    assert read_manifest(tmp_path / "out")["workers"] == 2


def test_a_refused_claim_leaves_nothing_behind(tmp_path):
    batch = load_batch(write(tmp_path, "b.toml", batch_text("b")))
    out = tmp_path / "new" / "out"
    with pytest.raises(ConfigError), claim_out_dir(out, batch):
        assert (out / LOCK_NAME).exists()
        raise ConfigError("refused after the claim (e.g. Ray unreachable)")
    assert not (tmp_path / "new").exists()
    # Two claims of one folder exclude each other, even in one process.
    with claim_out_dir(out, batch) as claim:
        claim.committed = True
        with pytest.raises(ConfigError, match="batch 'b' .* is running there"):
            with claim_out_dir(out, batch):
                pass
    with claim_out_dir(out, batch):
        pass  # released


def test_a_batch_with_a_failed_run_exits_1(tmp_path, capsys):
    batch = write(tmp_path, "b.toml", batch_text("b", ("kinematic_pid", EXPLODING)))
    out = tmp_path / "out"
    argv = ["--import-controller", EXPLODING, "batch", str(batch), "--out", str(out)]
    assert main([*argv, "--workers", "1"]) == 1
    captured = capsys.readouterr()
    assert "2 runs (1 completed, 1 failed)" in captured.out
    assert one_line(captured.err) == (
        f"ssmr batch: 1 of 2 runs failed or diverged (reasons in {out / 'results.md'})"
    )
    assert read_manifest(out)["status"] == "finished"


def test_a_full_disk_mid_batch_is_one_line_and_keeps_what_was_written(
    tmp_path, capsys, monkeypatch
):
    batch = write(tmp_path, "b.toml", batch_text("b", seeds=(0, 1, 2)))
    out = tmp_path / "out"
    written, real_write_record = [], engine.write_record

    def write_record(folder, record):  # the third record finds the disk full
        if len(written) == 2:
            raise OSError(28, "No space left on device", str(folder / "runs" / "x.json.part"))
        written.append(real_write_record(folder, record))

    monkeypatch.setattr(engine, "write_record", write_record)
    assert main(["batch", str(batch), "--out", str(out), "--workers", "1"]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"ssmr batch: error: --out {out}: cannot write {out}/runs/x.json.part")
    assert "(No space left on device); the runs recorded so far are kept" in line
    manifest = read_manifest(out)
    assert manifest["status"] == "failed" and manifest["error"].startswith("OSError")
    assert manifest["counts"] == {"completed": 2} and all(p.exists() for p in written)


def test_a_signal_before_the_batch_starts_writes_nothing(tmp_path, capsys, monkeypatch):
    batch = write(tmp_path, "b.toml", batch_text("b"))
    out = tmp_path / "out"

    def expand_then_sigterm(plan):  # SIGTERM while the batch expands (a long sweep)
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("SIGTERM did not interrupt the batch")

    monkeypatch.setattr(engine, "plan_runs", expand_then_sigterm)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["batch", str(batch), "--out", str(out)]) == 130
    assert one_line(capsys.readouterr().err) == (
        "ssmr batch: interrupted by SIGTERM: before the batch started; nothing was written"
    )
    assert not out.exists()
    assert signal.getsignal(signal.SIGTERM) is before  # the handlers are put back


def test_the_same_file_with_other_settings_is_another_batch(tmp_path):
    path = write(tmp_path, "alpha.toml", batch_text("alpha"))
    batch = load_batch(path)
    out = tmp_path / "out"
    run_batch(batch, out_dir=out, backend="inline")
    before = snapshot(out)
    changed = dataclasses.replace(batch, sets={**batch.sets, "lookahead_m": 0.4})
    assert changed.spec_sha256() != batch.spec_sha256()
    with pytest.raises(ConfigError, match="run with other settings over the same file"):
        run_batch(changed, out_dir=out, backend="inline", resume=True)
    assert snapshot(out) == before
    run_batch(batch, out_dir=out, backend="inline", resume=True)  # the same batch resumes

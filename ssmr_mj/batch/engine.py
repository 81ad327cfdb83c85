"""``run_batch``: runs a batch on a backend, resumes, shows progress, writes the outputs.

Output folder::

    <out>/manifest.json        what ran, where, how, with which status (written first and last)
    <out>/results.csv          one row per run: labels, status, reason, every metric (bit-exact)
    <out>/results.md           the same with the paper's metrics, for reading, and the runs of
                               the paper's setting beside its Tables 2 and 3
    <out>/plots/scenario-<name>.png, <metric>.png   the controllers side by side (+ .json:
                               exactly what is drawn)
    <out>/runs/<run_id>.json   each run's record
    <out>/logs/<run_id>.mcap   each run's log (written by the worker)
    <out>/.batch.lock          held (flock) while a batch runs there: one batch at a time

A run's record is written by this process as soon as its future completes, atomically; a
failed or diverged run is recorded with its reason and the batch goes on. ``resume`` skips the
runs ``ssmr_mj.run.scenario_run.is_run_complete`` accepts (record and log both final).

Order: check everything (backend, workers, run count, every run, ``--out``), then lock the
folder, then write. A termination signal stops the pool, records the runs that had finished,
marks the manifest ``interrupted`` and raises ``BatchInterrupted``.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import ssmr_mj
from ssmr_mj.batch.executors import (
    InlineExecutor,
    check_backend,
    make_executor,
    pool_size,
    process_pool,
    stop_executor,
    warm_up_process_pool,
)
from ssmr_mj.batch.expand import RunTask, expand_batch
from ssmr_mj.batch.figures import write_figures
from ssmr_mj.batch.outdir import BatchOutputError, check_out_dir, claim_out_dir
from ssmr_mj.batch.outputs import write_csv, write_manifest, write_markdown
from ssmr_mj.batch.paper_table import paper_runs, paper_section
from ssmr_mj.batch.signals import BatchInterrupted, termination_signals
from ssmr_mj.batch.spec import BatchSpec
from ssmr_mj.batch.worker import run_task
from ssmr_mj.run.scenario_run import (
    STATUS_FAILED,
    is_run_complete,
    log_path,
    read_record,
    record_path,
    write_record,
)


@dataclass
class BatchReport:
    """What ``run_batch`` did.

    Attributes:
        out_dir: the output folder.
        tasks: every run of the batch, in table order.
        records: their records, in the same order.
        ran: ids of the runs executed this time.
        skipped: ids of the runs ``resume`` skipped.
        counts: number of runs per status.
        files: output name (manifest, csv, markdown, plots) -> path(s).
        wall_s: wall-clock time, s.
    """

    out_dir: Path
    tasks: list[RunTask]
    records: list[dict[str, Any]]
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    files: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _failed(task: RunTask, reason: str) -> dict[str, Any]:
    return {"run_id": task.run_id, "status": STATUS_FAILED, "reason": reason, "metrics": {}}


def _progress(total: int, name: str, enabled: bool | None) -> Any:
    from tqdm import tqdm

    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, desc=name, unit="run", disable=not enabled, file=sys.stderr)


def run_batch(
    batch: BatchSpec,
    *,
    out_dir: str | Path,
    backend: str = "process",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: bool | None = None,
    on_record: Callable[[RunTask, dict[str, Any]], None] | None = None,
) -> BatchReport:
    """Runs every run of ``batch`` and writes the outputs to ``out_dir``.

    Everything is checked before anything is created: the backend and ``workers``, the run
    count (``MAX_RUNS``), every run's scenario, and ``out_dir`` (``check_out_dir``). The folder
    is then locked for the whole batch (``claim_out_dir``). SIGTERM, SIGINT and SIGHUP stop the
    pool, mark the manifest ``interrupted`` (with every run that finished) and raise
    ``BatchInterrupted``.

    Args:
        batch: the parsed batch file.
        out_dir: output folder (created).
        backend: inline, process or ray (``ssmr_mj.batch.executors``).
        workers: worker processes / local Ray CPUs, 1..``max_workers()``; None: the CPUs
            this process may use. A process pool has at most one worker per run.
        address: Ray cluster address (ray only); None: a local cluster for this batch.
        resume: skip complete runs (``is_run_complete``: record and log final).
        force: rerun everything even if ``out_dir`` holds results, another batch's included.
        progress: show a progress bar; None: only when stderr is a terminal.
        on_record: called with each new record as it is written (tests, custom reporting).

    Raises:
        ConfigError: a bad backend setting or worker count; too many runs; a bad run; an
            ``out_dir`` that holds results (neither ``resume`` nor ``force``), another batch
            (not ``force``), or is in use by a batch running now.
        BatchOutputError: a file could not be written mid-batch (the manifest says
            ``failed`` if it still can; the records written are kept).
        BatchInterrupted: a termination signal arrived (the manifest says ``interrupted``).
    """
    with termination_signals():
        return _run_batch(
            batch,
            out=Path(out_dir),
            backend=backend,
            workers=workers,
            address=address,
            resume=resume,
            force=force,
            progress=progress,
            on_record=on_record,
        )


def _run_batch(
    batch: BatchSpec,
    *,
    out: Path,
    backend: str,
    workers: int | None,
    address: str | None,
    resume: bool,
    force: bool,
    progress: bool | None,
    on_record: Callable[[RunTask, dict[str, Any]], None] | None,
) -> BatchReport:
    start = time.perf_counter()
    n_workers = check_backend(backend, workers, address)
    if backend == "process" and n_workers > 1:
        warm_up_process_pool()  # imports in the forkserver while the batch expands
    tasks = expand_batch(batch)
    check_out_dir(out, batch, resume=resume, force=force)
    with claim_out_dir(out, batch) as claim, contextlib.ExitStack() as pool:
        # Again under the lock: a batch may have ended or begun here since the first check.
        check_out_dir(out, batch, resume=resume, force=force, check_lock=False)
        todo = [t for t in tasks if force or not (resume and is_run_complete(out, t.run_id))]
        # Longest first (stable), so that a long run does not start last and hold up the end.
        todo.sort(key=estimated_cost_s, reverse=True)
        executor = None
        if todo:  # a Ray cluster that cannot be reached is refused here, before any write
            executor = pool.enter_context(
                make_executor(backend, workers=n_workers, address=address, runs=len(todo))
            )
        claim.committed = True
        return _execute(
            batch,
            out,
            tasks,
            todo,
            executor,
            pool,
            backend=backend,
            workers=pool_size(backend, n_workers, len(todo)),
            address=address,
            resume=resume,
            progress=progress,
            on_record=on_record,
            start=start,
        )


def _execute(
    batch: BatchSpec,
    out: Path,
    tasks: list[RunTask],
    todo: list[RunTask],
    executor: concurrent.futures.Executor | None,
    pool: contextlib.ExitStack,
    *,
    backend: str,
    workers: int,
    address: str | None,
    resume: bool,
    progress: bool | None,
    on_record: Callable[[RunTask, dict[str, Any]], None] | None,
    start: float,
) -> BatchReport:
    """Runs ``todo`` on ``executor`` in the claimed ``out`` and writes the outputs.

    Raises:
        BatchOutputError: a file could not be written (a full disk); the manifest says
            ``failed`` if it still can.
    """
    todo_ids = {t.run_id for t in todo}
    report = BatchReport(out_dir=out, tasks=tasks, records=[])
    report.skipped = [t.run_id for t in tasks if t.run_id not in todo_ids]
    manifest: dict[str, Any] = {
        "batch": batch.name,
        "description": batch.description,
        "file": str(batch.source),
        "file_sha256": batch.text_sha256,
        "spec_sha256": batch.spec_sha256(),
        "ssmr_mj_version": ssmr_mj.__version__,
        "backend": backend,
        "workers": workers,
        "address": address,
        "resume": resume,
        "pid": os.getpid(),
        "started_utc": _now(),
        "status": "running",
        "runs": [_manifest_entry(out, t, None, t.run_id in todo_ids) for t in tasks],
    }
    counts: dict[str, int] = {}
    bar = _progress(len(todo), batch.name, progress)

    def finish(task: RunTask, record: dict[str, Any]) -> None:
        record = {**record, "labels": task.labels, "batch": batch.name}
        write_record(out, record)
        report.ran.append(task.run_id)
        status = record.get("status", STATUS_FAILED)
        counts[status] = counts.get(status, 0) + 1
        bar.set_postfix(counts, refresh=False)
        bar.update(1)
        if on_record is not None:
            on_record(task, record)

    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
        (out / "logs").mkdir(parents=True, exist_ok=True)
        write_manifest(out / "manifest.json", manifest)
        if report.skipped:
            # stderr, like the bar: stdout holds only the summary (docs/batches.md)
            bar.write(
                f"resume: {len(report.skipped)} of {len(tasks)} runs already complete",
                file=sys.stderr,
            )
        broken = _run_all(todo, out, executor, finish)
        for task in broken:  # a worker process died: run each alone, so only its own fails
            finish(task, _run_isolated(task, out))
        pool.close()  # the pool is done: its workers exit before the outputs are written
        bar.close()
        report.records = [
            read_record(out, t.run_id) or _failed(t, "no record was written") for t in tasks
        ]
        report.counts = _count(report.records)
        report.files = _write_outputs(out, batch, tasks, report.records)
        report.wall_s = time.perf_counter() - start
        manifest.update(
            status="finished",
            finished_utc=_now(),
            wall_s=report.wall_s,
            counts=report.counts,
            ran_this_time=len(report.ran),
            skipped=len(report.skipped),
            outputs={
                "csv": "results.csv",
                "markdown": "results.md",
                "plots": [str(p.relative_to(out)) for p in report.files["plots"]],
            },
        )
        _fill_manifest(manifest, out, tasks)
        write_manifest(report.files["manifest"], manifest)
    except BaseException as error:
        bar.close()
        # The pool is already stopped (_run_all, _run_isolated): say what finished.
        _write_stopped_manifest(manifest, out, tasks, error, report, start)
        if isinstance(error, BatchInterrupted):
            error.manifest = out / "manifest.json"
        if isinstance(error, OSError):
            where = f" {error.filename}" if error.filename else ""
            raise BatchOutputError(
                f"--out {out}: cannot write{where} ({error.strerror or error}); the runs "
                "recorded so far are kept, --resume continues"
            ) from error
        raise
    return report


def _write_stopped_manifest(
    manifest: dict[str, Any],
    out: Path,
    tasks: list[RunTask],
    error: BaseException,
    report: BatchReport,
    start: float,
) -> None:
    """Marks the manifest ``interrupted`` (a signal) or ``failed`` (an error), if it can."""
    interrupted = isinstance(error, KeyboardInterrupt | SystemExit)
    manifest.update(
        status="interrupted" if interrupted else "failed",
        finished_utc=_now(),
        wall_s=time.perf_counter() - start,
        ran_this_time=len(report.ran),
        skipped=len(report.skipped),
    )
    if isinstance(error, BatchInterrupted):
        manifest["signal"] = error.name
    elif not interrupted:
        manifest["error"] = f"{type(error).__name__}: {error}".splitlines()[0]
    with contextlib.suppress(Exception):  # e.g. a full disk: keep the original error
        _fill_manifest(manifest, out, tasks)
        manifest["counts"] = _count([e for e in manifest["runs"] if e["status"] is not None])
        write_manifest(out / "manifest.json", manifest)


def _count(items: list[dict[str, Any]]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for item in items:
        status = item.get("status") or STATUS_FAILED
        counts[status] = counts.get(status, 0) + 1
    return counts


def _write_outputs(
    out: Path, batch: BatchSpec, tasks: list[RunTask], records: list[dict[str, Any]]
) -> dict[str, Any]:
    labels = [t.labels for t in tasks]
    files: dict[str, Any] = {
        "manifest": out / "manifest.json",
        "csv": out / "results.csv",
        "markdown": out / "results.md",
    }
    write_csv(files["csv"], records, labels)
    paper = paper_section(paper_runs(tasks, records))
    write_markdown(
        files["markdown"], records, labels, title=f"Batch {batch.name}", sections=[paper]
    )
    files["plots"] = write_figures(out / "plots", batch, tasks, records)
    return files


PLANT_COST_PER_SIM_S = {"mujoco": 0.05, "reference": 0.12}
"""Rough wall seconds per simulated second of each plant with a controller (one core here);
only the order of the estimates matters (longest runs are submitted first)."""


def estimated_cost_s(task: RunTask) -> float:
    """Returns a rough wall-clock estimate of a run, s (for scheduling only)."""
    scenario = task.scenario
    return scenario.resolved_duration_s() * PLANT_COST_PER_SIM_S.get(scenario.plant, 0.1)


def _manifest_entry(
    out: Path, task: RunTask, record: dict[str, Any] | None, todo: bool
) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "run_id": task.run_id,
        "labels": task.labels,
        "record": str(record_path(out, task.run_id).relative_to(out)),
        "log": str(log_path(out, task.run_id).relative_to(out)),
        "status": None if record is None else record.get("status"),
        "scheduled": todo,
    }
    if record is not None:
        entry["reason"] = record.get("reason", "")
        entry["wall_s"] = record.get("wall_s")
    return entry


def _fill_manifest(manifest: dict[str, Any], out: Path, tasks: list[RunTask]) -> None:
    scheduled = {e["run_id"]: e["scheduled"] for e in manifest["runs"]}
    manifest["runs"] = [
        _manifest_entry(out, t, read_record(out, t.run_id), scheduled[t.run_id]) for t in tasks
    ]


def task_payload(task: RunTask, out: Path) -> dict[str, Any]:
    """Returns the worker's payload: the task's, plus where its log goes (absolute path)."""
    return {**task.payload(), "log_path": str(log_path(out, task.run_id).resolve())}


def _run_all(
    todo: list[RunTask],
    out: Path,
    executor: concurrent.futures.Executor | None,
    finish: Callable[[RunTask, dict[str, Any]], None],
) -> list[RunTask]:
    """Runs ``todo`` on ``executor``; returns the tasks lost to a dead worker process.

    On any exception (an interrupt) the executor is stopped first (``stop_executor``), then
    the runs that had finished by then are recorded too, then it propagates.
    """
    broken: list[RunTask] = []
    if not todo or executor is None:
        return broken
    collected: set[str] = set()

    def collect(task: RunTask, future: concurrent.futures.Future) -> None:
        collected.add(task.run_id)
        try:
            record = future.result()
        except BrokenProcessPool:
            broken.append(task)
            return
        except Exception as error:  # noqa: BLE001 - e.g. a Ray task error: record it
            record = _failed(task, f"{type(error).__name__}: {error}".splitlines()[0])
        finish(task, record)

    futures: dict[concurrent.futures.Future, RunTask] = {}
    try:
        if isinstance(executor, InlineExecutor):
            # submit() runs the task: record each one before starting the next.
            for task in todo:
                collect(task, executor.submit(run_task, task_payload(task, out)))
            return broken
        for index, task in enumerate(todo):
            try:
                futures[executor.submit(run_task, task_payload(task, out))] = task
            except BrokenProcessPool:  # a worker died already: the rest go one by one
                broken.extend(todo[index:])
                break
        for future in concurrent.futures.as_completed(futures):
            collect(futures[future], future)
    except BaseException:
        stop_executor(executor)
        for future, task in futures.items():
            if task.run_id not in collected and _has_result(future):
                finish(task, future.result())
        raise
    return broken


def _has_result(future: concurrent.futures.Future) -> bool:
    return future.done() and not future.cancelled() and future.exception() is None


def _run_isolated(task: RunTask, out: Path) -> dict[str, Any]:
    """Runs one task in a fresh single-worker pool; a crash there fails only this run."""
    pool = process_pool(1)
    try:
        return pool.submit(run_task, task_payload(task, out)).result()
    except BrokenProcessPool:
        return _failed(task, "the worker process died (a crash in native code?)")
    except BaseException:
        stop_executor(pool)
        raise
    finally:
        pool.shutdown(wait=True)

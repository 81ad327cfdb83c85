"""``run_batch``: runs a batch on a backend, resumes, shows progress, writes the outputs.

Output folder::

    <out>/manifest.json        what ran, where, how, with which status (written first and last)
    <out>/journal.jsonl        one line per finished run, appended as it finishes
    <out>/results.csv          one row per run: labels, status, reason, every metric (bit-exact)
    <out>/results.md           the same with the paper's metrics, for reading, and the runs of
                               the paper's setting beside its Tables 2 and 3
    <out>/plots/scenario-<name>.png, <metric>.png   the controllers side by side (+ .json:
                               exactly what is drawn)
    <out>/runs/<run_id>.json   each run's record
    <out>/logs/<run_id>.mcap   each run's log (written by the worker)
    <out>/.batch.lock          held (flock) while a batch runs there: one batch at a time

A run's record is written by this process as soon as its future completes, atomically, and a
line appended to the journal; a failed or diverged run is recorded with its reason and the
batch goes on. ``resume`` skips the runs ``ssmr_mj.run.scenario_run.is_run_complete``
accepts (record and log both final).

Scale: the driver keeps per run only its index in the batch, its id and a cost estimate
(``RunList``); runs are built when they are submitted, at most a few per worker in flight
(``in_flight_limit``), and the manifest, tables and plots are written row by row from the
records on disk. Memory is flat in the number of runs and time linear
(``bench/batch_scale.py``).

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
from collections.abc import Callable, Iterator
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
from ssmr_mj.batch.expand import BatchPlan, RunTask
from ssmr_mj.batch.figures import FIGURE_METRICS, figure_runs, write_figure_runs
from ssmr_mj.batch.identity import code_identity
from ssmr_mj.batch.journal import JOURNAL_NAME, Journal
from ssmr_mj.batch.outdir import BatchOutputError, check_out_dir, claim_out_dir
from ssmr_mj.batch.outputs import ResultTables, label_columns, metric_columns, write_manifest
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

IN_FLIGHT_PER_WORKER = 2
"""Runs submitted but not finished, per worker: one running, one queued behind it."""


@dataclass
class RunList:
    """The runs of a batch, in table order: what the driver keeps per run (a few bytes).

    Attributes:
        indices: each run's index in the batch's full product (``BatchPlan.task``).
        run_ids: each run's id.
        costs: each run's rough wall-clock estimate, s (``estimated_cost_s``).
    """

    indices: list[int] = field(default_factory=list)
    run_ids: list[str] = field(default_factory=list)
    costs: list[float] = field(default_factory=list)


def plan_runs(plan: BatchPlan) -> RunList:
    """Builds and validates every run once, keeping only its index, id and cost.

    Raises:
        ConfigError: a run's scenario is invalid.
    """
    runs = RunList()
    for index, task in plan.tasks():
        runs.indices.append(index)
        runs.run_ids.append(task.run_id)
        runs.costs.append(estimated_cost_s(task))
    return runs


@dataclass
class BatchReport:
    """What ``run_batch`` did.

    ``tasks`` and ``records`` are built again from the batch and read from the folder when
    asked for (the driver holds no run in memory): cheap for small batches, a second expansion
    for large ones.

    Attributes:
        out_dir: the output folder.
        plan: the batch's runs, built on demand.
        runs: index, id and cost of every run, in table order.
        ran: ids of the runs executed this time.
        skipped: ids of the runs ``resume`` skipped.
        counts: number of runs per status.
        files: output name (manifest, csv, markdown, plots, journal) -> path(s).
        wall_s: wall-clock time, s.
    """

    out_dir: Path
    plan: BatchPlan
    runs: RunList
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    files: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def n_runs(self) -> int:
        """Number of runs of the batch (duplicates removed)."""
        return len(self.runs.run_ids)

    @property
    def tasks(self) -> list[RunTask]:
        """Every run of the batch, in table order (built again)."""
        return [self.plan.task(index) for index in self.runs.indices]

    @property
    def records(self) -> list[dict[str, Any]]:
        """Every run's record, in table order (read from the folder)."""
        return [_record_or_failed(self.out_dir, run_id) for run_id in self.runs.run_ids]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _failed(run_id: str, reason: str) -> dict[str, Any]:
    return {"run_id": run_id, "status": STATUS_FAILED, "reason": reason, "metrics": {}}


def _record_or_failed(out: Path, run_id: str) -> dict[str, Any]:
    return read_record(out, run_id) or _failed(run_id, "no record was written")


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
            or other code's results (not ``force``), or is in use by a batch running now.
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


@dataclass
class _Settings:
    """How this pass runs (what the manifest says about it)."""

    backend: str
    workers: int
    address: str | None
    resume: bool
    progress: bool | None
    on_record: Callable[[RunTask, dict[str, Any]], None] | None
    start: float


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
    plan = BatchPlan(batch)
    runs = plan_runs(plan)
    check_out_dir(out, batch, resume=resume, force=force)
    with claim_out_dir(out, batch) as claim, contextlib.ExitStack() as pool:
        # Again under the lock: a batch may have ended or begun here since the first check.
        check_out_dir(out, batch, resume=resume, force=force, check_lock=False)
        todo = [
            position
            for position, run_id in enumerate(runs.run_ids)
            if force or not (resume and is_run_complete(out, run_id))
        ]
        # Longest first (stable), so that a long run does not start last and hold up the end.
        todo.sort(key=lambda position: runs.costs[position], reverse=True)
        executor = None
        if todo:  # a Ray cluster that cannot be reached is refused here, before any write
            executor = pool.enter_context(
                make_executor(backend, workers=n_workers, address=address, runs=len(todo))
            )
        claim.committed = True
        settings = _Settings(
            backend=backend,
            workers=pool_size(backend, n_workers, len(todo)),
            address=address,
            resume=resume,
            progress=progress,
            on_record=on_record,
            start=start,
        )
        return _execute(batch, out, plan, runs, todo, executor, pool, settings)


def _manifest_head(batch: BatchSpec, settings: _Settings) -> dict[str, Any]:
    code = code_identity()
    return {
        "batch": batch.name,
        "description": batch.description,
        "file": str(batch.source),
        "file_sha256": batch.text_sha256,
        "spec_sha256": batch.spec_sha256(),
        "code_sha256": code["sha256"],
        "code": {k: v for k, v in code.items() if k != "sha256"},
        "ssmr_mj_version": ssmr_mj.__version__,
        "backend": settings.backend,
        "workers": settings.workers,
        "address": settings.address,
        "resume": settings.resume,
        "pid": os.getpid(),
        "started_utc": _now(),
        "status": "running",
        "journal": JOURNAL_NAME,
    }


def _execute(
    batch: BatchSpec,
    out: Path,
    plan: BatchPlan,
    runs: RunList,
    todo: list[int],
    executor: concurrent.futures.Executor | None,
    pool: contextlib.ExitStack,
    settings: _Settings,
) -> BatchReport:
    """Runs the ``todo`` positions of ``runs`` on ``executor`` in the claimed ``out``.

    Raises:
        BatchOutputError: a file could not be written (a full disk); the manifest says
            ``failed`` if it still can.
    """
    report = BatchReport(out_dir=out, plan=plan, runs=runs)
    scheduled = set(todo)
    report.skipped = [r for p, r in enumerate(runs.run_ids) if p not in scheduled]
    manifest = _manifest_head(batch, settings)
    counts: dict[str, int] = {}
    bar = _progress(len(todo), batch.name, settings.progress)
    journal: Journal | None = None

    def finish(task: RunTask, record: dict[str, Any]) -> None:
        record = {**record, "labels": task.labels, "batch": batch.name}
        write_record(out, record)
        status = record.get("status", STATUS_FAILED)
        assert journal is not None
        journal.append(
            {
                "run_id": task.run_id,
                "status": status,
                "reason": record.get("reason", ""),
                "wall_s": record.get("wall_s"),
            }
        )
        report.ran.append(task.run_id)
        counts[status] = counts.get(status, 0) + 1
        bar.set_postfix(counts, refresh=False)
        bar.update(1)
        if settings.on_record is not None:
            settings.on_record(task, record)

    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
        (out / "logs").mkdir(parents=True, exist_ok=True)
        journal = Journal(out / JOURNAL_NAME)
        write_manifest(out / "manifest.json", manifest, _start_entries(out, plan, runs, scheduled))
        journal.append(
            {
                "event": "start",
                "pid": os.getpid(),
                "runs": report.n_runs,
                "todo": len(todo),
                "resume": settings.resume,
                "spec_sha256": manifest["spec_sha256"],
                "code_sha256": manifest["code_sha256"],
            }
        )
        if report.skipped:
            # stderr, like the bar: stdout holds only the summary (docs/batches.md)
            bar.write(
                f"resume: {len(report.skipped)} of {report.n_runs} runs already complete",
                file=sys.stderr,
            )
        pending = (plan.task(runs.indices[position]) for position in todo)
        broken = _run_all(pending, out, executor, finish, settings.workers)
        for task in broken:  # a worker process died: run each alone, so only its own fails
            finish(task, _run_isolated(task, out))
        pool.close()  # the pool is done: its workers exit before the outputs are written
        bar.close()
        report.files, report.counts = _write_outputs(out, batch, plan, runs)
        report.wall_s = time.perf_counter() - settings.start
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
        write_manifest(
            report.files["manifest"], manifest, _final_entries(out, plan, runs, scheduled)
        )
        journal.append({"event": "end", "status": "finished", "counts": report.counts})
    except BaseException as error:
        bar.close()
        # The pool is already stopped (_run_all, _run_isolated): say what finished.
        _write_stopped_manifest(manifest, out, plan, runs, scheduled, error, report, settings)
        if journal is not None:
            with contextlib.suppress(Exception):
                journal.append({"event": "end", "status": manifest["status"], "counts": counts})
        if isinstance(error, BatchInterrupted):
            error.manifest = out / "manifest.json"
        if isinstance(error, OSError):
            where = f" {error.filename}" if error.filename else ""
            raise BatchOutputError(
                f"--out {out}: cannot write{where} ({error.strerror or error}); the runs "
                "recorded so far are kept, --resume continues"
            ) from error
        raise
    finally:
        if journal is not None:
            journal.close()
    return report


def _entry(
    out: Path, run_id: str, labels: dict[str, Any], record: dict[str, Any] | None, todo: bool
) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "run_id": run_id,
        "labels": labels,
        "record": str(record_path(out, run_id).relative_to(out)),
        "log": str(log_path(out, run_id).relative_to(out)),
        "status": None if record is None else record.get("status"),
        "scheduled": todo,
    }
    if record is not None:
        entry["reason"] = record.get("reason", "")
        entry["wall_s"] = record.get("wall_s")
    return entry


def _start_entries(
    out: Path, plan: BatchPlan, runs: RunList, scheduled: set[int]
) -> Iterator[dict[str, Any]]:
    for position, (index, run_id) in enumerate(zip(runs.indices, runs.run_ids, strict=True)):
        yield _entry(out, run_id, plan.labels(index), None, position in scheduled)


def _final_entries(
    out: Path, plan: BatchPlan, runs: RunList, scheduled: set[int]
) -> Iterator[dict[str, Any]]:
    for position, (index, run_id) in enumerate(zip(runs.indices, runs.run_ids, strict=True)):
        record = read_record(out, run_id)
        yield _entry(out, run_id, plan.labels(index), record, position in scheduled)


def _records(out: Path, plan: BatchPlan, runs: RunList) -> Iterator[tuple[dict, dict]]:
    """Yields (record, labels) of every run in table order, read from the folder."""
    for index, run_id in zip(runs.indices, runs.run_ids, strict=True):
        yield _record_or_failed(out, run_id), plan.labels(index)


def _write_outputs(
    out: Path, batch: BatchSpec, plan: BatchPlan, runs: RunList
) -> tuple[dict[str, Any], dict[str, int]]:
    """Writes the tables and figures in two passes over the records; returns files and counts.

    The second pass builds each run again (for the figures' settings and the paper table):
    linear in runs. What the figures keep of a run is its labels, settings, status and their
    four metrics; the paper table keeps only the runs of the paper's setting.
    """
    files: dict[str, Any] = {
        "manifest": out / "manifest.json",
        "csv": out / "results.csv",
        "markdown": out / "results.md",
        "journal": out / JOURNAL_NAME,
    }
    metrics = metric_columns(record for record, _ in _records(out, plan, runs))
    extra = label_columns(plan.labels(index) for index in runs.indices[:1])
    figures = []
    paper = []
    counts: dict[str, int] = {}
    with ResultTables(
        files["csv"], files["markdown"], title=f"Batch {batch.name}", extra=extra, metrics=metrics
    ) as tables:
        for index, run_id in zip(runs.indices, runs.run_ids, strict=True):
            record = _record_or_failed(out, run_id)
            task = plan.task(index)
            tables.add(record, task.labels)
            drawn = {k: v for k, v in (record.get("metrics") or {}).items() if k in FIGURE_METRICS}
            figures += figure_runs([task], [{"status": record.get("status"), "metrics": drawn}])
            paper += paper_runs([task], [record])
            status = record.get("status") or STATUS_FAILED
            counts[status] = counts.get(status, 0) + 1
        tables.sections = [paper_section(paper)]
    files["plots"] = write_figure_runs(out / "plots", batch, figures)
    return files, counts


def _write_stopped_manifest(
    manifest: dict[str, Any],
    out: Path,
    plan: BatchPlan,
    runs: RunList,
    scheduled: set[int],
    error: BaseException,
    report: BatchReport,
    settings: _Settings,
) -> None:
    """Marks the manifest ``interrupted`` (a signal) or ``failed`` (an error), if it can."""
    interrupted = isinstance(error, KeyboardInterrupt | SystemExit)
    manifest.update(
        status="interrupted" if interrupted else "failed",
        finished_utc=_now(),
        wall_s=time.perf_counter() - settings.start,
        ran_this_time=len(report.ran),
        skipped=len(report.skipped),
    )
    if isinstance(error, BatchInterrupted):
        manifest["signal"] = error.name
    elif not interrupted:
        manifest["error"] = f"{type(error).__name__}: {error}".splitlines()[0]
    with contextlib.suppress(Exception):  # e.g. a full disk: keep the original error
        counts: dict[str, int] = {}
        for run_id in runs.run_ids:
            record = read_record(out, run_id)
            if record is not None and record.get("status") is not None:
                counts[record["status"]] = counts.get(record["status"], 0) + 1
        manifest["counts"] = counts
        write_manifest(out / "manifest.json", manifest, _final_entries(out, plan, runs, scheduled))


PLANT_COST_PER_SIM_S = {"mujoco": 0.05, "reference": 0.12}
"""Rough wall seconds per simulated second of each plant with a controller (one core here);
only the order of the estimates matters (longest runs are submitted first)."""


def estimated_cost_s(task: RunTask) -> float:
    """Returns a rough wall-clock estimate of a run, s (for scheduling only)."""
    scenario = task.scenario
    return scenario.resolved_duration_s() * PLANT_COST_PER_SIM_S.get(scenario.plant, 0.1)


def task_payload(task: RunTask, out: Path) -> dict[str, Any]:
    """Returns the worker's payload: the task's, plus where its log goes and the code.

    The log's path is absolute; ``code_sha256`` is the driver's code fingerprint (a worker
    running other code fails the run, ``ssmr_mj.batch.worker``).
    """
    return {
        **task.payload(),
        "log_path": str(log_path(out, task.run_id).resolve()),
        "code_sha256": code_identity()["sha256"],
    }


def in_flight_limit(executor: concurrent.futures.Executor, workers: int) -> int:
    """Returns how many runs may be submitted and not yet finished.

    Inline: one (each is recorded before the next starts). A pool or cluster: a few per
    worker (``IN_FLIGHT_PER_WORKER``), enough to keep every worker busy while the driver
    records, few enough that the driver never holds the batch's runs in memory.
    """
    if isinstance(executor, InlineExecutor):
        return 1
    capacity = getattr(executor, "capacity", None) or workers
    return max(1, IN_FLIGHT_PER_WORKER * int(capacity))


def _run_all(
    pending: Iterator[RunTask],
    out: Path,
    executor: concurrent.futures.Executor | None,
    finish: Callable[[RunTask, dict[str, Any]], None],
    workers: int,
) -> list[RunTask]:
    """Runs the ``pending`` tasks on ``executor``; returns the tasks lost to a dead worker.

    At most ``in_flight_limit`` tasks are submitted and unfinished at a time; each next task
    is built only when there is room. A dead worker process breaks a process pool for the runs
    in flight: those are returned (to be run alone, so that only the culprit fails) and the
    rest go on in a fresh pool of the same size. On any exception (an interrupt) the executor
    is stopped first (``stop_executor``), then the runs that had finished by then are
    recorded too, then it propagates.
    """
    broken: list[RunTask] = []
    if executor is None:
        return broken
    limit = in_flight_limit(executor, workers)
    current = executor
    replacements: list[concurrent.futures.Executor] = []
    in_flight: dict[concurrent.futures.Future, RunTask] = {}

    def collect(future: concurrent.futures.Future) -> None:
        task = in_flight.pop(future)
        try:
            record = future.result()
        except BrokenProcessPool:
            broken.append(task)
            return
        except Exception as error:  # noqa: BLE001 - e.g. a Ray task error: record it
            record = _failed(task.run_id, f"{type(error).__name__}: {error}".splitlines()[0])
        finish(task, record)

    try:
        for task in pending:
            while len(in_flight) >= limit:
                done, _ = concurrent.futures.wait(
                    in_flight, return_when=concurrent.futures.FIRST_COMPLETED
                )
                for future in done:
                    collect(future)
            try:
                future = current.submit(run_task, task_payload(task, out))
            except BrokenProcessPool:  # a worker died: the runs in flight are broken too
                for future in list(in_flight):
                    collect(future)
                current = _replace_pool(current, workers)
                replacements.append(current)
                future = current.submit(run_task, task_payload(task, out))
            in_flight[future] = task
            if isinstance(current, InlineExecutor):
                collect(future)  # submit() ran it: record it before building the next
        for future in concurrent.futures.as_completed(list(in_flight)):
            collect(future)
    except BaseException:
        stop_executor(current)
        for future, task in list(in_flight.items()):
            if _has_result(future):
                finish(task, future.result())
        raise
    finally:
        for replacement in replacements:
            replacement.shutdown(wait=True)
    return broken


def _replace_pool(
    executor: concurrent.futures.Executor, workers: int
) -> concurrent.futures.Executor:
    """Returns a fresh process pool in place of a broken one (which is shut down)."""
    if not isinstance(executor, concurrent.futures.ProcessPoolExecutor):
        raise RuntimeError("only a process pool breaks")
    executor.shutdown(wait=True)
    return process_pool(workers)


def _has_result(future: concurrent.futures.Future) -> bool:
    return future.done() and not future.cancelled() and future.exception() is None


def _run_isolated(task: RunTask, out: Path) -> dict[str, Any]:
    """Runs one task in a fresh single-worker pool; a crash there fails only this run."""
    pool = process_pool(1)
    try:
        return pool.submit(run_task, task_payload(task, out)).result()
    except BrokenProcessPool:
        return _failed(task.run_id, "the worker process died (a crash in native code?)")
    except BaseException:
        stop_executor(pool)
        raise
    finally:
        pool.shutdown(wait=True)

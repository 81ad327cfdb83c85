"""``ssmr batch``: run a batch file headless and write its manifest, tables and plots.

Every run gets a content-hash id from its resolved scenario; ``--resume`` skips runs whose
record is complete; a failing or diverging run is recorded with its reason and the batch goes
on. One batch at a time may use an output folder. Exit codes: 0 every run completed; 1 a run
failed or diverged; 2 bad input, or the folder is in use or holds another batch; 130
interrupted (SIGINT, SIGTERM, SIGHUP: the manifest says ``interrupted``, --resume continues).
See docs/batches.md.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from ssmr_mj.batch.engine import run_batch
from ssmr_mj.batch.executors import default_workers, max_workers
from ssmr_mj.batch.signals import INTERRUPTED_EXIT_CODE, BatchInterrupted, termination_signals
from ssmr_mj.batch.spec import MAX_RUNS, load_batch
from ssmr_mj.run.scenario_run import STATUS_COMPLETED


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``batch`` sub-command."""
    p = subparsers.add_parser(
        "batch",
        help="run a batch of scenarios",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "file", help=f"batch file (path, or a library name such as paper); at most {MAX_RUNS} runs"
    )
    p.add_argument("--out", default=None, help="output folder (default out/<batch name>)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="skip runs that are already complete (only into a folder of this same batch file)",
    )
    add_engine_arguments(
        p,
        force_help="rerun every run into an existing --out, even one holding another batch or "
        "other files (its manifest and tables are replaced; other files are kept)",
    )
    p.set_defaults(func=run)


def add_engine_arguments(p: argparse.ArgumentParser, *, force_help: str) -> None:
    """Adds how a batch runs: --workers, --backend, --address, --force, --progress.

    ``ssmr batch`` and ``ssmr paper`` (a report over a batch) share them.
    """
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help=f"parallel runs, 1..{max_workers()} (default {default_workers()}; a process pool "
        "never has more workers than runs)",
    )
    p.add_argument(
        "--backend",
        default="process",
        choices=("process", "ray", "inline"),
        help="process: local process pool (default); ray: a Ray cluster; inline: serial",
    )
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--force", action="store_true", help=force_help)
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: only on a terminal)",
    )


def run_interruptible(command: str, body: Callable[[], int], how_to_continue: str) -> int:
    """Runs ``body`` with the termination signals turned into a clean stop (exit 130).

    Args:
        command: the sub-command's name, for the message.
        body: the work; returns the exit code.
        how_to_continue: what the user runs to continue an interrupted batch.
    """
    with termination_signals():
        try:
            return body()
        except BatchInterrupted as signal:
            if signal.manifest is None:
                what = "before the batch started; nothing was written"
            else:
                what = f"{signal.manifest} says interrupted; {how_to_continue}"
            print(f"ssmr {command}: interrupted by {signal.name}: {what}", file=sys.stderr)
            return INTERRUPTED_EXIT_CODE


def run(args: argparse.Namespace) -> int:
    """Runs the batch; prints where the outputs are.

    Returns:
        0 if every run completed, 1 if any failed or diverged, 130 if interrupted.
    """
    return run_interruptible("batch", lambda: _run(args), "--resume continues the batch")


def _run(args: argparse.Namespace) -> int:
    batch = load_batch(args.file)
    out = args.out or f"out/{batch.name}"
    report = run_batch(
        batch,
        out_dir=out,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        resume=args.resume,
        force=args.force,
        progress=args.progress,
    )
    counts = ", ".join(f"{n} {s}" for s, n in sorted(report.counts.items()))
    print(
        f"batch {batch.name}: {report.n_runs} runs ({counts}); ran {len(report.ran)}, "
        f"skipped {len(report.skipped)} in {report.wall_s:.1f} s"
    )
    for name in ("manifest", "csv", "markdown"):
        print(f"  {name:<9} {report.files[name]}")
    for path in report.files["plots"]:
        print(f"  plot      {path}")
    bad = sum(n for status, n in report.counts.items() if status != STATUS_COMPLETED)
    if bad:
        print(
            f"ssmr batch: {bad} of {report.n_runs} runs failed or diverged "
            f"(reasons in {report.files['markdown']})",
            file=sys.stderr,
        )
        return 1
    return 0

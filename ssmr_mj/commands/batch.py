"""``ssmr batch``: run a batch file headless and write its manifest, tables and plots.

Every run gets a content-hash id from its resolved scenario; ``--resume`` skips runs whose
record is complete; a failing or diverging run is recorded with its reason and the batch goes
on. See docs/batches.md.
"""

from __future__ import annotations

import argparse

from ssmr_mj.batch.engine import run_batch
from ssmr_mj.batch.executors import default_workers
from ssmr_mj.batch.spec import load_batch


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``batch`` sub-command."""
    p = subparsers.add_parser("batch", help="run a batch of scenarios", description=__doc__)
    p.add_argument("file", help="batch file (path, or a library name such as paper)")
    p.add_argument(
        "--workers", type=int, default=None, help=f"parallel runs (default {default_workers()})"
    )
    p.add_argument(
        "--backend",
        default="process",
        choices=("process", "ray", "inline"),
        help="process: local process pool (default); ray: a Ray cluster; inline: serial",
    )
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--out", default=None, help="output folder (default out/<batch name>)")
    p.add_argument("--resume", action="store_true", help="skip runs that are already complete")
    p.add_argument("--force", action="store_true", help="rerun every run into an existing --out")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: only on a terminal)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs the batch; prints where the outputs are. Exit code 0 even if some runs failed."""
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
        f"batch {batch.name}: {len(report.tasks)} runs ({counts}); ran {len(report.ran)}, "
        f"skipped {len(report.skipped)} in {report.wall_s:.1f} s"
    )
    for name in ("manifest", "csv", "markdown"):
        print(f"  {name:<9} {report.files[name]}")
    for path in report.files["plots"]:
        print(f"  plot      {path}")
    return 0

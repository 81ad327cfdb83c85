"""``make bench``: runs every ratio benchmark and prints each ratio beside its target.

Each script in ``SCRIPTS`` prints lines ``ratio <name> <value> target <op><value> <met|NOT
met>`` (``bench/ratios.py``); this runner runs them one after the other, passes its options
on, and repeats the ratio lines at the end as one table. Add a benchmark by adding its script
to ``SCRIPTS``. Nothing is asserted: a target not met is reported, not failed.

    .venv/bin/python bench/all.py [--base ROOT] [--rounds N] [--only NAME...]

``--base ROOT`` measures another checkout in the same rounds (``before`` lines): the
before/after tables of docs/performance.md come from that.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent

SCRIPTS: tuple[str, ...] = (
    "startup.py",
    "reference_speed.py",
    "loop_speed.py",
    "replay.py",
    "batch.py",
    "batch_scale.py",
)
"""The ratio benchmarks, in running order (the quick ones first)."""


def main() -> int:
    """Runs the scripts; returns 1 if one of them failed (a target not met is not a failure)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--base", default=None, metavar="ROOT")
    parser.add_argument("--rounds", type=int, default=None)
    parser.add_argument("--only", nargs="*", default=None, metavar="SCRIPT")
    args = parser.parse_args()
    extra = []
    if args.base:
        extra += ["--base", args.base]
    if args.rounds:
        extra += ["--rounds", str(args.rounds)]
    lines, failed = [], False
    for script in SCRIPTS:
        if args.only and Path(script).stem not in args.only and script not in args.only:
            continue
        print(f"== {script}", flush=True)
        done = subprocess.run(
            [sys.executable, str(BENCH / script), *extra], stdout=subprocess.PIPE, text=True
        )
        print(done.stdout, end="", flush=True)
        if done.returncode != 0:
            print(f"{script}: failed ({done.returncode})")
            failed = True
        lines += [ln for ln in done.stdout.splitlines() if ln.startswith(("ratio ", "before "))]
    print("== summary")
    for line in sorted(lines, key=lambda ln: (ln.split()[1], ln.split()[0] != "before")):
        print(line)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

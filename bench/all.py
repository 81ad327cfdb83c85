"""Runs every benchmark of the speed goals and prints their ratio lines together.

Each script prints one line per goal, ``ratio <name> <value> target <op><value> <met|NOT met>``,
measured in one run of that script; this runner runs them one after another with this
interpreter and ends with all those lines. Exit code 1 if a script failed (a missed target is
reported, not an error: on a shared machine it can be the neighbours' load).

Run: ``.venv/bin/python bench/all.py [--quick]`` (``--quick``: fewer repetitions, smaller
batches).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

SCRIPTS: list[tuple[str, list[str], list[str]]] = [
    ("replay.py", [], ["--repeat", "1", "--replays", "3"]),
    ("batch.py", ["--ray"], ["--ray", "--repeat", "1", "--duration", "5"]),
    ("batch_scale.py", [], ["--sizes", "200", "2000"]),
]
"""(script, its arguments, its arguments with ``--quick``)."""


def main() -> int:
    """Runs the scripts; returns 1 if any failed."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="smaller, shorter measurements")
    args = parser.parse_args()
    ratios: list[str] = []
    failed = []
    for script, full, quick in SCRIPTS:
        argv = [sys.executable, str(HERE / script), *(quick if args.quick else full)]
        print(f"== {script}", flush=True)
        result = subprocess.run(argv, capture_output=True, text=True)
        sys.stdout.write(result.stdout)
        if result.returncode != 0:
            failed.append(script)
            sys.stdout.write(result.stderr)
        ratios += [line for line in result.stdout.splitlines() if line.startswith("ratio ")]
    print("== ratios")
    print("\n".join(ratios))
    if failed:
        print(f"failed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""Batches that scale: runs per second and the driver's peak memory against the number of runs.

Each size is one batch of short reference-plant runs (``s-flat``, ``kinematic_pid``,
``--duration`` s each, a sweep over the seed), run by ``ssmr batch --workers 2`` as a user runs
it, in a fresh folder, start-up and outputs included. The driver reports its own peak resident
memory (``ru_maxrss``: the pool's workers are other processes) when it exits.

The ratios compare the largest size with the smallest: throughput (runs per second) should
stay the same (wall time linear in runs), the driver's CPU time per run too (its own work is
linear, whatever the neighbours' load does to the wall time), and its peak memory flat.

``--command`` runs another checkout's driver (a shell-split prefix that runs a Python script,
e.g. ``python bench/checkout.py ROOT``), so one invocation per checkout gives before and
after figures measured the same way.

Run: ``.venv/bin/python bench/batch_scale.py [--sizes 1000 10000] [--duration 0.2]``.
Goal (issue 12): at 10,000 runs, throughput >= 0.9 x and driver CPU per run and peak RSS
<= 1.1 x those at 1000.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

THROUGHPUT_TARGET = 0.9
"""Runs per second at the largest size over that at the smallest, at least."""

CPU_TARGET = 1.1
"""The driver's CPU time per run at the largest size over that at the smallest, at most: its
own work is linear in runs whatever the machine's load does to the wall time."""

MEMORY_TARGET = 1.1
"""The driver's peak RSS at the largest size over that at the smallest, at most."""

BATCH = """[batch]
name = "scale{n}"
scenarios = ["s-flat"]
controllers = ["kinematic_pid"]

[batch.set]
duration_s = {duration}
plant = "reference"

[sweep]
seed = {seeds}
"""

DRIVER = """
import resource, sys
from ssmr_mj.cli import main
if __name__ == "__main__":  # the pool's workers import this module too
    code = main(sys.argv[1:])
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(f"DRIVER_PEAK_RSS_KB {usage.ru_maxrss}", file=sys.stderr)
    print(f"DRIVER_CPU_S {usage.ru_utime + usage.ru_stime}", file=sys.stderr)
    sys.exit(code)
"""
"""Runs ``ssmr`` in this process and reports its peak RSS (Linux: kB) and CPU time."""


def run_size(command: list[str], tmp: Path, n: int, duration: float) -> tuple[float, float, float]:
    """Runs a batch of ``n`` runs; returns (wall s, driver peak RSS MB, driver CPU s)."""
    batch = tmp / f"scale{n}.toml"
    batch.write_text(BATCH.format(n=n, duration=duration, seeds=list(range(n))))
    driver = tmp / "driver.py"
    driver.write_text(DRIVER)
    out = tmp / f"out{n}"
    argv = [*command, str(driver), "batch", str(batch), "--out", str(out), "--workers", "2"]
    start = time.perf_counter()
    result = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)} failed ({result.returncode}): {result.stderr}")
    said = dict(x.split()[:2] for x in result.stderr.splitlines() if x.startswith("DRIVER_"))
    rows = (out / "results.csv").read_text().count("\n") - 1
    assert rows == n, f"{rows} rows for {n} runs"
    return wall, int(said["DRIVER_PEAK_RSS_KB"]) / 1024, float(said["DRIVER_CPU_S"])


def main() -> None:
    """Prints runs per second and peak RSS per size, and the two ratios."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--duration", type=float, default=0.2, help="simulated s per run")
    parser.add_argument("--command", default=None, help="python prefix that runs a script")
    parser.add_argument("--base", default=None, metavar="ROOT", help="not measured here")
    parser.add_argument("--rounds", type=int, default=None, help="rounds (make bench)")
    args = parser.parse_args()
    if args.base:
        # A process pool's workers import the installed checkout, not the one
        # bench/checkout.py maps: run this script with the other checkout's venv instead.
        print(f"note: --base {args.base} is not measured by this script")
    command = shlex.split(args.command) if args.command else [sys.executable]
    print(f"command: {shlex.join(command)}; runs of {args.duration:g} s on the reference plant")
    print(
        f"{'runs':>7s} {'wall s':>8s} {'runs/s':>8s} {'driver peak MB':>15s}"
        f" {'driver CPU ms/run':>18s} {'load':>5s}"
    )
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            wall, rss, cpu = run_size(command, Path(tmp), n, args.duration)
            results[n] = (wall, rss, cpu)
            load = os.getloadavg()[0]
            print(
                f"{n:7d} {wall:8.1f} {n / wall:8.1f} {rss:15.1f} {1000 * cpu / n:18.2f} {load:5.1f}"
            )
    small, large = min(results), max(results)
    throughput = (large / results[large][0]) / (small / results[small][0])
    memory = results[large][1] / results[small][1]
    driver_cpu = (results[large][2] / large) / (results[small][2] / small)
    print(f"(load: 1-min average on {os.cpu_count()} CPUs when each size ended)")
    verdict = "met" if throughput >= THROUGHPUT_TARGET else "NOT met"
    print(
        f"ratio batch_throughput_{large}_vs_{small} {throughput:.2f}"
        f" target >={THROUGHPUT_TARGET:g} {verdict}"
    )
    verdict = "met" if driver_cpu <= CPU_TARGET else "NOT met"
    print(
        f"ratio batch_driver_cpu_per_run_{large}_vs_{small} {driver_cpu:.2f}"
        f" target <={CPU_TARGET:g} {verdict}"
    )
    verdict = "met" if memory <= MEMORY_TARGET else "NOT met"
    print(
        f"ratio batch_driver_rss_{large}_vs_{small} {memory:.2f}"
        f" target <={MEMORY_TARGET:g} {verdict}"
    )


if __name__ == "__main__":
    main()

"""Batch throughput: runs per minute serially and on 2 workers (and on Ray), in one run.

The batch is 8 MuJoCo runs of the S path (4 scenarios x 2 controllers, ``--duration`` s each);
each backend runs it into a fresh folder, start-up included (the process pool's forkserver, or
``ray.init`` of a local cluster). It checks that every backend wrote the same table.

"runs" is the time to the last run's record (batch expansion and worker start-up included),
"total" adds the outputs (tables, plots: ~1.5 s, the same on every backend).

Each backend's time is the best of ``--repeat`` interleaved repetitions (other jobs on a
shared machine make single timings noisy); the first line measures what two processes get over
one on pure Python arithmetic, the machine's own ceiling for any process pool.

Run: ``.venv/bin/python bench/batch.py [--duration 20] [--ray] [--repeat 3]``.
Goal (issue 5): 2 workers at least 1.8x serial on 8 runs.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from ssmr_mj.batch import load_batch, run_batch

BATCH = """
[batch]
name = "bench"
scenarios = ["s-flat", "s-lost-wheel", "s-push", "s-payload-step"]
controllers = ["dynamic_arc", "coordinated_arc"]

[batch.set]
duration_s = {duration}
plant = "mujoco"
"""


def measure(batch_file: Path, out: Path, backend: str, workers: int) -> tuple[float, float, str]:
    """Returns (seconds to the last run's record, seconds end to end, results.csv text).

    The first includes expanding the batch and starting the workers; the second adds the
    outputs (table, plots), which cost the same on every backend.
    """
    batch = load_batch(batch_file)
    last = [0.0]
    start = time.perf_counter()
    report = run_batch(
        batch,
        out_dir=out,
        backend=backend,
        workers=workers,
        progress=False,
        on_record=lambda task, record: last.__setitem__(0, time.perf_counter()),
    )
    wall = time.perf_counter() - start
    assert report.counts == {"completed": len(report.tasks)}, report.counts
    return last[0] - start, wall, Path(report.files["csv"]).read_text()


def _spin(n: int) -> float:
    start = time.perf_counter()
    x = 0
    for i in range(n):
        x += i
    return time.perf_counter() - start


def cpu_ceiling(n: int = 10_000_000) -> float:
    """Returns what 2 processes get over 1 on pure Python arithmetic: the machine's ceiling.

    2.0 on two free cores; less when the cores are shared (other jobs, a VM's CPU quota).
    """
    import concurrent.futures
    import multiprocessing

    alone = _spin(n)
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(2, mp_context=context) as pool:
        list(pool.map(_spin, [1000, 1000]))  # start both workers first
        start = time.perf_counter()
        list(pool.map(_spin, [n, n]))
        pair = time.perf_counter() - start
    return 2 * alone / pair


def main() -> None:
    """Prints runs per minute and the speed-up over serial for each backend."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per run")
    parser.add_argument("--ray", action="store_true", help="also a local Ray cluster, 2 CPUs")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many (default 3)")
    args = parser.parse_args()
    cases = [("serial", "inline", 1), ("2 workers", "process", 2)]
    if args.ray:
        cases.append(("ray, 2 CPUs", "ray", 2))
    with tempfile.TemporaryDirectory() as tmp:
        batch_file = Path(tmp) / "bench.toml"
        batch_file.write_text(BATCH.format(duration=args.duration))
        n_runs = 8
        print(f"batch throughput: {n_runs} MuJoCo runs of {args.duration:g} s, start-up included")
        print(
            f"{'backend':12s} {'runs s':>7s} {'runs/min':>9s} {'vs serial':>10s}"
            f" {'total s':>8s} {'vs serial':>10s}"
        )
        best: dict[str, tuple[float, float]] = {}
        table = None
        ceilings = []
        for repeat in range(args.repeat):  # interleaved, so a noisy moment hits every backend
            ceilings.append(cpu_ceiling())
            for label, backend, workers in cases:
                out = Path(tmp) / f"{label.replace(' ', '_')}_{repeat}"
                runs, total, csv = measure(batch_file, out, backend, workers)
                table = csv if table is None else table
                assert csv == table, f"{label}: the results table differs from serial"
                old = best.get(label, (float("inf"), float("inf")))
                best[label] = (min(old[0], runs), min(old[1], total))
        base = best["serial"]
        for label, _, _ in cases:
            runs, total = best[label]
            print(
                f"{label:12s} {runs:7.2f} {60 * n_runs / runs:9.1f} {base[0] / runs:9.2f}x"
                f" {total:8.2f} {base[1] / total:9.2f}x"
            )
        print(f"(best of {args.repeat}; every backend wrote the same results table)")
        print(
            f"machine ceiling: 2 processes did {min(ceilings):.2f}x-{max(ceilings):.2f}x the work "
            "of 1 on pure Python arithmetic during these repetitions"
        )


if __name__ == "__main__":
    main()

"""Batch throughput: serial against 2 worker processes (and a local Ray cluster), in one run.

The batch is 8 MuJoCo runs of the S path (4 scenarios x 2 controllers, ``--duration`` s each);
each backend runs it into a fresh folder, and ``--repeat`` rounds interleave the backends, so
a noisy moment on a shared machine hits all of them. Each backend's figure is its median.

"runs" is the time from ``run_batch`` to the last run's record (expansion and the pool's
start included), "total" adds the outputs (tables, plots: the same on every backend). Serial
and the pool start the same way (the pool's forkserver is started while the batch expands,
and stays up between rounds). The Ray cluster (``--ray``, 2 CPUs) is started once before the
rounds and warmed with a 2-run batch, so its figure is the batch once Ray has started
(``ray.init`` itself, ~3-5 s, is printed apart). Every backend must write the same table.

Each round also measures what two processes get over one on pure Python arithmetic: the
machine's own ceiling for any pool, which other jobs on a shared machine pull below 2.

Run: ``.venv/bin/python bench/batch.py [--duration 20] [--ray] [--repeat 3]``.
Goal (issue 12): 2 workers >= 1.8x serial; Ray within 1.2x of the pool once started.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from ssmr_mj.batch import load_batch, run_batch

POOL_TARGET = 1.8
"""2 workers over serial, at least."""

RAY_TARGET = 1.2
"""Ray's time over the pool's once the cluster is up, at most."""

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
    """Returns (seconds to the last run's record, seconds end to end, results.csv text)."""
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
    assert report.counts == {"completed": len(report.ran)}, report.counts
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


def start_ray(tmp: Path, duration: float) -> float:
    """Starts a local 2-CPU cluster in this process and warms its workers; returns ``ray.init`` s.

    Later ``run_batch(backend="ray")`` calls use this cluster (and leave it running).
    """
    import ray

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    start = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    elapsed = time.perf_counter() - start
    warm = tmp / "warm.toml"
    text = BATCH.format(duration=min(duration, 1.0)).replace(
        '"s-flat", "s-lost-wheel", "s-push", "s-payload-step"', '"s-flat"'
    )
    warm.write_text(text)
    measure(warm, tmp / "ray-warm-up", "ray", 2)  # each worker imports the project once
    return elapsed


def main() -> None:
    """Prints the time of each backend and the two ratios."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per run")
    parser.add_argument("--ray", action="store_true", help="also a local Ray cluster, 2 CPUs")
    parser.add_argument("--repeat", type=int, default=3, help="rounds (default 3)")
    parser.add_argument("--base", default=None, metavar="ROOT", help="not measured here")
    parser.add_argument("--rounds", type=int, default=None, help="rounds (make bench)")
    args = parser.parse_args()
    if args.base:
        # A process pool's workers import the installed checkout, not the one
        # bench/checkout.py maps: run this script with the other checkout's venv instead.
        print(f"note: --base {args.base} is not measured by this script")
    if args.rounds:
        args.repeat = args.rounds
    cases = [("serial", "inline", 1), ("2 workers", "process", 2)]
    if args.ray:
        cases.append(("ray, 2 CPUs", "ray", 2))
    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        batch_file = Path(tmp) / "bench.toml"
        batch_file.write_text(BATCH.format(duration=args.duration))
        n_runs = 8
        ray_init = start_ray(Path(tmp), args.duration) if args.ray else None
        times: dict[str, list[tuple[float, float]]] = {label: [] for label, _, _ in cases}
        table = None
        ceilings = []
        for repeat in range(args.repeat):
            ceilings.append(cpu_ceiling())
            for label, backend, workers in cases:
                out = Path(tmp) / f"{label.replace(' ', '_').replace(',', '')}_{repeat}"
                runs, total, csv = measure(batch_file, out, backend, workers)
                table = csv if table is None else table
                assert csv == table, f"{label}: the results table differs from serial"
                times[label].append((runs, total))
            loads.append(os.getloadavg()[0])
        if args.ray:
            import ray

            ray.shutdown()  # the cluster this process started, nothing else
    median = {
        label: (statistics.median(r for r, _ in t), statistics.median(w for _, w in t))
        for label, t in times.items()
    }
    print(f"batch throughput: {n_runs} MuJoCo runs of {args.duration:g} s, median of {args.repeat}")
    print(
        f"{'backend':12s} {'runs s':>7s} {'runs/min':>9s} {'vs serial':>10s}"
        f" {'total s':>8s} {'vs serial':>10s}"
    )
    base = median["serial"]
    for label, _, _ in cases:
        runs, total = median[label]
        print(
            f"{label:12s} {runs:7.2f} {60 * n_runs / runs:9.1f} {base[0] / runs:9.2f}x"
            f" {total:8.2f} {base[1] / total:9.2f}x"
        )
    print("(every backend wrote the same results table)")
    if ray_init is not None:
        print(f"ray.init of the local cluster: {ray_init:.1f} s (before the rounds, not counted)")
    print(
        f"machine: 2 processes did {min(ceilings):.2f}x-{max(ceilings):.2f}x the work of 1 on "
        f"pure Python arithmetic; 1-min load {min(loads):.1f}-{max(loads):.1f} on "
        f"{os.cpu_count()} CPUs"
    )
    speedup = base[0] / median["2 workers"][0]
    verdict = "met" if speedup >= POOL_TARGET else "NOT met"
    print(f"ratio batch_pool_2_workers_vs_serial {speedup:.2f} target >={POOL_TARGET:g} {verdict}")
    if args.ray:
        ray_ratio = median["ray, 2 CPUs"][0] / median["2 workers"][0]
        verdict = "met" if ray_ratio <= RAY_TARGET else "NOT met"
        print(f"ratio batch_ray_vs_pool {ray_ratio:.2f} target <={RAY_TARGET:g} {verdict}")


if __name__ == "__main__":
    main()

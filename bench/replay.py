"""Metrics replay against simulating: whole processes, as a user runs them, in one run.

``ssmr run --scenario figure8-flat`` simulates the figure-eight (125.7 s of simulated time on
MuJoCo, logged) and ``ssmr replay LOG --metrics`` recomputes its metrics from the log; both are
timed from process start to exit, interleaved (``--repeat`` rounds, each one simulation and
``--replays`` replays), and the ratio is the median simulation over the median replay. The
CPU time (user + system, from ``wait4``) is printed beside the wall time: on a shared machine
the wall time of both grows with the neighbours' load, the CPU time much less.

``--command`` runs another ``ssmr`` (a shell-split prefix, e.g. another checkout's), so one
invocation per checkout gives before and after figures measured the same way.

The floor is measured in the same rounds: the whole process ``python -c "import numpy,
mcap.reader"`` (this venv's interpreter, with the ``OPENBLAS_NUM_THREADS=1`` and
``NPY_DISABLE_CPU_FEATURES`` that ``ssmr replay --metrics`` runs with), the least any replay
that decodes the log with numpy and mcap can take; ``replay_floor`` is the simulation over
it, the highest ``replay_speedup`` could be.

Run: ``.venv/bin/python bench/replay.py [--repeat 2] [--replays 5] [--scenario figure8-flat]``.
Goal (issue 12): replay at least 50x faster than simulating.
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET = 50.0
"""Replay must be at least this many times faster than simulating (issue 12)."""


FLOOR = ("-c", "import numpy, mcap.reader")
"""The floor process's arguments: the imports every replay of the metrics needs."""


def run_children(argv: list[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """Runs ``argv`` and returns (wall s, CPU s of that process tree, stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(argv, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)} failed ({result.returncode}): {result.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, result.stdout


def default_command() -> list[str]:
    """Returns this venv's ``ssmr`` (the console script a user runs)."""
    script = Path(sys.executable).with_name("ssmr")
    return [str(script)] if script.exists() else [sys.executable, "-m", "ssmr_mj.cli"]


def main() -> None:
    """Prints the wall and CPU times of both, and the replay ratio."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="figure8-flat", help="scenario to simulate")
    parser.add_argument("--repeat", type=int, default=2, help="simulations (default 2)")
    parser.add_argument("--replays", type=int, default=5, help="replays per simulation (5)")
    parser.add_argument("--command", default=None, help="the ssmr to run (default this venv's)")
    parser.add_argument("--base", default=None, metavar="ROOT", help="another checkout too")
    parser.add_argument("--rounds", type=int, default=None, help="same as --repeat (make bench)")
    args = parser.parse_args()
    if args.rounds:
        args.repeat = args.rounds
    ssmr = shlex.split(args.command) if args.command else default_command()
    measure(args, ssmr, "ratio")
    if args.base:  # the other checkout, with this venv (bench/checkout.py), measured the same way
        base = [sys.executable, str(Path(__file__).with_name("checkout.py")), args.base]
        measure(args, [*base, "-m", "ssmr_mj.cli"], "before")


def measure(args: argparse.Namespace, ssmr: list[str], label: str) -> None:
    """Times ``args.repeat`` simulations and their replays with ``ssmr``; prints the ratios."""
    sims: list[tuple[float, float]] = []
    replays: list[tuple[float, float]] = []
    floors: list[tuple[float, float]] = []
    # the environment ssmr replay --metrics gives numpy (ssmr_mj and its CLI set these)
    floor_env = {
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
        **os.environ,
        "OPENBLAS_NUM_THREADS": "1",
    }
    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        for round_index in range(args.repeat):
            out = Path(tmp) / f"round{round_index}"
            wall, cpu, _ = run_children(
                [*ssmr, "run", "--scenario", args.scenario, "--out", str(out), "--json"]
            )
            sims.append((wall, cpu))
            (log,) = out.glob("*.mcap")
            for _ in range(args.replays):
                wall, cpu, text = run_children([*ssmr, "replay", str(log), "--metrics"])
                assert "equal (bit for bit)" in text, text
                replays.append((wall, cpu))
                wall, cpu, _ = run_children([sys.executable, *FLOOR], floor_env)
                floors.append((wall, cpu))
            loads.append(os.getloadavg()[0])
    sim_wall = statistics.median(w for w, _ in sims)
    sim_cpu = statistics.median(c for _, c in sims)
    rep_wall = statistics.median(w for w, _ in replays)
    rep_cpu = statistics.median(c for _, c in replays)
    print(f"command: {shlex.join(ssmr)}")
    print(
        f"simulate {args.scenario}: wall {sim_wall:.2f} s, CPU {sim_cpu:.2f} s"
        f" (median of {len(sims)})"
    )
    print(
        f"replay --metrics: wall {rep_wall:.3f} s, CPU {rep_cpu:.3f} s (median of {len(replays)})"
    )
    print(
        f"machine load (1-min average) during the run: {min(loads):.1f}-{max(loads):.1f}"
        f" on {os.cpu_count()} CPUs"
    )
    floor_wall = statistics.median(w for w, _ in floors)
    floor_cpu = statistics.median(c for _, c in floors)
    print(
        f"floor (python -c 'import numpy, mcap.reader'): wall {floor_wall:.3f} s,"
        f" CPU {floor_cpu:.3f} s (median of {len(floors)})"
    )
    ratio = sim_wall / rep_wall
    print(f"(CPU time: replay {sim_cpu / rep_cpu:.1f}x faster than simulating)")
    print(
        f"# {label}: replay_floor {sim_wall / floor_wall:.1f}"
        f" (wall; CPU {sim_cpu / floor_cpu:.1f}): the most replay_speedup can be"
    )
    verdict = "met" if ratio >= TARGET else "NOT met"
    print(f"{label} replay_speedup {ratio:.1f} target >={TARGET:g} {verdict}")


if __name__ == "__main__":
    main()

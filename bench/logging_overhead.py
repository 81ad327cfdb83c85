"""Logging overhead and replay speed, measured in one process.

1. The same closed-loop run (coordinated ARC, figure-eight, MuJoCo, flat ground) without a log,
   with the full log (every channel every period) and with ``--log-rate 5``, alternated and
   repeated; the best time of each is compared. Goal: the log adds at most 10%.
2. The whole 126 s figure-eight with its log: the seconds it took to simulate against the
   seconds to recompute its metrics from the log (``ssmr replay --metrics``). Goal: >= 50x.

    python bench/logging_overhead.py [--duration 20] [--repeats 3] [--skip-replay]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.replay import load_run, metrics_from_log
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import scenario_from_dict
from ssmr_mj.task.trajectories import make_trajectory


def one_run(duration: float, folder: Path, log_rate: int | None) -> tuple[float, object]:
    """Runs the scenario once (the one run path, as ``ssmr run`` does); returns (CPU s, result)."""
    scenario = scenario_from_dict(
        {"duration_s": duration, "trajectory": {"kind": "figure8"}, "plant": "mujoco"}
    )
    factory = None
    if log_rate is not None:
        path = folder / f"run_{log_rate}.mcap"
        path.unlink(missing_ok=True)  # logs are never overwritten: each repeat starts anew
        factory = scenario_logger(path, plot_every=log_rate)
    # CPU time of this process: on these shared machines wall time also counts the neighbours.
    start = time.process_time()
    outcome = run_scenario(scenario, logger_factory=factory)
    assert outcome.status == "completed", outcome.reason
    return time.process_time() - start, outcome.result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=20.0, help="s of simulated time")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-replay", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        best: dict[str, float] = {}
        for _ in range(args.repeats):
            for label, rate in (("no log", None), ("log", 1), ("log rate 5", 5)):
                seconds, _ = one_run(args.duration, folder, rate)
                best[label] = min(best.get(label, float("inf")), seconds)
        periods = round(args.duration / 0.01)
        size = (folder / "run_1.mcap").stat().st_size
        print(
            f"1. {args.duration:g} s figure-eight ({periods} periods), CPU seconds, best of "
            f"{args.repeats}:"
        )
        for label, seconds in best.items():
            ratio = seconds / best["no log"]
            print(
                f"   {label:<11} {seconds:7.3f} s  {1e6 * seconds / periods:6.0f} us/period"
                f"  ratio {ratio:5.3f}  (+{100 * (ratio - 1):4.1f}%)"
            )
        print(f"   log size {size / 1e6:.2f} MB ({size / 1e6 / args.duration * 60:.1f} MB/min)")
        if args.skip_replay:
            return
        trajectory = make_trajectory("figure8")
        seconds, result = one_run(trajectory.default_duration_s, folder, 1)
        path = folder / "run_1.mcap"
        replay = []
        for _ in range(args.repeats):
            start = time.process_time()
            metrics = metrics_from_log(path)
            replay.append(time.process_time() - start)
        start = time.process_time()
        load_run(path)
        load = time.process_time() - start
        same = metrics == result.metrics
        print(
            f"2. {trajectory.default_duration_s:.1f} s figure-eight (CPU s): simulated, logged in "
            f"{seconds:.2f} s; metrics from the log in {min(replay):.3f} s (best of "
            f"{args.repeats}; reading {load:.3f} s): {seconds / min(replay):.0f}x faster; "
            f"equal to the run's: {same}; log {path.stat().st_size / 1e6:.1f} MB"
        )


if __name__ == "__main__":
    main()

"""The closed loop against bare MuJoCo stepping, and logging against no log (issue 12).

Ratios, each measured in one interleaved run on this machine:

- ``process_vs_bare``: the whole ``ssmr run --controller coordinated_arc --trajectory figure8
  --terrain iso-c`` process (default logging, start-up included, 126 s simulated) divided by
  bare stepping of the same compiled model for the same simulated time
  (``mj_step(model, data, nstep=10)`` per control period, constant torques, in a process of
  its own, timed around the loop). Target <= 1.25. CPU seconds (``bench/ratios.py``).
- ``log_vs_nolog``: that process divided by the same with ``--no-log``. Target <= 1.10.
- ``nolog_vs_bare`` (no target): the loop without logging, against bare stepping.

    .venv/bin/python bench/loop_speed.py [--duration S] [--rounds 3] [--base ROOT]

``--duration`` shortens the run (start-up then weighs more). With ``--base`` the same is
measured for another checkout in the same rounds (``before`` lines).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time

if __package__ in (None, ""):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])

import ratios  # noqa: E402

RUN = ("--controller", "coordinated_arc", "--trajectory", "figure8", "--terrain", "iso-c")


def bare_seconds(duration_s: float | None) -> float:
    """Times bare stepping of the ISO C scene for the figure-eight's duration; prints it."""
    import mujoco
    import numpy as np

    from ssmr_mj.plants.base import InitialState
    from ssmr_mj.plants.mujoco import Simulation
    from ssmr_mj.task.trajectories import make_trajectory

    seconds = duration_s or make_trajectory("figure8").default_duration_s
    sim = Simulation(terrain="iso-c")
    sim.reset(InitialState(v_x_mps=0.2))
    model, data = sim.model, sim.data
    data.ctrl[:] = np.full(4, 0.004)  # a slow roll: stays on the ground the whole time
    periods = round(seconds / sim.control_period_s)
    step, n_sub = mujoco.mj_step, sim.n_substeps
    start = time.process_time()
    for _ in range(periods):
        step(model, data, nstep=n_sub)
    return time.process_time() - start


def main() -> None:
    """Prints the ratio lines (and the before lines with --base)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=None, help="simulated s")
    parser.add_argument("--measure-bare", action="store_true", help=argparse.SUPPRESS)
    ratios.add_base_argument(parser)
    args = parser.parse_args()
    duration = () if args.duration is None else ("--duration", str(args.duration))
    if args.measure_bare:
        print(f"bare {bare_seconds(args.duration):.6f}")
        return
    me = __file__
    with tempfile.TemporaryDirectory() as out:

        def ssmr(root: str | None, *extra: str) -> float:
            cli = ratios.command(root, "-m", "ssmr_mj.cli", "run", *RUN, *duration, *extra)
            return ratios.cpu(cli, cwd=out)

        measures = {
            "bare": lambda root: ratios.printed(
                ratios.command(root, me, "--measure-bare", *duration)
            ),
            "run": lambda root: ssmr(root, "--out", out),
            "run --no-log": lambda root: ssmr(root, "--no-log"),
        }
        roots = [None] if args.base is None else [args.base, None]
        samples = ratios.interleave(measures, roots, args.rounds)
    for root in roots:
        label = "ratio" if root is None else "before"
        got = {name: ratios.best(samples[(root, name)]) for name in measures}
        for name in measures:
            print(f"# {label}: {name}: {ratios.spread(samples[(root, name)])}")
        print(ratios.ratio_line("process_vs_bare", got["run"] / got["bare"], "<=1.25", label))
        print(ratios.ratio_line("log_vs_nolog", got["run"] / got["run --no-log"], "<=1.10", label))
        print(f"# {label}: nolog_vs_bare {got['run --no-log'] / got['bare']:.3f} (no target)")


if __name__ == "__main__":
    main()

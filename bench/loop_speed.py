"""The closed loop against bare MuJoCo stepping, and logging against no log (issue 12).

Ratios, each measured in one interleaved run on this machine:

- ``process_vs_bare``: the whole ``ssmr run --controller coordinated_arc --trajectory figure8
  --terrain iso-c`` process (default logging, start-up included, 126 s simulated) divided by
  bare stepping of the same compiled model through the same motion: the run's own applied
  torques, recorded once, then ``d.ctrl[:] = torque; mj_step(model, data, nstep=10)`` per
  control period from the run's initial state, in a process of its own, timed around the
  loop (a robot left standing still steps about twice as fast as one driving the
  figure-eight, so constant torques would flatter nothing). Target <= 1.25. CPU seconds
  (``bench/ratios.py``).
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


def record_commands(duration_s: float | None, path: str) -> None:
    """Runs the benchmark's scenario once and saves the torques its plant applied (.npy)."""
    import numpy as np

    from ssmr_mj.run.scenario_run import run_scenario
    from ssmr_mj.scenario.core import scenario_from_dict

    outcome = run_scenario(scenario_from_dict(scenario_data(duration_s)))
    if outcome.status != "completed":
        raise SystemExit(f"the run {outcome.status}: {outcome.reason}")
    np.save(path, outcome.result.series["motor_torque_nm"])  # after the limit: d.ctrl


def scenario_data(duration_s: float | None) -> dict:
    """Returns the scenario ``ssmr run`` builds from ``RUN`` (and ``--duration``)."""
    data = {
        "controller": {"name": "coordinated_arc"},
        "trajectory": {"kind": "figure8"},
        "terrain": {"preset": "iso-c"},
        "plant": "mujoco",
    }
    if duration_s is not None:
        data["duration_s"] = duration_s
    return data


def bare_seconds(commands_path: str) -> float:
    """Returns the CPU seconds of bare stepping through the run's own motion.

    The same compiled model from the same initial state, with the torques the run applied,
    period by period: ``d.ctrl[:] = torque; mj_step(model, data, nstep=10)``. The states are
    the run's, bit for bit (what ``ssmr replay --verify`` relies on), so the physics work is
    exactly the run's, without the loop around it.
    """
    import mujoco
    import numpy as np

    from ssmr_mj.run.scenario_run import build_run
    from ssmr_mj.scenario.core import scenario_from_dict
    from ssmr_mj.task.trajectories import initial_state_on_trajectory

    commands = np.load(commands_path)
    built = build_run(scenario_from_dict(scenario_data(None)))
    sim = built.plant.plant
    sim.reset(initial_state_on_trajectory(built.trajectory, built.lookahead_m))
    model, data = sim.model, sim.data
    ctrl, step, n_sub = data.ctrl, mujoco.mj_step, sim.n_substeps
    start = time.process_time()
    for torque in commands:
        ctrl[:] = torque
        step(model, data, nstep=n_sub)
    return time.process_time() - start


def main() -> None:
    """Prints the ratio lines (and the before lines with --base)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=None, help="simulated s")
    parser.add_argument("--measure-bare", metavar="NPY", help=argparse.SUPPRESS)
    parser.add_argument("--record", metavar="NPY", help=argparse.SUPPRESS)
    ratios.add_base_argument(parser)
    args = parser.parse_args()
    duration = () if args.duration is None else ("--duration", str(args.duration))
    if args.record:
        record_commands(args.duration, args.record)
        return
    if args.measure_bare:
        print(f"bare {bare_seconds(args.measure_bare):.6f}")
        return
    me = __file__
    with tempfile.TemporaryDirectory() as out:
        commands = f"{out}/commands.npy"
        ratios.cpu(ratios.command(None, me, "--record", commands, *duration))

        def ssmr(root: str | None, *extra: str) -> float:
            cli = ratios.command(root, "-m", "ssmr_mj.cli", "run", *RUN, *duration, *extra)
            return ratios.cpu(cli, cwd=out)

        measures = {
            "bare": lambda root: ratios.printed(
                ratios.command(root, me, "--measure-bare", commands)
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

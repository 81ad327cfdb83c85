"""The reference plant's closed loop with coordinated_arc, in real-time factors (issue 12).

- ``reference_realtime``: simulated seconds per CPU second of the 20 s S path on the
  reference plant with coordinated_arc, through the one run path (``run_scenario``, no log),
  set-up excluded, in CPU seconds (``bench/ratios.py``). Target >= 200.
- ``reference_controller_floor`` (no target): the real-time factor the controller alone
  would allow, ``controller.step`` timed on the same run's observations: no plant can make
  the loop faster than this.

    .venv/bin/python bench/reference_speed.py [--rounds 3] [--base ROOT]
"""

from __future__ import annotations

import argparse
import sys
import time

if __package__ in (None, ""):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])

import ratios  # noqa: E402

SCENARIO = {"plant": "reference", "trajectory": {"kind": "s"}, "duration_s": 20.0}


def loop_seconds() -> float:
    """Returns the CPU seconds of the run (``run_closed_loop`` only, the build excluded)."""
    from ssmr_mj.run import scenario_run
    from ssmr_mj.scenario.core import scenario_from_dict

    scenario = scenario_from_dict({**SCENARIO, "controller": {"name": "coordinated_arc"}})
    original = scenario_run.run_closed_loop
    spent = []

    def timed(*args: object, **kwargs: object) -> object:
        start = time.process_time()
        result = original(*args, **kwargs)
        spent.append(time.process_time() - start)
        return result

    scenario_run.run_closed_loop = timed  # type: ignore[assignment]
    outcome = scenario_run.run_scenario(scenario)
    if outcome.status != "completed":
        raise SystemExit(f"reference run {outcome.status}: {outcome.reason}")
    return spent[0]


def controller_seconds() -> float:
    """Returns the CPU seconds coordinated_arc's ``step`` takes over the run's observations."""
    import numpy as np

    from ssmr_mj.plants.reference import ReferencePlant
    from ssmr_mj.run.registry import create_controller
    from ssmr_mj.task.controller import ControlContext
    from ssmr_mj.task.trajectories import initial_state_on_trajectory, make_trajectory

    trajectory, plant = make_trajectory("s"), ReferencePlant()
    controller = create_controller("coordinated_arc")
    context = ControlContext(plant.robot, 0.01, trajectory, 0.3, np.random.default_rng(0))
    obs = plant.reset(initial_state_on_trajectory(trajectory, 0.3))
    controller.reset(context)
    seen = []
    for _ in range(round(SCENARIO["duration_s"] / 0.01)):
        seen.append(obs)
        obs = plant.step(controller.step(obs.t_s, obs))
    controller.reset(context)
    start = time.process_time()
    for o in seen:
        controller.step(o.t_s, o)
    return time.process_time() - start


def main() -> None:
    """Prints the ratio lines (and the before lines with --base)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--measure", choices=("loop", "controller"), help=argparse.SUPPRESS)
    ratios.add_base_argument(parser)
    args = parser.parse_args()
    if args.measure == "loop":
        print(f"loop {loop_seconds():.6f}")
        return
    if args.measure == "controller":
        print(f"controller {controller_seconds():.6f}")
        return
    me = __file__
    measures = {
        name: (lambda root, name=name: ratios.printed(ratios.command(root, me, "--measure", name)))
        for name in ("loop", "controller")
    }
    roots = [None] if args.base is None else [args.base, None]
    samples = ratios.interleave(measures, roots, args.rounds)
    simulated = SCENARIO["duration_s"]
    for root in roots:
        label = "ratio" if root is None else "before"
        loop = ratios.best(samples[(root, "loop")])
        controller = ratios.best(samples[(root, "controller")])
        print(f"# {label}: loop {ratios.spread(samples[(root, 'loop')])}")
        print(ratios.ratio_line("reference_realtime", simulated / loop, ">=200", label))
        print(
            f"# {label}: reference_controller_floor {simulated / controller:.1f}x real time "
            f"(coordinated_arc.step alone, {1e6 * controller / 2000:.0f} us per period)"
        )


if __name__ == "__main__":
    main()

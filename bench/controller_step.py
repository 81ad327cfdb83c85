"""Microseconds per control step of each built-in controller on the S path.

Drives the reference plant for the whole run and times only ``controller.step`` (and, for
comparison, ``controller.internals`` and one reference-plant period). Prints one line per
controller. Timings vary +-20% on shared machines; nothing here is asserted.

    .venv/bin/python bench/controller_step.py [--duration 20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.run.registry import create_controller
from ssmr_mj.task.controller import ControlContext
from ssmr_mj.task.trajectories import initial_state_on_trajectory, make_trajectory


def bench(name: str, duration_s: float, lookahead_m: float = 0.3) -> tuple[float, float, float]:
    traj = make_trajectory("s")
    plant = ReferencePlant()
    ctrl = create_controller(name)
    obs = plant.reset(initial_state_on_trajectory(traj, lookahead_m))
    ctrl.reset(ControlContext(plant.robot, 0.01, traj, lookahead_m, np.random.default_rng(0)))
    n = round(duration_s / plant.control_period_s)
    t_step = t_int = t_plant = 0.0
    clock = time.perf_counter
    for _ in range(n):
        a = clock()
        tau = ctrl.step(obs.t_s, obs)
        b = clock()
        ctrl.internals()
        c = clock()
        obs = plant.step(tau)
        d = clock()
        t_step += b - a
        t_int += c - b
        t_plant += d - c
    return 1e6 * t_step / n, 1e6 * t_int / n, 1e6 * t_plant / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds")
    args = parser.parse_args()
    for name in ("kinematic_pid", "dynamic_arc", "coordinated_arc"):
        step, internals, plant = bench(name, args.duration)
        print(
            f"{name:<16} step {step:6.1f} us   internals {internals:5.1f} us   "
            f"reference-plant period {plant:6.1f} us"
        )


if __name__ == "__main__":
    main()

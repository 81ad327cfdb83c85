"""Bare physics speed: simulated seconds per wall second and microseconds per physics step.

The robot drives forward under constant motor torques (no controller, no logging), on flat
ground and on ISO 8608 class C ground. Run: ``.venv/bin/python bench/physics.py``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation


def measure(terrain: str, seconds: float, timestep_s: float) -> tuple[float, float]:
    """Returns (real-time factor, us per physics step) for ``seconds`` of simulation."""
    sim = Simulation(terrain=terrain, physics_timestep_s=timestep_s)
    sim.reset(InitialState(v_x_mps=1.0))
    torque = np.full(4, 0.015)  # about 0.9 m/s: 20 s stay inside the default arena
    periods = round(seconds / sim.control_period_s)
    start = time.perf_counter()
    for _ in range(periods):
        sim.step(torque)
    wall = time.perf_counter() - start
    return seconds / wall, 1e6 * wall / (periods * sim.n_substeps)


def main() -> None:
    """Prints one line per terrain."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per case")
    parser.add_argument("--timestep", type=float, default=0.001, help="physics timestep, s")
    args = parser.parse_args()
    print(f"bare physics, {args.seconds:g} s simulated per case, timestep {args.timestep} s")
    print(f"{'terrain':10s} {'x real time':>12s} {'us/step':>9s}")
    for terrain in ("flat", "iso-c"):
        factor, us = measure(terrain, args.seconds, args.timestep)
        print(f"{terrain:10s} {factor:12.1f} {us:9.1f}")


if __name__ == "__main__":
    main()

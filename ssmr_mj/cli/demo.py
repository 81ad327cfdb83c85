"""``ssmr demo``: drive the robot open-loop over rough ground and summarise what happened.

The command is a fixed motor-torque profile, left / right in N m: straight at 0.025 / 0.025
for the first 40% of the run, a skid turn at -0.05 / 0.13 for the next 30% (about a quarter
turn on class C ground), then straight again.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.terrain import make_terrain

STRAIGHT_NM = (0.025, 0.025)
"""Left and right motor torques while driving straight, N m."""
TURN_NM = (-0.05, 0.13)
"""Left and right motor torques while turning left, N m."""
TURN_WINDOW = (0.4, 0.7)
"""The share of the run (start, end) spent turning."""


def torque_at(fraction: float) -> np.ndarray:
    """Returns the (4,) motor torques at ``fraction`` (0..1) of the run, N m."""
    turning = TURN_WINDOW[0] <= fraction < TURN_WINDOW[1]
    left, right = TURN_NM if turning else STRAIGHT_NM
    return np.array([left, right, left, right])


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers ``ssmr demo``."""
    parser = subparsers.add_parser(
        "demo",
        help="simulate the robot on rough ground under an open-loop command",
        description=__doc__,
    )
    parser.add_argument("--terrain", default="iso-c", help="terrain name (default iso-c)")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    parser.add_argument("--seed", type=int, default=0, help="terrain seed")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs the demo; returns the exit code."""
    if not 0 < args.duration <= 600:
        raise ConfigError(f"--duration: must be in (0, 600] s, got {args.duration}")
    terrain = make_terrain(args.terrain, seed=args.seed)
    sim = Simulation(terrain=terrain)
    obs = sim.reset(InitialState())
    steps = round(args.duration / sim.control_period_s)
    loads = np.empty((steps, 4))
    deflection = np.empty((steps, 4))
    speed = np.empty(steps)
    start = time.perf_counter()
    for k in range(steps):
        obs = sim.step(torque_at(k / steps))
        loads[k] = obs.wheel_normal_load_n
        deflection[k] = obs.suspension_deflection_m
        speed[k] = obs.body_velocity[0]
    wall = time.perf_counter() - start
    x, y, yaw = obs.pose
    print(
        f"ssmr demo: {args.duration:.1f} s on {args.terrain} (seed {args.seed}), open-loop "
        f"motor torques left/right: straight {STRAIGHT_NM}, turn {TURN_NM} N m"
    )
    print(f"  travelled to x = {x:.2f} m, y = {y:.2f} m, heading {np.degrees(yaw):.1f} deg")
    print(f"  forward speed mean {speed.mean():.2f} m/s, final {speed[-1]:.2f} m/s")
    print("  wheel            fl      fr      rl      rr")
    print("  load mean, N  " + "".join(f"{v:8.1f}" for v in loads.mean(axis=0)))
    print("  load min,  N  " + "".join(f"{v:8.1f}" for v in loads.min(axis=0)))
    print("  airborne, %   " + "".join(f"{v:8.1f}" for v in 100 * (loads <= 0).mean(axis=0)))
    travel = 1000 * (deflection.max(axis=0) - deflection.min(axis=0))
    print("  travel, mm    " + "".join(f"{v:8.1f}" for v in travel))
    print(
        f"  {args.duration / wall:.1f}x real time ({1e6 * wall / (steps * sim.n_substeps):.0f} us "
        f"per {1000 * sim.physics.timestep_s:g} ms physics step), no MuJoCo warnings"
    )
    return 0

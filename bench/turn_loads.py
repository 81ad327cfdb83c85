"""Per-wheel normal loads in a steady skid turn, for each suspension geometry.

A body-level PI loop (forward speed and yaw rate) holds a turn of radius R at speed v on flat
ground; after it settles, the script prints the mean and spread of each wheel's normal load,
the fraction of samples with a wheel off the ground, and the chassis roll and pitch. It is
the measurement behind the geometry choice in mjcf/README.md ("Suspension geometry").

Run: ``.venv/bin/python bench/turn_loads.py [--radius 1.8] [--speed 1.0] [--mu 0.6]``.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from ssmr_mj.params import SIGMA, RobotParams
from ssmr_mj.plant import InitialState
from ssmr_mj.sim import Simulation
from ssmr_mj.terrain import make_terrain


def steady_turn(robot: RobotParams, radius_m: float, speed_mps: float, mu: float) -> dict:
    """Holds the turn for 8 s and returns load statistics over the last 4 s."""
    terrain = dataclasses.replace(make_terrain("flat"), friction_mu=mu)
    sim = Simulation(robot=robot, terrain=terrain)
    omega_ref = speed_mps / radius_m
    obs = sim.reset(InitialState(v_x_mps=speed_mps, omega_radps=omega_ref))
    sigma = np.array(SIGMA)
    int_v = int_w = 0.0
    loads, rolls, pitches, yaw_rates = [], [], [], []
    for k in range(800):
        v, _, w = obs.body_velocity
        ev, ew = speed_mps - v, omega_ref - w
        int_v += ev * sim.control_period_s
        int_w += ew * sim.control_period_s
        common = 0.3 * ev + 0.6 * int_v
        differential = 0.4 * ew + 1.0 * int_w
        obs = sim.step(common + sigma * differential)
        if k >= 400:
            loads.append(obs.wheel_normal_load_n.copy())
            w_, x_, y_, z_ = obs.imu_quat
            rolls.append(np.arctan2(2 * (w_ * x_ + y_ * z_), 1 - 2 * (x_ * x_ + y_ * y_)))
            pitches.append(np.arcsin(np.clip(2 * (w_ * y_ - z_ * x_), -1, 1)))
            yaw_rates.append(obs.body_velocity[2])
    loads = np.array(loads)
    return {
        "mean": loads.mean(axis=0),
        "std": loads.std(axis=0),
        "airborne": (loads <= 0).mean(axis=0),
        "roll_deg": float(np.degrees(np.mean(rolls))),
        "pitch_deg": float(np.degrees(np.mean(pitches))),
        "yaw_rate": float(np.mean(yaw_rates)),
        "torque": obs.motor_torque_nm,
    }


def main() -> None:
    """Prints one block per geometry."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--radius", type=float, default=1.8, help="turn radius, m")
    parser.add_argument("--speed", type=float, default=1.0, help="forward speed, m/s")
    parser.add_argument("--mu", type=float, default=0.6, help="ground friction")
    args = parser.parse_args()
    print(f"steady turn R = {args.radius} m at {args.speed} m/s, mu = {args.mu}")
    for label, robot in (
        ("trailing arms (default)", RobotParams()),
        ("mirrored arms (front trailing, rear leading)", RobotParams(arms_trailing=False)),
        ("trailing arms, cylinder tyres", RobotParams(tyre_shape="cylinder")),
    ):
        r = steady_turn(robot, args.radius, args.speed, args.mu)
        print(
            f"\n{label}: yaw rate {r['yaw_rate']:.3f} rad/s (wanted "
            f"{args.speed / args.radius:.3f}), roll {r['roll_deg']:.2f} deg, "
            f"pitch {r['pitch_deg']:.2f} deg"
        )
        print("  wheel              fl      fr      rl      rr")
        print("  load mean, N  " + "".join(f"{v:8.1f}" for v in r["mean"]))
        print("  load std, N   " + "".join(f"{v:8.1f}" for v in r["std"]))
        print("  airborne, %   " + "".join(f"{100 * v:8.1f}" for v in r["airborne"]))
        print("  torque, N m   " + "".join(f"{v:8.3f}" for v in r["torque"]))


if __name__ == "__main__":
    main()

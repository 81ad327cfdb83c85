"""Per-wheel normal loads in a steady skid turn, for each suspension geometry.

A body-level PI loop (forward speed and yaw rate) holds a turn of radius R at speed v on flat
ground; after it settles, the script prints the mean and spread of each wheel's normal load,
the fraction of samples with a wheel off the ground, and the chassis roll and pitch. It is
the measurement behind the geometry choice in mjcf/README.md ("Suspension geometry").

Run: ``.venv/bin/python bench/turn_loads.py [--radius 1.8] [--speed 1.0] [--mu 0.6]``.
"""

from __future__ import annotations

import argparse

from ssmr_mj.robot.params import RobotParams
from ssmr_mj.robot.suspension_study import steady_turn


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

"""Cost of logging one control step, and log size per simulated minute.

One control step logs the per-period message set: /tf (one transform), /pose, /reference_pose,
/wheels + /body (the observation), /command, /controller (4 numbers), /tracking (4 numbers);
/state (a 150-number integration state) is logged either every step or at 1 Hz. The inputs are
prepared outside the timed loop, so the figures are the logger's own cost, compression and
flushes included. Best of three repeats (these shared machines vary +-20%).

Usage: python bench/logging_cost.py [--minutes 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from ssmr_mj.log.mcap import RunLogger, Transform, open_log, run_metadata, to_ns, yaw_quat_wxyz
from ssmr_mj.plants.observation import Observation

CONTROL_PERIOD_S = 0.01
BARE_STEP_US = (
    400.0  # measured: bare MuJoCo stepping of one 10 ms control period (bench/physics.py)
)
NSTATE = 150


def make_inputs(steps: int, rng: np.random.Generator) -> list[tuple]:
    """Precomputes what a run loop would hand the logger at each step."""
    inputs = []
    for k in range(steps):
        t_s = k * CONTROL_PERIOD_S
        yaw = 0.1 * t_s
        position = np.array([np.cos(yaw), np.sin(yaw), 0.12]) + 1e-3 * rng.standard_normal(3)
        quat = np.array(yaw_quat_wxyz(yaw))
        r = rng.standard_normal
        obs = Observation(
            t_s=t_s,
            pose=np.array([position[0], position[1], yaw]),
            body_velocity=r(3),
            wheel_angle_rad=r(4),
            wheel_speed_radps=r(4),
            motor_angle_rad=r(4),
            motor_speed_radps=r(4),
            suspension_deflection_m=r(4),
            imu_gyro_radps=r(3),
            imu_accel_mps2=r(3),
            imu_quat=quat,
            wheel_normal_load_n=50 + r(4),
            motor_torque_nm=r(4),
        )
        controller = {"s": float(r()), "v_hat_mps": float(r()), "omega_hat_radps": float(r())}
        controller["u_eq_nm"] = r(2)
        tracking = {
            "along_track_m": float(r()),
            "cross_track_m": float(r()),
            "heading_rad": float(r()),
            "distance_m": float(r()),
        }
        inputs.append(
            (
                to_ns(t_s),
                [Transform("world", "base_link", position, quat)],
                position,
                quat,
                obs,
                r(4),
                controller,
                tracking,
                r(NSTATE),
            )
        )
    return inputs


def run(path: Path, inputs: list[tuple], state_every: int) -> float:
    """Logs every step of ``inputs``; returns the wall time of the loop, s."""
    metadata = run_metadata(seed=0, controller="bench", gains={"k": 1.0}, plant="none")
    path.unlink(missing_ok=True)  # RunLogger never overwrites a log: each repeat starts anew
    with RunLogger(path, metadata=metadata) as log:
        start = time.perf_counter()
        for k, (t_ns, tf, position, quat, obs, cmd, ctrl, track, state) in enumerate(inputs):
            log.log_transforms(t_ns, tf)
            log.log_pose(t_ns, position, quat)
            log.log_pose(t_ns, position, quat, reference=True)
            log.log_observation(t_ns, obs)
            log.log_command(t_ns, cmd)
            log.log_controller(t_ns, ctrl)
            log.log_tracking(t_ns, track)
            if k % state_every == 0:
                log.log_state(t_ns, state)
        log.flush()
        elapsed = time.perf_counter() - start
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=1.0, help="simulated minutes per run")
    args = parser.parse_args()
    steps = round(args.minutes * 60 / CONTROL_PERIOD_S)
    inputs = make_inputs(steps, np.random.default_rng(0))
    with tempfile.TemporaryDirectory() as folder:
        for label, every in (
            ("/state at 1 Hz", round(1 / CONTROL_PERIOD_S)),
            ("/state every step", 1),
        ):
            path = Path(folder) / "bench.mcap"
            best = min(run(path, inputs, every) for _ in range(3))
            us = best / steps * 1e6
            mb_per_min = path.stat().st_size / 1e6 / args.minutes
            per_step = sum(s.message_count for s in open_log(path).topic_stats().values()) / steps
            print(
                f"{label:18s}: {us:6.1f} us per control step ({per_step:.2f} messages), "
                f"{us / BARE_STEP_US * 100:4.1f}% of bare stepping (~{BARE_STEP_US:.0f} us), "
                f"{mb_per_min:5.2f} MB per simulated minute"
            )


if __name__ == "__main__":
    main()

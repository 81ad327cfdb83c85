"""A steady skid turn held by a body-level PI loop: the per-wheel load measurement.

Used by ``bench/turn_loads.py`` (the table in mjcf/README.md) and by the suspension tests.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.robot.params import SIGMA, RobotParams
from ssmr_mj.terrain import make_terrain

SPEED_GAINS = (0.3, 0.6)
"""Forward-speed loop (P, N m per m/s; I, N m per m) acting on all four motors."""
YAW_GAINS = (0.4, 1.0)
"""Yaw-rate loop (P, N m per rad/s; I, N m per rad) acting left against right."""


def steady_turn(robot: RobotParams, radius_m: float, speed_mps: float, mu: float) -> dict:
    """Holds a turn of ``radius_m`` at ``speed_mps`` for 8 s on flat ground of friction ``mu``.

    Returns:
        Over the last 4 s: per-wheel load mean and std (N), airborne fraction of control
        periods, mean roll and pitch (deg), mean yaw rate (rad/s), last motor torques (N m).
    """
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
        common = SPEED_GAINS[0] * ev + SPEED_GAINS[1] * int_v
        differential = YAW_GAINS[0] * ew + YAW_GAINS[1] * int_w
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

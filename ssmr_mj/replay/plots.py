"""Figures of a logged run in the style of the paper's Figures 7-10 (``ssmr replay --plot``).

``path.png`` (Figures 7 and 9: desired path and the tracked point's path), ``errors.png``
(Figures 8 and 10: e_x, e_y and e_r over time with their RMS and maximum), ``wheel_torques.png``
(the four applied motor torques and the limit) and ``estimates.png`` (the controller's
parameter estimates: every ``/controller`` internal whose name contains ``hat``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ssmr_mj.replay.data import RunData
from ssmr_mj.robot.params import SIGMA, WHEELS


def _pyplot():
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def wheel_speed_error_mps(run: RunData) -> np.ndarray:
    """(n,) e_r of docs/model.md (M21): RMS over wheels of r (thetadot_i - thetadot_ref,i), m/s."""
    robot = run.robot
    r, half_b = robot.wheel_radius_m, robot.track_m / 2
    vel, acc = run.reference_vel_mps, run.reference_acc_mps2
    speed = np.linalg.norm(vel, axis=1)
    safe = np.where(speed > 1e-9, speed, 1.0)
    omega_ref = np.where(speed > 1e-9, (vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0]) / safe**2, 0)
    ref = (speed[:, None] + np.asarray(SIGMA)[None, :] * half_b * omega_ref[:, None]) / r
    return np.sqrt(np.mean(np.square(r * (run.wheel_speed_radps - ref)), axis=1))


def write_plots(run: RunData, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Writes the figures into ``out_dir`` (created); returns their paths."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = (
        f"{run.settings.get('controller', '?')} on "
        f"{run.settings.get('trajectory', {}).get('name', '?')}, "
        f"{run.settings.get('plant', '?')} plant"
    )
    t = run.t_s
    files = []

    fig, ax = plt.subplots(figsize=(6, 5))
    ref, oz = run.reference_pos_m, run.tracked_point_m
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1.5, label="desired o_d")
    ax.plot(oz[:, 0], oz[:, 1], lw=1, label="tracked point o_z")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax.set_title(f"path (Figures 7 / 9 style)\n{title}", fontsize=9)
    files.append(out / "path.png")
    fig.savefig(files[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    err = oz - ref
    e_r = wheel_speed_error_mps(run)
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for ax, values, label, unit in (
        (axes[0], err[:, 0], "e_x", "m"),
        (axes[1], err[:, 1], "e_y", "m"),
        (axes[2], e_r, "e_r", "m/s"),
    ):
        rms = float(np.sqrt(np.mean(values**2))) if values.size else float("nan")
        peak = float(np.max(np.abs(values))) if values.size else float("nan")
        ax.plot(t, values, lw=0.8)
        ax.set_ylabel(f"{label} ({unit})")
        ax.set_title(f"{label}: RMS {rms:.3e} {unit}, max {peak:.3e} {unit}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"tracking errors (Figures 8 / 10 style): {title}", fontsize=10)
    fig.tight_layout()
    files.append(out / "errors.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4))
    tau = run.motor_torque_nm
    for i, w in enumerate(WHEELS):
        ax.plot(t, tau[:, i], lw=0.7, label=w)
    lim = run.robot.motor_torque_limit_nm
    ax.axhline(lim, color="k", lw=0.5, ls=":")
    ax.axhline(-lim, color="k", lw=0.5, ls=":", label="limit")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("motor torque (N m)")
    ax.legend(fontsize=7, ncol=5)
    ax.set_title(f"applied motor torques: {title}", fontsize=9)
    files.append(out / "wheel_torques.png")
    fig.savefig(files[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    internals = run.series("/controller") if "/controller" in run.log.topics() else {}
    estimates = {k: v for k, v in internals.items() if "hat" in k and k != "t"}
    if estimates:
        fig, axes = plt.subplots(len(estimates), 1, figsize=(8, 2.2 * len(estimates)), sharex=True)
        axes = np.atleast_1d(axes)
        for ax, (name, values) in zip(axes, estimates.items(), strict=True):
            values = np.asarray(values, dtype=float)
            ax.plot(internals["t"], values.reshape(len(values), -1), lw=0.8)
            ax.set_ylabel(name, fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("t (s)")
        fig.suptitle(f"parameter estimates: {title}", fontsize=10)
        fig.tight_layout()
        files.append(out / "estimates.png")
        fig.savefig(files[-1], dpi=120)
        plt.close(fig)
    return files

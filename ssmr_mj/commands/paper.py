"""``ssmr paper``: the paper's Tables 2 and 3 and Figures 7-10, recomputed.

Runs the three controllers on the S (42) and figure-eight (43) paths on each plant, prints our
e_x, e_y (m) and e_r (m/s) next to the paper's printed values, and writes plots in the style of
Figures 7-10 (paths; errors over time with their RMS and max) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ssmr_mj.commands.run import finite_or_none
from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.metrics import PAPER_METRIC_KEYS
from ssmr_mj.params import RobotParams
from ssmr_mj.plant_factory import make_plant
from ssmr_mj.registry import create_controller
from ssmr_mj.runner import RunResult, run_closed_loop
from ssmr_mj.trajectories import make_trajectory

CONTROLLERS = (
    ("kinematic_pid", "kinematics"),
    ("dynamic_arc", "dynamics"),
    ("coordinated_arc", "proposed"),
)
"""(registry name, the paper's row label)."""

PATHS = (
    ("s", "Table 2 / Figures 7-8: S type (42)"),
    ("figure8", "Table 3 / Figures 9-10: figure-eight (43)"),
)
"""(trajectory name, caption)."""

PAPER_VALUES = {
    ("s", "kinematics"): (3.21e-4, 3.81e-4, 2.46e-4, 2.76e-4, 2.22e-4, 2.77e-4),
    ("s", "dynamics"): (2.53e-4, 2.71e-4, 1.82e-4, 2.12e-4, 1.56e-4, 2.21e-4),
    ("s", "proposed"): (1.47e-4, 1.52e-4, 1.41e-4, 1.88e-4, 1.21e-4, 1.57e-4),
    ("figure8", "kinematics"): (3.71e-3, 4.31e-3, 2.96e-3, 3.26e-3, 2.72e-3, 3.27e-3),
    ("figure8", "dynamics"): (2.93e-3, 3.22e-3, 2.32e-3, 2.62e-3, 2.06e-3, 2.61e-3),
    ("figure8", "proposed"): (1.87e-3, 1.92e-3, 1.81e-3, 2.28e-3, 1.61e-3, 2.07e-3),
}
"""Tables 2 and 3 as printed, in PAPER_METRIC_KEYS order (no units given; e_x, e_y in m)."""

QUICK_DURATION_S = {"s": 5.0, "figure8": 20.0}
"""Run lengths of ``--quick`` (a smoke test, not the paper's runs), s."""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``paper`` sub-command."""
    p = subparsers.add_parser(
        "paper", help="recompute the paper's Tables 2-3, Figures 7-10", description=__doc__
    )
    p.add_argument("--out", default="out/paper", help="directory for plots and results.json")
    p.add_argument("--plant", default="both", choices=("both", "reference", "mujoco"))
    p.add_argument("--preset", default="tuned", choices=("tuned", "paper"))
    p.add_argument("--lookahead", type=float, default=0.3, help="L, m (default 0.3)")
    p.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=run)


def _run_one(
    plant_name: str, controller: str, path: str, args: argparse.Namespace
) -> tuple[RunResult | None, str]:
    trajectory = make_trajectory(path)
    duration = QUICK_DURATION_S[path] if args.quick else trajectory.default_duration_s
    gains = {"chassis": {"preset": args.preset}} if controller != "kinematic_pid" else None
    plant = make_plant(plant_name, robot=RobotParams())
    try:
        result = run_closed_loop(
            plant,
            create_controller(controller, gains),
            trajectory,
            duration_s=duration,
            lookahead_m=args.lookahead,
        )
    except PhysicsError as error:
        return None, f"diverged ({error})"
    return result, ""


def _fmt(value: float | None) -> str:
    return "   n/a  " if value is None or not math.isfinite(value) else f"{value:8.2e}"


def format_table(path: str, caption: str, rows: dict[str, dict[str, float] | None]) -> str:
    """Returns one table: per controller, ours | paper for each of the six columns."""
    head = f"{'controller':<11}" + "".join(f" {k:>17}" for k in PAPER_METRIC_KEYS)
    sub = f"{'':<11}" + " ".join(f"{'ours':>8} {'paper':>8}" for _ in PAPER_METRIC_KEYS)
    lines = [caption, head, sub]
    for label, metrics in rows.items():
        paper = PAPER_VALUES[(path, label)]
        cells = []
        for key, ref in zip(PAPER_METRIC_KEYS, paper, strict=True):
            ours = None if metrics is None else metrics.get(key)
            cells.append(f"{_fmt(ours)} {ref:8.2e}")
        lines.append(f"{label:<11} " + " ".join(cells))
    return "\n".join(lines)


def _plots(out: Path, plant_name: str, path: str, results: dict[str, RunResult]) -> list[Path]:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_no = {"s": (7, 8), "figure8": (9, 10)}[path]
    files = []
    fig, ax = plt.subplots(figsize=(6, 5))
    first = next(iter(results.values()))
    ref = first.series["reference_pos_m"]
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1.5, label="desired")
    for label, res in results.items():
        oz = res.series["tracked_point_m"]
        ax.plot(oz[:, 0], oz[:, 1], lw=1, label=label)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax.set_title(f"Figure {fig_no[0]} style: {path} path, {plant_name} plant")
    files.append(out / f"{plant_name}_fig{fig_no[0]}_{path}_paths.png")
    fig.savefig(files[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for label, res in results.items():
        t, err = res.series["t_s"], res.series["error_m"]
        axes[0, 0].plot(t, err[:, 0], lw=0.8, label=label)
        axes[0, 1].plot(t, err[:, 1], lw=0.8, label=label)
    axes[0, 0].set_ylabel("e_x (m)")
    axes[0, 1].set_ylabel("e_y (m)")
    for a in axes[0]:
        a.set_xlabel("t (s)")
        a.legend(fontsize=7)
    labels = list(results)
    x = np.arange(len(PAPER_METRIC_KEYS))
    width = 0.8 / max(1, len(labels))
    for j, label in enumerate(labels):
        vals = [results[label].metrics[k] for k in PAPER_METRIC_KEYS]
        axes[1, 0].bar(x + j * width, vals, width, label=label)
    axes[1, 0].set_xticks(x + 0.4 - width / 2, PAPER_METRIC_KEYS, rotation=30, fontsize=7)
    axes[1, 0].set_yscale("log")
    axes[1, 0].set_title("RMS and max (e_x, e_y m; e_r m/s)", fontsize=9)
    axes[1, 0].legend(fontsize=7)
    for label, res in results.items():
        axes[1, 1].plot(res.series["t_s"], res.series["motor_torque_nm"][:, 0], lw=0.6, label=label)
    axes[1, 1].set_xlabel("t (s)")
    axes[1, 1].set_ylabel("front-left motor torque (N m)")
    axes[1, 1].legend(fontsize=7)
    fig.suptitle(f"Figure {fig_no[1]} style: {path} tracking errors, {plant_name} plant")
    fig.tight_layout()
    files.append(out / f"{plant_name}_fig{fig_no[1]}_{path}_errors.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    return files


def run(args: argparse.Namespace) -> int:
    """Runs every (plant, path, controller) and prints the tables."""
    from ssmr_mj.paths import check_output_dir

    if not (math.isfinite(args.lookahead) and 0 < args.lookahead <= 2):
        raise ConfigError(f"--lookahead: must be in (0, 2] m, got {args.lookahead}")
    plants = ("reference", "mujoco") if args.plant == "both" else (args.plant,)
    out = check_output_dir(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {
        "preset": args.preset,
        "lookahead_m": args.lookahead,
        "quick": args.quick,
        "runs": [],
    }
    for plant_name in plants:
        try:
            make_plant(plant_name)
        except ConfigError as error:
            if args.plant == "both":
                print(f"[{plant_name} plant skipped: {error}]\n")
                continue
            raise
        for path, caption in PATHS:
            rows: dict[str, dict[str, float] | None] = {}
            results: dict[str, RunResult] = {}
            notes = []
            for controller, label in CONTROLLERS:
                result, note = _run_one(plant_name, controller, path, args)
                rows[label] = None if result is None else result.metrics
                if result is not None:
                    results[label] = result
                if note:
                    notes.append(f"  {label}: {note}")
                summary["runs"].append(
                    {
                        "plant": plant_name,
                        "trajectory": path,
                        "controller": controller,
                        "note": note,
                        "metrics": None
                        if result is None
                        else {k: finite_or_none(v) for k, v in result.metrics.items()},
                    }
                )
            title = f"{caption}; plant={plant_name}, preset={args.preset}, L={args.lookahead} m"
            print(format_table(path, title, rows))
            for line in notes:
                print(line)
            print("  (e_x, e_y in m; e_r in m/s: the paper prints no units)\n")
            if results and not args.no_plots:
                for f in _plots(out, plant_name, path, results):
                    print(f"  wrote {f}")
                print()
    (out / "results.json").write_text(json.dumps(summary, indent=1))
    print(f"wrote {out / 'results.json'}")
    return 0

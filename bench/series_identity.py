"""Per-period series of real runs, to check that a speed change leaves every number alone.

Runs a fixed set of closed-loop runs (both plants, the three controllers, flat and ISO C
ground, runs with and without events, and the reference plant with load transfer, body
and wheel disturbances, per-wheel friction and RK4) and writes every per-period series of
each into one ``.npz``; ``--compare A B`` says, run by run, whether two such files hold the
same bytes. With ``--base ROOT`` it runs both this checkout and ROOT (``bench/checkout.py``)
and compares them.

    .venv/bin/python bench/series_identity.py --out /tmp/after.npz
    .venv/bin/python bench/series_identity.py --base ../main      # both, then compare
    .venv/bin/python bench/series_identity.py --compare /tmp/before.npz /tmp/after.npz
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

BENCH = Path(__file__).resolve().parent

SCENARIOS: dict[str, dict[str, Any]] = {
    "ref-s-coordinated": {"plant": "reference", "trajectory": {"kind": "s"}},
    "ref-fig8-coordinated": {"plant": "reference", "trajectory": {"kind": "figure8"}},
    "ref-s-dynamic": {
        "plant": "reference",
        "trajectory": {"kind": "s"},
        "controller": {"name": "dynamic_arc"},
    },
    "ref-s-pid": {
        "plant": "reference",
        "trajectory": {"kind": "s"},
        "controller": {"name": "kinematic_pid"},
    },
    "ref-s-events": {
        "plant": "reference",
        "trajectory": {"kind": "s"},
        "events": [
            {"kind": "push", "t_s": 3.0, "force_n": [0.0, 80.0], "duration_s": 0.3},
            {"kind": "payload_step", "t_s": 5.0, "mass_kg": 5.0},
            {"kind": "encoder_noise", "t_s": 6.0, "speed_std_radps": 0.3},
            {"kind": "friction_change", "t_s": 8.0, "friction_mu": 0.4},
        ],
    },
    "mj-fig8-isoc-coordinated": {
        "plant": "mujoco",
        "trajectory": {"kind": "figure8"},
        "terrain": {"preset": "iso-c"},
        "duration_s": 6.0,
    },
    "mj-s-flat-pid": {
        "plant": "mujoco",
        "trajectory": {"kind": "s"},
        "controller": {"name": "kinematic_pid"},
        "duration_s": 4.0,
    },
    "mj-s-flat-dynamic": {
        "plant": "mujoco",
        "trajectory": {"kind": "s"},
        "controller": {"name": "dynamic_arc"},
        "duration_s": 4.0,
    },
    "mj-s-push-dropout": {
        "plant": "mujoco",
        "trajectory": {"kind": "s"},
        "duration_s": 5.0,
        "events": [
            {"kind": "push", "t_s": 1.0, "force_n": [0.0, 100.0], "duration_s": 0.3},
            {"kind": "encoder_dropout", "t_s": 2.0, "wheel": "fl", "duration_s": 0.5},
        ],
    },
}
"""Scenario runs (``run_scenario``, no log); the default controller is coordinated_arc."""

DURATION_S = 20.0


def _scenario_series(data: dict[str, Any]) -> dict[str, np.ndarray]:
    from ssmr_mj.run import scenario_run
    from ssmr_mj.scenario.core import scenario_from_dict

    data = {"duration_s": DURATION_S, "controller": {"name": "coordinated_arc"}, **data}
    outcome = scenario_run.run_scenario(scenario_from_dict(data), record_internals=True)
    series = {"status": np.array([outcome.status == "completed"], dtype=float)}
    if outcome.result is not None:
        series.update(outcome.result.series)
    return series


def _reference_plant_series(**settings: Any) -> dict[str, np.ndarray]:
    """coordinated_arc on a reference plant with non-default physics, and the tyre forces."""
    from ssmr_mj.plants.reference import ReferencePlant
    from ssmr_mj.run.registry import create_controller
    from ssmr_mj.run.runner import run_closed_loop
    from ssmr_mj.task.trajectories import make_trajectory

    plant = ReferencePlant(**settings)
    forces: list[np.ndarray] = []
    result = run_closed_loop(
        plant,
        create_controller("coordinated_arc"),
        make_trajectory("s"),
        duration_s=8.0,
        on_step=lambda period: forces.append(plant.tyre_force_n.copy()),
        record_internals=True,
    )
    return {**result.series, "tyre_force_n": np.array(forces)}


def collect() -> dict[str, np.ndarray]:
    """Returns every series of every run, keyed ``run/series``."""
    runs: dict[str, dict[str, np.ndarray]] = {
        name: _scenario_series(data) for name, data in SCENARIOS.items()
    }
    runs["ref-physics-load-transfer"] = _reference_plant_series(
        load_transfer=True,
        disturbance=(3.0, -2.0, 0.5),
        wheel_bias_nm=(0.05, -0.02, 0.0, 0.1),
        tyre_friction=(0.6, 0.55, 0.65, 0.5),
    )
    runs["ref-physics-rk4"] = _reference_plant_series(
        integrator="rk4", physics_timestep_s=2.5e-4, load_transfer=True
    )
    return {f"{run}/{key}": value for run, series in runs.items() for key, value in series.items()}


def compare(a_path: str, b_path: str) -> bool:
    """Prints, run by run, whether the two files hold the same series bytes; True if all do."""
    a, b = np.load(a_path), np.load(b_path)
    runs = sorted({key.split("/")[0] for key in (*a.files, *b.files)})
    same_all = True
    for run in runs:
        keys = sorted({k for k in (*a.files, *b.files) if k.split("/")[0] == run})
        differ = [
            k.split("/", 1)[1]
            for k in keys
            if k not in a.files
            or k not in b.files
            or a[k].shape != b[k].shape
            or a[k].tobytes() != b[k].tobytes()
        ]
        periods = len(a[f"{run}/t_s"]) if f"{run}/t_s" in a.files else 0
        verdict = "identical" if not differ else "DIFFERENT: " + ", ".join(differ[:8])
        print(f"{run:30s} {len(keys):3d} series, {periods:5d} periods: {verdict}")
        same_all &= not differ
    return same_all


def main() -> None:
    """Writes, or compares, the series."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", help="write this checkout's series here (.npz)")
    parser.add_argument("--base", metavar="ROOT", help="also run ROOT and compare the two")
    parser.add_argument("--compare", nargs=2, metavar="NPZ", help="compare two written files")
    args = parser.parse_args()
    if args.compare:
        sys.exit(0 if compare(*args.compare) else 1)
    if args.base:
        with tempfile.TemporaryDirectory() as tmp:
            before, after = str(Path(tmp, "before.npz")), str(Path(tmp, "after.npz"))
            base = [sys.executable, str(BENCH / "checkout.py"), args.base]
            subprocess.run([*base, __file__, "--out", before], check=True)
            subprocess.run([sys.executable, __file__, "--out", after], check=True)
            sys.exit(0 if compare(before, after) else 1)
    np.savez(args.out or "series.npz", **collect())


if __name__ == "__main__":
    main()

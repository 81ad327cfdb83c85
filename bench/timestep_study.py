"""Does a 2 ms physics step keep the physics? The closed loop and the contact study, per step.

For each physics step (0.5, 1 and 2 ms; the control period stays 10 ms):

1. the closed loop: coordinated_arc on MuJoCo, the figure-eight on ISO class C ground and the
   S path on flat ground (the paper batch's MuJoCo case), through the one run path: tracking
   metrics, and the CPU time of the loop;
2. the contact study's rough-ground case (``bench/contact_study.py``: sphere tyre on ISO C,
   5 cm cells): rolling ripple, penetration, and the skid turn's airborne share and load std.

Each metric is printed beside its value at 0.5 ms (the reference: the finest step) as the
relative error, so 1 ms and 2 ms are judged the same way. Nothing is adopted here: the
project's step stays 1 ms (docs/performance.md reports the result).

    .venv/bin/python bench/timestep_study.py [--duration 40]
"""

from __future__ import annotations

import argparse
import sys
import time

if __package__ in (None, ""):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])

import contact_study  # noqa: E402

from ssmr_mj.run import scenario_run  # noqa: E402
from ssmr_mj.scenario.core import scenario_from_dict  # noqa: E402

STEPS_S = (0.0005, 0.001, 0.002)
METRICS = ("e_x_rms", "e_y_rms", "e_x_max", "e_y_max", "torque_tv_per_s")
CASES = {
    "figure8 iso-c": {"trajectory": {"kind": "figure8"}, "terrain": {"preset": "iso-c"}},
    "S flat": {"trajectory": {"kind": "s"}},
}


def closed_loop(case: dict, timestep_s: float, duration_s: float | None) -> dict[str, float]:
    """Runs coordinated_arc on MuJoCo; returns the metrics and ``wall_s`` (CPU s) of the loop."""
    data = {
        **case,
        "plant": "mujoco",
        "controller": {"name": "coordinated_arc"},
        "physics_timestep_s": timestep_s,
    }
    if duration_s is not None:
        data["duration_s"] = duration_s
    original = scenario_run.run_closed_loop
    spent: list[float] = []

    def timed(*args: object, **kwargs: object) -> object:
        start = time.process_time()
        result = original(*args, **kwargs)
        spent.append(time.process_time() - start)
        return result

    scenario_run.run_closed_loop = timed  # type: ignore[assignment]
    try:
        outcome = scenario_run.run_scenario(scenario_from_dict(data))
    finally:
        scenario_run.run_closed_loop = original  # type: ignore[assignment]
    if outcome.status != "completed":
        return {"status": float("nan"), "wall_s": float("nan")}
    metrics = outcome.result.metrics
    out = {name: metrics[name] for name in METRICS if name in metrics}
    out["wall_s"] = spent[0]
    return out


def relative(value: float, reference: float) -> str:
    """Returns the relative difference as a percentage text."""
    if reference == 0:
        return "n/a"
    return f"{100 * (value - reference) / abs(reference):+.1f}%"


def main() -> None:
    """Prints one table for the closed loop and one for the contact study."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=40.0, help="figure-eight s")
    args = parser.parse_args()
    print("## closed loop, coordinated_arc on MuJoCo (error: against 0.5 ms)")
    print("| case | step ms | " + " | ".join(METRICS) + " | loop CPU s |")
    print("|---" * (len(METRICS) + 3) + "|")
    for name, case in CASES.items():
        duration = args.duration if "figure8" in name else None
        rows = {dt: closed_loop(case, dt, duration) for dt in STEPS_S}
        ref = rows[STEPS_S[0]]
        for dt, row in rows.items():
            cells = []
            for metric in METRICS:
                if metric not in row:
                    cells.append("-")
                    continue
                text = f"{row[metric]:.3g}"
                if dt != STEPS_S[0] and metric in ref:
                    text += f" ({relative(row[metric], ref[metric])})"
                cells.append(text)
            print(f"| {name} | {1000 * dt:g} | " + " | ".join(cells) + f" | {row['wall_s']:.1f} |")
    print()
    print("## contact study, sphere tyre on rough5 (ISO C, 5 cm cells)")
    keys = ("ripple_pct", "pen_mm", "contacts", "warn", "us_step", "skid_air", "skid_std_n")
    print("| step ms | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    rows = {dt: contact_study.run_case("sphere", "rough5", dt) for dt in STEPS_S}
    for dt, row in rows.items():
        print(f"| {1000 * dt:g} | " + " | ".join(f"{row[k]:.3g}" for k in keys) + " |")


if __name__ == "__main__":
    main()

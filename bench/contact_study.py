"""Contact study: tyre shape x ground resolution x timestep (the table in mjcf/README.md).

Each case drives the whole robot (belts, arms, dampers) straight at 1 m/s under a wheel-speed
servo for 5 s, then spins it in place for 2 s, and reports:

- ripple: std of v / (omega r) over the last 3 s of the straight run (rolling-radius ripple),
- pen_mm: worst penetration of any contact, mm,
- contacts: mean number of contacts,
- warn: MuJoCo warnings (any kind),
- us/step: wall time per physics step of the straight run,
- skid_air: fraction of spin-in-place samples in which a wheel had no contact (the soft
  contact's sliding bounce; see mjcf/README.md),
- skid_std: std of one wheel's normal load while spinning in place, N.

Run: ``.venv/bin/python bench/contact_study.py [--quick]`` (prints a Markdown table).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import mujoco
import numpy as np

from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.terrain import Ramp, TerrainParams

ARENA = {"x_range_m": (-3.0, 12.0), "y_range_m": (-4.0, 4.0)}
# A heightfield needs a feature to be one: a ramp well outside the test lane keeps it flat.
FAR_RAMP = Ramp(foot_xy_m=(10.0, -3.0), slope=0.05, run_m=0.5, plateau_m=0.2, width_m=0.5)


def ground(kind: str) -> TerrainParams:
    """Returns the study's ground: plane, flat heightfield of N cm, or rough class C."""
    if kind == "plane":
        return TerrainParams(kind="flat", **ARENA)
    if kind.startswith("hfield"):
        cell = float(kind.removeprefix("hfield")) / 100
        return TerrainParams(kind="ramp", ramp=FAR_RAMP, cell_m=cell, **ARENA)
    return TerrainParams(kind="iso", iso_class="C", cell_m=0.05, seed=1, **ARENA)


def run_case(shape: str, kind: str, timestep_s: float, solref_s: float = 0.01) -> dict:
    """Runs one case and returns its metrics."""
    terrain = ground(kind)
    if solref_s != 0.01:
        terrain = dataclasses.replace(terrain, solref=(solref_s, 1.0))
    sim = Simulation(
        robot=RobotParams(tyre_shape=shape), terrain=terrain, physics_timestep_s=timestep_s
    )
    data = sim.data
    r = sim.robot.wheel_radius_m
    obs = sim.reset(InitialState(v_x_mps=1.0))
    ratios, contacts, penetration = [], [], 0.0
    periods = round(5.0 / sim.control_period_s)
    start = time.perf_counter()
    for k in range(periods):
        obs = sim.step(0.05 * (1.0 / r - obs.wheel_speed_radps))
        if k >= periods * 2 // 5:
            ratios.append(obs.body_velocity[0] / (obs.wheel_speed_radps.mean() * r))
            contacts.append(data.ncon)
            if data.ncon:
                penetration = max(penetration, -float(data.contact.dist[: data.ncon].min()))
    wall = time.perf_counter() - start
    us_step = 1e6 * wall / (periods * sim.n_substeps)
    sim.reset(InitialState())
    airborne, loads = [], []
    for _ in range(round(2.0 / sim.control_period_s)):
        obs = sim.step(np.array([-0.15, 0.15, -0.15, 0.15]))
        airborne.append(obs.wheel_normal_load_n <= 0)
        loads.append(obs.wheel_normal_load_n[1])
    return {
        "shape": shape,
        "ground": kind,
        "dt_ms": 1000 * timestep_s,
        "solref_s": solref_s,
        "ripple_pct": 100 * float(np.std(ratios)),
        "pen_mm": 1000 * penetration,
        "contacts": float(np.mean(contacts)),
        "warn": int(sum(data.warning.number)),
        "us_step": us_step,
        "skid_air": float(np.mean(airborne)),
        "skid_std_n": float(np.std(loads)),
    }


def table(rows: list[dict]) -> str:
    """Formats rows as a Markdown table."""
    head = "| tyre | ground | dt ms | solref s | ripple % | pen mm | contacts | warn | us/step |"
    head += " skid airborne | skid load std N |"
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['shape']} | {r['ground']} | {r['dt_ms']:g} | {r['solref_s']:g} "
            f"| {r['ripple_pct']:.2f} | {r['pen_mm']:.2f} | {r['contacts']:.1f} | {r['warn']} "
            f"| {r['us_step']:.0f} | {r['skid_air']:.2f} | {r['skid_std_n']:.0f} |"
        )
    return "\n".join(lines)


def main() -> None:
    """Runs the grid and prints the tables."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="only 1 ms and the 5 cm grids")
    args = parser.parse_args()
    shapes = ("sphere", "ellipsoid", "cylinder")
    grounds = (
        ("plane", "hfield5", "rough5")
        if args.quick
        else ("plane", "hfield2", "hfield5", "hfield10", "rough5")
    )
    steps = (0.001,) if args.quick else (0.0005, 0.001, 0.002)
    print(f"mujoco {mujoco.__version__}")
    rows = [run_case(s, g, dt) for s in shapes for g in grounds for dt in steps]
    print(table(rows))
    print()
    print(table([run_case("sphere", "plane", 0.001, tc) for tc in (0.005, 0.02, 0.03)]))


if __name__ == "__main__":
    main()

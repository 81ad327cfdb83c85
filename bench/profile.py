"""Where the microseconds of one control period go, per block, in a real logged run.

Runs one scenario through the one run path (``run_scenario`` with the ``ssmr run`` log) with
a timer around each block: the methods are wrapped on the run's own objects, so the code
that runs is the product's. Each wrapper costs about 0.1-0.2 us, which the "timer" line
estimates; a block's time excludes the blocks nested in it (the "self" column), and the
last line is what no wrapper covers (the runner's own bookkeeping and the record row).

    .venv/bin/python bench/profile.py [--duration 20] [--terrain iso-c] [--no-log]
        [--trajectory figure8] [--controller coordinated_arc] [--plant mujoco]

Also prints bare stepping of the same compiled model (``mj_step`` nstep=n_sub per period,
back to back) for comparison with the "physics: mj_step" block inside the loop.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.run import scenario_run
from ssmr_mj.scenario.core import scenario_from_dict

CLOCK = time.perf_counter


class Blocks:
    """Inclusive and self times of named, possibly nested, blocks."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.inner: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[str] = []
        self.setup = 0.0

    def wrap(self, owner: Any, attr: str, name: str) -> None:
        """Replaces ``owner.attr`` (a callable) by a timed one, if it exists."""
        original = getattr(owner, attr, None)
        if original is None:
            return
        stack, total, inner, calls = self._stack, self.total, self.inner, self.calls

        def timed(*args: Any, **kwargs: Any) -> Any:
            stack.append(name)
            start = CLOCK()
            try:
                return original(*args, **kwargs)
            finally:
                spent = CLOCK() - start
                stack.pop()
                total[name] += spent
                calls[name] += 1
                if stack:
                    inner[stack[-1]] += spent

        object.__setattr__(owner, attr, timed)  # frozen dataclasses too (trajectories)


def bare_us(model: mujoco.MjModel, data: mujoco.MjData, n_sub: int, periods: int) -> float:
    """Returns us per period of ``mj_step(nstep=n_sub)`` back to back from the current state."""
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    start = CLOCK()
    for _ in range(periods):
        mujoco.mj_step(model, data, nstep=n_sub)
    spent = CLOCK() - start
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    return 1e6 * spent / periods


def timer_overhead_us(blocks: Blocks) -> float:
    """Returns the cost of one wrapped call of an empty function, us."""

    class Empty:
        def f(self) -> None:
            return None

    probe = Empty()
    blocks.wrap(probe, "f", "_probe")
    n = 20000
    start = CLOCK()
    for _ in range(n):
        probe.f()
    spent = CLOCK() - start
    for table in (blocks.total, blocks.calls, blocks.inner):
        table.pop("_probe", None)
    return 1e6 * spent / n


def instrument(blocks: Blocks, built: Any) -> None:
    """Wraps the blocks of a built run (plant, controller, trajectory)."""
    w = blocks.wrap
    plant = built.plant  # EventPlant
    inner = plant.plant
    w(inner, "step", "plant: substep loop, load means")
    if "step" in vars(plant):  # no events: the EventPlant hands over the plant's own step
        plant.step = inner.step
    else:
        w(plant, "step", "plant: EventPlant wrapper")
    w(inner, "observe", "plant: observe")
    w(inner, "_check", "plant: _check")
    w(inner, "_observe", "plant: observe")  # the reference plant
    w(inner, "_euler_period", "plant: reference Euler steps")
    w(plant, "sensor_view", "controller: sensor faults view")
    ctl = built.controller  # SensorFaultController
    w(ctl, "step", "controller: wrapper")  # (without events its reset binds the inner step)
    w(ctl, "internals", "controller: internals()")
    w(built.trajectory, "sample", "trajectory.sample")
    original_reset = ctl.inner.reset

    def reset(context: Any) -> None:
        # The layers exist after reset: wrap them then.
        original_reset(context)
        core = ctl.inner
        w(core, "step", "controller: step (other)")
        for attr, label in (("chassis", "chassis ARC"), ("belt", "belt ARC")):
            part = getattr(core, attr, None)
            if part is not None:
                w(part, "step", f"controller: {label}")
        alloc = getattr(core, "allocation", None)
        if alloc is not None:
            w(alloc, "allocate", "controller: allocation")
            w(alloc, "loads", "controller: allocation loads filter")

    ctl.inner.reset = reset


def instrument_log(blocks: Blocks, log: Any) -> None:
    """Wraps the logger's blocks once the recorder exists."""
    w = blocks.wrap
    w(log, "on_step", "log: recorder (encoding)")
    w(log.log, "_put", "log: writer bookkeeping")
    w(log.log, "_append", "log: writer append (mcap)")


def main() -> None:
    """Runs the instrumented scenario and prints the table."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds")
    parser.add_argument("--terrain", default="iso-c")
    parser.add_argument("--trajectory", default="figure8")
    parser.add_argument("--controller", default="coordinated_arc")
    parser.add_argument("--plant", default="mujoco")
    parser.add_argument("--no-log", action="store_true")
    args = parser.parse_args()
    data: dict[str, Any] = {
        "duration_s": args.duration,
        "plant": args.plant,
        "trajectory": {"kind": args.trajectory},
        "controller": {"name": args.controller},
    }
    if args.plant == "mujoco":
        data["terrain"] = {"preset": args.terrain}
    scenario = scenario_from_dict(data)
    blocks = Blocks()
    overhead = timer_overhead_us(blocks)
    sims: list[Any] = []
    original_run = scenario_run.run_closed_loop

    def timed_run(*a: Any, **k: Any) -> Any:
        start = CLOCK()
        result = original_run(*a, **k)
        blocks.total["_loop"] = CLOCK() - start
        return result

    scenario_run.run_closed_loop = timed_run  # type: ignore[assignment]
    with tempfile.TemporaryDirectory() as tmp:
        logging = None if args.no_log else scenario_logger(Path(tmp) / "run.mcap")

        def factory(sc: Any, built: Any) -> Any:
            instrument(blocks, built)
            sims.append(built.plant.plant)
            if logging is None:
                return _NoLog()
            log = logging(sc, built)
            first = log.on_step

            def on_step(*a: Any) -> None:
                # The first period builds the recorder and logs the terrain and the path:
                # timed on its own (a fixed cost per run); the blocks are wrapped after it.
                if not wrapped:
                    tables = (blocks.total, blocks.calls, blocks.inner)
                    before = [dict(table) for table in tables]
                    start = CLOCK()
                    first(*a)
                    blocks.setup = CLOCK() - start
                    # what the set-up called (the path's samples) is not a period's
                    for table, old in zip(tables, before, strict=True):
                        table.clear()
                        table.update(old)
                    log.on_step = first
                    instrument_log(blocks, log)
                    wrapped.append(log.on_step)
                    return
                wrapped[0](*a)

            wrapped: list[Any] = []
            log.on_step = on_step
            return log

        mj_step = mujoco.mj_step
        if args.plant == "mujoco":
            blocks.wrap(mujoco, "mj_step", "plant: physics mj_step")
        outcome = scenario_run.run_scenario(scenario, logger_factory=factory)
        mujoco.mj_step = mj_step
    if outcome.status != "completed":
        sys.exit(f"the run {outcome.status}: {outcome.reason}")
    periods = outcome.result.info["steps"]
    loop = blocks.total.pop("_loop") - blocks.setup
    periods -= 1 if blocks.setup else 0
    print(
        f"{args.controller}, {args.trajectory}, {args.plant}"
        + (f" {args.terrain}" if args.plant == "mujoco" else "")
        + f", {args.duration:g} s, {'no log' if args.no_log else 'default log'}: "
        f"{1e6 * loop / periods:.0f} us per period ({args.duration / loop:.1f}x real time)"
    )
    print(f"{'block':<40} {'calls/period':>12} {'self us':>8} {'incl us':>8}")
    covered = 0.0
    rows = []
    for name, total in blocks.total.items():
        self_s = total - blocks.inner.get(name, 0.0)
        covered += self_s
        rows.append((name, blocks.calls[name] / periods, 1e6 * self_s / periods, total))
    for name, calls, self_us, total in sorted(rows, key=lambda r: -r[2]):
        print(f"{name:<40} {calls:12.2f} {self_us:8.1f} {1e6 * total / periods:8.1f}")
    calls = sum(blocks.calls.values()) / periods
    print(f"{'(not wrapped: runner, record row, ...)':<40} {'':>12} "
          f"{1e6 * (loop - covered) / periods:8.1f}")  # fmt: skip
    if blocks.setup:
        print(f"log set-up in the first period (terrain, path; not in the table): "
              f"{1e3 * blocks.setup:.0f} ms")  # fmt: skip
    print(f"timer: {overhead:.2f} us per wrapped call, {calls:.1f} calls per period "
          f"(~{overhead * calls:.0f} us of the total)")  # fmt: skip
    if sims and args.plant == "mujoco":
        sim = sims[0]
        bare = bare_us(sim.model, sim.data, sim.n_substeps, min(periods, 1000))
        print(f"bare mj_step(nstep={sim.n_substeps}) back to back, same model and state: "
              f"{bare:.0f} us per period")  # fmt: skip


class _NoLog:
    """A logger that logs nothing (``--no-log``)."""

    def __enter__(self) -> _NoLog:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    on_step = None  # run_scenario chains only the callbacks that exist

    def on_event(self, t_s: float, message: str) -> None:  # noqa: D102
        return None

    def on_finish(self, result: Any) -> None:  # noqa: D102
        return None


if __name__ == "__main__":
    main()

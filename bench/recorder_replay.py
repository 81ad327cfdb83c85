"""The run recorder alone: periods of a real run captured once, replayed through ``RunRecorder``.

``capture`` runs the ISO C figure-eight (coordinated_arc, MuJoCo) and keeps, per period, what
``RunRecorder.on_step`` reads (the observation, command, reference, record row, internals in
the plotting periods, ``qpos`` and the integration state); ``time`` replays them into a new
log with this checkout's recorder (CPU per period, plotting and other periods apart, best of
N); ``count`` replays them REPS times for an instruction count, load-free:

    .venv/bin/python bench/recorder_replay.py capture /tmp/p10.pkl 10
    .venv/bin/python bench/recorder_replay.py time /tmp/p10.pkl 5
    NO_FLUSH_TIMER=1 valgrind --tool=callgrind --callgrind-out-file=/dev/null \\
        .venv/bin/python bench/recorder_replay.py count /tmp/p10.pkl 1     # "Collected : N1"
    (the same with 3: N3)          instructions a period = (N3 - N1) / (2 x periods)

``NO_FLUSH_TIMER=1`` turns the 1 s wall-clock flush off, which under valgrind would close a
chunk every few periods. The capture is plain arrays: any checkout replays it
(``bench/checkout.py ROOT bench/recorder_replay.py time ...``).
"""

from __future__ import annotations

import os
import pickle
import sys
import tempfile
import time
from typing import Any

import numpy as np

from ssmr_mj.log.run import RunRecorder, open_run_log, run_settings
from ssmr_mj.plants.observation import Observation
from ssmr_mj.run import scenario_run
from ssmr_mj.run.runner import Period
from ssmr_mj.scenario.core import scenario_from_dict

SCENARIO = {
    "controller": {"name": "coordinated_arc"},
    "trajectory": {"kind": "figure8"},
    "terrain": {"preset": "iso-c"},
    "plant": "mujoco",
}
PLOT_EVERY = 5


def _copy(value: Any) -> Any:
    return np.array(value) if isinstance(value, np.ndarray) else value


def capture(out: str, duration_s: float) -> None:
    """Runs the scenario and pickles what the recorder reads, period by period."""
    built_runs = []
    build = scenario_run.build_run

    def keep(*args: Any, **kwargs: Any) -> Any:
        built = build(*args, **kwargs)
        built_runs.append(built)
        return built

    scenario_run.build_run = keep
    rows = []

    def on_step(p: Period) -> None:
        sim = built_runs[0].plant.plant
        inner = p._controller.internals() if p.index % PLOT_EVERY == 0 else None
        rows.append(
            {
                "index": p.index,
                "t_s": p.t_s,
                "obs": {f: _copy(getattr(p.obs, f)) for f in p.obs.__slots__},
                "command": p.command.copy(),
                "reference": tuple(np.array(r) for r in p.reference),
                "row": p.row.copy(),
                "internals": None if inner is None else {k: _copy(v) for k, v in inner.items()},
                "qpos": sim.data.qpos.copy(),
                "state": sim.get_state().copy(),
            }
        )

    scenario = scenario_from_dict({**SCENARIO, "duration_s": duration_s})
    scenario_run.run_scenario(scenario, on_step=on_step)
    with open(out, "wb") as stream:
        pickle.dump(rows, stream)
    print(len(rows), "periods")


class _Internals:
    """Stands in for the controller: returns the captured internals of the period."""

    def __init__(self) -> None:
        self.current: dict[str, Any] | None = None

    def internals(self) -> dict[str, Any] | None:
        return self.current


def replay(capture_path: str, log_path: str, reps: int = 1) -> dict[str, float]:
    """Writes the captured periods (``reps`` times over) to a new log; returns CPU seconds."""
    with open(capture_path, "rb") as stream:
        rows = pickle.load(stream)
    duration = rows[-1]["t_s"]
    built = scenario_run.build_run(scenario_from_dict({**SCENARIO, "duration_s": duration}))
    plant, sim = built.plant, built.plant.plant
    settings = run_settings(
        plant,
        built.controller,
        built.trajectory,
        duration_s=duration,
        lookahead_m=built.lookahead_m,
        start="trajectory",
        seed=0,
        controller_robot=None,
        plot_every=PLOT_EVERY,
        state_every=100,
    )
    observations = [Observation(**r["obs"]) for r in rows]
    t0 = time.process_time()
    log = open_run_log(log_path, plant, built.controller, settings=settings)
    t1 = time.process_time()
    if os.environ.get("NO_FLUSH_TIMER"):
        log._flush_every_s, log._next_flush = 1e9, float("inf")
    recorder = RunRecorder(
        log, plant, built.trajectory, lookahead_m=built.lookahead_m, duration_s=duration
    )
    t2 = time.process_time()
    controller = _Internals()
    state: list[np.ndarray] = []
    recorder._get_state = lambda: state[0]
    qpos = sim.data.qpos
    spent = [0.0, 0.0]  # plotting periods, the others
    for _ in range(reps):
        for r, obs in zip(rows, observations, strict=True):
            p = Period(controller)  # type: ignore[arg-type]
            p.index, p.t_s, p.obs, p.command = r["index"], r["t_s"], obs, r["command"]
            p.reference, p.row = r["reference"], r["row"]
            controller.current = r["internals"]
            qpos[:] = r["qpos"]
            state[:] = [r["state"]]
            start = time.process_time()
            recorder.on_step(p)
            spent[r["index"] % PLOT_EVERY != 0] += time.process_time() - start
    t3 = time.process_time()
    recorder.finish({"x": 1.0})
    log.close()
    t4 = time.process_time()
    return {
        "open": t1 - t0,
        "static": t2 - t1,
        "plot": spent[0],
        "other": spent[1],
        "finish": t4 - t3,
        "n": len(rows) * reps,
    }


def main() -> None:
    """``capture OUT [DURATION]``, ``time CAPTURE [ROUNDS]`` or ``count CAPTURE REPS``."""
    what, path = sys.argv[1], sys.argv[2]
    if what == "capture":
        capture(path, float(sys.argv[3]) if len(sys.argv) > 3 else 10.0)
        return
    with tempfile.TemporaryDirectory() as folder:
        if what == "count":
            replay(path, os.path.join(folder, "x.mcap"), int(sys.argv[3]))
            return
        rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 5
        best: dict[str, float] = {}
        for i in range(rounds):
            got = replay(path, os.path.join(folder, f"{i}.mcap"))
            best = {k: min(best.get(k, v), v) for k, v in got.items()}
    n = best["n"]
    plot = best["plot"] / (n / PLOT_EVERY) * 1e6
    other = best["other"] / (n - n / PLOT_EVERY) * 1e6
    print(
        f"open {best['open'] * 1e3:.1f} ms, recorder set-up {best['static'] * 1e3:.1f} ms, "
        f"a plotting period {plot:.1f} us, another {other:.1f} us, "
        f"close {best['finish'] * 1e3:.1f} ms ({n:.0f} periods)"
    )


if __name__ == "__main__":
    main()

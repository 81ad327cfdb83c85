"""Exact period-mean wheel loads from MuJoCo's own sensor history (MuJoCo >= 4.1 only).

The MuJoCo plant averages the four normal-load sensors over the 10 physics steps of a
control period in Python (``Simulation.step``: one ``mj_step`` and one ``np.add`` per step).
MuJoCo 4.1 sensors can keep a history (``nsample`` samples, ``interp``): with ``nsample =
n_substeps`` on the load sensors one ``mj_step(nstep=n_substeps)`` call leaves exactly the
period's samples in ``data.history``, and their mean, summed oldest first as the loop sums
them, is the same number. This script checks that on ISO C ground (loads and state, bit for
bit, every period of a driven run) and times both.

The project is pinned to MuJoCo 4.0.1 (4.1 moves the MJCF snapshots and the terrain contact
heights), so run it in a throw-away venv with MuJoCo 4.1 and numpy, importing this checkout::

    python3 -m venv /tmp/mj41 && /tmp/mj41/bin/pip install mujoco==4.1.0 numpy
    /tmp/mj41/bin/python bench/checkout.py . bench/native_load_means.py [--periods 2000]

History slot layout (read from 4.1.0, checked here): per sensor ``[user, cursor,
times[nsample], values[nsample * dim]]`` at ``sensor_historyadr``; ``cursor`` is the index
of the newest sample.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.robot.params import WHEELS

# The integration state without the history buffers (MuJoCo 4.1 counts them in it), so one
# state vector fits both models.
STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION) & ~int(
    getattr(mujoco.mjtState, "mjSTATE_HISTORY", 0)
)


def get_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Returns the state ``STATE`` of ``data``."""
    state = np.empty(mujoco.mj_stateSize(model, STATE))
    mujoco.mj_getState(model, data, state, STATE)
    return state


def native_model(sim: Simulation) -> tuple[mujoco.MjModel, list[int]]:
    """Returns the plant's model with history on the load sensors, and their ids."""
    spec = sim.spec.copy() if hasattr(sim.spec, "copy") else sim.spec
    for sensor in spec.sensors:
        if sensor.name in {f"{w}_load" for w in WHEELS}:
            sensor.nsample = sim.n_substeps
            sensor.interp = 0  # zero-order hold; only the samples are read
    model = spec.compile()
    return model, [model.sensor(f"{w}_load").id for w in WHEELS]


def history_mean(model: mujoco.MjModel, data: mujoco.MjData, ids: list[int], n: int) -> np.ndarray:
    """Returns the mean of each sensor's last ``n`` samples, summed oldest first from 0.

    One gather of the (n, 4) samples in time order, then one reduction along time, which
    numpy runs row after row (not pairwise: the reduced axis is not the contiguous one).
    """
    adr = model.sensor_historyadr[ids]
    cursor = data.history[adr + 1].astype(int)  # each sensor's newest sample
    order = (cursor[None, :] + 1 + np.arange(n)[:, None]) % n  # oldest first
    samples = data.history[adr[None, :] + 2 + n + order]
    return np.add.reduce(samples, axis=0, initial=0.0) / n


def main() -> None:
    """Runs both variants from the same state with the same commands and compares."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--periods", type=int, default=2000)
    args = parser.parse_args()
    if not hasattr(mujoco.MjModel, "sensor_history"):
        raise SystemExit(f"mujoco {mujoco.__version__} has no sensor history (needs >= 4.1)")
    sim = Simulation(terrain="iso-c")
    sim.reset(InitialState(v_x_mps=0.5))
    start = get_state(sim.model, sim.data)
    model, ids = native_model(sim)
    data = mujoco.MjData(model)
    n = sim.n_substeps
    rng = np.random.default_rng(0)
    commands = rng.uniform(-0.1, 0.1, (args.periods, 4)) + 0.02
    loads_slice = sim._load_slice  # noqa: SLF001 - the plant's own index of the four loads

    clock = time.perf_counter
    mujoco.mj_resetData(model, data)
    mujoco.mj_setState(model, data, start, STATE)
    mujoco.mj_forward(model, data)
    spent = {"python loop": 0.0, "native history": 0.0}
    same_loads = True
    loads_view = sim.data.sensordata[loads_slice]
    # Both run side by side, period by period (alternating which goes first), so the load of
    # the machine falls on both alike.
    for k in range(args.periods):
        names = ("python loop", "native history")
        for name in names if k % 2 == 0 else names[::-1]:
            begin = clock()
            if name == "python loop":
                sim.data.ctrl[:] = commands[k]
                total = np.zeros(4)
                for _ in range(n):
                    mujoco.mj_step(sim.model, sim.data)
                    np.add(total, loads_view, out=total)
                python_mean = total / n
            else:
                data.ctrl[:] = commands[k]
                mujoco.mj_step(model, data, nstep=n)
                native_mean = history_mean(model, data, ids, n)
            spent[name] += clock() - begin
        same_loads = same_loads and python_mean.tobytes() == native_mean.tobytes()
    same_state = get_state(sim.model, sim.data).tobytes() == get_state(model, data).tobytes()
    print(f"mujoco {mujoco.__version__}, ISO C, {args.periods} periods of {n} steps")
    print(f"loads bit-identical every period: {same_loads}")
    print(f"final state bit-identical: {same_state}")
    for name, value in spent.items():
        print(f"{name:<16} {1e6 * value / args.periods:7.1f} us per period")
    ratio = spent["native history"] / spent["python loop"]
    print(f"native / python loop: {ratio:.3f} (history mean: one numpy gather, one reduction)")


if __name__ == "__main__":
    main()

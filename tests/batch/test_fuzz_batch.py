"""Property-based suite over batch files: each runs, or ends in one line before anything runs.

Batch tables are drawn from valid and hostile parts (unknown scenarios and controllers, path
names, non-finite values, sweeps and Monte Carlo draws of up to 1e9 runs, bad worker counts)
and run through ``ssmr batch`` in this process. Valid batches are tiny (reference plant, 20 ms
runs); huge ones must be refused by counting, within the time and memory bound of
``fuzzing.py``. A refused batch leaves no output folder behind.
"""

import itertools
import os

import pytest
from fuzzing import DEADLINE_MS, check_outcome, scratch_folder
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ssmr_mj.scenario.tomlio import dumps

WORK = scratch_folder("ssmr-fuzz-batch-")
FIFO = WORK / "fifo.toml"
os.mkfifo(FIFO)
_counter = itertools.count()

NAMES = ["fz", "fz", "../../escape", "a" * 300, "with space", 5]
SCENARIOS = ["s-flat", "s-lost-wheel", "figure8-flat", "nope", str(FIFO), "/etc/passwd"]
CONTROLLERS = ["kinematic_pid", "coordinated_arc", "dynamic_arc", "this:x", "os:system", 3]
SET_VALUES = {
    "duration_s": [0.02, float("inf"), float("nan"), 1e12, -1.0, "x"],
    "plant": ["reference", "mujoco", "moon"],
    "seed": [0, -1, 2**70],
    "lookahead_m": [0.3, float("nan"), 0.0],
}
SWEEP_KEYS = ["seed", "terrain.seed", "lookahead_m", "controller.assumed_friction", "nope.key"]
SWEEP_VALUES = [0, 1, 0.2, 0.6, -1, float("nan"), "x", [1, 2]]


def _pick(draw, pool):
    """The first entry of a pool is valid: draw it often, so that some batches run."""
    return pool[0] if draw(st.integers(0, 9)) < 7 else draw(st.sampled_from(pool))


@st.composite
def batch_tables(draw):
    sets = {"duration_s": 0.02, "plant": "reference"}
    for key in draw(st.lists(st.sampled_from(sorted(SET_VALUES)), unique=True, max_size=2)):
        sets[key] = draw(st.sampled_from(SET_VALUES[key]))
    batch = {
        "name": _pick(draw, NAMES),
        "scenarios": [_pick(draw, SCENARIOS) for _ in range(_pick(draw, [1, 2, 0]))],
        "set": sets,
    }
    if draw(st.booleans()):
        batch["controllers"] = [_pick(draw, CONTROLLERS) for _ in range(draw(st.integers(0, 2)))]
    tables = {"batch": batch}
    shape = draw(st.sampled_from(["none", "small", "small", "huge"]))
    keys = [_pick(draw, SWEEP_KEYS) for _ in range(draw(st.integers(1, 2)))]
    if shape == "small":
        tables["sweep"] = {
            k: [_pick(draw, SWEEP_VALUES) for _ in range(_pick(draw, [2, 1, 0]))] for k in keys
        }
    elif shape == "huge":
        # 1000 values per key, at least two keys: 1e6 to 1e9 runs, to be refused by counting.
        tables["sweep"] = {k: list(range(1000)) for k in ["seed", "terrain.seed", *keys[:1]]}
    if draw(st.integers(0, 3)) == 0:
        tables["monte_carlo"] = {
            "draws": draw(st.sampled_from([1, 2, 10**9, 0, -1, "x"])),
            "seed": draw(st.sampled_from([0, -1, 2**70])),
            "parameters": draw(st.sampled_from(["drivetrain", ["robot.nope"], ["seed"], 5])),
        }
    if draw(st.integers(0, 9)) == 0:
        tables["extra"] = {"x": 1}
    return tables


@pytest.mark.slow
@settings(
    max_examples=150,
    deadline=DEADLINE_MS,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(
    batch_tables(),
    st.sampled_from([["--backend", "inline"]] * 6 + [["--workers", "0"], ["--workers", "1000"]]),
)
def test_batch_files_run_or_fail_in_one_line(tables, flags):
    case = next(_counter)
    path = WORK / f"batch-{case}.toml"
    try:
        path.write_text(dumps(tables))
    except ValueError:
        path.write_text(dumps({**tables, "batch": {**tables["batch"], "set": {}}}))
    out = WORK / f"out-{case}"
    code, err = check_outcome(["batch", str(path), "--out", str(out), "--no-progress", *flags])
    event(f"exit {code}")
    if code == 2:
        assert not out.exists(), f"refused batch left {out}: {err}"

"""Property-based suite over ``ssmr`` command lines: every case succeeds or ends in one line.

Arguments are drawn from pools of valid and hostile values for each flag (non-finite and huge
numbers, wrong types, bad JSON, deep nesting, long strings, paths through files, FIFOs). Valid
runs are kept short by the duration pools, so a case costs milliseconds. See ``fuzzing.py``
for the checks and bounds.
"""

import os

import pytest
from fuzzing import DEADLINE_MS, check_outcome, scratch_folder
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

WORK = scratch_folder("ssmr-fuzz-cli-")
(WORK / "afile").write_text("not a folder")
FIFO = WORK / "fifo.toml"
os.mkfifo(FIFO)

HOSTILE_NUMBERS = ["nan", "inf", "-inf", "1e400", "1e12", "-1", "0", "abc", "", "1e-300"]
DEEP_JSON = '{"a":' * 400 + "1" + "}" * 400

RUN_FLAGS = {
    "--controller": [
        "kinematic_pid",
        "coordinated_arc",
        "dynamic_arc",
        "nope",
        "this:x",
        "a" * 300,
    ],
    "--trajectory": ["s", "figure8", "line", "circle", "lemniscate", "spline", "octagon", ""],
    "--plant": ["reference", "mujoco", "moon"],
    "--terrain": ["flat", "iso-c", "bump", "low-mu", "nope", ""],
    "--duration": ["0.02", "0.05", *HOSTILE_NUMBERS],
    "--lookahead": ["0.3", "0.1", "5", *HOSTILE_NUMBERS],
    "--preset": ["tuned", "paper", "fast"],
    "--gains": [
        "{}",
        '{"chassis": 5}',
        "{bad",
        "[]",
        '{"k_p_1ps": "x"}',
        '{"belt": {"k_r_nmsprad": 2.0}}',
        '{"chassis": {"preset": "paper"}}',
        '{"belt": {"k_r_nmsprad": 1e999}}',
        DEEP_JSON,
    ],
    "--traj-param": [
        "amplitude_m=nan",
        "amplitude_m=0.5",
        "x=1",
        "=",
        "forward_speed_mps=1e300",
        "waypoints_m=[[0,0],[1,1]]",
        "waypoints_m=[[0,0]]",
        f"waypoints_m={[[i, 0] for i in range(1500)]}",
    ],
    "--start": ["trajectory", "rest", "pose"],
    "--friction": ["0.6", "0.3", *HOSTILE_NUMBERS],
    "--assumed-friction": ["0.6", *HOSTILE_NUMBERS],
    "--physics-timestep": ["0.0005", "0.001", "0.5", *HOSTILE_NUMBERS],
    "--control-period": ["0.01", "0.003", "1", *HOSTILE_NUMBERS],
    "--seed": ["0", "7", "-1", "99999999999999999999", "x"],
    "--log-rate": ["5", "1", "0", "-3", "x"],
    "--out": [str(WORK / "logs"), str(WORK / "afile"), str(WORK / "afile" / "sub"), ""],
}
SCENARIO_SETS = [
    "duration_s=0.05",
    "duration_s=inf",
    "duration_s=1e12",
    "seed=-1",
    "plant=reference",
    "plant=moon",
    "name=" + "n" * 300,
    "name=../x",
    "controller.name=this:x",
    "controller.gains.chassis=5",
    "trajectory.amplitude_m=nan",
    "events[0].t_s=0.01",
    "events[5].t_s=1",
    ".".join(["a"] * 500) + "=1",
    "a..b=1",
    "=1",
    "terrain.cell_m=1e-9",
    "terrain.preset=iso-e",
]


def _value(draw, flag):
    """The first value of each pool is valid: draw it often, so that many cases run."""
    pool = RUN_FLAGS[flag]
    return pool[0] if draw(st.integers(0, 9)) < 7 else draw(st.sampled_from(pool))


@st.composite
def run_argv(draw):
    flags = draw(st.lists(st.sampled_from(sorted(RUN_FLAGS)), unique=True, max_size=6))
    argv = ["run"]
    for flag in ["--controller", "--trajectory", "--duration", *flags]:
        if flag in argv:
            continue
        argv += [flag, _value(draw, flag)]
    if draw(st.booleans()):
        argv.append("--no-log")
    if draw(st.booleans()):
        argv.append("--json")
    if draw(st.integers(0, 9)) == 0:
        argv.append("--bogus-flag")
    return argv


@st.composite
def scenario_argv(draw):
    name = draw(st.sampled_from(["s-flat", "s-lost-wheel", "figure8-flat", "nope", str(FIFO)]))
    argv = ["run", "--scenario", name, "--set", "duration_s=0.05", "--set", "plant=reference"]
    for item in draw(st.lists(st.sampled_from(SCENARIO_SETS), max_size=3)):
        argv += ["--set", item]
    if draw(st.booleans()):
        argv += ["--out", draw(st.sampled_from(RUN_FLAGS["--out"]))]
    else:
        argv.append("--no-log")
    if draw(st.integers(0, 5)) == 0:
        argv += ["--controller", "kinematic_pid"]  # not allowed with --scenario
    return argv


@pytest.fixture(scope="module", autouse=True)
def _inside_the_work_folder():
    """Default outputs (``--out logs``) land in the scratch folder, not the checkout."""
    before = os.getcwd()
    os.chdir(WORK)
    yield
    os.chdir(before)


CASES = settings(
    max_examples=400,
    deadline=DEADLINE_MS,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.mark.slow
@CASES
@given(run_argv())
def test_plain_run_command_lines(argv):
    event(f"exit {check_outcome(argv)[0]}")


@pytest.mark.slow
@settings(CASES, max_examples=300)
@given(scenario_argv())
def test_scenario_run_command_lines(argv):
    event(f"exit {check_outcome(argv)[0]}")


@settings(CASES, max_examples=200)
@given(
    st.lists(
        st.one_of(
            st.sampled_from(["run", "batch", "replay", "inspect", "recover", "scenarios", "paper"]),
            st.sampled_from(["--help-me", "--out", "--workers", "-1", "0", "1000", "x" * 500]),
            st.sampled_from([str(FIFO), str(WORK / "afile"), str(WORK / "missing.mcap")]),
            st.text(max_size=20),
        ),
        min_size=1,
        max_size=5,
    )
)
def test_any_command_line_ends_in_a_documented_way(argv):
    if argv[0] in ("batch", "paper") and not any(a.endswith(".toml") for a in argv):
        argv = [argv[0], "--help-me"]  # a real batch would run for minutes: keep it to parsing
    if argv[0] == "run":
        # a whole default run costs about 8 s of CPU, not a case's milliseconds; durations
        # have their own pools in the two suites above
        argv = ["run", "--duration", "0.05", *argv[1:]]
    event(f"exit {check_outcome(argv)[0]}")

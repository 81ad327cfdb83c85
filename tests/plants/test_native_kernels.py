"""The compiled kernels (setup.py) give the Python code's numbers, bit for bit.

``ssmr_mj.plants._reference_native`` runs the reference plant's control period,
``ssmr_mj.controllers._allocation_native`` the allocation (allocate, the load filter) and
``ssmr_mj.controllers._belt_native`` the belt ARC's loop over the wheels,
``ssmr_mj.plants._mujoco_native`` the MuJoCo plant's control period (its mj_step calls); each
module falls back to its Python code when the kernel could not be built. Both paths must give
the same bytes: on real closed-loop runs (both plants) and on random inputs, saturated ones
included.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import sysconfig

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssmr_mj.controllers import allocation, belt_arc, chassis_arc, model_trust, tyre
from ssmr_mj.controllers.allocation import AllocationSettings, ControlAllocation
from ssmr_mj.controllers.belt_arc import BeltArc, BeltArcGains
from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains
from ssmr_mj.controllers.encoder_check import EncoderCheckSettings
from ssmr_mj.controllers.model_trust import ModelTrustSettings, TyreModelTrust
from ssmr_mj.plants import mujoco as mujoco_plant
from ssmr_mj.plants import reference
from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.robot.params import GRAVITY_MPS2, RobotParams
from ssmr_mj.run.registry import create_controller
from ssmr_mj.run.runner import run_closed_loop
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.task.trajectories import make_trajectory

ROBOT = RobotParams()
N0 = ROBOT.total_mass_kg * GRAVITY_MPS2 / 4


def _compiler_present() -> bool:
    # the compiler setuptools builds with: $CC, else the one Python was built with
    compiler = (os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which(compiler) is not None


@pytest.mark.skipif(not _compiler_present(), reason="no C compiler: the Python code runs")
def test_the_kernels_are_built_where_a_compiler_is():
    # `make` (pip install -e .) builds them; a silent fallback would be 10x slower.
    assert reference.native is not None, "ssmr_mj/plants/_reference_native.c did not build"
    assert allocation.native is not None, "controllers/_allocation_native.c did not build"
    assert belt_arc.native is not None, "controllers/_belt_native.c did not build"
    assert mujoco_plant.native is not None, "ssmr_mj/plants/_mujoco_native.c did not build"


KERNEL_MODULES = (reference, allocation, belt_arc, mujoco_plant)

needs_kernels = pytest.mark.skipif(
    any(module.native is None for module in KERNEL_MODULES), reason="kernels not built"
)


@contextlib.contextmanager
def python_code():
    """Runs the block on the Python loops (the fallback of a machine without a compiler)."""
    # chassis_arc and model_trust call kernels of the belt and allocation modules
    modules = (*KERNEL_MODULES, chassis_arc, model_trust)
    saved = [module.native for module in modules]
    for module in modules:
        module.native = None
    try:
        yield
    finally:
        for module, kernel in zip(modules, saved, strict=True):
            module.native = kernel


def _series_bytes(result, extra) -> dict[str, bytes]:
    out = {name: np.asarray(v).tobytes() for name, v in result.series.items()}
    out["tyre_force_n"] = np.array(extra).tobytes()
    return out


def _same_run_on_kernels_and_python(scenario, **options) -> list:
    """Runs a scenario on the kernels and on the Python loops; asserts the same series, bit
    for bit, and the same events; returns the events."""

    def run() -> tuple[dict[str, bytes], list]:
        outcome = run_scenario(scenario, **options)
        assert outcome.status == "completed", outcome.reason
        return _series_bytes(outcome.result, []), outcome.events

    native = run()
    with python_code():
        python = run()
    assert [k for k in native[0] if native[0][k] != python[0][k]] == []
    assert native[1] == python[1]
    return native[1]


def _reference_run(**plant_settings) -> dict[str, bytes]:
    plant = ReferencePlant(**plant_settings)
    forces = []
    result = run_closed_loop(
        plant,
        create_controller("coordinated_arc"),
        make_trajectory("s"),
        duration_s=4.0,
        on_step=lambda period: forces.append(plant.tyre_force_n.copy()),
    )
    return _series_bytes(result, forces)


@needs_kernels
@pytest.mark.parametrize(
    "plant_settings",
    [
        {},
        {
            "load_transfer": True,
            "disturbance": (3.0, -2.0, 0.5),
            "wheel_bias_nm": (0.05, -0.02, 0.0, 0.1),
            "tyre_friction": (0.6, 0.55, 0.65, 0.5),
        },
    ],
    ids=["default", "load-transfer-disturbed"],
)
def test_reference_runs_are_bit_identical_to_the_python_code(plant_settings):
    native = _reference_run(**plant_settings)
    with python_code():
        python = _reference_run(**plant_settings)
    assert native.keys() == python.keys()
    assert [k for k in native if native[k] != python[k]] == []
    assert len(native["t_s"]) == 8 * 400  # 400 periods of float64: the run completed


@needs_kernels
@pytest.mark.parametrize("terrain", ["flat", "iso-c"])
def test_a_mujoco_run_is_bit_identical_to_the_python_code(terrain):
    from ssmr_mj.plants.mujoco import Simulation

    def run() -> dict[str, bytes]:
        result = run_closed_loop(
            Simulation(terrain=terrain),
            create_controller("coordinated_arc"),
            make_trajectory("figure8"),
            duration_s=1.5,
        )
        return _series_bytes(result, [])

    native = run()
    with python_code():
        python = run()
    assert [k for k in native if native[k] != python[k]] == []
    assert len(native["t_s"]) == 8 * 150


@needs_kernels
def test_a_mujoco_fault_run_is_bit_identical_to_the_python_code():
    # every fault operation that changes the model or the applied wrench between periods
    from ssmr_mj.scenario.core import scenario_from_dict

    events = [
        {"kind": "payload_step", "t_s": 0.2, "mass_kg": 6.0},
        {"kind": "push", "t_s": 0.3, "force_n": [0.0, 100.0], "duration_s": 0.2},
        {"kind": "friction_change", "t_s": 0.4, "friction_mu": 0.3},
        {"kind": "belt_tooth_skip", "t_s": 0.5, "wheel": "rr", "teeth": 2},
        {"kind": "belt_slip", "t_s": 0.6, "wheel": "fl", "stiffness_scale": 0.2},
        {"kind": "weak_damper", "t_s": 0.7, "wheel": "fr", "damping_scale": 0.3},
    ]
    data = {"plant": "mujoco", "trajectory": {"kind": "s"}, "duration_s": 1.2}
    scenario = scenario_from_dict({**data, "terrain": {"preset": "iso-c"}, "events": events})

    events_logged = _same_run_on_kernels_and_python(scenario)
    assert len(events_logged) >= len(events)


def _mujoco_failure(prepare) -> tuple[str, str]:
    from ssmr_mj.plants.mujoco import Simulation

    sim = Simulation(terrain="flat")
    sim.step(np.full(4, 0.2))
    prepare(sim)
    with pytest.raises(Exception) as raised:
        sim.step(np.full(4, 0.2))
    return type(raised.value).__name__, str(raised.value)


@needs_kernels
def test_an_error_inside_mj_step_raises_as_through_the_bindings():
    # mjERROR inside the kernel's mj_step: the bindings' mujoco.FatalError with MuJoCo's
    # message, not the default handler's exit; the log handler is restored after it
    import mujoco

    def bad_integrator(sim) -> None:
        sim.model.opt.integrator = 99  # mj_step's switch: mjERROR("invalid integrator")

    native = _mujoco_failure(bad_integrator)
    with python_code():
        python = _mujoco_failure(bad_integrator)
    assert native == python == ("FatalError", "mj_step: invalid integrator")
    sim = mujoco_plant.Simulation(terrain="flat")
    sim.model.opt.integrator = 99
    with pytest.raises(mujoco.FatalError):
        sim.step(np.zeros(4))
    sim.model.opt.integrator = int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    sim.reset(mujoco_plant.InitialState())
    assert np.isfinite(sim.step(np.zeros(4)).pose).all()


@needs_kernels
def test_a_warning_inside_the_kernel_is_logged_and_raised_as_in_the_python_code(caplog):
    # MuJoCo's warning goes on to the project's handler (the logger) and _check raises the
    # same PhysicsError at the same time
    def bad_velocity(sim) -> None:
        sim.data.qvel[0] = np.inf

    with caplog.at_level("WARNING", logger="ssmr_mj.mujoco"):
        native = _mujoco_failure(bad_velocity)
        native_log = [r.getMessage() for r in caplog.records]
        caplog.clear()
        with python_code():
            python = _mujoco_failure(bad_velocity)
        python_log = [r.getMessage() for r in caplog.records]
    assert native == python
    # MuJoCo resets the data on the bad velocity (time 0) and steps the period on: t = 0.01
    assert native[0] == "PhysicsError" and "bad velocity" in native[1] and "0.0100" in native[1]
    assert native_log == python_log and "QVEL" in native_log[0]


finite = st.floats(-3.0, 3.0, allow_nan=False)


@needs_kernels
@settings(max_examples=300, deadline=None)
@given(
    st.floats(-0.999, 0.999),
    finite,
    st.sampled_from([90.0, 20.0, 200.0]),
    st.one_of(st.none(), finite),
    st.sampled_from([1e-5, 1e-9]),
    st.integers(0, 20),
)
def test_inverse_slip_is_the_python_function(f, s_y, k_s, guess, tol, max_iter):
    expected = tyre.inverse_slip(f, s_y, k_s, guess, tol, max_iter)
    got = allocation.native.inverse_slip(f, s_y, k_s, guess, tol, max_iter)
    assert np.array(got).tobytes() == np.array(expected).tobytes()


@needs_kernels
def test_inverse_slip_rejects_a_force_beyond_friction_like_the_python_function():
    with pytest.raises(ValueError) as python:
        tyre.inverse_slip(1.25, 0.0, 90.0)
    with pytest.raises(ValueError) as native:
        allocation.native.inverse_slip(1.25, 0.0, 90.0, None, 1e-6, 20)
    assert str(native.value) == str(python.value)


STATE_NAMES = (
    "force_n",
    "slip_mps",
    "lateral_force_n",
    "bound_n",
    "wheel_saturated",
    "force_clipped",
    "yaw_saturated",
    "yaw_residual_nm",
    "lateral_moment_nm",
    "iterations",
    "_q",
    "_dfy",
    "_dfdq",
)


@needs_kernels
@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-400, 400),  # u_x: beyond what the wheels carry, to clip
            st.floats(-120, 120),  # u_phi: beyond the yaw moment they give, to saturate
            st.floats(-0.5, 0.5),  # v_y
            st.floats(-3, 3),  # omega
            st.lists(st.floats(0.05 * N0, 2.5 * N0), min_size=4, max_size=4),
        ),
        min_size=1,
        max_size=6,
    ),
    st.booleans(),
    st.lists(st.booleans(), min_size=4, max_size=4),
    st.booleans(),
)
def test_allocate_is_the_python_solve_on_random_demands(demands, compensate, available, precise):
    config = AllocationSettings(compensate_lateral_friction=compensate)
    pair = [ControlAllocation(config, ROBOT), ControlAllocation(config, ROBOT)]
    for al in pair:
        al.available = available
        al.precise = precise
    for u_x, u_phi, v_y, omega, loads in demands:
        pair[0].allocate(u_x, u_phi, 0.0, v_y, omega, loads)
        with python_code():
            pair[1].allocate(u_x, u_phi, 0.0, v_y, omega, loads)
        for name in STATE_NAMES:
            native, python = (np.array(getattr(al, name), dtype=float) for al in pair)
            assert native.tobytes() == python.tobytes(), name
    assert all(math.isfinite(f) for f in pair[0].force_n)


@needs_kernels
def test_allocate_fails_like_the_python_code_on_zero_loads():
    config = AllocationSettings()
    errors = []
    for native in (True, False):
        al = ControlAllocation(config, ROBOT)
        with contextlib.nullcontext() if native else python_code():
            with pytest.raises(ZeroDivisionError) as error:
                al.allocate(10.0, 1.0, 0.0, 0.0, 0.0, [0.0, 30.0, 0.0, 30.0])
        errors.append(str(error.value))
    assert errors[0] == errors[1]


reading = st.one_of(
    st.floats(-50.0, 3 * N0),
    st.sampled_from([0.0, -0.0, math.nan, math.inf, -math.inf, 1e-300]),
)


@needs_kernels
@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(reading, min_size=4, max_size=4), min_size=1, max_size=8))
def test_the_load_filter_is_the_python_filter(readings):
    pair = [ControlAllocation(AllocationSettings(), ROBOT) for _ in range(2)]
    for values in readings:
        measured = np.array(values)
        native = pair[0].loads(measured)
        with python_code():
            python = pair[1].loads(measured)
        assert np.array(native).tobytes() == np.array(python).tobytes()
        estimates = [al._load_estimate for al in pair]
        assert (estimates[0] is None) == (estimates[1] is None)
        if estimates[0] is not None:
            assert np.array(estimates[0]).tobytes() == np.array(estimates[1]).tobytes()


@needs_kernels
@pytest.mark.parametrize(
    "events",
    [
        [{"kind": "wheel_torque_loss", "t_s": 1.0, "wheel": "fl", "duration_s": 1.5}],
        [
            {"kind": "encoder_dropout", "t_s": 1.0, "wheel": "fr", "duration_s": 0.4},
            {"kind": "encoder_noise", "t_s": 2.0, "speed_std_radps": 0.5},
        ],
    ],
    ids=["lost-wheel", "encoder-faults"],
)
def test_fault_runs_are_bit_identical_to_the_python_code(events):
    # the belt loop's held adaptation (a lost wheel) and its feed-forward-only wheels (bad
    # readings), with the notices they raise
    from ssmr_mj.scenario.core import scenario_from_dict

    data = {"plant": "reference", "trajectory": {"kind": "s"}, "duration_s": 4.0}
    scenario = scenario_from_dict({**data, "events": events})

    events_logged = _same_run_on_kernels_and_python(scenario, record_internals=True)
    assert any("controller:" in message for _, message in events_logged)  # a detection ran


BELT_STATE = (
    "reference_speed_radps",
    "reference_angle_rad",
    "reference_accel_radps2",
    "sliding_radps",
    "motor_torque_nm",
    "saturated",
    "slip_reference_mps",
    "_slip_rate",
    "_started",
)

wheel_values = st.lists(st.floats(-30.0, 30.0), min_size=4, max_size=4)


@needs_kernels
@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(st.floats(-300, 300), min_size=4, max_size=4),  # F_xi*
            st.lists(st.floats(-0.5, 0.5), min_size=4, max_size=4),  # s_x*
            st.floats(-2, 2),  # v_x
            st.floats(-3, 3),  # omega
            wheel_values,  # angles: jumps too (a bad reading)
            wheel_values,  # speeds
            st.one_of(st.none(), st.tuples(st.floats(-5, 5), st.floats(-9, 9))),
            st.one_of(st.none(), st.lists(st.booleans(), min_size=4, max_size=4)),
            st.one_of(st.none(), st.floats(0.0, 0.1)),
            st.one_of(st.none(), st.floats(0.0, 0.1)),
        ),
        min_size=1,
        max_size=12,
    ),
    st.sampled_from(["command", "measured"]),
    st.booleans(),
    st.sampled_from([1.0, 0.05]),
)
def test_the_belt_step_is_the_python_loop(calls, accel_reference, check, max_error):
    gains = BeltArcGains(
        accel_reference=accel_reference,
        encoder_check=EncoderCheckSettings(enabled=check, stall_periods=3),
        max_angle_error_rad=max_error,
        gamma=(0.0, 0.01, 0.05, 2.0),  # A_f adapts too: its bounds are reached
    )
    pair = [BeltArc(gains, ROBOT, 0.01), BeltArc(gains, ROBOT, 0.01)]
    for call in calls:
        native = pair[0].step(*call)
        with python_code():
            python = pair[1].step(*call)
        assert np.array(native).tobytes() == np.array(python).tobytes()
        for name in BELT_STATE:
            got, want = (np.array(getattr(b, name), dtype=float) for b in pair)
            assert got.tobytes() == want.tobytes(), name
        for a, b in zip(pair[0].adaptation, pair[1].adaptation, strict=True):
            assert np.array(a.estimate).tobytes() == np.array(b.estimate).tobytes()
            assert a.projected == b.projected
        _assert_same_check(*(b.encoder_check for b in pair))


CHECK_STATE = (
    "_last",
    "_frozen",
    "_good",
    "_moves",
    "_integral",
    "_last_speed",
    "_filled",
    "bad",
    "resynced",
    "pending",
    "detections",
)


def _assert_same_check(native, python) -> None:
    for name in CHECK_STATE:
        got, want = getattr(native, name), getattr(python, name)
        assert repr(got) == repr(want), name  # floats by repr: NaN equal, -0.0 distinct


@needs_kernels
@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_encoder_check_is_the_python_check(seed):
    # Readings that are live, frozen, held with noise on top (stalled), jumping and
    # recovering, so every path of EncoderCheck.update runs through the belt's loop.
    rng = np.random.default_rng(seed)
    gains = BeltArcGains(encoder_check=EncoderCheckSettings(stall_periods=4))
    pair = [BeltArc(gains, ROBOT, 0.01), BeltArc(gains, ROBOT, 0.01)]
    angle = np.zeros(4)
    for k in range(400):
        phase = (k // 25) % 4  # 0 live, 1 stalled (noise), 2 live with jumps, 3 frozen
        speed = 6.0 + rng.normal(0.0, 0.5, 4)
        if phase in (0, 2):
            angle = angle + speed * 0.01
        if phase == 1:
            angle = angle + rng.normal(0.0, 0.002, 4)
        if phase == 2 and k % 25 == 10:
            angle = angle + rng.choice([0.0, 1.5], 4)
        call = ([20.0] * 4, [0.01] * 4, 0.5, 0.2, angle.tolist(), speed.tolist(), (0.1, 0.0))
        native = pair[0].step(*call)
        with python_code():
            python = pair[1].step(*call)
        assert np.array(native).tobytes() == np.array(python).tobytes()
        _assert_same_check(*(b.encoder_check for b in pair))
    reasons = {m.split()[3] for m in pair[0].encoder_check.pending if "fault" in m}
    assert reasons == {"frozen", "stalled:", "jump"}


@needs_kernels
def test_the_belt_step_fails_like_the_python_loop_on_a_zero_speed_scale():
    errors = []
    for native in (True, False):
        belt = BeltArc(BeltArcGains(shaft_speed_scale_radps=0.0), ROBOT, 0.01)
        with contextlib.nullcontext() if native else python_code():
            with pytest.raises(ZeroDivisionError) as error:
                belt.step([1.0] * 4, [0.01] * 4, 0.5, 0.1, [0.0] * 4, [1.0] * 4, (0.1, 0.2))
        errors.append((str(error.value), belt.reference_speed_radps, belt.reference_angle_rad))
    assert errors[0] == errors[1]


@needs_kernels
@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=False, allow_infinity=False),
            st.floats(-1e-3, 1e-3),
            st.floats(min_value=1e300, max_value=1.7e308),
            st.sampled_from([1e-16, 1.0, 1e16, -0.0, 5e-324, 2.0**-1074, 0.1, -0.1]),
        ),
        max_size=120,
    )
)
def test_the_compiled_fsum_is_math_fsum(values):
    # the encoder check's window sums: math.fsum's value, or None (math.fsum decides: its
    # OverflowError where a partial overflows)
    compiled = belt_arc.native.fsum(values)
    try:
        expected = math.fsum(values)
    except OverflowError:
        assert compiled is None
        return
    assert compiled is not None
    assert np.float64(compiled).tobytes() == np.float64(expected).tobytes()


@needs_kernels
def test_the_compiled_fsum_leaves_special_values_to_math_fsum():
    native = belt_arc.native
    assert native.fsum([1e-16, 1.0, 1e16]) == math.fsum([1e-16, 1.0, 1e16]) == 1e16 + 2
    assert native.fsum([0.1] * 10) == 1.0
    assert native.fsum([]) == 0.0
    for values in ([1.0, math.nan], [math.inf, 1.0], [1e308, 1e308], [1, 2.0], [0.0] * 1025):
        assert native.fsum(values) is None, values


def _chassis_state(arc: ChassisArc) -> bytes:
    ad = arc.adaptation
    values = (
        *arc.error_m,
        *arc.sliding_mps,
        *arc.force_n,
        arc.reference_yaw_rate_radps,
        float(arc.error_bounded),
        *ad.estimate,
        *map(float, ad.projected),
    )
    return np.array(values).tobytes()


@needs_kernels
@pytest.mark.parametrize("max_error", [None, 0.02])
def test_the_chassis_step_is_the_python_step(max_error):
    # random call sequences (large errors: the bound acts; tiny and huge estimates: the
    # projection acts), kernel and Python side by side, every output and state compared
    rng = np.random.default_rng(11)
    gains = ChassisArcGains(gamma=(5.0, 0.3, 1380.0, 0.0, 1380.0, 40.0))
    pair = [
        ChassisArc(gains, ROBOT, 0.3, 0.01, feedback_nspm=(400, 1200), max_error_m=max_error)
        for _ in range(2)
    ]
    seen_bound = seen_projection = False
    for k in range(400):
        scale = (1e-3, 1.0, 50.0)[k % 3]
        pose = rng.normal(size=3) * scale
        velocity = (rng.normal(size=3) * scale).tolist()
        ref = [rng.normal(size=2) * scale for _ in range(3)]
        if k % 17 == 0:
            velocity[k % 3] = math.nan
        lateral = None if k % 4 == 0 else float(rng.normal() * 100)
        flags = dict(
            adapt=k % 5 != 0,
            coupling_feedforward=k % 2 == 0,
            lateral_force_n=lateral,
            lateral_weight=float(rng.uniform()),
        )
        native = pair[0].step(pose, list(velocity), *ref, **flags)
        with python_code():
            python = pair[1].step(pose, list(velocity), *ref, **flags)
        assert np.array(native).tobytes() == np.array(python).tobytes()
        assert _chassis_state(pair[0]) == _chassis_state(pair[1]), k
        seen_bound |= pair[0].error_bounded
        seen_projection |= any(pair[0].adaptation.projected)
        if k % 50 == 49:
            for arc in pair:
                arc.reset()
    assert seen_projection and seen_bound == (max_error is not None)


@needs_kernels
def test_the_chassis_step_fails_like_the_python_step():
    errors = []
    for native in (True, False):
        arc = ChassisArc(ChassisArcGains(yaw_friction_speed_scale_radps=0.0), ROBOT, 0.3, 0.01)
        with contextlib.nullcontext() if native else python_code():
            with pytest.raises(ZeroDivisionError) as error:
                arc.step(np.zeros(3), [0.5, 0.0, 0.1], np.ones(2), np.ones(2), np.zeros(2))
        errors.append((str(error.value), _chassis_state(arc)))
    assert errors[0] == errors[1]
    assert chassis_arc.native.chassis_step([0.0], [], [], [], [], (), None, 1, 1, None, 1.0) is None
    arc = ChassisArc(ChassisArcGains(), ROBOT, 0.3, 0.01, max_error_m=0.02)
    finite = ([0.0, 0.0, 0.0], [0.5, 0.0, 0.1], [0.3, 0.01], [1.0, 0.0], [0.0, 0.0])
    args = (arc._native_consts, arc.adaptation, True, True, 10.0, 0.5)
    assert chassis_arc.native.chassis_step(*finite, *args) is not None  # the kernel's case
    # the bound acting, a NaN: the Python step's
    assert chassis_arc.native.chassis_step(*finite[:2], [1.0, 1.0], *finite[3:], *args) is None
    nan_speed = [0.5, math.nan, 0.1]
    assert chassis_arc.native.chassis_step(finite[0], nan_speed, *finite[2:], *args) is None


@needs_kernels
def test_the_trust_prediction_is_the_python_loop():
    trust = TyreModelTrust(ModelTrustSettings(), ROBOT.total_mass_kg, 0.2, 90.0, 0.01)
    rng = np.random.default_rng(5)
    compiled = 0
    for k in range(2000):
        scale = (1e-14, 1e-3, 1.0, 1e3, 1e160)[k % 5]
        slips = (rng.normal(size=4) * scale).tolist()
        v_y, v_x, omega = (rng.normal(size=3) * scale).tolist()
        loads = rng.uniform(0, 100, size=4).tolist()
        if k % 13 == 0:
            slips[k % 4] = (math.nan, math.inf, -math.inf, 0.0)[k % 4]
        if k % 7 == 0:
            slips[k % 4] = 0.0
            v_y, omega = 0.0, 0.0  # a = 0: the G(0) branch
        args = (slips, v_y, v_x, omega, float(rng.uniform(0.1, 1.0)), loads)
        native = trust.predicted_lateral_accel(*args)
        with python_code():
            python = trust.predicted_lateral_accel(*args)
        assert np.float64(native).tobytes() == np.float64(python).tobytes(), (k, args)
        compiled += model_trust.native.lateral_accel(*args, trust._native_consts) is not None
    assert 1000 < compiled < 2000  # both paths taken

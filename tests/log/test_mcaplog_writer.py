"""RunLogger: round trip, non-finite values, status at close, the fast path's bytes."""

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader

from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.log.mcap import (
    RunLogger,
    Transform,
    jsonsafe,
    open_log,
    run_metadata,
    to_ns,
    yaw_quat_wxyz,
)
from ssmr_mj.log.mcap.encoding import FlatEncoder
from ssmr_mj.log.mcap.scene import terrain_update, terrain_update_json
from ssmr_mj.log.mcap.writer import ENVIRONMENT_KEYS

METADATA = run_metadata(seed=3, controller="pid", gains={"kp": 1.5, "kd": 0.1}, plant="mujoco")


def _strict_loads(data: bytes):
    """json.loads that refuses NaN/Infinity (which Python's json accepts by default)."""

    def refuse(name):
        raise ValueError(f"invalid JSON constant {name}")

    return json.loads(data, parse_constant=refuse)


def test_round_trip(tmp_path):
    path = tmp_path / "run.mcap"
    with RunLogger(path, metadata=METADATA, attachments={"robot.xml": "<mujoco/>"}) as log:
        for k in range(50):
            t_ns = to_ns(0.01 * k)
            q = yaw_quat_wxyz(0.02 * k)
            log.log_transforms(t_ns, [Transform("world", "base_link", [0.1 * k, 0, 0.1], q)])
            log.log_pose(t_ns, [0.1 * k, 0.0, 0.1], q)
            log.log_command(t_ns, [k, -k, 1 / 3, 0.0])
            log.log_tracking(t_ns, {"cross_track_m": 0.001 * k})
        log.log_state(t_ns, np.array([1 / 3, 2.0, -1e-300]))
    log = open_log(path)
    assert not log.truncated
    assert log.duration_s == pytest.approx(0.49)
    meta = log.metadata()
    assert meta["run"]["seed"] == "3" and json.loads(meta["run"]["gains"]) == {"kd": 0.1, "kp": 1.5}
    assert set(ENVIRONMENT_KEYS) <= set(meta["run"])
    assert meta["status"]["status"] == "completed"
    assert log.attachments() == {"robot.xml": b"<mujoco/>"}
    stats = log.topic_stats()
    assert stats["/tf"].message_count == 50 and stats["/tf"].rate_hz == pytest.approx(100.0)
    tracking = log.series("/tracking")
    np.testing.assert_allclose(tracking["t"], 0.01 * np.arange(50), atol=1e-12)
    np.testing.assert_allclose(tracking["cross_track_m"], 0.001 * np.arange(50), rtol=1e-8)
    pose = log.series("/pose")
    np.testing.assert_allclose(pose["pose.orientation.z"], np.sin(0.01 * np.arange(50)), rtol=1e-8)
    # Quaternions go in as w, x, y, z and come out in Foxglove's x, y, z, w fields.
    np.testing.assert_allclose(pose["pose.orientation.w"], np.cos(0.01 * np.arange(50)), rtol=1e-8)
    # /command and /state are bit-exact.
    assert log.series("/command", "motor_torque_cmd_nm")[3].tolist() == [3.0, -3.0, 1 / 3, 0.0]
    assert log.series("/state", "state")[0].tolist() == [1 / 3, 2.0, -1e-300]


def test_nonfinite_values_give_valid_json_and_are_noted(tmp_path):
    path = tmp_path / "nan.mcap"
    nan, inf = float("nan"), float("inf")
    with RunLogger(path, metadata=METADATA) as log:
        log.log_pose(0, [nan, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
        log.log_transforms(0, [Transform("world", "base_link", [0, inf, 0], [1, 0, 0, 0])])
        log.log_command(0, [nan, 1.0, 2.0, -inf])
        log.log_controller(0, {"x": np.float32("nan"), "v": np.array([1.0, inf])})
        log.log_state(0, np.array([0.0, nan]))
        log.log_terrain(0, [0.0, 1.0], [0.0, 1.0], np.array([[0.0, nan], [0.1, 0.2]]))
        assert log.nonfinite_counts == {
            "/pose": 1,
            "/tf": 1,
            "/command": 2,
            "/controller": 2,
            "/state": 1,
            "/terrain": 1,
        }
    with open(path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages():
            _strict_loads(message.data)  # raises on NaN / Infinity
    log = open_log(path)
    assert json.loads(log.metadata()["status"]["nonfinite_replaced"])["/command"] == 2
    warnings = [m["message"] for _, m in log.messages("/events") if m["level"] == 3]
    assert len(warnings) == 6 and "/pose" in warnings[0]
    assert math.isnan(log.series("/command", "motor_torque_cmd_nm")[0, 0])


finite_or_not = st.floats(allow_nan=True, allow_infinity=True)
nested = st.recursive(
    finite_or_not | st.integers() | st.text(max_size=5) | st.none(),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=4)
    ),
    max_leaves=20,
)


def _count_nonfinite(value):
    if isinstance(value, float):
        return 0 if math.isfinite(value) else 1
    if isinstance(value, dict):
        return sum(_count_nonfinite(v) for v in value.values())
    if isinstance(value, list):
        return sum(_count_nonfinite(v) for v in value)
    return 0


@given(nested)
def test_jsonsafe_always_valid(value):
    data, replaced = jsonsafe.dumps(value)
    decoded = _strict_loads(data)
    assert replaced == _count_nonfinite(value)
    assert decoded == _strict_loads(jsonsafe.dumps(jsonsafe.clean_nonfinite(value)[0])[0])


@given(st.lists(finite_or_not, min_size=5, max_size=5))
def test_flat_encoder_matches_json(values):
    for exact in (False, True):
        data, replaced = FlatEncoder([("a", 0), ("v", 4)], exact=exact).encode(
            (values[0], values[1:])
        )
        decoded = _strict_loads(data)
        assert replaced == sum(not math.isfinite(v) for v in values)
        flat = [decoded["a"], *decoded["v"]]
        for got, want in zip(flat, values, strict=True):
            if not math.isfinite(want):
                assert got is None
            else:
                assert got == want  # every channel is exact (shortest round-trip)


def test_flat_encoder_names_a_wrong_length():
    with pytest.raises(ValueError, match="v: expected 4 values, got 3"):
        FlatEncoder([("a", 0), ("v", 4)]).encode((1.0, [1.0, 2.0, 3.0]))


@pytest.mark.parametrize(
    ("raised", "status"),
    [
        (KeyboardInterrupt(), "interrupted"),
        (PhysicsError(1.25, "qacc not finite"), "diverged at t=1.2500 s: qacc not finite"),
        (RuntimeError("boom"), "failed: RuntimeError: boom"),
    ],
)
def test_status_at_close(tmp_path, raised, status):
    path = tmp_path / "s.mcap"
    with pytest.raises(type(raised)):
        with RunLogger(path, metadata=METADATA) as log:
            log.log_command(to_ns(0.5), [0.0] * 4)
            raise raised
    log = open_log(path)
    assert log.metadata()["status"]["status"] == status
    assert log.metadata()["status"]["end_time_s"] == "0.5"
    last_event = list(log.messages("/events"))[-1][1]
    assert last_event["message"] == f"run {status}"


def test_mark_diverged_and_closed_logger(tmp_path):
    with RunLogger(tmp_path / "d.mcap", metadata=METADATA) as log:
        log.mark_diverged(2.0, "warning: Nan, Inf or huge value in QACC")
    assert (
        open_log(tmp_path / "d.mcap")
        .metadata()["status"]["status"]
        .startswith("diverged at t=2.0000 s")
    )
    with pytest.raises(Exception, match="closed"):
        log.log_command(0, [0.0] * 4)


def test_bad_arguments(tmp_path):
    with pytest.raises(ConfigError, match="seed"):
        RunLogger(tmp_path / "x.mcap", metadata={"seed": 3})
    with pytest.raises(ConfigError, match="robot.xml"):
        RunLogger(tmp_path / "x.mcap", metadata={}, attachments={"robot.xml": 3})
    with RunLogger(tmp_path / "x.mcap", metadata={}) as log:
        with pytest.raises(ConfigError, match="not registered"):
            log.log_json("/nope", 0, {})
        log.register_json_channel("/extra", {"title": "test.Extra", "type": "object"})
        log.log_json("/extra", 0, {"a": 1})
    assert list(open_log(tmp_path / "x.mcap").messages("/extra")) == [(0, {"a": 1})]


def test_terrain_decimation_keeps_the_extent():
    xs = np.linspace(0, 24, 481)
    ys = np.linspace(-8, 8, 321)
    z = np.zeros((321, 481))
    update, stride = terrain_update(0, xs, ys, z, max_points=10_000)
    triangles = update["entities"][0]["triangles"][0]
    points = triangles["points"]
    assert len(points) <= 10_000 and stride > 1
    assert {p["x"] for p in points} >= {0.0, 24.0} and {p["y"] for p in points} >= {-8.0, 8.0}
    assert max(triangles["indices"]) == len(points) - 1
    assert len(triangles["colors"]) == len(points)
    with pytest.raises(ValueError, match="len\\(ys\\), len\\(xs\\)"):
        terrain_update(0, xs, ys, z.T)


@given(st.integers(1, 400), st.integers(1, 60))
def test_terrain_decimation_is_np_unique_of_the_stride_and_the_last(n, stride):
    from ssmr_mj.log.mcap.scene import decimation_indices

    got = decimation_indices(n, stride)
    expected = np.unique(np.r_[np.arange(0, n, stride), n - 1])  # the old code (numpy.ma)
    assert got.dtype == expected.dtype and np.array_equal(got, expected)


def test_the_encoded_terrain_is_the_bytes_of_the_scene_update():
    """``terrain_update_json`` writes what ``jsonsafe.dumps(terrain_update(...))`` writes."""
    from ssmr_mj.log.mcap import jsonsafe

    rng = np.random.default_rng(7)
    z = rng.standard_normal((23, 31)) * 10.0 ** rng.integers(-9, 3, (23, 31))
    z[3, 4], z[7, 0], z[0, 5] = np.nan, np.inf, -0.0
    xs, ys = np.linspace(-1.5, 2.0, 31), np.cumsum(rng.uniform(0.01, 0.2, 23))
    for grid in ((xs, ys, z), ([0.0, 1.0], [0.0, 1.0], np.zeros((2, 2)))):
        for max_points in (4, 50, 100_000):
            for frame in ("world", 'odd "\x00points\x00" frame'):
                update, stride = terrain_update(
                    123_456_789_012, *grid, max_points=max_points, frame_id=frame
                )
                data, bad = jsonsafe.dumps(update)
                got = terrain_update_json(
                    123_456_789_012, *grid, max_points=max_points, frame_id=frame
                )
                assert got == (data, bad, stride)

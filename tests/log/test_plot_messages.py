"""The plotting period's messages from one buffer are the messages each encoder writes alone."""

import dataclasses
import json
import math

import numpy as np
import pytest

from ssmr_mj.log.mcap import encoding, yaw_quat_wxyz
from ssmr_mj.log.mcap.schemas import BODY_FIELDS, COMMAND_FIELDS, WHEEL_FIELDS
from ssmr_mj.log.plot_messages import PlotMessages, plant_frames
from ssmr_mj.log.run import base_plant, plant_kind
from ssmr_mj.run.runner import run_closed_loop
from ssmr_mj.run.scenario_run import build_run
from ssmr_mj.scenario.core import scenario_from_dict

SPECIAL = [math.nan, math.inf, -math.inf, -0.0, 0.0, 5e-324, 1e-7, 1e-5, 1e16, -1.5e300]


def _flat(fields):
    return encoding.FlatEncoder([(name, n) for name, n, _ in fields])


def test_a_flat_encoders_template_writes_its_very_bytes():
    rng = np.random.default_rng(3)
    encoder = _flat(WHEEL_FIELDS)
    for _ in range(200):
        values = rng.standard_normal(28) * 10.0 ** rng.integers(-12, 12, 28)
        values[rng.integers(0, 28, 3)] = rng.choice(SPECIAL, 3)
        arrays = tuple(values[i : i + 4] for i in range(0, 28, 4))
        texts, bad = encoding.number_texts(values)
        assert (encoder.template.fill_texts(texts), bad) == encoder.encode(arrays)


def _periods(plant: str, terrain: str):
    """Runs 0.3 s; returns the encoder and, each period, its inputs, messages and /tf rows."""
    data = {
        "controller": {"name": "coordinated_arc"},
        "trajectory": {"kind": "figure8"},
        "terrain": {"preset": terrain},
        "plant": plant,
    }
    built = build_run(scenario_from_dict(data))
    frames = plant_frames(plant_kind(built.plant), base_plant(built.plant))
    ids = {}
    messages = PlotMessages(frames, lambda topic: ids.setdefault(topic, len(ids)), 0.5)
    periods = []

    def keep(period):
        inputs = (period.obs, period.command.copy(), period.reference, period.internals())
        got = messages.messages(round(period.t_s * 1e9), *inputs)
        periods.append((period.t_s, *inputs, got, frames.encoder.buffer.copy()))

    run_closed_loop(
        built.plant,
        built.controller,
        built.trajectory,
        duration_s=0.3,
        lookahead_m=0.5,
        on_step=keep,
    )
    return messages, periods


@pytest.mark.parametrize("plant,terrain", [("mujoco", "iso-c"), ("reference", "flat")])
def test_every_message_is_what_its_own_encoder_writes(plant, terrain):
    messages, periods = _periods(plant, terrain)
    tf = messages.frames.encoder
    for t_s, obs, command, (p, v, _), internals, (got, bad), rows in periods:
        t_ns = round(t_s * 1e9)
        topics = [topic for _, topic, _, _ in got]
        assert topics == [
            "/command", "/tf", "/wheels", "/body", "/pose", "/reference_pose", "/controller",
            "/tracking",
        ]  # fmt: skip
        data = {topic: message for _, topic, message, _ in got}
        transforms = [
            (parent, child, row[0:3], (row[6], row[3], row[4], row[5]))
            for (parent, child), row in zip(tf.frames, rows, strict=True)
        ]
        expected = {
            "/command": _flat(COMMAND_FIELDS).encode((command,))[0],
            "/tf": encoding.encode_frame_transforms(t_ns, transforms)[0],
            "/wheels": _flat(WHEEL_FIELDS).encode(
                tuple(getattr(obs, name) for name, _, _ in WHEEL_FIELDS)
            )[0],
            "/body": _flat(BODY_FIELDS).encode(
                tuple(getattr(obs, name) for name, _, _ in BODY_FIELDS)
            )[0],
            "/pose": encoding.encode_pose_in_frame(t_ns, "world", rows[0, 0:3], transforms[0][3])[
                0
            ],
            "/reference_pose": encoding.encode_pose_in_frame(
                t_ns,
                "world",
                (float(p[0]), float(p[1]), float(rows[0, 2])),
                yaw_quat_wxyz(math.atan2(float(v[1]), float(v[0]))),
            )[0],
        }
        for topic, message in expected.items():
            assert data[topic] == message, topic
        x, y, phi = obs.pose.tolist()
        tracking = json.loads(data["/tracking"])
        assert tracking["e_x_m"] == x + 0.5 * math.cos(phi) - float(p[0])
        assert tracking["e_y_m"] == y + 0.5 * math.sin(phi) - float(p[1])
        controller = json.loads(data["/controller"])
        assert list(controller) == list(internals)
        for name, value in internals.items():
            assert np.array_equal(np.ravel(controller[name]), np.ravel(value)), name
        assert bad == 0


def test_non_finite_numbers_are_null_and_counted_per_topic():
    messages, periods = _periods("reference", "flat")
    t_s, obs, command, reference, internals = periods[3][:5]
    obs = dataclasses.replace(
        obs,
        wheel_speed_radps=np.array([math.nan, 1.0, math.inf, -0.0]),
        imu_gyro_radps=np.array([0.0, -math.inf, 2.0]),
    )
    command = np.array([1.0, math.nan, 2.0, 3.0])
    got, bad = messages.messages(round(t_s * 1e9), obs, command, reference, internals)
    counts = {topic: n for _, topic, _, n in got}
    nulls = {topic: data.count(b"null") for _, topic, data, _ in got}
    assert counts == nulls
    assert counts["/wheels"] == 2 and counts["/command"] == 1
    assert counts["/body"] == 1 and counts["/tracking"] == 0
    assert bad == sum(counts.values())


def test_an_observation_field_of_the_wrong_size_is_named():
    messages, periods = _periods("reference", "flat")
    t_s, obs, command, reference, internals = periods[0][:5]
    obs = dataclasses.replace(obs, wheel_speed_radps=np.zeros(3))
    with pytest.raises(ValueError, match="wheel_speed_radps: expected 4 values, got 3"):
        messages.messages(round(t_s * 1e9), obs, command, reference, internals)

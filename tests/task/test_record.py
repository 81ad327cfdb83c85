"""The per-period record is defined once: the runner, /replay, the loader and the docs agree."""

import re
from pathlib import Path

import numpy as np

from ssmr_mj.log.run import REPLAY_FIELDS, REPLAY_WIDTH
from ssmr_mj.plants.observation import Observation
from ssmr_mj.task.record import (
    PERIOD_RECORD,
    RECORD_WIDTH,
    SLICES,
    fill_row,
    markdown_table,
    split,
)

DOC = Path(__file__).resolve().parents[2] / "docs" / "logging.md"


def test_docs_table_is_generated_from_the_record():
    text = DOC.read_text()
    match = re.search(r"<!-- record-table[^>]*-->\n(.*?)\n<!-- /record-table -->", text, re.S)
    assert match is not None, "docs/logging.md lost its record table markers"
    assert match.group(1) == markdown_table(), (
        "regenerate with ssmr_mj.task.record.markdown_table()"
    )


def test_the_replay_channel_is_the_record():
    assert REPLAY_WIDTH == RECORD_WIDTH == sum(f.width for f in PERIOD_RECORD)
    assert [name for name, _, _ in REPLAY_FIELDS] == [f.name for f in PERIOD_RECORD]


def test_fill_and_split_round_trip_every_field():
    obs = Observation.__new__(Observation)
    values = {}
    rng = np.random.default_rng(0)
    for name in ("pose", "body_velocity"):
        values[name] = rng.normal(size=3)
    for name in ("wheel_speed_radps", "motor_speed_radps", "wheel_normal_load_n"):
        values[name] = rng.normal(size=4)
    for name, value in values.items():
        object.__setattr__(obs, name, value)
    object.__setattr__(obs, "t_s", 1.25)
    command = rng.normal(size=4)
    ref = (rng.normal(size=2), rng.normal(size=2), rng.normal(size=2))
    rows = np.zeros((3, RECORD_WIDTH))
    fill_row(rows[1], obs, command, ref)
    series = split(rows)
    assert series["t_s"].shape == (3,) and series["t_s"][1] == 1.25
    for name, value in values.items():
        assert np.array_equal(series[name][1], value), name
    assert np.array_equal(series["motor_torque_cmd_nm"][1], command)
    for name, value in zip(
        ("reference_pos_m", "reference_vel_mps", "reference_acc_mps2"), ref, strict=True
    ):
        assert np.array_equal(series[name][1], value)
    assert not rows[0].any() and not rows[2].any()  # only the row asked for


def _getter_row(obs, command, ref):
    row = np.zeros(RECORD_WIDTH)
    for f, where in SLICES:
        row[where] = f.get(obs, command, ref)
    return row


def test_the_written_out_row_is_the_getters_row_bit_for_bit():
    rng = np.random.default_rng(3)
    obs = Observation.__new__(Observation)
    for name, width in (("pose", 3), ("body_velocity", 3), ("wheel_speed_radps", 4)):
        object.__setattr__(obs, name, rng.normal(size=width) * 1e3)
    for name in ("motor_speed_radps", "wheel_normal_load_n"):
        object.__setattr__(obs, name, rng.normal(size=4) / 7)
    object.__setattr__(obs, "t_s", 0.1 * 3)
    command = np.array([np.nan, -np.inf, 5e-324, -0.0])
    ref = (rng.normal(size=2), rng.normal(size=2), rng.normal(size=2))
    row = np.zeros(RECORD_WIDTH)
    fill_row(row, obs, command, ref)
    assert row.tobytes() == _getter_row(obs, command, ref).tobytes()
    # not arrays (a list command, a float32 reference): the getters, the same values
    ref32 = tuple(r.astype(np.float32) for r in ref)
    fill_row(row, obs, [1.0, 2.0, 3.0, 4.0], ref32)
    assert row.tobytes() == _getter_row(obs, [1.0, 2.0, 3.0, 4.0], ref32).tobytes()
    # a row that is not one contiguous float64 block (packing would need one): the getters
    table = np.zeros((2, 2 * RECORD_WIDTH))
    fill_row(table[1, ::2], obs, command, ref)
    assert table[1, ::2].tobytes() == _getter_row(obs, command, ref).tobytes()
    assert not table[0].any() and not table[1, 1::2].any()
    row32 = np.zeros(RECORD_WIDTH, dtype=np.float32)
    fill_row(row32, obs, command, ref)
    assert row32.tobytes() == _getter_row(obs, command, ref).astype(np.float32).tobytes()

"""The per-period record: what every control period of a run keeps, defined once.

``PERIOD_RECORD`` lists the quantities (name, width, unit, meaning, and where each comes from).
Everything else derives from it:

- ``ssmr_mj.run.runner.run_closed_loop`` fills one float64 row per period (``fill_row``) and its
  ``RunResult.series`` are views of those rows (``split``);
- the bit-exact ``/replay`` MCAP channel is that row (``ssmr_mj.log.run``);
- ``ssmr replay`` decodes ``/replay`` back into the same series (``split``);
- the metrics take the series by these names (``ssmr_mj.task.metrics.metrics_of_series``);
- docs/logging.md's ``/replay`` table is ``markdown_table()`` (a test checks it is current).

Adding a logged quantity is one ``RecordField`` line here (plus its test): the runner, the log,
the replay loader and the docs follow. Appending keeps older logs readable up to their width.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssmr_mj.plants.observation import Observation

Reference = tuple[np.ndarray, np.ndarray, np.ndarray]
"""The reference point's (position, velocity, acceleration) at the period's time."""

Getter = Callable[[Observation, np.ndarray, Reference], Any]
"""Returns a field's value from (observation, command, reference)."""


@dataclass(frozen=True)
class RecordField:
    """One quantity of the per-period record.

    Attributes:
        name: the series name (``RunResult.series``, ``RunData``, the metrics' inputs).
        width: numbers per period (1: a scalar series of shape (n,)).
        unit: the unit of each number.
        doc: what it is.
        source: ``plant`` (the observation), ``controller`` (its command) or ``reference``.
        get: takes it from (observation, command, reference).
    """

    name: str
    width: int
    unit: str
    doc: str
    source: str
    get: Getter


PERIOD_RECORD: tuple[RecordField, ...] = (
    RecordField("t_s", 1, "s", "the plant's time (log_time is rounded to ns)", "plant",
                lambda o, c, r: o.t_s),
    RecordField("pose", 3, "m, m, rad", "x, y, yaw (unwrapped)", "plant",
                lambda o, c, r: o.pose),
    RecordField("body_velocity", 3, "m/s, m/s, rad/s", "v_x, v_y, omega in the body frame",
                "plant", lambda o, c, r: o.body_velocity),
    RecordField("wheel_speed_radps", 4, "rad/s", "wheel speeds (fl, fr, rl, rr)", "plant",
                lambda o, c, r: o.wheel_speed_radps),
    RecordField("motor_speed_radps", 4, "rad/s", "motor speeds", "plant",
                lambda o, c, r: o.motor_speed_radps),
    RecordField("wheel_normal_load_n", 4, "N", "normal loads (period means)", "plant",
                lambda o, c, r: o.wheel_normal_load_n),
    RecordField("motor_torque_cmd_nm", 4, "N m", "the controller's command (before the limit)",
                "controller", lambda o, c, r: c),
    RecordField("reference_pos_m", 2, "m", "reference point o_d", "reference",
                lambda o, c, r: r[0]),
    RecordField("reference_vel_mps", 2, "m/s", "its velocity", "reference",
                lambda o, c, r: r[1]),
    RecordField("reference_acc_mps2", 2, "m/s^2", "its acceleration", "reference",
                lambda o, c, r: r[2]),
)  # fmt: skip
"""The per-period record, in the order of its float64 row."""

RECORD_NAMES = tuple(f.name for f in PERIOD_RECORD)
"""The field names, in row order."""

RECORD_WIDTH = sum(f.width for f in PERIOD_RECORD)
"""Numbers per row."""


def _slices() -> tuple[tuple[RecordField, slice | int], ...]:
    out, start = [], 0
    for f in PERIOD_RECORD:
        # A width-1 field is a scalar column (shape (n,)), the others 2-D (n, width).
        out.append((f, start if f.width == 1 else slice(start, start + f.width)))
        start += f.width
    return tuple(out)


SLICES = _slices()
"""(field, its column index or slice in a row), in row order."""


_WRITTEN_OUT = (
    "t_s",
    "pose",
    "body_velocity",
    "wheel_speed_radps",
    "motor_speed_radps",
    "wheel_normal_load_n",
    "motor_torque_cmd_nm",
    "reference_pos_m",
    "reference_vel_mps",
    "reference_acc_mps2",
)
"""The record ``fill_row``'s fast path writes out; any other record takes the getters."""

_FLOAT64 = np.dtype(np.float64)
"""numpy's one native float64 dtype (an ``is`` test: any other takes the getters)."""

_FAST = RECORD_NAMES == _WRITTEN_OUT

_PACK_ROW = struct.Struct(f"{RECORD_WIDTH}d").pack_into
"""Writes RECORD_WIDTH floats into a row's memory as native doubles."""


def fill_row(row: np.ndarray, obs: Observation, command: np.ndarray, ref: Reference) -> None:
    """Writes one period's record into ``row`` (RECORD_WIDTH float64), in place.

    The fields' getters, written out: one ``tolist`` an array and the row's bytes packed
    as doubles (a float64 array's ``tolist`` gives its exact values and ``struct`` packs a
    float's own double, so the row is the same, bit for bit, as ten slice assignments, at
    a fraction of their cost; numpy's assignment of the list, which first finds its dtype
    and shape, takes twice the packing's time). A field that is not an array (a list
    command), or a row that is not one contiguous block of native float64, takes the
    getters.
    """
    if _FAST and row.dtype is _FLOAT64:  # (a row that is not contiguous: TypeError below)
        try:
            pos, vel, acc = ref
            _PACK_ROW(
                row,
                0,
                obs.t_s,
                *obs.pose.tolist(),
                *obs.body_velocity.tolist(),
                *obs.wheel_speed_radps.tolist(),
                *obs.motor_speed_radps.tolist(),
                *obs.wheel_normal_load_n.tolist(),
                *command.tolist(),
                *pos.tolist(),
                *vel.tolist(),
                *acc.tolist(),
            )
            return
        except (AttributeError, ValueError, TypeError, struct.error):
            pass  # not all arrays, or not their widths: the getters say what is wrong
    for f, where in SLICES:
        row[where] = f.get(obs, command, ref)


def split(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Returns the series of an (n, RECORD_WIDTH) table by name: views, (n,) or (n, width)."""
    return {f.name: rows[:, where] for f, where in SLICES}


def markdown_table() -> str:
    """Returns the docs table of the record (docs/logging.md holds this text)."""
    lines = ["| # | field | numbers | unit | from | meaning |", "|---|---|---|---|---|---|"]
    start = 0
    for f in PERIOD_RECORD:
        span = str(start) if f.width == 1 else f"{start}-{start + f.width - 1}"
        lines.append(f"| {span} | `{f.name}` | {f.width} | {f.unit} | {f.source} | {f.doc} |")
        start += f.width
    return "\n".join(lines)

"""Fast JSON encoders for the messages logged every control period.

``json.dumps`` spends most of its time in ``float.__repr__`` (about 0.5 us a float on these
machines). The per-step messages have a fixed layout, so each one is a single ``%``-format
string filled in one call: plotting channels use 9 significant digits (``%.9g``, a relative
resolution of 1e-9, far below any sensor or integration error), the channels needed for exact
re-simulation use ``repr`` (shortest round-trip). A message with a non-finite number takes the
slow path (:func:`ssmr_mj.log.mcap.jsonsafe.dumps`), which writes ``null`` and counts it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from ssmr_mj.log.mcap import jsonsafe

PLOT_FORMAT = "%.9g"
"""Number format of the plotting channels: 9 significant digits."""

EXACT_FORMAT = "%r"
"""Number format of the exact channels (``/command``, ``/state``): round-trips bit for bit."""

_NS_PER_S = 1_000_000_000
_FLOAT64 = np.dtype(np.float64)


def as_floats(value: Any) -> list[float]:
    """Returns ``value`` (a number, sequence or array) as a flat list of Python floats."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.ndim == 1:
        return value.tolist()  # the common case, without the ~0.5 us of asarray and ravel
    return np.asarray(value, dtype=np.float64).ravel().tolist()


@lru_cache(maxsize=256)
def json_string(text: str) -> str:
    """Returns ``text`` as a JSON string literal (cached: frame ids repeat every step)."""
    return json.dumps(text)


class FlatEncoder:
    """Encodes a fixed set of named numbers and fixed-length number arrays as a JSON object.

    Args:
        fields: ``(name, length)`` pairs in message order; length 0 means a scalar.
        exact: write numbers with ``repr`` (bit-exact) instead of 9 significant digits.
    """

    def __init__(self, fields: Sequence[tuple[str, int]], *, exact: bool = False) -> None:
        self.fields = tuple((str(name), int(length)) for name, length in fields)
        number = EXACT_FORMAT if exact else PLOT_FORMAT
        parts = []
        for name, length in self.fields:
            key = json_string(name).replace("%", "%%")  # only the number slots hold a format
            if length == 0:
                parts.append(f"{key}:{number}")
            else:
                parts.append(f"{key}:[{','.join([number] * length)}]")
        self._format = "{" + ",".join(parts) + "}"
        self._count = sum(max(1, length) for _, length in self.fields)

    def _raise_shape(self, values: Sequence[Any]) -> None:
        """Raises the ValueError naming the first field whose value has the wrong size."""
        if len(values) != len(self.fields):
            raise ValueError(f"expected {len(self.fields)} fields, got {len(values)}")
        for (name, length), value in zip(self.fields, values, strict=True):
            size = len(as_floats(value))
            if size != max(1, length):
                raise ValueError(f"{name}: expected {max(1, length)} values, got {size}")

    def encode(self, values: Sequence[Any]) -> tuple[bytes, int]:
        """Encodes one message.

        Args:
            values: one entry per field, a number or an array-like of the field's length.

        Returns:
            (JSON bytes, number of non-finite values written as ``null``).

        Raises:
            ValueError: a value has the wrong length.
        """
        flat: list[float] = []
        for value in values:
            if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.ndim == 1:
                flat += value.tolist()  # the common case, inline: this runs 7 times a step
            elif isinstance(value, int | float):
                flat.append(float(value))
            else:
                flat += as_floats(value)
        if len(flat) != self._count or len(values) != len(self.fields):
            self._raise_shape(values)
        # NaN and inf propagate through a sum; an overflow to inf only costs the slow path.
        if math.isfinite(sum(flat)):
            return (self._format % tuple(flat)).encode(), 0
        message: dict[str, Any] = {}
        start = 0
        for name, length in self.fields:
            if length == 0:
                message[name] = flat[start]
                start += 1
            else:
                message[name] = flat[start : start + length]
                start += length
        return jsonsafe.dumps(message)


def _stamp(t_ns: int) -> tuple[int, int]:
    return divmod(int(t_ns), _NS_PER_S)


_TIME = '"timestamp":{"sec":%d,"nsec":%d}'
_V3 = '{"x":%.9g,"y":%.9g,"z":%.9g}'
_Q = '{"x":%.9g,"y":%.9g,"z":%.9g,"w":%.9g}'
_TRANSFORM = (
    "{" + _TIME + ',"parent_frame_id":%s,"child_frame_id":%s,"translation":' + _V3 + ","
    '"rotation":' + _Q + "}"
)
_POSE = "{" + _TIME + ',"frame_id":%s,"pose":{"position":' + _V3 + ',"orientation":' + _Q + "}}"


def _xyzw(quat_wxyz: Any) -> list[float]:
    w, x, y, z = as_floats(quat_wxyz)
    return [x, y, z, w]


def encode_frame_transforms(
    t_ns: int, transforms: Sequence[tuple[str, str, Any, Any]]
) -> tuple[bytes, int]:
    """Encodes a ``foxglove.FrameTransforms`` message.

    Args:
        t_ns: timestamp, ns of simulation time.
        transforms: ``(parent, child, translation_m (3,), quat_wxyz (4,))`` each; the quaternion
            is in MuJoCo's w, x, y, z order and is written in Foxglove's x, y, z, w order.

    Returns:
        (JSON bytes, number of non-finite values written as ``null``).
    """
    sec, nsec = _stamp(t_ns)
    pieces = []
    numbers: list[float] = []
    for parent, child, translation_m, quat_wxyz in transforms:
        xyz = as_floats(translation_m)
        q = _xyzw(quat_wxyz)
        numbers += xyz
        numbers += q
        pieces.append(_TRANSFORM % (sec, nsec, json_string(parent), json_string(child), *xyz, *q))
    if math.isfinite(sum(numbers)):
        return ('{"transforms":[' + ",".join(pieces) + "]}").encode(), 0
    message = {
        "transforms": [
            {
                "timestamp": {"sec": sec, "nsec": nsec},
                "parent_frame_id": parent,
                "child_frame_id": child,
                "translation": dict(zip("xyz", as_floats(translation_m), strict=True)),
                "rotation": dict(zip("xyzw", _xyzw(quat_wxyz), strict=True)),
            }
            for parent, child, translation_m, quat_wxyz in transforms
        ]
    }
    return jsonsafe.dumps(message)


def encode_pose_in_frame(
    t_ns: int, frame_id: str, position_m: Any, quat_wxyz: Any
) -> tuple[bytes, int]:
    """Encodes a ``foxglove.PoseInFrame`` message.

    Args:
        t_ns: timestamp, ns of simulation time.
        frame_id: frame the pose is expressed in.
        position_m: (3,) position, m.
        quat_wxyz: (4,) orientation quaternion, w, x, y, z (MuJoCo's order).

    Returns:
        (JSON bytes, number of non-finite values written as ``null``).
    """
    sec, nsec = _stamp(t_ns)
    xyz = as_floats(position_m)
    q = _xyzw(quat_wxyz)
    if len(xyz) != 3:
        raise ValueError(f"position_m: expected 3 values, got {len(xyz)}")
    if math.isfinite(sum(xyz) + sum(q)):
        return (_POSE % (sec, nsec, json_string(frame_id), *xyz, *q)).encode(), 0
    message = {
        "timestamp": {"sec": sec, "nsec": nsec},
        "frame_id": frame_id,
        "pose": {
            "position": dict(zip("xyz", xyz, strict=True)),
            "orientation": dict(zip("xyzw", q, strict=True)),
        },
    }
    return jsonsafe.dumps(message)


def timestamp(t_ns: int) -> dict[str, int]:
    """Returns Foxglove's ``{"sec", "nsec"}`` time for ``t_ns`` nanoseconds."""
    sec, nsec = _stamp(t_ns)
    return {"sec": sec, "nsec": nsec}

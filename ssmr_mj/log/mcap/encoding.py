"""Fast, exact JSON encoders for the messages logged every control period.

Numbers are written by orjson: the shortest text that reads back to the same float64, bit
for bit (``repr``'s digits), at about 30 ns a number against about 500 ns for
``float.__repr__`` or ``%.9g``. So every channel is exact, the plotting channels included.
orjson writes a non-finite float as ``null`` without a word; the encoders here count the
``null`` they wrote (the messages hold numbers only, and their keys are checked not to
contain the word), so the log still records how many non-finite values it replaced
(``RunLogger.nonfinite_counts``, docs/logging.md).

Fixed-layout messages (``/tf``, ``/pose``) are a bytes template with one ``%b`` slot per
number, filled from one orjson call over all the numbers (:func:`number_texts`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np
import orjson

from ssmr_mj.log.mcap import jsonsafe

ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY
"""numpy arrays and scalars are serialised natively (C-contiguous float64 arrays directly)."""

_NS_PER_S = 1_000_000_000
_FLOAT64 = np.dtype(np.float64)
_NULL = b"null"


def as_floats(value: Any) -> list[float]:
    """Returns ``value`` (a number, sequence or array) as a flat list of Python floats."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.ndim == 1:
        return value.tolist()  # the common case, without the ~0.5 us of asarray and ravel
    return np.asarray(value, dtype=np.float64).ravel().tolist()


def number_texts(values: Any) -> tuple[list[bytes], int]:
    """Returns each number of ``values`` as its JSON text, and how many were non-finite.

    Args:
        values: a flat list of floats or a 1-D float64 array.

    Returns:
        (one ``bytes`` per number, shortest round-trip or ``null``; the count of ``null``).
    """
    text = orjson.dumps(values, option=ORJSON_OPTIONS)
    return text[1:-1].split(b","), text.count(_NULL)


@lru_cache(maxsize=256)
def json_string(text: str) -> str:
    """Returns ``text`` as a JSON string literal (cached: frame ids repeat every step)."""
    return json.dumps(text)


def _braces(text: str) -> str:
    """Returns ``text`` with its braces doubled (literal text of a :class:`NumberTemplate`)."""
    return text.replace("{", "{{").replace("}", "}}")


class FlatEncoder:
    """Encodes a fixed set of named numbers and fixed-length number arrays as a JSON object.

    Args:
        fields: ``(name, length)`` pairs in message order; length 0 means a scalar.
        exact: kept for callers: every number is exact (shortest round-trip) now.
    """

    def __init__(self, fields: Sequence[tuple[str, int]], *, exact: bool = True) -> None:
        del exact
        self.fields = tuple((str(name), int(length)) for name, length in fields)
        self._names = tuple(name for name, _ in self.fields)
        self._count = sum(max(1, length) for _, length in self.fields)
        # What a message of the right shape holds: commas between the fields and between the
        # numbers of each array, one "[" per array. A key with a comma, a bracket or "null"
        # would upset the counts: such fields always take the checked path.
        self._commas = len(self.fields) - 1 + sum(max(0, n - 1) for _, n in self.fields)
        self._brackets = sum(1 for _, n in self.fields if n > 0)
        self._fast = not any(
            c in json_string(name) for name, _ in self.fields for c in (",", "[", "null")
        )
        self.template = NumberTemplate(
            "{{"
            + ",".join(
                _braces(json_string(name)) + ":" + ("[" + ",".join(["{}"] * n) + "]" if n else "{}")
                for name, n in self.fields
            )
            + "}}"
        )
        """The same message as a :class:`NumberTemplate`: one slot per number, in field order
        (for a caller that formats the numbers of several messages in one call)."""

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
        if self._fast and len(values) == len(self._names):
            try:
                message = dict(zip(self._names, values, strict=True))
                data = orjson.dumps(message, option=ORJSON_OPTIONS)
            except orjson.JSONEncodeError:  # not C-contiguous, an odd type: the checked path
                pass
            else:
                if data.count(b",") == self._commas and data.count(b"[") == self._brackets:
                    return data, data.count(_NULL)
        return self._encode_checked(values)

    def _encode_checked(self, values: Sequence[Any]) -> tuple[bytes, int]:
        """Flattens every value, checks the sizes and encodes (any array-like, any shape)."""
        flat: list[float] = []
        for value in values:
            if isinstance(value, int | float):
                flat.append(float(value))
            else:
                flat += as_floats(value)
        if len(flat) != self._count or len(values) != len(self.fields):
            self._raise_shape(values)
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


class NumberTemplate:
    """A JSON message of fixed layout: literal text with ``{}`` where each number goes.

    Args:
        text: the message with one ``{}`` per number (``%`` is literal; no other braces
            need escaping: ``{{`` and ``}}`` are literal braces).
    """

    def __init__(self, text: str) -> None:
        parts = text.replace("%", "%%").split("{}")
        self.count = len(parts) - 1
        template = "%b".join(p.replace("{{", "{").replace("}}", "}") for p in parts)
        self._template = template.encode()

    def fill(self, numbers: Any) -> tuple[bytes, int]:
        """Returns the message with ``numbers`` (flat list or 1-D array) in its slots.

        Returns:
            (JSON bytes, how many of the numbers were non-finite, written as ``null``).
        """
        texts, bad = number_texts(numbers)
        if len(texts) != self.count:
            raise ValueError(f"expected {self.count} numbers, got {len(texts)}")
        return self._template % tuple(texts), bad

    def fill_texts(self, texts: Sequence[bytes]) -> bytes:
        """Returns the message with ready number texts (JSON numbers or ``null``) in its slots.

        Raises:
            ValueError: not :attr:`count` texts.
        """
        if len(texts) != self.count:
            raise ValueError(f"expected {self.count} numbers, got {len(texts)}")
        return self._template % tuple(texts)


def _stamp(t_ns: int) -> tuple[int, int]:
    return divmod(int(t_ns), _NS_PER_S)


def _xyzw(quat_wxyz: Any) -> list[float]:
    w, x, y, z = as_floats(quat_wxyz)
    return [x, y, z, w]


def _vector(names: str, values: list[float], what: str) -> dict[str, float]:
    if len(values) != len(names):
        raise ValueError(f"{what}: expected {len(names)} values, got {len(values)}")
    return dict(zip(names, values, strict=True))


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
    stamp = timestamp(t_ns)
    message = {
        "transforms": [
            {
                "timestamp": stamp,
                "parent_frame_id": parent,
                "child_frame_id": child,
                "translation": _vector("xyz", as_floats(translation_m), "translation_m"),
                "rotation": _vector("xyzw", _xyzw(quat_wxyz), "quat_wxyz"),
            }
            for parent, child, translation_m, quat_wxyz in transforms
        ]
    }
    return jsonsafe.dumps(message)


@lru_cache(maxsize=64)
def pose_template(frame_id: str) -> NumberTemplate:
    """The ``foxglove.PoseInFrame`` template of ``frame_id``: sec, nsec, x, y, z, qx, qy, qz, qw."""
    return _pose_template(frame_id)


@lru_cache(maxsize=64)
def _pose_template(frame_id: str) -> NumberTemplate:
    frame = _braces(json_string(frame_id))
    return NumberTemplate(
        '{{"timestamp":{{"sec":{},"nsec":{}}},"frame_id":' + frame + ',"pose":{{"position":'
        '{{"x":{},"y":{},"z":{}}},"orientation":{{"x":{},"y":{},"z":{},"w":{}}}}}}}'
    )


def _numbers(value: Any) -> list[float]:
    if type(value) is tuple or type(value) is list:
        return [float(v) for v in value]
    return as_floats(value)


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
    xyz = _numbers(position_m)
    w, x, y, z = _numbers(quat_wxyz)
    if len(xyz) != 3:
        raise ValueError(f"position_m: expected 3 values, got {len(xyz)}")
    sec, nsec = _stamp(t_ns)
    return _pose_template(frame_id).fill([sec, nsec, *xyz, x, y, z, w])


def timestamp(t_ns: int) -> dict[str, int]:
    """Returns Foxglove's ``{"sec", "nsec"}`` time for ``t_ns`` nanoseconds."""
    sec, nsec = _stamp(t_ns)
    return {"sec": sec, "nsec": nsec}

"""JSON that is always valid: non-finite floats become ``null`` and are counted.

Python's ``json`` writes ``NaN`` and ``Infinity``, which are not JSON; Foxglove and most parsers
reject such a message. orjson writes them as ``null`` without saying so. The fast path encodes
with orjson (numbers as the shortest text that reads back bit for bit) and, only when the
text holds ``null`` at all (a non-finite float, a ``None``, or the word in a string), walks the
object to replace and count the non-finite values, so clean data pays nothing for the check.
Anything orjson refuses (an integer beyond 64 bits, a lone surrogate, a non-string key) goes
through Python's ``json`` with the same rules.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import orjson

_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def _numpy_default(value: Any) -> Any:
    """Converts the numpy types ``json`` does not know (arrays, float32, int64...)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


# One encoder for the process: building a JSONEncoder per call costs about a microsecond.
_STRICT = json.JSONEncoder(separators=(",", ":"), allow_nan=False, default=_numpy_default)


def clean_nonfinite(value: Any) -> tuple[Any, int]:
    """Returns a copy of ``value`` with NaN and +-inf replaced by ``None``, and how many were.

    Args:
        value: nested dicts, lists, tuples, numpy arrays and scalars, numbers, strings.

    Returns:
        (cleaned copy made of plain Python types, number of non-finite values replaced).
    """
    if isinstance(value, float | np.floating):
        return (float(value), 0) if math.isfinite(value) else (None, 1)
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        count = 0
        for key, item in value.items():
            out[key], n = clean_nonfinite(item)
            count += n
        return out, count
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        items = []
        count = 0
        for item in value:
            cleaned, n = clean_nonfinite(item)
            items.append(cleaned)
            count += n
        return items, count
    if isinstance(value, np.generic):
        return value.item(), 0
    return value, 0


def dumps(value: Any) -> tuple[bytes, int]:
    """Encodes ``value`` as compact, valid JSON.

    Args:
        value: anything :func:`clean_nonfinite` accepts.

    Returns:
        (UTF-8 JSON bytes, number of non-finite values written as ``null``).
    """
    try:
        data = orjson.dumps(value, default=_numpy_default, option=_OPTIONS)
    except orjson.JSONEncodeError:
        return _dumps_json(value)
    if b"null" not in data:
        return data, 0
    cleaned, count = clean_nonfinite(value)
    if count == 0:
        return data, 0  # the null was a None or inside a string
    try:
        return orjson.dumps(cleaned, default=_numpy_default, option=_OPTIONS), count
    except orjson.JSONEncodeError:
        return _dumps_json(value)


def _dumps_json(value: Any) -> tuple[bytes, int]:
    """``dumps`` through Python's json, for what orjson refuses."""
    try:
        return _STRICT.encode(value).encode(), 0
    except ValueError:  # "Out of range float values are not JSON compliant"
        cleaned, count = clean_nonfinite(value)
        return _STRICT.encode(cleaned).encode(), count

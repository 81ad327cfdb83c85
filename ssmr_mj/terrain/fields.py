"""Field checks for the terrain dataclasses: bounds in ``dataclasses.field`` metadata.

Each scalar field of ``TerrainParams`` and of its features declares its type hint and its
bounds (``gt``, ``ge``, ``le``, ``choices``: the keys of ``scenario.tomlio``); ``check_fields``
converts and checks them all in ``__post_init__``, so every bad value is one ``ConfigError``
naming the field. Fields marked ``table=True`` (features: tables of their own) are skipped here.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

from ssmr_mj.errors import ConfigError
from ssmr_mj.scenario.tomlio import check_bounds, check_value, field_hints

_hints = functools.cache(field_hints)  # the hints of a class never change


def bounded(default: Any, **bounds: Any) -> Any:
    """Returns a dataclass field with ``default`` and tomlio bounds in its metadata."""
    return dataclasses.field(default=default, metadata=bounds)


def check_fields(obj: Any, where: str) -> None:
    """Converts and checks every bounded field of the frozen dataclass ``obj`` in place.

    Raises:
        ConfigError: ``<where>.<field>: <what is allowed>, got <value>``.
    """
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        if f.metadata.get("table"):
            continue
        name = f"{where}.{f.name}"
        value = check_value(getattr(obj, f.name), hints[f.name], name)
        check_bounds(value, f.metadata, name)
        object.__setattr__(obj, f.name, value)


def from_mapping(cls: type, data: Any, where: str) -> Any:
    """Returns ``data`` as a ``cls`` (an instance passes through), naming ``where`` on errors."""
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: must be a table, got {data!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; allowed: {', '.join(names)}")
    try:
        return cls(**data)
    except ConfigError as err:
        # Features name themselves ("patch.width_m"); say where in the terrain it was.
        prefix = cls.__name__.lower()
        message = str(err)
        if message.startswith(prefix + ".") and where != prefix:
            raise ConfigError(where + message[len(prefix) :]) from None
        raise

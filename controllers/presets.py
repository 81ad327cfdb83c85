"""Named gain presets: plain tables of numbers, registered per gains dataclass.

A gains dataclass with a ``preset: str`` field registers its tables here (the chassis ARC's
``paper`` and ``tuned`` are in ``chassis_arc.py``); its own code turns the selected table
into numbers. Tools list the names (``preset_names``), find which gains blocks of a
controller take a preset (``preset_blocks``) and read a table (``preset_values``) through the
functions below, never through the tables' module. A plug-in registers its own the same way.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from types import MappingProxyType

from ssmr_mj.errors import ConfigError

_TABLES: dict[type, Mapping[str, Mapping[str, float]]] = {}
"""Gains dataclass -> preset name -> field or parameter name -> value."""

_LABELS: dict[type, str] = {}
"""Gains dataclass -> the word its errors start with (e.g. "chassis")."""


def register_presets(
    gains_type: type, table: Mapping[str, Mapping[str, float]], label: str
) -> None:
    """Registers the named presets of ``gains_type`` (read-only copies of ``table``).

    Args:
        gains_type: a frozen dataclass with a str field ``preset`` whose default names one of
            the presets.
        table: preset name -> parameter name -> finite number.
        label: the block's word in error messages ("chassis preset 'x'; allowed: ...").

    Raises:
        ConfigError: ``gains_type`` has no ``preset`` field with a registered default, a value
            is not a finite number, or the type already has a different table.
    """
    where = f"presets of {gains_type.__name__}"
    fields = {f.name: f for f in dataclasses.fields(gains_type)} if _is_gains(gains_type) else {}
    if "preset" not in fields:
        raise ConfigError(f"{where}: need a frozen dataclass with a 'preset' field")
    frozen = MappingProxyType({name: MappingProxyType(dict(row)) for name, row in table.items()})
    if fields["preset"].default not in frozen:
        default = fields["preset"].default
        raise ConfigError(f"{where}: default preset {default!r} is not in the table")
    for name, row in frozen.items():
        for key, value in row.items():
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ConfigError(f"{where}: {name}.{key} must be a finite number, got {value!r}")
    old = _TABLES.get(gains_type)
    if old is not None and old != frozen:
        raise ConfigError(f"{where}: registered twice with different tables")
    _TABLES[gains_type] = frozen
    _LABELS[gains_type] = label


def preset_names(gains_type: type) -> tuple[str, ...]:
    """Returns the preset names of ``gains_type`` in registration order (() if it has none)."""
    return tuple(_TABLES.get(gains_type, ()))


def default_preset(gains_type: type) -> str:
    """Returns the preset ``gains_type`` selects by default (its ``preset`` field's default).

    Raises:
        ConfigError: ``gains_type`` has no registered presets.
    """
    _table(gains_type)
    return next(f.default for f in dataclasses.fields(gains_type) if f.name == "preset")


def preset_values(gains_type: type, preset: str) -> Mapping[str, float]:
    """Returns the table of the preset ``preset`` of ``gains_type`` (read-only).

    Raises:
        ConfigError: ``gains_type`` has no registered presets, or no preset ``preset`` (the
            message lists the allowed ones).
    """
    table = _table(gains_type)
    if preset not in table:
        label = _LABELS[gains_type]
        raise ConfigError(f"{label} preset {preset!r}; allowed: {', '.join(table)}")
    return table[preset]


def preset_blocks(gains_type: type | None) -> dict[str, tuple[str, ...]]:
    """Returns the gains blocks of ``gains_type`` that select a preset, with the preset names.

    A block is named by its field path from ``gains_type`` ("" for ``gains_type`` itself,
    "chassis" for its field ``chassis``, "a.b" deeper), e.g. ``{"chassis": ("paper", "tuned")}``
    for the controllers with a chassis ARC; {} for None or a type without any.
    """
    if gains_type is None or not _is_gains(gains_type):
        return {}
    out: dict[str, tuple[str, ...]] = {}
    if gains_type in _TABLES:
        out[""] = preset_names(gains_type)
    hints = typing.get_type_hints(gains_type)
    for field in dataclasses.fields(gains_type):
        hint = hints.get(field.name)
        if isinstance(hint, type) and _is_gains(hint):
            for path, names in preset_blocks(hint).items():
                out[f"{field.name}.{path}" if path else field.name] = names
    return out


def _table(gains_type: type) -> Mapping[str, Mapping[str, float]]:
    table = _TABLES.get(gains_type)
    if table is None:
        raise ConfigError(f"{gains_type.__name__}: no registered gain presets")
    return table


def _is_gains(cls: type) -> bool:
    return isinstance(cls, type) and dataclasses.is_dataclass(cls)

"""Strict TOML tables: plain values checked against dataclass fields, and TOML out.

Scenario and batch files are parsed with ``tomllib`` into plain dicts; ``build_dataclass``
turns a table into a frozen dataclass, checking every key against the dataclass's fields, every
value against the field's type hint and against the field's ``metadata`` bounds:

| metadata key | meaning                                   |
|--------------|-------------------------------------------|
| ``ge``/``gt`` | lower bound (inclusive / exclusive)      |
| ``le``/``lt`` | upper bound (inclusive / exclusive)      |
| ``choices``   | tuple of allowed values                  |
| ``max_len``   | longest string (characters)              |
| ``pattern``   | regular expression a string must match whole |

Every failure is one ``ConfigError`` line: ``<where>: <what is allowed>, got <value>``, where
``where`` is the key path (``events[2].t_s``). ``dumps`` writes nested dicts back as TOML
(``tomli_w``) that ``tomllib`` reads to the same dicts (floats via ``repr``, so bit-exact).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import types
import typing
from collections.abc import Mapping
from typing import Any

import tomli_w

from ssmr_mj.errors import ConfigError

_REPR_LIMIT = 60
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")

MAX_DEPTH = 16
"""Deepest nesting of tables and arrays (and parts of a key path) a file may have."""

MAX_STRING_LENGTH = 4096
"""Longest string value any field takes unless its metadata says less."""


def check_depth(data: Any, where: str, limit: int = MAX_DEPTH) -> Any:
    """Returns ``data`` if its tables and arrays nest at most ``limit`` deep.

    Iterative, so a hostile file cannot reach Python's recursion limit here or later.

    Raises:
        ConfigError: one line naming ``where`` and the limit.
    """
    todo = [(data, 1)]
    while todo:
        node, depth = todo.pop()
        children = node.values() if isinstance(node, Mapping) else node
        if isinstance(node, Mapping | list | tuple):
            if depth > limit:
                raise ConfigError(f"{where}: nested more than {limit} tables or arrays deep")
            todo.extend((child, depth + 1) for child in children)
    return data


def short_repr(value: object) -> str:
    """Returns ``repr(value)`` cut to a readable length for one-line errors."""
    text = repr(value)
    return text if len(text) <= _REPR_LIMIT else text[: _REPR_LIMIT - 3] + "..."


def key_text(key: object) -> str:
    """Returns a key for a key path in a message: bare if it can be, else quoted and escaped."""
    text = str(key)
    return text if _BARE_KEY.fullmatch(text) else json.dumps(text)


def one_line(message: str) -> str:
    """Returns ``message`` with any line breaks folded into spaces."""
    return " ".join(message.split("\n")).replace("\r", " ")


def describe(hint: Any) -> str:
    """Returns a short human description of a type hint ("a number", "a list of 2 numbers")."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return "any value"
    if origin in (typing.Union, types.UnionType):
        arms = [describe(a) for a in args if a is not type(None)]
        return " or ".join(arms)
    if hint is float:
        return "a finite number"
    if hint is int:
        return "an integer"
    if hint is bool:
        return "true or false"
    if hint is str:
        return "a string"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}"
        if args and all(a is args[0] for a in args):
            return f"a list of {len(args)} {_plural(args[0])}"
        return f"a list of {len(args)} values"
    if origin is dict or hint is dict:
        return "a table"
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return "a table"
    return str(hint)


def _plural(hint: Any) -> str:
    if hint is float:
        return "numbers"
    if hint is int:
        return "integers"
    if hint is str:
        return "strings"
    return describe(hint).removeprefix("a ").removeprefix("an ") + "s"


def _fail(where: str, hint: Any, value: object) -> ConfigError:
    return ConfigError(f"{where}: must be {describe(hint)}, got {short_repr(value)}")


def check_value(value: Any, hint: Any, where: str) -> Any:
    """Returns ``value`` converted to ``hint`` (ints to floats, lists to tuples), or raises.

    Args:
        value: a plain value as ``tomllib`` gives it.
        hint: the field's resolved type hint.
        where: key path for the error message.

    Raises:
        ConfigError: one line naming ``where``, what is allowed and what was given.
    """
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for arm in args:
            if arm is type(None):
                continue
            try:
                return check_value(value, arm, where)
            except ConfigError:
                continue
        raise _fail(where, hint, value)
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise _fail(where, hint, value)
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise _fail(where, hint, value)
    if hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            try:
                number = float(value)
            except OverflowError:
                raise _fail(where, hint, value) from None
            if math.isfinite(number):
                return number
        raise _fail(where, hint, value)
    if hint is str:
        if isinstance(value, str):
            if len(value) > MAX_STRING_LENGTH:
                raise ConfigError(
                    f"{where}: at most {MAX_STRING_LENGTH} characters, got {len(value)}"
                )
            return value
        raise _fail(where, hint, value)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise _fail(where, hint, value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(check_value(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise _fail(where, hint, value)
        return tuple(
            check_value(v, a, f"{where}[{i}]")
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin is dict or hint is dict:
        if not isinstance(value, Mapping):
            raise _fail(where, hint, value)
        return dict(value)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return build_dataclass(hint, value, where)
    raise ConfigError(f"{where}: unsupported field type {hint!r}")  # a bug, not bad input


def _bounds_text(meta: Mapping[str, Any]) -> str:
    low = ("[", meta["ge"]) if "ge" in meta else ("(", meta["gt"]) if "gt" in meta else None
    high = ("]", meta["le"]) if "le" in meta else (")", meta["lt"]) if "lt" in meta else None
    if low and high:
        return f"in {low[0]}{low[1]:g}, {high[1]:g}{high[0]}"
    if low:
        return f"{'>=' if low[0] == '[' else '>'} {low[1]:g}"
    if high:
        return f"{'<=' if high[0] == ']' else '<'} {high[1]:g}"
    return ""


def check_bounds(value: Any, meta: Mapping[str, Any], where: str) -> None:
    """Checks ``value`` (a number, a string or a tuple of them) against field metadata.

    Raises:
        ConfigError: naming ``where`` and what is allowed.
    """
    if value is None:
        return
    if isinstance(value, tuple):
        for i, item in enumerate(value):
            check_bounds(item, meta, f"{where}[{i}]")
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        allowed = ", ".join(str(c) for c in choices)
        raise ConfigError(f"{where}: must be one of {allowed}, got {short_repr(value)}")
    if isinstance(value, str):
        limit = meta.get("max_len", MAX_STRING_LENGTH)
        if len(value) > limit:
            raise ConfigError(f"{where}: at most {limit} characters, got {len(value)}")
        pattern = meta.get("pattern")
        if pattern is not None and not re.fullmatch(pattern, value):
            raise ConfigError(
                f"{where}: must match {pattern} (letters, digits, . _ + -), got {short_repr(value)}"
            )
    if isinstance(value, int | float) and not isinstance(value, bool):
        ok = (
            ("ge" not in meta or value >= meta["ge"])
            and ("gt" not in meta or value > meta["gt"])
            and ("le" not in meta or value <= meta["le"])
            and ("lt" not in meta or value < meta["lt"])
        )
        if not ok:
            raise ConfigError(f"{where}: must be {_bounds_text(meta)}, got {value:g}")


def field_hints(cls: type) -> dict[str, Any]:
    """Returns the resolved type hints of a dataclass's init fields."""
    return dict(_field_hints(cls))


@functools.cache
def _field_hints(cls: type) -> dict[str, Any]:
    # Resolving the hints evaluates every annotation string: ~0.25 ms a class, paid five
    # times a scenario, which made up half of expanding a batch of many runs.
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}


def build_dataclass(cls: type, data: Any, where: str, *, skip: tuple[str, ...] = ()) -> Any:
    """Builds the frozen dataclass ``cls`` from a plain table, checking every key and value.

    Args:
        cls: a dataclass whose fields may carry bounds in ``metadata`` (module docstring).
        data: the table (a mapping).
        where: key path of the table ("" for the top level).
        skip: keys of ``data`` the caller handles itself (not passed to ``cls``).

    Raises:
        ConfigError: an unknown key (the message lists the allowed ones), a wrong type, an
            out-of-range value, or what the dataclass's ``__post_init__`` rejects.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or 'file'}: must be a table, got {short_repr(data)}")
    prefix = f"{where}." if where else ""
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = field_hints(cls)
    unknown = sorted(key_text(k) for k in set(data) - set(fields) - set(skip))
    if unknown:
        allowed = ", ".join(n for n in fields if n not in skip)
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown key; allowed in {where or 'the top level'}: {allowed}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        if name in skip:
            continue
        converted = check_value(value, hints[name], f"{prefix}{name}")
        check_bounds(converted, fields[name].metadata, f"{prefix}{name}")
        kwargs[name] = converted
    try:
        return cls(**kwargs)
    except ConfigError as error:
        message = str(error)
        if where and not message.startswith(where):
            raise ConfigError(f"{prefix}{message}") from None
        raise


def to_plain(value: Any) -> Any:
    """Returns dataclasses as dicts and tuples as lists, dropping None (TOML has no null)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in dataclasses.fields(value):
            item = getattr(value, f.name)
            if f.init and item is not None:
                out[f.name] = to_plain(item)
        return out
    if isinstance(value, Mapping):
        return {str(k): to_plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, tuple | list):
        return [to_plain(v) for v in value]
    return value


# --------------------------------------------------------------------------------------------
# writer
# --------------------------------------------------------------------------------------------
def dumps(data: Mapping[str, Any]) -> str:
    """Returns ``data`` (nested dicts of TOML values) as TOML text, written by ``tomli_w``.

    Dataclasses become tables and tuples arrays (``to_plain``), None values are left out
    (TOML has no null). ``tomli_w`` writes floats with ``repr``, so ``tomllib`` reads them
    back bit-exact.

    Raises:
        ConfigError: a value TOML cannot hold (None inside an array, an object).
    """
    try:
        return tomli_w.dumps(to_plain(data))
    except (TypeError, ValueError) as error:
        raise ConfigError(f"cannot write as TOML: {one_line(str(error))}") from None

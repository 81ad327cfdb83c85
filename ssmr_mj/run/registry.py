"""Controllers by name: the built-ins, third-party plug-ins, and allowed ``module:Class`` paths.

- Built-ins: ``kinematic_pid``, ``dynamic_arc``, ``coordinated_arc`` (lazy ``module:Class``).
- Plug-ins: entry points in the group ``ssmr_mj.controllers`` (``importlib.metadata``), e.g.
  in a plug-in's pyproject.toml::

      [project.entry-points."ssmr_mj.controllers"]
      my_ctrl = "my_pkg.ctrl:MyController"

  Set the environment variable ``SSMR_MJ_DISABLE_PLUGINS=1`` to ignore them.
- A ``module:Class`` path only after ``allow_import`` named it: the person at the command line
  (``ssmr --import-controller module:Class``) or a Python caller, never a data file. Names in
  scenario, batch and log files come here as plain strings, so a file that names
  ``os:system`` or a module on ``PYTHONPATH`` imports nothing: it gets "unknown controller".

A name defined twice (two plug-ins, or a plug-in shadowing a built-in) raises ``ConfigError``.
Every class is checked against the declared ``Controller`` interface when it is loaded (name,
description, gains_type), and every instance ``create_controller`` builds against its
``gains_type``; what is missing comes back as one ``ConfigError`` line naming it. With a
``gains_type`` (a frozen dataclass) ``create_controller`` builds the gains from a plain dict
(nested dicts for nested dataclasses) and passes them positionally; ``gain_presets`` tells
which of its gains blocks select a registered preset (``ssmr_mj.controllers.presets``).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata
import os
import sys
import typing
from dataclasses import dataclass
from typing import Any

from ssmr_mj.controllers.presets import preset_blocks
from ssmr_mj.errors import ConfigError
from ssmr_mj.task.controller import Controller, gains_problem, interface_problems

ENTRY_POINT_GROUP = "ssmr_mj.controllers"
"""Entry-point group third-party controllers register in."""

DISABLE_PLUGINS_ENV = "SSMR_MJ_DISABLE_PLUGINS"
"""Environment variable that, set to 1, hides third-party controllers."""

BUILTINS = {
    "kinematic_pid": "ssmr_mj.controllers.kinematic_pid:KinematicPid",
    "dynamic_arc": "ssmr_mj.controllers.dynamic_arc:DynamicArc",
    "coordinated_arc": "ssmr_mj.controllers.coordinated_arc:CoordinatedArc",
}
"""Built-in controllers: name -> ``module:Class``."""

_allowed_imports: dict[str, type[Controller]] = {}
"""``module:Class`` paths this process was told to import, with their classes."""


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller.

    Attributes:
        name: registry name.
        target: ``module:Class``.
        source: "builtin" or the distribution that provides the entry point.
    """

    name: str
    target: str
    source: str

    def load(self) -> type[Controller]:
        """Imports and returns the controller class."""
        return _import_target(self.target)


def _import_target(target: str) -> type[Controller]:
    module_name, _, attr = target.partition(":")
    if not module_name or not attr:
        raise ConfigError(f"controller {target!r}: expected 'module:Class'")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as error:
        raise ConfigError(f"controller {target!r}: cannot import ({error})") from None
    if not (isinstance(obj, type) and issubclass(obj, Controller)):
        raise ConfigError(
            f"controller {target!r}: not a subclass of ssmr_mj.task.controller.Controller"
        )
    problems = interface_problems(obj)
    if problems:
        raise ConfigError(
            f"controller {target!r}: missing or wrong {', '.join(problems)} "
            "(see ssmr_mj.task.controller.Controller)"
        )
    return obj


def allow_import(target: str) -> type[Controller]:
    """Imports the controller class at ``target`` and lets names resolve to it from now on.

    This is the only way a ``module:Class`` path gets imported; call it only with a path the
    user chose (``ssmr --import-controller``), never with one read from a file.

    Raises:
        ConfigError: not ``module:Class``, not importable, or not a ``Controller``.
    """
    if target not in _allowed_imports:
        _allowed_imports[target] = _import_target(target)
    return _allowed_imports[target]


def allowed_imports() -> tuple[str, ...]:
    """Returns the ``module:Class`` paths ``allow_import`` accepted (for batch workers)."""
    return tuple(_allowed_imports)


@functools.lru_cache(maxsize=8)
def _entry_points(search_path: tuple[str, ...]) -> tuple[importlib.metadata.EntryPoint, ...]:
    """The plug-in entry points visible on ``search_path`` (``sys.path``), read once per path.

    Reading the installed metadata costs ~5 ms, and a batch resolves a name for every run.
    """
    del search_path  # only the cache key: a changed sys.path is read again
    return tuple(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))


def available_controllers() -> dict[str, ControllerEntry]:
    """Returns every registered controller by name (built-ins first, then plug-ins).

    Raises:
        ConfigError: two different definitions of one name.
    """
    entries = {name: ControllerEntry(name, target, "builtin") for name, target in BUILTINS.items()}
    if os.environ.get(DISABLE_PLUGINS_ENV, "") in ("", "0"):
        for ep in _entry_points(tuple(sys.path)):
            dist = getattr(ep, "dist", None)
            source = f"{dist.name} {dist.version}" if dist is not None else "entry point"
            old = entries.get(ep.name)
            if old is not None:
                if old.target == ep.value:  # the same distribution seen twice on sys.path
                    continue
                raise ConfigError(
                    f"controller name {ep.name!r} defined twice: {old.target} ({old.source}) "
                    f"and {ep.value} ({source})"
                )
            entries[ep.name] = ControllerEntry(ep.name, ep.value, source)
    return entries


def get_controller_class(name: str) -> type[Controller]:
    """Returns the controller class registered as ``name`` (or an allowed ``module:Class``).

    Raises:
        ConfigError: unknown name (the message lists the available ones), a ``module:Class``
            path that ``allow_import`` was not given, or an import failure.
    """
    if name in _allowed_imports:
        return _allowed_imports[name]
    entries = available_controllers()
    if name in entries:
        return entries[name].load()
    shown = name if len(name) <= 80 else name[:77] + "..."
    if ":" in name:
        raise ConfigError(
            f"controller {shown!r} is not registered; a module:Class path is imported only "
            f"when given on the command line: ssmr --import-controller {shown} ..."
        )
    raise ConfigError(
        f"unknown controller {shown!r}; available: {', '.join(entries)} "
        "(or a module:Class path given with ssmr --import-controller)"
    )


def gains_from_dict(gains_type: type, values: dict[str, Any] | None, where: str = "gains") -> Any:
    """Builds the frozen gains dataclass ``gains_type`` from plain values.

    Nested dataclass fields take nested dicts; lists become tuples.

    Raises:
        ConfigError: unknown field (the message lists the allowed ones) or a bad value.
    """
    values = dict(values or {})
    fields = {f.name: f for f in dataclasses.fields(gains_type) if f.init}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; allowed: {sorted(fields)}")
    hints = typing.get_type_hints(gains_type)
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        hint = hints.get(key)
        if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, dict):
            kwargs[key] = gains_from_dict(hint, value, f"{where}.{key}")
        elif isinstance(value, list):
            kwargs[key] = tuple(value)
        else:
            kwargs[key] = value
    try:
        return gains_type(**kwargs)
    except (TypeError, ValueError) as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"{where}: {error}") from None


def create_controller(name: str, gains: dict[str, Any] | None = None) -> Controller:
    """Returns a new controller by registry name (or ``module:Class``) with ``gains``.

    Args:
        name: a name of ``available_controllers()`` or ``module:Class``.
        gains: field values of the controller's ``gains_type`` (nested dicts for nested
            blocks); for a class without ``gains_type``, keyword arguments of its constructor.
    """
    cls = get_controller_class(name)
    if cls.gains_type is not None:
        values = gains_from_dict(cls.gains_type, gains, f"{name} gains")
        controller = cls(values)  # type: ignore[call-arg]
    else:
        try:
            controller = cls(**(gains or {}))
        except TypeError as error:
            raise ConfigError(f"{name} gains: {error}") from None
    problem = gains_problem(controller)
    if problem is not None:
        raise ConfigError(f"controller {name!r}: {problem}")
    return controller


def gain_presets(name: str) -> dict[str, tuple[str, ...]]:
    """Returns the gains blocks of controller ``name`` that select a named preset.

    E.g. ``{"chassis": ("paper", "tuned")}`` for ``dynamic_arc`` and ``coordinated_arc`` (set
    as ``gains.chassis.preset``), {} for ``kinematic_pid`` or a class without ``gains_type``.

    Raises:
        ConfigError: as ``get_controller_class``.
    """
    return preset_blocks(get_controller_class(name).gains_type)

"""MCAP run logs: writing (crash-safe, CRC-checked), reading into numpy, recovering killed runs.

See ``docs/logging.md`` for the topics, schemas, units and metadata.

The names below are imported on first use (PEP 562), so a reader (``ssmr replay``,
``ssmr inspect``) that imports ``ssmr_mj.log.mcap.reader`` does not pay for the writer, which
imports MuJoCo.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

_NAMES = {
    "CorruptLogError": "errors",
    "LogFileError": "errors",
    "TruncatedLogWarning": "errors",
    "LogFile": "reader",
    "TopicStats": "reader",
    "open_log": "reader",
    "RecoveryReport": "recover",
    "recover_log": "recover",
    "LogLevel": "writer",
    "RunLogger": "writer",
    "Transform": "writer",
    "diverged_status": "writer",
    "environment_metadata": "writer",
    "run_metadata": "writer",
    "to_ns": "writer",
    "yaw_quat_wxyz": "writer",
}
"""Public name -> the submodule that defines it."""

__all__ = sorted([*_NAMES, "recover"])


def __getattr__(name: str) -> Any:
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'ssmr_mj.log.mcap' has no attribute {name!r}")
    return getattr(importlib.import_module(f"ssmr_mj.log.mcap.{module}"), name)


class _Package(types.ModuleType):
    """This package, whose ``recover`` stays the function of its submodule ``recover``."""

    @property
    def recover(self) -> Any:
        """``ssmr_mj.log.mcap.recover.recover``, imported on first use."""
        return importlib.import_module(f"{__name__}.recover").recover

    @recover.setter
    def recover(self, value: Any) -> None:
        # Importing the submodule sets the package's attribute of the same name to it; the
        # function keeps the name (as when this package imported everything up front).
        del value


sys.modules[__name__].__class__ = _Package

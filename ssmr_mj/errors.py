"""The project's exceptions: each one says where the problem was found."""

from __future__ import annotations


class SsmrError(Exception):
    """Base class: the CLI prints these as one line and exits non-zero."""


class ConfigError(SsmrError, ValueError):
    """A parameter, scenario or command-line value is out of what is allowed."""


class PhysicsError(SsmrError, RuntimeError):
    """The simulation diverged (non-finite state or a MuJoCo warning).

    Attributes:
        time_s: simulation time at which it was detected, s.
        cause: short name of what went wrong.
    """

    def __init__(self, time_s: float, cause: str) -> None:
        super().__init__(f"simulation diverged at t = {time_s:.4f} s: {cause}")
        self.time_s = time_s
        self.cause = cause

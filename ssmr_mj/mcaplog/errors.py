"""What the MCAP log code raises or warns about."""

from __future__ import annotations

from ssmr_mj.errors import SsmrError


class LogFileError(SsmrError, OSError):
    """A log file is missing, unreadable, not MCAP, or lacks what was asked for (topic, field)."""


class TruncatedLogWarning(UserWarning):
    """The log ends mid-record (the run was killed): only its complete chunks are read."""

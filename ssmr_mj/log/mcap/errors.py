"""What the MCAP log code raises or warns about."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from ssmr_mj.errors import SsmrError


class LogFileError(SsmrError, OSError):
    """A log file is missing, unreadable, not MCAP, or lacks what was asked for (topic, field)."""


class CorruptLogError(LogFileError):
    """A log's bytes are damaged (a failed CRC, a record that does not parse).

    The message names the file and the damage and points at ``ssmr recover``, which keeps
    every intact chunk.

    Attributes:
        path: the file.
        problem: what is wrong, e.g. ``chunk at offset 1234 fails its CRC``.
        offset: where, in bytes from the start of the file (-1 if unknown).
    """

    def __init__(self, path: str | os.PathLike[str], problem: str, offset: int = -1) -> None:
        self.path = os.fspath(path)
        self.problem = problem
        self.offset = offset
        super().__init__(
            f"{self.path}: {problem}; the log is damaged, "
            f"`ssmr recover {self.path} FIXED.mcap` saves its intact chunks"
        )

    def __reduce__(self) -> tuple[type, tuple[str, str, int]]:
        # OSError's default pickling passes the message as errno: keep our three fields.
        return type(self), (self.path, self.problem, self.offset)


class TruncatedLogWarning(UserWarning):
    """The log ends mid-record (the run was killed): only its complete chunks are read."""


def _foreign_errors() -> tuple[type[BaseException], ...]:
    """What decoding damaged bytes can raise inside mcap, zstandard, json, struct, numpy."""
    import struct

    from mcap.exceptions import McapError

    found: list[type[BaseException]] = [
        McapError,
        struct.error,
        ValueError,  # UnicodeDecodeError, json.JSONDecodeError, binascii.Error, CRC errors
        EOFError,
        KeyError,
        IndexError,
        TypeError,
        AttributeError,
        OverflowError,
        MemoryError,
        RecursionError,
    ]
    try:
        from zstandard import ZstdError

        found.append(ZstdError)
    except ImportError:  # pragma: no cover - mcap needs zstandard to read our files
        pass
    return tuple(found)


@contextmanager
def decoding(path: str | os.PathLike[str]) -> Iterator[None]:
    """Turns any exception from decoding a log's bytes into one :class:`CorruptLogError`.

    The boundary every reader wraps its decoding in: project errors pass through unchanged,
    anything a damaged file can make a library raise becomes one line naming the file.
    """
    try:
        yield
    except SsmrError:
        raise
    except _foreign_errors() as error:
        text = " ".join(str(error).split())[:120]
        raise CorruptLogError(
            path, f"cannot be decoded ({type(error).__name__}: {text})".replace(": )", ")")
        ) from None

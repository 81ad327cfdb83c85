"""Reading everything that survives in an MCAP file, up to where a crash tore it.

A killed writer leaves no summary or footer, so ``mcap.reader.make_reader`` (which starts from
the footer) fails at once. Reading front to back with ``mcap.stream_reader.StreamReader`` --
what ``NonSeekingReader(f).iter_messages(log_time_order=False)`` does, but also yielding the
metadata and attachment records -- gives every complete chunk and then raises at the torn
one (a short read, a bad zstd frame or a CRC mismatch); :class:`IntactRecords` stops there.
``log_time_order=True`` would sort, hence hold everything until the end, which never comes.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Footer, McapRecord
from mcap.stream_reader import StreamReader

from ssmr_mj.mcaplog.errors import LogFileError

try:
    from zstandard import ZstdError
except ImportError:  # pragma: no cover - mcap needs zstandard to read our files anyway
    ZstdError = ValueError  # type: ignore[misc,assignment]

MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts and (when closed properly) ends with."""

# What a torn or corrupt tail raises inside StreamReader: short reads (EndOfFile is a
# McapError), garbage lengths (struct.error), bad zstd frames, CRC mismatches (ValueError),
# garbage strings (UnicodeDecodeError is a ValueError).
TORN_ERRORS = (McapError, struct.error, ZstdError, ValueError, EOFError)


def check_mcap(path: str | os.PathLike[str]) -> bool:
    """Checks that ``path`` is an MCAP file; returns whether it ends with the closing magic.

    Raises:
        LogFileError: missing, a folder, unreadable, or not starting with the MCAP magic.
    """
    path = Path(path)
    if not path.exists():
        raise LogFileError(f"{path}: no such file")
    if path.is_dir():
        raise LogFileError(f"{path}: is a folder, not an MCAP file")
    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
            size = f.seek(0, os.SEEK_END)
            f.seek(max(0, size - len(MAGIC)))
            tail = f.read(len(MAGIC))
    except OSError as error:
        raise LogFileError(f"{path}: cannot read: {error.strerror}") from None
    if head != MAGIC:
        what = "empty" if size == 0 else "does not start with the MCAP magic"
        raise LogFileError(f"{path}: not an MCAP file ({what})")
    return size >= 2 * len(MAGIC) and tail == MAGIC


class IntactRecords:
    """Iterates the records of an MCAP file front to back, stopping cleanly at a torn end.

    Chunks are opened and their schemas, channels and messages yielded in file order (chunks
    are CRC-checked, so a torn chunk yields nothing). After the iteration, :attr:`complete`
    says whether the footer was reached and :attr:`stop_reason` why it stopped early.

    Args:
        path: the MCAP file (checked with :func:`check_mcap` first).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        check_mcap(self.path)
        self.complete = False
        self.stop_reason = ""

    def __iter__(self) -> Iterator[McapRecord]:
        with open(self.path, "rb") as f:
            records = StreamReader(f, validate_crcs=True).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    return
                except TORN_ERRORS as error:
                    self.stop_reason = f"{type(error).__name__}: {error}".rstrip(": ")
                    return
                if isinstance(record, Footer):
                    self.complete = True
                yield record

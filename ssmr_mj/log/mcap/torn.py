"""Reading everything that survives in an MCAP file, up to where a crash tore it.

A killed writer leaves no summary or footer, so ``mcap.reader.make_reader`` (which starts from
the footer) fails at once. :class:`IntactRecords` reads front to back instead
(:func:`ssmr_mj.log.mcap.scan.walk`: lengths bounded by the file, chunks CRC-checked) and stops
cleanly where the file ends mid-record. Damage is not a tear: a chunk that fails its CRC, or
a record that does not parse, raises :class:`~ssmr_mj.log.mcap.errors.CorruptLogError`, unless
``salvage`` (what ``ssmr recover`` uses), which skips it, resumes at the next record that
verifies and counts what it skipped.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Footer, McapRecord

from ssmr_mj.log.mcap.errors import CorruptLogError, LogFileError
from ssmr_mj.log.mcap.files import open_for_reading
from ssmr_mj.log.mcap.scan import MAGIC, Damage, Source, WalkReport, walk

try:
    from zstandard import ZstdError
except ImportError:  # pragma: no cover - mcap needs zstandard to read our files anyway
    ZstdError = ValueError  # type: ignore[misc,assignment]

__all__ = ["MAGIC", "TORN_ERRORS", "IntactRecords", "check_mcap"]

TORN_ERRORS = (McapError, struct.error, ZstdError, ValueError, EOFError)
"""What mcap raises on a torn or damaged file (short reads, garbage lengths, bad zstd)."""


def check_mcap(path: str | os.PathLike[str]) -> bool:
    """Checks that ``path`` is an MCAP file; returns whether it ends with the closing magic.

    Raises:
        LogFileError: missing, not a regular file (folder, FIFO, device), empty, too large,
            unreadable, or not starting with the MCAP magic.
    """
    path = Path(path)
    handle, size = open_for_reading(path)
    with handle:
        head = handle.read(len(MAGIC))
        handle.seek(max(0, size - len(MAGIC)))
        tail = handle.read(len(MAGIC))
    if head != MAGIC:
        raise LogFileError(f"{path}: not an MCAP file (does not start with the MCAP magic)")
    return size >= 2 * len(MAGIC) and tail == MAGIC


class IntactRecords:
    """Iterates the records of an MCAP file front to back, stopping cleanly at a torn end.

    Chunks are opened and their schemas, channels and messages yielded in file order (a chunk
    is yielded whole or not at all). After the iteration, :attr:`complete` says whether the
    footer was reached, :attr:`stop_reason` why it stopped early and :attr:`report` what was
    found and skipped.

    Args:
        path: the MCAP file (checked with :func:`check_mcap` first).
        salvage: skip damaged records (counted in ``report``) instead of raising.

    Raises:
        CorruptLogError: while iterating, a damaged record (not with ``salvage``).
    """

    def __init__(self, path: str | os.PathLike[str], *, salvage: bool = False) -> None:
        self.path = Path(path)
        check_mcap(self.path)
        self.salvage = salvage
        self.complete = False
        self.stop_reason = ""
        self.report = WalkReport()

    def __iter__(self) -> Iterator[McapRecord]:
        return self.records()

    def records(self, *, chunks: bool = True) -> Iterator[McapRecord]:
        """Yields the records (``chunks=False``: skips the chunks, for the summary only)."""
        self.report = WalkReport()
        handle, size = open_for_reading(self.path)
        with handle:
            src = Source(handle, size)
            if src.read(0, len(MAGIC)) != MAGIC:  # replaced since it was checked
                raise LogFileError(f"{self.path}: not an MCAP file")
            try:
                for record in walk(src, self.report, salvage=self.salvage, chunks=chunks):
                    if isinstance(record, Footer):
                        self.complete = True
                    yield record
            except Damage as damage:
                raise CorruptLogError(self.path, damage.problem, damage.offset) from None
        self.stop_reason = self.report.stop_reason

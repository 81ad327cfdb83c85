"""Checking a log's bytes before it is read: every reader calls :func:`verify_log` first.

A closed file (ending with the magic) is checked through its CRCs without decompressing
anything: the footer, the summary CRC and the data-section CRC that ``RunLogger`` writes,
which together cover every byte. A file written before data-section CRCs is checked chunk by
chunk instead. If a CRC fails, the file is walked to name the damaged record ("chunk at offset
N fails its CRC"). A file that does not end with the magic (a killed run) is walked up to its
torn end; damage before that end is an error, the tear itself is not.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ssmr_mj.log.mcap.errors import CorruptLogError, LogFileError
from ssmr_mj.log.mcap.files import open_for_reading
from ssmr_mj.log.mcap.scan import MAGIC, Damage, Source, WalkReport, check_closed, walk


@dataclass(frozen=True)
class Integrity:
    """The outcome of :func:`verify_log`.

    Attributes:
        complete: the file is closed and every CRC passed.
        indexed: complete with a summary (chunk indexes, statistics): read it through its
            index; otherwise front to back.
        stop_reason: for a file that is not indexed, why (where a torn file ends early).
    """

    complete: bool
    indexed: bool
    stop_reason: str = ""


def _walk_all(src: Source) -> WalkReport:
    """Walks every record (chunks CRC-checked); raises :class:`Damage` at the first damage."""
    report = WalkReport()
    for _ in walk(src, report):
        pass
    return report


def _locate(src: Source, fallback: Damage) -> Damage:
    """Returns the first damaged record of a closed file whose CRC failed."""
    try:
        report = _walk_all(src)
    except Damage as damage:
        return damage
    if not report.complete:
        return Damage(report.torn_at, report.stop_reason.replace("runs past", "overruns"))
    if fallback.offset < 0:
        return Damage(
            -1,
            "the data section fails its CRC (a damaged byte outside the chunks: "
            "a metadata or message index record)",
        )
    return fallback


def verify_log(path: str | os.PathLike[str], *, walk_truncated: bool = True) -> Integrity:
    """Checks a log's integrity before reading it.

    Args:
        path: the ``.mcap`` file.
        walk_truncated: walk a file that is not closed up to its torn end (False: leave that
            to the caller, who reads it front to back anyway).

    Returns:
        Whether the file is complete (read it through its index) or truncated, and why.

    Raises:
        LogFileError: missing, not a regular file, empty, too large or not MCAP.
        CorruptLogError: a CRC fails or a record does not parse (names the record).
    """
    path = Path(path)
    handle, size = open_for_reading(path)
    with handle:
        src = Source(handle, size)
        if src.read(0, min(size, len(MAGIC))) != MAGIC:
            raise LogFileError(f"{path}: not an MCAP file (does not start with the MCAP magic)")
        closed = size >= 2 * len(MAGIC) and src.read(size - len(MAGIC), len(MAGIC)) == MAGIC
        try:
            if closed:
                try:
                    info = check_closed(src)
                    if info.data_crc == 0:  # an older log: no data CRC, check each chunk
                        report = _walk_all(src)
                        if not report.complete:
                            raise Damage(report.torn_at, report.stop_reason)
                except Damage as damage:
                    raise _locate(src, damage) from None
                if info.summary_start:
                    return Integrity(complete=True, indexed=True)
                return Integrity(
                    complete=True, indexed=False, stop_reason="closed without a summary"
                )
            if not walk_truncated:
                return Integrity(complete=False, indexed=False)
            report = _walk_all(src)
        except Damage as damage:
            raise CorruptLogError(path, damage.problem, damage.offset) from None
    return Integrity(complete=False, indexed=False, stop_reason=report.stop_reason or "no footer")

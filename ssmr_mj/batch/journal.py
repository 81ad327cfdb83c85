"""The batch journal: ``<out>/journal.jsonl``, one JSON line per finished run, only ever appended.

The driver appends a line when a run's record is written, and one when a pass starts and ends,
so the journal says what finished, when and in which pass while the batch runs and after any
end, SIGKILL included (the manifest is written only when a pass starts and ends). Nothing in it
is ever rewritten: a run's line costs one ``write`` of its own, whatever the size of the batch.

Each line is written with one ``os.write`` on a descriptor opened with ``O_APPEND``, and not
synced (like the run logs: safe against kills, not against a power cut). A line cut short (a
power cut, a full disk) is skipped by ``read_journal``, and the next pass starts its lines on
a fresh line, so one torn line never spoils the rest. ``--resume`` does not depend on the
journal: it checks each run's record and log (``is_run_complete``).

Lines::

    {"event": "start", "utc": ..., "pid": ..., "runs": 12, "todo": 4, "resume": true, ...}
    {"run_id": "...", "status": "completed", "reason": "", "wall_s": 1.2, "utc": ...}
    {"event": "end", "status": "finished", "utc": ..., "counts": {...}}
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

JOURNAL_NAME = "journal.jsonl"
"""The journal's file in the output folder."""


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


class Journal:
    """The journal of one pass of a batch, open for appending.

    Args:
        path: ``<out>/journal.jsonl`` (created if missing; an existing one is appended to).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        size = os.fstat(self._fd).st_size
        if size:
            with open(path, "rb") as handle:
                handle.seek(size - 1)
                torn = handle.read(1) != b"\n"
            if torn:  # the last line was cut short: end it, so this pass starts cleanly
                os.write(self._fd, b"\n")

    def append(self, entry: dict[str, Any]) -> None:
        """Appends one line (``entry`` plus the time, ``utc``) with a single ``write``.

        Raises:
            OSError: the disk refused (the caller reports it like any failed write).
        """
        line = json.dumps({**entry, "utc": _now()}, separators=(",", ":"), allow_nan=False)
        data = (line + "\n").encode()
        written = os.write(self._fd, data)
        if written != len(data):  # a full disk mid-line: say so (the line is torn)
            raise OSError(28, "No space left on device", str(self.path))

    def close(self) -> None:
        """Closes the file (idempotent)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> Journal:
        """Returns the journal."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Closes the file."""
        self.close()


def read_journal(path: Path) -> Iterator[dict[str, Any]]:
    """Yields the journal's entries in order; a torn or unreadable line is skipped.

    A missing journal yields nothing (a folder written before the journal existed).
    """
    try:
        handle = open(path, "rb")
    except FileNotFoundError:
        return
    with handle:
        for line in handle:
            if not line.endswith(b"\n"):
                continue  # cut short
            try:
                entry = json.loads(line)
            except (ValueError, UnicodeDecodeError):
                continue
            if isinstance(entry, dict):
                yield entry

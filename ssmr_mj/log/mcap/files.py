"""Opening log files safely: regular files only, exclusive creation, one writer per file.

Reading: :func:`open_for_reading` opens with ``O_NONBLOCK`` and checks ``fstat`` before any
read, so a FIFO, a device or a folder given as a log is refused at once instead of blocking
(``open()`` of a FIFO waits for a writer forever) or streaming without end (``/dev/zero``).

Writing: :func:`create_exclusive` never truncates a file that holds data; :func:`reserve_unique`
picks the first free name ``stem.mcap``, ``stem-1.mcap``, ... with ``O_CREAT | O_EXCL``, so
runs started in the same second each get their own file. Every writer holds an exclusive
``flock`` on its file, so a second writer of the same path is refused rather than
interleaving its bytes with the first's.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path
from typing import BinaryIO

from ssmr_mj.log.mcap.errors import LogFileError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no advisory locks
    fcntl = None  # type: ignore[assignment]

MAX_LOG_BYTES = 8 * 2**30
"""Largest log the readers accept, bytes (a run log grows ~70 kB per simulated second)."""

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a file")


def _strerror(error: OSError) -> str:
    return error.strerror or type(error).__name__


def _not_regular(path: Path, mode: int) -> LogFileError:
    return LogFileError(f"{path}: not a regular file ({_kind(mode)})")


def open_for_reading(
    path: str | os.PathLike[str], max_bytes: int | None = None
) -> tuple[BinaryIO, int]:
    """Opens a log for reading after checking it is a non-empty regular file.

    Args:
        path: the file.
        max_bytes: largest size accepted (default :data:`MAX_LOG_BYTES`).

    Returns:
        The open binary file and its size in bytes.

    Raises:
        LogFileError: missing, unreadable, not a regular file, empty or too large.
    """
    path = Path(path)
    limit = MAX_LOG_BYTES if max_bytes is None else max_bytes
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise LogFileError(f"{path}: no such file") from None
    except OSError as error:
        raise LogFileError(f"{path}: cannot read: {_strerror(error)}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _not_regular(path, info.st_mode)
        if info.st_size == 0:
            raise LogFileError(f"{path}: empty file (0 bytes), not an MCAP log")
        if info.st_size > limit:
            raise LogFileError(
                f"{path}: {info.st_size} bytes is more than the {limit} bytes a log may have"
            )
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        handle = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    return handle, info.st_size


def _lock(fd: int, path: Path) -> None:
    """Takes this process's exclusive lock on the open file, or refuses if another holds it."""
    if fcntl is None:  # pragma: no cover
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise LogFileError(f"{path}: another process is writing this log") from None
    except OSError:  # a file system without locks: exclusive creation still holds
        pass


def _adopt_empty(path: Path) -> int:
    """Opens an existing empty regular file (a reserved name) for writing, locked."""
    fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _not_regular(path, info.st_mode)
        _lock(fd, path)
        # Checked under the lock: another writer may have started between open and lock.
        if os.fstat(fd).st_size != 0:
            raise LogFileError(f"{path}: exists and is not empty; a log is never overwritten")
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _replace(path: Path) -> int:
    """Writes a fresh file over ``path``: a new inode renamed into place, never a truncation.

    Readers that have the old file open keep reading it whole; a writer still holding the
    old file's lock makes this refuse.
    """
    old = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        info = os.fstat(old)
        if not stat.S_ISREG(info.st_mode):
            raise _not_regular(path, info.st_mode)
        _lock(old, path)
        fd, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
        try:
            os.fchmod(fd, 0o644)  # mkstemp makes it private; a log is as readable as a new file
            _lock(fd, path)
            os.replace(temp, path)
        except BaseException:
            os.close(fd)
            Path(temp).unlink(missing_ok=True)
            raise
    finally:
        os.close(old)
    return fd


def create_exclusive(path: str | os.PathLike[str], *, replace: bool = False) -> BinaryIO:
    """Creates a log file for writing with ``O_CREAT | O_EXCL`` and locks it.

    An existing empty regular file (a name :func:`reserve_unique` reserved) is taken over;
    an existing file with data is refused unless ``replace``, which renames a new file over
    it (a batch rerun of the same run id).

    Args:
        path: the file to create (its folder must exist).
        replace: put a new file in place of an existing one that holds data.

    Returns:
        The file, open for binary writing.

    Raises:
        LogFileError: it exists (with data, and not ``replace``), is not a regular file,
            another process is writing it, or it cannot be created.
    """
    path = Path(path)
    try:
        try:
            fd = os.open(
                path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o644
            )
            try:
                _lock(fd, path)
            except BaseException:
                os.close(fd)
                raise
        except FileExistsError:
            info = os.stat(path)
            if not stat.S_ISREG(info.st_mode):
                raise _not_regular(path, info.st_mode) from None
            if info.st_size == 0:
                fd = _adopt_empty(path)
            elif replace:
                fd = _replace(path)
            else:
                raise LogFileError(
                    f"{path}: exists and is not empty; a log is never overwritten "
                    "(choose another name or remove it)"
                ) from None
    except LogFileError:
        raise
    except OSError as error:
        raise LogFileError(f"{path}: cannot create the log: {_strerror(error)}") from None
    return os.fdopen(fd, "wb")


def reserve_unique(folder: str | os.PathLike[str], stem: str, suffix: str = ".mcap") -> Path:
    """Creates and returns a new empty file ``stem``, ``stem-1``, ``stem-2``... in ``folder``.

    Each name is tried with ``O_CREAT | O_EXCL``, which the kernel grants to exactly one
    process: concurrent callers get distinct files and no existing file is touched. The
    empty file is the reservation; :func:`create_exclusive` takes it over.

    Args:
        folder: where (created if missing).
        stem: the name without suffix.
        suffix: the extension.

    Raises:
        LogFileError: the folder cannot be created or written.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for n in range(100_000):
            path = folder / (f"{stem}{suffix}" if n == 0 else f"{stem}-{n}{suffix}")
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
            except FileExistsError:
                continue
            return path
    except OSError as error:
        raise LogFileError(f"{folder}: cannot create a log there: {_strerror(error)}") from None
    raise LogFileError(f"{folder}: no free log name for {stem}{suffix} (100000 taken)")


def discard_if_empty(path: str | os.PathLike[str]) -> None:
    """Removes a reservation that was never written (the run failed before its log opened)."""
    try:
        if os.stat(path).st_size == 0:
            os.unlink(path)
    except OSError:
        pass

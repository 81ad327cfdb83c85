"""Checks on the files and folders a command is given, made before anything is run or written.

Each check raises one ``ConfigError`` line that names the flag and the path, so a bad ``--out``
or input file fails at once instead of after a whole run.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ssmr_mj.errors import ConfigError

MAX_INPUT_FILE_BYTES = 4 * 1024 * 1024
"""Largest scenario or batch file read (the library's are a few kB)."""

MAX_PATH_NAME_BYTES = 255
"""Longest file name most file systems take (NAME_MAX)."""


def check_output_dir(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Checks that ``path`` is, or can be made as, a folder this process may write into.

    Nothing is created: the first existing folder on the way must be writable and every
    existing part must be a folder.

    Args:
        path: the output folder.
        flag: the option that gave it, for the message.

    Returns:
        The path.

    Raises:
        ConfigError: an existing part is a file, or the folder cannot be written.
    """
    if not str(path).strip():
        raise ConfigError(f"{flag}: empty path; give a folder")
    target = Path(path)
    probe = target
    while True:
        try:
            mode = os.stat(probe).st_mode
        except FileNotFoundError:
            parent = probe.parent
            if parent == probe:
                raise ConfigError(f"{flag} {target}: no existing folder on the way") from None
            probe = parent
            continue
        except NotADirectoryError:
            raise ConfigError(f"{flag} {target}: a part of the path is a file") from None
        except OSError as error:
            raise ConfigError(f"{flag} {target}: cannot be used ({error.strerror})") from None
        break
    if not stat.S_ISDIR(mode):
        what = "is a file" if probe == target else f"{probe} is a file"
        raise ConfigError(f"{flag} {target}: {what}, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK) or _read_only_mount(probe):
        raise ConfigError(f"{flag} {target}: {probe} is not writable")
    return target


def _read_only_mount(path: Path) -> bool:
    """Whether ``path`` is on a read-only file system (``os.access`` misses it for root)."""
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def check_input_file(path: str | os.PathLike[str], what: str = "file") -> Path:
    """Checks that ``path`` is a regular file of a sane size, without opening it.

    A FIFO or device would block or never end when read: it is refused by its type.

    Raises:
        ConfigError: missing, not a regular file, empty, or larger than
            ``MAX_INPUT_FILE_BYTES``.
    """
    target = Path(path)
    try:
        info = os.stat(target)
    except OSError as error:
        raise ConfigError(f"{target}: cannot read {what} ({error.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"{target}: not a regular file")
    if info.st_size > MAX_INPUT_FILE_BYTES:
        raise ConfigError(
            f"{target}: {what} of {info.st_size} bytes; at most {MAX_INPUT_FILE_BYTES} allowed"
        )
    return target

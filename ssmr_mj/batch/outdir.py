"""A batch's output folder: may this batch write there, and only one batch at a time.

``check_out_dir`` only reads. It refuses (``ConfigError``, one line):

- a path that is not a folder;
- a folder another batch is running in (its lock is held);
- a folder holding another batch: its manifest names another batch or another version of the
  batch file (SHA-256), or cannot be read, unless ``force``;
- run records of an earlier batch, unless ``resume`` or ``force``;
- run records made by other code (``ssmr_mj.batch.identity``: the manifest's
  ``code_sha256``), unless ``force``: a resume would mix their results with this code's;
- a non-empty folder that is not a batch's (no manifest), unless ``force``.

``claim_out_dir`` then creates the folder and takes its lock: ``fcntl.flock`` on
``<out>/.batch.lock``, held on an open file descriptor until the batch ends. The kernel drops
it when the process ends, however it ends, so a killed batch never leaves a stale lock. The
lock file stays (deleting it would let two batches lock two different files).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ssmr_mj.batch.identity import code_identity
from ssmr_mj.batch.spec import BatchSpec
from ssmr_mj.errors import ConfigError, SsmrError
from ssmr_mj.paths import check_output_dir

LOCK_NAME = ".batch.lock"
"""The lock file in the output folder."""

MANIFEST_NAME = "manifest.json"


class BatchOutputError(SsmrError):
    """The output folder could not be written while the batch ran (a full disk, say)."""


def _describe(holder: dict[str, Any]) -> str:
    parts = [f"pid {holder['pid']}"] if "pid" in holder else []
    if "started_utc" in holder:
        parts.append(f"started {holder['started_utc']}")
    name = f"batch {holder['batch']!r}" if "batch" in holder else "another batch"
    return f"{name} ({', '.join(parts)})" if parts else name


def lock_holder(out: Path) -> str | None:
    """Returns who holds the lock of ``out`` (``batch 'x' (pid N, ...)``), or None if free.

    Creates nothing: without a lock file the folder is free.
    """
    lock = out / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDWR)
    except FileNotFoundError:
        return None
    except OSError:  # unreadable: claim_out_dir will say why
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return _describe(_read_holder(fd))
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def _read_holder(fd: int) -> dict[str, Any]:
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode())
    except (OSError, ValueError, UnicodeDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def _busy_error(out: Path, holder: str) -> ConfigError:
    return ConfigError(
        f"--out {out}: {holder} is running there; wait for it to end or use another --out"
    )


def read_manifest(out: Path) -> dict[str, Any] | None:
    """Returns ``<out>/manifest.json``, or None if there is none.

    Raises:
        ConfigError: it exists but is not a JSON object.
    """
    path = out / MANIFEST_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError, UnicodeDecodeError) as error:
        raise ConfigError(
            f"--out {out}: {path.name} cannot be read ({type(error).__name__}); "
            "use another --out, or --force to replace it"
        ) from None
    if not isinstance(data, dict):
        raise ConfigError(
            f"--out {out}: {path.name} is not a batch manifest; "
            "use another --out, or --force to replace it"
        )
    return data


def _check_same_batch(out: Path, manifest: dict[str, Any], batch: BatchSpec) -> None:
    name, digest = manifest.get("batch"), manifest.get("file_sha256")
    # The spec hash covers settings made in code over the file; manifests written before it
    # existed are compared by the file alone.
    spec = manifest.get("spec_sha256")
    same_spec = spec is None or spec == batch.spec_sha256()
    if name == batch.name and digest == batch.text_sha256 and same_spec:
        return
    if name == batch.name and digest == batch.text_sha256:
        raise ConfigError(
            f"--out {out}: holds batch {name!r} run with other settings over the same file "
            f"(spec sha256 {str(spec)[:12]}, now {batch.spec_sha256()[:12]}); use another "
            "--out, or --force to replace its manifest and tables"
        )
    theirs = f"{str(digest)[:12]} of {manifest.get('file', '?')}"
    ours = f"{batch.text_sha256[:12]} of {batch.source}"
    if name == batch.name:
        what = f"batch {name!r} from another version of its file (sha256 {theirs}; now {ours})"
    else:
        what = f"batch {name!r} (sha256 {theirs}), not batch {batch.name!r} (sha256 {ours})"
    raise ConfigError(
        f"--out {out}: holds {what}; use another --out, or --force to run "
        f"{batch.name!r} there (its manifest and tables are replaced)"
    )


def _check_same_code(out: Path, manifest: dict[str, Any]) -> None:
    theirs = manifest.get("code_sha256")
    ours = code_identity()
    if theirs == ours["sha256"]:
        return
    if theirs is None:
        what = "by a version of ssmr-mj that did not record its code"
    else:
        code = manifest.get("code") or {}
        versions = ", ".join(f"{k} {v}" for k, v in sorted(code.items()) if isinstance(v, str))
        what = f"by other code (code sha256 {str(theirs)[:12]}: {versions or 'unknown'})"
    now = ", ".join(f"{k} {v}" for k, v in sorted(ours.items()) if k != "sha256")
    raise ConfigError(
        f"--out {out}: holds runs made {what}, not by this code (code sha256 "
        f"{ours['sha256'][:12]}: {now}); their results would mix with this code's: use "
        "another --out, or --force to rerun every run there"
    )


def check_out_dir(
    out: Path, batch: BatchSpec, *, resume: bool, force: bool, check_lock: bool = True
) -> None:
    """Checks that ``batch`` may write to ``out``; reads only.

    Args:
        out: the output folder (need not exist).
        batch: the batch that would write there.
        resume: ``--resume`` (run records of this batch are fine).
        force: ``--force`` (records, another batch's manifest, a non-batch folder are fine).
        check_lock: check that no batch runs there (False: this process holds the lock).

    Raises:
        ConfigError: one line naming ``--out`` and what to do (see the module docstring).
    """
    check_output_dir(out)  # a folder, or one that can be made there, and writable
    if not out.exists():
        return
    holder = lock_holder(out) if check_lock else None
    if holder is not None:
        raise _busy_error(out, holder)
    if force:
        return
    manifest = read_manifest(out)
    if manifest is not None:
        _check_same_batch(out, manifest, batch)
    runs = out / "runs"
    records = list(runs.glob("*.json")) if runs.is_dir() else []
    if records and not resume:
        raise ConfigError(
            f"--out {out}: holds {len(records)} run records of an earlier batch; "
            "--resume continues it, --force reruns every run"
        )
    if records and manifest is not None:
        _check_same_code(out, manifest)
    if manifest is None and not records:
        try:
            entries = [p.name for p in out.iterdir() if p.name != LOCK_NAME]
        except OSError as error:
            raise ConfigError(f"--out {out}: cannot be listed ({error.strerror})") from None
        if entries:
            raise ConfigError(
                f"--out {out}: is not a batch folder (no {MANIFEST_NAME}; holds "
                f"{len(entries)} entries such as {sorted(entries)[0]!r}); use another --out, "
                "or --force to write the batch there"
            )


@dataclass
class OutClaim:
    """A held output folder.

    Attributes:
        out: the folder.
        fd: the lock file's descriptor (the lock lives as long as it is open).
        created: what ``claim_out_dir`` created, deepest last (undone if the batch is refused).
        committed: set once the batch writes to the folder; from then on nothing is undone.
    """

    out: Path
    fd: int
    created: list[Path] = field(default_factory=list)
    committed: bool = False


def _make_folder(out: Path) -> list[Path]:
    missing = []
    for path in (out, *out.parents):
        if path.exists():
            break
        missing.append(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"--out {out}: cannot be created ({error.strerror})") from None
    return list(reversed(missing))


@contextlib.contextmanager
def claim_out_dir(out: Path, batch: BatchSpec) -> Iterator[OutClaim]:
    """Creates ``out`` and holds its lock while the block runs.

    If the block raises before ``committed`` is set (the batch was refused after all, e.g. the
    Ray cluster is unreachable, or interrupted before it began), what this created is removed.

    Raises:
        ConfigError: another batch holds the lock, or the folder cannot be created or locked.
    """
    created = _make_folder(out)
    lock = out / LOCK_NAME
    new_lock = not lock.exists()
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as error:
        _undo(created)
        raise ConfigError(f"--out {out}: cannot create {LOCK_NAME} ({error.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _describe(_read_holder(fd))
        os.close(fd)
        raise _busy_error(out, holder) from None
    claim = OutClaim(out=out, fd=fd, created=[*created, lock] if new_lock else created)
    try:
        holder = {"pid": os.getpid(), "batch": batch.name, "started_utc": _now()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
        yield claim
    except BaseException:
        if not claim.committed:
            _undo(claim.created)
        raise
    finally:
        os.close(fd)  # releases the lock


def _undo(created: list[Path]) -> None:
    for path in reversed(created):
        with contextlib.suppress(OSError):
            if path.is_dir():
                path.rmdir()  # only if empty: never remove what someone else put there
            else:
                path.unlink()


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")

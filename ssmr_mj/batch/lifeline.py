"""Pool workers end with their batch: a killed driver (SIGKILL) leaves no worker behind.

A pool worker's parent is the forkserver (or, under spawn, the driver itself). The forkserver
ends when it reads EOF on its "alive" pipe from the driver, but every worker it forks gets a
copy of the driver's end of that pipe (so that it could start processes of its own), so while
a worker lives the forkserver never sees EOF and a SIGKILLed driver would leave both behind.
``guard_worker``, the pool's initializer, therefore:

- closes the worker's copy of that pipe end (workers start no processes), so the forkserver
  exits as soon as the driver is gone;
- Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the worker when its parent
  (the forkserver) ends;
- everywhere: starts a daemon thread that checks every ``POLL_S`` that the parent and the
  driver are still there and ends the worker if not (no prctl, the parent died before it was
  set, or the driver is a zombie its own parent has not reaped yet);
- ignores SIGINT and SIGHUP: Ctrl-C and a closed terminal reach the whole process group, and
  they are the driver's to handle (it stops the pool, SIGTERM to each worker, and writes the
  manifest).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

POLL_S = 0.5
"""Seconds between two checks of the watchdog thread."""

ORPHAN_EXIT_CODE = 3
"""Exit code of a worker that ended because its driver was gone."""

_PR_SET_PDEATHSIG = 1


def set_parent_death_signal(signum: int = signal.SIGKILL) -> bool:
    """Asks the kernel to send ``signum`` to this process when its parent ends (Linux).

    Returns:
        Whether it was set (False off Linux or when prctl fails).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _proc_stat(pid: int) -> tuple[str, int] | None:
    """Returns (state, start time in clock ticks) from /proc, or None if gone or no /proc."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return fields[0], int(fields[19])


@dataclass(frozen=True)
class ProcessRef:
    """A process that must not be mistaken for another one reusing its pid.

    Attributes:
        pid: its pid.
        start: its start time from /proc (None without /proc).
    """

    pid: int
    start: int | None

    @classmethod
    def of(cls, pid: int) -> ProcessRef:
        """Returns a reference to the running process ``pid``."""
        stat = _proc_stat(pid)
        return cls(pid, None if stat is None else stat[1])

    def alive(self) -> bool:
        """Returns whether it still runs: not ended, not a zombie, not a reused pid."""
        if self.start is not None or Path("/proc/self/stat").exists():
            stat = _proc_stat(self.pid)
            return stat is not None and stat[0] not in ("Z", "X") and stat[1] == self.start
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # exists, belongs to someone else
            return True
        return True


def start_watchdog(parent_pid: int, driver: ProcessRef, poll_s: float = POLL_S) -> threading.Thread:
    """Starts a daemon thread that ends this process once its parent or the driver is gone.

    Args:
        parent_pid: this process's parent when it started (a change means it was orphaned).
        driver: the batch's driver process.
        poll_s: seconds between checks.
    """

    def watch() -> None:
        while os.getppid() == parent_pid and driver.alive():
            time.sleep(poll_s)
        os._exit(ORPHAN_EXIT_CODE)  # no cleanup to wait for: the driver is gone

    thread = threading.Thread(target=watch, name="ssmr-batch-watchdog", daemon=True)
    thread.start()
    return thread


def _close_forkserver_alive_fd() -> None:
    from multiprocessing import forkserver

    server = getattr(forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if fd is not None:  # None: not a forkserver child (spawn)
        with contextlib.suppress(OSError):
            os.close(fd)
        server._forkserver_alive_fd = None


def guard_worker(driver: ProcessRef) -> None:
    """Pool initializer: the worker ignores Ctrl-C and hangups, and ends with its driver.

    Args:
        driver: ``ProcessRef.of(os.getpid())`` of the process that made the pool.
    """
    for signum in (signal.SIGINT, getattr(signal, "SIGHUP", None)):
        if signum is not None:
            signal.signal(signum, signal.SIG_IGN)
    _close_forkserver_alive_fd()
    parent = os.getppid()
    set_parent_death_signal(signal.SIGKILL)
    # The parent may have died before prctl took effect: then the kernel never signals us,
    # but the driver is gone too, and the first check of the watchdog sees it.
    start_watchdog(parent, driver)

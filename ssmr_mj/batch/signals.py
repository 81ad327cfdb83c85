"""Termination signals (SIGTERM, SIGINT, SIGHUP) become one ``BatchInterrupted`` exception.

Python's default for SIGTERM and SIGHUP is to die on the spot: the manifest would stay
``running`` and the pool's workers would be left behind. Inside ``termination_signals`` each
of the three raises ``BatchInterrupted`` (a ``KeyboardInterrupt``, as Ctrl-C is) in the main
thread, so the batch's ``except``/``finally`` code stops the pool and writes the manifest. A
second signal while that runs is ignored: the cleanup is bounded and must not be cut short.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

TERMINATION_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGINT", "SIGHUP") if hasattr(signal, name)
)
"""The signals that interrupt a batch."""

INTERRUPTED_EXIT_CODE = 130
"""Exit code of an interrupted command (128 + SIGINT, whatever the signal was)."""


class BatchInterrupted(KeyboardInterrupt):
    """A termination signal arrived.

    Attributes:
        signum: the signal's number.
        name: its name (``SIGTERM``).
        manifest: the manifest marked ``interrupted``; None if the batch had not started
            (nothing was written).
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.manifest: Path | None = None
        super().__init__(self.name)


@contextlib.contextmanager
def termination_signals() -> Iterator[None]:
    """Turns SIGTERM, SIGINT and SIGHUP into ``BatchInterrupted`` while the block runs.

    Off the main thread (where Python cannot install handlers) it does nothing. The previous
    handlers are put back afterwards.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def handler(signum: int, frame: FrameType | None) -> None:
        nonlocal raised
        if raised:
            return  # already stopping
        raised = True
        raise BatchInterrupted(signum)

    previous = {signum: signal.signal(signum, handler) for signum in TERMINATION_SIGNALS}
    try:
        yield
    finally:
        for signum, old in previous.items():
            if old is not None:  # None: a handler set from C, which Python cannot put back
                signal.signal(signum, old)

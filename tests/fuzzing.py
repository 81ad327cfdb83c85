"""Shared checks of the property-based input suites: exit codes, one line, time and memory.

Every generated case runs the real ``ssmr`` entry point in this process and must end in one
of the documented ways (docs/reliability.md): 0, or 1 (a run failed) / 2 (bad input) with one
line on stderr and no traceback, using at most ``MAX_PEAK_BYTES`` of traced memory. The time
bound is hypothesis's ``deadline`` on each case.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import shutil
import tempfile
import tracemalloc
from collections.abc import Sequence
from pathlib import Path

from ssmr_mj import cli

MAX_PEAK_BYTES = 300 * 1024 * 1024
"""Traced allocation peak one case may reach (a 1e9-run sweep needs gigabytes)."""

DEADLINE_MS = 30000
"""Longest a case may take: a hang guard, not a speed bound (the slowest valid case is a short
MuJoCo run, ~0.5 s; 8 s failed now and then on a 2-core machine loaded 6-8x)."""


def scratch_folder(prefix: str) -> Path:
    """Returns a new folder for a suite's generated files, removed when the process ends.

    The suites make it at import (their strategies name files in it); each left 2-25 MB in the
    temporary folder per test run before.
    """
    path = Path(tempfile.mkdtemp(prefix=prefix))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def run_cli(argv: Sequence[str]) -> tuple[int, str, str]:
    """Runs ``ssmr argv`` in this process; returns (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(list(argv))
        except SystemExit as stop:  # argparse's usage errors
            code = stop.code if isinstance(stop.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def check_outcome(argv: Sequence[str]) -> tuple[int, str]:
    """Runs a case under the memory bound and asserts it ended in a documented way.

    Returns:
        (exit code, stderr).
    """
    tracemalloc.start()
    try:
        code, _, err = run_cli(argv)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < MAX_PEAK_BYTES, f"{peak / 2**20:.0f} MiB for {list(argv)}"
    assert "Traceback" not in err, err
    assert code in (0, 1, 2), (code, err)
    if code != 0:
        assert err.count("\n") == 1 and err.endswith("\n"), f"{list(argv)}:\n{err}"
    return code, err

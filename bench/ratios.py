"""Shared parts of the ratio benchmarks: timing commands in one interleaved run, the output line.

Every ratio script prints one line per target::

    ratio <name> <value> target <op><value> <met|NOT met>

and, with ``--base ROOT`` (another checkout, e.g. main before a change), measures every
command for that checkout too, alternating the two in each round, and prints ``before`` lines
of the same form, so "before" and "after" share the machine's load (``bench/checkout.py``
runs the other checkout with this venv). Times are CPU seconds (user + system) of the
process that does the work: on a shared machine wall time also counts the neighbours, which
at a load of 5-10 on 2 cores made the same bare stepping take 8 s in one round and 15 s in
the next. The best of the rounds is used, the median is printed beside.
"""

from __future__ import annotations

import argparse
import compileall
import resource
import statistics
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

BENCH = Path(__file__).resolve().parent
PYTHON = sys.executable


def target_met(value: float, target: str) -> bool:
    """Returns whether ``value`` meets ``target`` (``<=1.25``, ``>=200``...)."""
    op, number = target[:2], float(target[2:])
    return value <= number if op == "<=" else value >= number


def ratio_line(name: str, value: float, target: str, label: str = "ratio") -> str:
    """Returns the line ``ratio <name> <value> target <op><value> <met|NOT met>``."""
    verdict = "met" if target_met(value, target) else "NOT met"
    return f"{label} {name} {value:.3f} target {target} {verdict}"


def add_base_argument(parser: argparse.ArgumentParser) -> None:
    """Adds ``--base ROOT`` and ``--rounds N``."""
    parser.add_argument(
        "--base",
        default=None,
        metavar="ROOT",
        help="another checkout to measure in the same run (prints 'before' lines)",
    )
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (best of)")


def command(root: str | None, *args: str) -> list[str]:
    """Returns the argv that runs ``args`` (``-m MODULE ...`` or ``SCRIPT ...``) in ``root``.

    ``root`` None: this checkout, as the venv runs it (no extra bootstrap).
    """
    if root is None:
        return [PYTHON, *args]
    return [PYTHON, str(BENCH / "checkout.py"), root, *args]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def cpu(argv: Sequence[str], cwd: str | Path | None = None) -> float:
    """Runs ``argv`` to the end and returns its CPU time (user + system), s."""
    start = _children_cpu()
    done = subprocess.run(argv, cwd=cwd, capture_output=True)
    spent = _children_cpu() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({done.returncode}):\n{done.stderr.decode()}")
    return spent


def printed(argv: Sequence[str]) -> float:
    """Runs ``argv`` and returns the number its last stdout line holds (an inner timing)."""
    done = subprocess.run(argv, capture_output=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({done.returncode}):\n{done.stderr.decode()}")
    return float(done.stdout.decode().split()[-1])


def interleave(
    measures: dict[str, Callable[[str | None], float]], roots: Sequence[str | None], rounds: int
) -> dict[tuple[str | None, str], list[float]]:
    """Runs every measure for every root, ``rounds`` times, alternating; returns the samples.

    Args:
        measures: name -> f(root) returning seconds (root None: this checkout).
        roots: the checkouts (None: this one).
        rounds: how many times each is taken.
    """
    fresh_bytecode(roots)
    samples: dict[tuple[str | None, str], list[float]] = {}
    for k in range(rounds):
        order = list(roots) if k % 2 == 0 else list(reversed(roots))
        for root in order:
            for name, measure in measures.items():
                samples.setdefault((root, name), []).append(measure(root))
    return samples


def fresh_bytecode(roots: Sequence[str | None]) -> None:
    """Writes the ``.pyc`` of every module of the checkouts whose bytecode is missing or stale.

    An installed package loads its modules' bytecode (pip compiles it). With
    ``PYTHONDONTWRITEBYTECODE`` set (as in this machine's sessions) a checkout whose sources
    are newer than their ``.pyc`` compiles those modules again in every process, none written:
    24 ms of each ``ssmr run`` in a main checkout with five stale files, more in a branch being
    edited. compileall writes them whatever that variable says.
    """
    for root in roots:
        base = BENCH.parent if root is None else Path(root)
        for folder in ("ssmr_mj", "controllers"):
            if (base / folder).is_dir():
                compileall.compile_dir(base / folder, quiet=1)


def best(values: list[float]) -> float:
    """Returns the best (least) of the samples."""
    return min(values)


def spread(values: list[float]) -> str:
    """Returns 'best / median' of the samples, s, for the detail lines."""
    return f"best {min(values):.3f} s, median {statistics.median(values):.3f} s"

"""``ssmr scenarios``: list the scenario library (scenarios/) with one line each."""

from __future__ import annotations

import argparse

from ssmr_mj.scenario.core import library_dir, list_library


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``scenarios`` sub-command."""
    parser = subparsers.add_parser(
        "scenarios", help="list the scenario library", description=__doc__
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Prints one line per library file: name, kind (scenario or batch), description."""
    del args
    entries = list_library()
    if not entries:
        print(f"no scenarios in {library_dir()}")
        return 0
    width = max(len(name) for name, _, _ in entries)
    for name, kind, description in entries:
        tag = "  [batch]" if kind == "batch" else "  [invalid]" if kind == "invalid" else ""
        print(f"{name:<{width}}  {description}{tag}")
    return 0

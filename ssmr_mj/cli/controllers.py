"""``ssmr controllers``: list the registered controllers with one-line descriptions."""

from __future__ import annotations

import argparse

from ssmr_mj.errors import ConfigError
from ssmr_mj.run.registry import available_controllers


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``controllers`` sub-command."""
    parser = subparsers.add_parser(
        "controllers", help="list the registered controllers", description=__doc__
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Prints one line per controller: name, description, source."""
    del args
    entries = available_controllers()
    width = max(len(name) for name in entries)
    for name, entry in entries.items():
        try:
            description = entry.load().description or "(no description)"
        except ConfigError as error:
            description = f"(cannot load: {error})"
        print(f"{name:<{width}}  {description}  [{entry.source}]")
    return 0

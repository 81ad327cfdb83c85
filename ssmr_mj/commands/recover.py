"""``ssmr recover BROKEN.mcap FIXED.mcap``: save what a killed run's log still holds."""

from __future__ import annotations

import argparse

from ssmr_mj.mcaplog import recover


def run(args: argparse.Namespace) -> int:
    """Recovers the log; returns 0 if any message was saved, else 1."""
    saved = recover(args.broken, args.fixed)
    print(f"saved {saved} messages from {args.broken} to {args.fixed}")
    return 0 if saved else 1


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers ``ssmr recover``."""
    parser = subparsers.add_parser(
        "recover",
        help="rewrite a truncated run log as a valid .mcap",
        description="Copy every complete chunk (messages), schema, channel, metadata record "
        "and attachment of a truncated MCAP log into a new, indexed file.",
    )
    parser.add_argument("broken", help="the truncated .mcap file")
    parser.add_argument("fixed", help="where to write the valid .mcap file")
    parser.set_defaults(func=run)

"""``ssmr recover BROKEN.mcap FIXED.mcap``: save what a killed or damaged run's log still holds."""

from __future__ import annotations

import argparse
import sys

from ssmr_mj.log.mcap.recover import recover_log


def run(args: argparse.Namespace) -> int:
    """Recovers the log and prints what was saved and skipped; 0 if any message was saved."""
    report = recover_log(args.broken, args.fixed, force=args.force)
    print("\n".join(report.lines()))
    if not report.messages:
        print(f"ssmr recover: no message of {args.broken} could be saved", file=sys.stderr)
        return 1
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers ``ssmr recover``."""
    parser = subparsers.add_parser(
        "recover",
        help="rewrite a truncated or damaged run log as a valid .mcap",
        description="Copy every intact chunk (messages), schema, channel, metadata record "
        "and attachment of a truncated or damaged MCAP log into a new, indexed file. Damaged "
        "chunks are skipped and counted, the chunks after them kept; the input is only read.",
    )
    parser.add_argument("broken", help="the truncated or damaged .mcap file")
    parser.add_argument("fixed", help="where to write the valid .mcap file (must not exist)")
    parser.add_argument(
        "--force", action="store_true", help="replace FIXED if it exists (never BROKEN)"
    )
    parser.set_defaults(func=run)

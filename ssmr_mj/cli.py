"""The ``ssmr`` command line: turns every project error into one line and an exit code."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import typing

from ssmr_mj import __version__
from ssmr_mj.commands import COMMANDS
from ssmr_mj.errors import PhysicsError, SsmrError


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (no usage block), exit code 2."""

    def error(self, message: str) -> typing.NoReturn:
        """Prints ``<prog>: error: <message> (see <prog> --help)`` and exits with 2."""
        text = " ".join(message.split())
        if len(text) > 300:
            text = text[:297] + "..."
        self.exit(2, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Returns the parser with every sub-command of ``ssmr_mj.commands`` registered."""
    parser = OneLineParser(prog="ssmr", description=__doc__)
    parser.add_argument("--version", action="version", version=f"ssmr-mj {__version__}")
    parser.add_argument(
        "--import-controller",
        action="append",
        default=[],
        metavar="MODULE:CLASS",
        help="import this controller class and accept its module:Class path as a controller "
        "name (repeatable); names in scenario, batch and log files never import anything",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module_name in COMMANDS:
        importlib.import_module(module_name).add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Runs ``ssmr``; returns the process exit code."""
    args = build_parser().parse_args(argv)
    try:
        if args.import_controller:
            from ssmr_mj.registry import allow_import

            for target in args.import_controller:
                allow_import(target)
        return int(args.func(args) or 0)
    except PhysicsError as error:
        # A run that diverged is a failed run (1), as in scenario runs and batches, not bad
        # input (2): see docs/reliability.md.
        print(f"ssmr {args.command}: run failed: {error}", file=sys.stderr)
        return 1
    except SsmrError as error:
        print(f"ssmr {args.command}: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # Output piped into `head` and the like: stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as error:
        # The environment refused (disk full, permissions changed mid-run, a vanished
        # folder): exit 2 like bad input, naming the file.
        where = f" {error.filename}" if error.filename else ""
        print(f"ssmr {args.command}: error:{where} {error.strerror or error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ssmr {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

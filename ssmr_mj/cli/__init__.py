"""The ``ssmr`` command line: turns every project error into one line and an exit code.

One module per sub-command lives here, each with ``add_parser(subparsers)``, which registers
the sub-command and sets ``func`` (a callable taking the parsed arguments and returning the exit
code) as the parser's default. ``COMMANDS`` names each command's module and one-line help, so
``ssmr --help`` imports no command module and ``ssmr <command>`` imports only its own.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import typing

from ssmr_mj import __version__
from ssmr_mj.errors import PhysicsError, SsmrError

COMMANDS = {
    "demo": ("ssmr_mj.cli.demo", "simulate the robot on rough ground under an open-loop command"),
    "controllers": ("ssmr_mj.cli.controllers", "list the registered controllers"),
    "run": (
        "ssmr_mj.cli.run",
        "run one scenario (the default one, a file, a log's) with overrides",
    ),
    "scenarios": ("ssmr_mj.cli.scenarios", "list the scenario library"),
    "batch": ("ssmr_mj.cli.batch", "run a batch of scenarios"),
    "paper": ("ssmr_mj.cli.paper", "the paper's Tables 2-3, Figures 7-10 from the paper batch"),
    "mjcf": ("ssmr_mj.cli.mjcf", "export the robot and a flat scene as MJCF"),
    "inspect": ("ssmr_mj.cli.inspect", "summarise a run log (.mcap)"),
    "recover": (
        "ssmr_mj.cli.recover",
        "rewrite a truncated or damaged run log as a valid .mcap",
    ),
    "replay": (
        "ssmr_mj.cli.replay",
        "metrics, plots, video and exact re-simulation from a run log",
    ),
}
"""Sub-command name -> (its module, its one-line help), in the order ``ssmr --help`` lists them."""


def chosen_command(argv: list[str]) -> str | None:
    """Returns the sub-command named in ``argv`` (the first word that is no option), or None."""
    words = iter(argv)
    for word in words:
        if word == "--import-controller":
            next(words, None)
        elif not word.startswith("-"):
            return word
    return None


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (no usage block), exit code 2."""

    def error(self, message: str) -> typing.NoReturn:
        """Prints ``<prog>: error: <message> (see <prog> --help)`` and exits with 2."""
        text = " ".join(message.split())
        if len(text) > 300:
            text = text[:297] + "..."
        self.exit(2, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """Returns the parser of ``ssmr``; only the sub-command ``argv`` names is imported.

    Every other sub-command is registered by name and help alone (enough for ``ssmr --help``);
    with ``argv`` None every sub-command's module is imported and registered in full.
    """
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
    chosen = None if argv is None else chosen_command(argv)
    for name, (module_name, help_text) in COMMANDS.items():
        if argv is None or name == chosen:
            importlib.import_module(module_name).add_parser(subparsers)
        else:
            subparsers.add_parser(name, help=help_text)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Runs ``ssmr``; returns the process exit code."""
    if argv is None:
        argv = sys.argv[1:]
        if chosen_command(argv) == "run":
            # The `ssmr run` process renders nothing: without a GL backend `import mujoco`
            # skips loading GLFW and its cffi parser (0.2-0.35 s of start-up,
            # docs/performance.md). Only for the process itself (argv None): a caller's
            # process may render later.
            os.environ.setdefault("MUJOCO_GL", "disable")
            # OpenBLAS's worker threads spin for 2**28 cycles after they start before they
            # sleep: 50-60 ms of CPU of every run process here, whose BLAS calls are all too
            # small to be threaded. The shortest spin (2**4) keeps the thread count, so a
            # call large enough to be threaded (a spline of 1000 waypoints) is split as
            # before and gives the same bits; OPENBLAS_NUM_THREADS=1 would change those
            # (docs/performance.md, "Fourth round").
            os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")
        elif chosen_command(argv) == "replay" and not {"--verify", "--video"} & set(argv):
            # Metrics and plots do no linear algebra large enough for OpenBLAS to thread
            # (every norm there is along an axis: no BLAS call), and starting its threads
            # is 30-60 ms of `import numpy` here (docs/performance.md, "Third round"). Only
            # for this process, and not for --verify, which re-simulates the run.
            os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args = build_parser(argv).parse_args(argv)
    try:
        if args.import_controller:
            from ssmr_mj.run.registry import allow_import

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

"""``ssmr mjcf``: export the robot and a flat scene as MJCF files."""

from __future__ import annotations

import argparse
from pathlib import Path

from ssmr_mj.paths import check_output_dir
from ssmr_mj.robot.mjcf_export import export_mjcf


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers ``ssmr mjcf``."""
    parser = subparsers.add_parser(
        "mjcf", help="export the robot and a flat scene as MJCF", description=__doc__
    )
    parser.add_argument("--out", type=Path, default=Path("mjcf"), help="output folder")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Writes the files and lists them."""
    check_output_dir(args.out)
    for path in export_mjcf(args.out):
        print(path)
    return 0

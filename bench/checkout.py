"""Runs a module of ``ssmr_mj`` from another checkout, with this venv's packages.

The before/after benchmarks time the same commands on two checkouts in one interleaved run;
the venv's editable install points at this worktree, so this puts a meta-path finder in front
of it that maps ``ssmr_mj`` (and the packages the wheel ships from the top level, see
pyproject.toml's ``package-dir``) to the other checkout.

    .venv/bin/python bench/checkout.py ROOT -m ssmr_mj.cli run ...   # as ``ssmr run``
    .venv/bin/python bench/checkout.py ROOT bench/some_script.py ...  # a script, same imports
"""

from __future__ import annotations

import runpy
import sys
from importlib.machinery import PathFinder
from importlib.util import spec_from_file_location
from pathlib import Path

PACKAGE_DIRS = {
    "ssmr_mj": "ssmr_mj",
    "ssmr_mj.controllers": "controllers",
    "ssmr_mj.mjcf": "mjcf",
    "ssmr_mj.scenarios": "scenarios",
}
"""Package -> folder in a checkout (pyproject.toml's ``[tool.setuptools.package-dir]``)."""


class CheckoutFinder:
    """A meta-path finder that imports ``ssmr_mj`` from ``root``."""

    def __init__(self, root: Path) -> None:
        self.dirs = {name: root / folder for name, folder in PACKAGE_DIRS.items()}

    def find_spec(self, fullname: str, path: object = None, target: object = None):  # noqa: D102
        folder = self.dirs.get(fullname)
        if folder is not None:
            return spec_from_file_location(
                fullname, folder / "__init__.py", submodule_search_locations=[str(folder)]
            )
        parent, _, _ = fullname.rpartition(".")
        if parent in self.dirs:
            return PathFinder.find_spec(fullname, [str(self.dirs[parent])])
        return None


def use_checkout(root: str | Path) -> None:
    """Makes every later ``import ssmr_mj...`` come from the checkout at ``root``."""
    sys.meta_path.insert(0, CheckoutFinder(Path(root).resolve()))


def main() -> None:
    """``checkout.py ROOT (-m MODULE | SCRIPT) ARGS...``."""
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    use_checkout(sys.argv[1])
    if sys.argv[2] == "-m":
        sys.argv = [sys.argv[3], *sys.argv[4:]]
        runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
    else:
        sys.argv = sys.argv[2:]
        runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    main()

__all__ = ["use_checkout"]

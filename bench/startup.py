"""Start-up: ``ssmr --help`` and ``ssmr controllers`` against ``python -c "import numpy"``.

- ``startup_help``: CPU time of ``ssmr --help`` divided by that of
  ``python -c "import numpy"``. Target <= 2.
- ``startup_controllers``: the same for ``ssmr controllers``. Target <= 2.

    .venv/bin/python bench/startup.py [--rounds 5] [--base ROOT]
"""

from __future__ import annotations

import argparse
import sys

if __package__ in (None, ""):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])

import ratios  # noqa: E402


def main() -> None:
    """Prints the ratio lines (and the before lines with --base)."""
    parser = argparse.ArgumentParser(description=__doc__)
    ratios.add_base_argument(parser)
    parser.set_defaults(rounds=5)
    args = parser.parse_args()
    numpy = [ratios.PYTHON, "-c", "import numpy"]
    measures = {
        "numpy": lambda root: ratios.cpu(numpy),
        "help": lambda root: ratios.cpu(ratios.command(root, "-m", "ssmr_mj.cli", "--help")),
        "controllers": lambda root: ratios.cpu(
            ratios.command(root, "-m", "ssmr_mj.cli", "controllers")
        ),
    }
    roots = [None] if args.base is None else [args.base, None]
    samples = ratios.interleave(measures, roots, args.rounds)
    for root in roots:
        label = "ratio" if root is None else "before"
        got = {name: ratios.best(samples[(root, name)]) for name in measures}
        for name in measures:
            print(f"# {label}: {name}: {ratios.spread(samples[(root, name)])}")
        print(ratios.ratio_line("startup_help", got["help"] / got["numpy"], "<=2", label))
        controllers = got["controllers"] / got["numpy"]
        print(ratios.ratio_line("startup_controllers", controllers, "<=2", label))


if __name__ == "__main__":
    main()

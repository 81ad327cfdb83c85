"""``python -m ssmr_mj.cli``: the ``ssmr`` command."""

import sys

from ssmr_mj.cli import main

if __name__ == "__main__":
    sys.exit(main())

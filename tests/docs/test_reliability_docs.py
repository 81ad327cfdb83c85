"""docs/reliability.md's bounds table holds the numbers the code uses."""

import importlib
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "reliability.md"
ROW = re.compile(r"^\| `(ssmr_mj(?:\.\w+)+)\.([A-Z_]+)` \| ([0-9.e+]+) \|", re.MULTILINE)


def test_bounds_table_matches_the_code():
    rows = ROW.findall(DOC.read_text())
    assert len(rows) >= 9, rows
    for module, name, value in rows:
        actual = getattr(importlib.import_module(module), name)
        assert float(value) == float(actual), f"{module}.{name} is {actual}, the doc says {value}"

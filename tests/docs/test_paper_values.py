"""The paper's values quoted in the docs are those of ``ssmr_mj.task.paper_results``.

docs/model.md §9.4 is generated from it (``python -m ssmr_mj.docs_tables``, checked in
tests/robot/test_params_docs.py); docs/results.md and the README quote the paper beside
measured values, written by hand, so this checks each quote against the one source.
"""

import re
from pathlib import Path

from ssmr_mj.task.metrics import PAPER_METRIC_KEYS
from ssmr_mj.task.paper_results import PAPER_TABLES, markdown_table, paper_table

ROOT = Path(__file__).resolve().parents[2]

OURS_PAPER_HEADING = re.compile(r"^### Table (\d): .*\(ours / paper\)$")


def test_every_ours_paper_cell_of_results_md_quotes_the_paper():
    lines = (ROOT / "docs" / "results.md").read_text(encoding="utf-8").splitlines()
    checked = 0
    for i, line in enumerate(lines):
        match = OURS_PAPER_HEADING.match(line)
        if not match:
            continue
        table = next(t for t in PAPER_TABLES if t.number == int(match.group(1)))
        header = [c.strip() for c in lines[i + 2].strip("|").split("|")]
        columns = [header.index(" ".join(k.rsplit("_", 1))) for k in PAPER_METRIC_KEYS]
        for row in lines[i + 4 :]:
            if not row.startswith("|"):
                break
            cells = [c.strip() for c in row.strip("|").split("|")]
            values = table.values(cells[0])
            for key, column in zip(PAPER_METRIC_KEYS, columns, strict=True):
                _, paper = cells[column].split(" / ")
                assert float(paper) == values[key], (line, cells[0], key)
                checked += 1
    assert checked == 4 * 3 * 6  # Tables 2 and 3 on both plants


def test_the_readme_quotes_the_proposed_controllers_row():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    for path, name in (("s", "S"), ("figure8", "figure-eight")):
        row = next(line for line in text.splitlines() if line.startswith(f"| {name}, reference"))
        quote = row.strip("|").split("|")[-1].strip()
        e_x, e_y = (float(v) for v in quote.split(" / "))
        values = paper_table(path).values("proposed")
        assert e_x == float(f"{values['e_x_rms']:.1e}") and e_y == float(f"{values['e_y_rms']:.1e}")


def test_model_md_holds_the_generated_table():
    assert markdown_table() in (ROOT / "docs" / "model.md").read_text(encoding="utf-8")

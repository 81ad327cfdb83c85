"""The table of fault kinds in docs/scenarios.md is the one the registered classes write."""

from ssmr_mj.faults import EVENT_TYPES
from ssmr_mj.faults.docs import DOC, committed_table, kinds_table, main


def test_committed_table_is_current():
    assert committed_table(DOC.read_text(encoding="utf-8")) == kinds_table(), (
        "docs/scenarios.md's fault table is stale: run python -m ssmr_mj.faults.docs"
    )
    assert main(["--check"]) == 0


def test_table_lists_exactly_the_registered_kinds_with_their_plants():
    rows = committed_table(DOC.read_text(encoding="utf-8")).splitlines()[2:]
    cells = [[c.strip() for c in row.strip("|").split("|")] for row in rows]
    assert [c[0] for c in cells] == [f"`{kind}`" for kind in EVENT_TYPES]
    for (_, _, _, plants), cls in zip(cells, EVENT_TYPES.values(), strict=True):
        assert plants == ("both" if len(cls.plants()) == 2 else ", ".join(cls.plants()))


def test_check_reports_a_stale_table(tmp_path, capsys):
    stale = tmp_path / "scenarios.md"
    text = DOC.read_text(encoding="utf-8").replace("| `push` |", "| `shove` |")
    stale.write_text(text, encoding="utf-8")
    assert main(["--check", "--file", str(stale)]) == 1
    assert "table fault-kinds is stale" in capsys.readouterr().out
    assert main(["--file", str(stale)]) == 0
    assert committed_table(stale.read_text(encoding="utf-8")) == kinds_table()

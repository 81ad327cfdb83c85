"""results.md: the runs of the paper's setting beside the paper's Tables 2 and 3."""

import pytest

from ssmr_mj.batch import expand_batch, load_batch
from ssmr_mj.batch.engine import _write_outputs
from ssmr_mj.batch.paper_table import HEADING, paper_runs, paper_section, paper_setting
from ssmr_mj.scenario.core import load_scenario
from ssmr_mj.task.metrics import PAPER_METRIC_KEYS
from ssmr_mj.task.paper_results import PAPER_TABLES, paper_table


def fake_records(tasks):
    """Completed records with made-up, distinct metrics (no simulation)."""
    return [
        {
            "run_id": t.run_id,
            "status": "completed",
            "plant": t.scenario.plant,
            "metrics": {k: (i + 1) * 1e-3 + j * 1e-5 for j, k in enumerate(PAPER_METRIC_KEYS)},
        }
        for i, t in enumerate(tasks)
    ]


def rows(text, number):
    """(label, source) -> cells of the Markdown table under ``### Table <number>``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"### Table {number}:"))
    out = {}
    for line in lines[start + 4 :]:
        if not line.startswith("|"):
            break
        label, source, *cells = (c.strip() for c in line.strip("|").split("|"))
        out[(label, source)] = cells
    return out


@pytest.mark.parametrize(
    ("name", "sets", "full_length", "expected"),
    [
        ("s-flat", [], True, True),
        ("figure8-flat", ["plant=reference"], True, True),
        ("s-flat", ["controller.name=dynamic_arc", "lookahead_m=0.5", "seed=3"], True, True),
        ("s-flat", ["duration_s=5"], True, False),  # a quarter of the path
        ("s-flat", ["duration_s=5"], False, True),
        ("s-low-mu", [], True, False),  # other ground
        ("s-iso-b", [], True, False),
        ("s-lost-wheel", [], True, False),  # a fault
        ("s-flat", ["robot.payload_mass_kg=5"], True, False),  # another robot
        ("s-flat", ["start.kind=rest"], True, False),
        ("s-flat", ["trajectory.kind=circle"], False, False),  # not a paper path
    ],
)
def test_which_runs_are_the_papers_setting(name, sets, full_length, expected):
    scenario = load_scenario(name, sets)
    assert paper_setting(scenario, full_length=full_length) is expected


def test_the_paper_batch_gets_both_tables_paper_rows_beside_each_plant():
    tasks = expand_batch(load_batch("paper"))
    records = fake_records(tasks)
    text = paper_section(paper_runs(tasks, records))
    assert text.startswith(f"## {HEADING}")
    by_id = {r["run_id"]: r for r in records}
    for table in PAPER_TABLES:
        table_rows = rows(text, table.number)
        assert len(table_rows) == 3 * 3  # paper, ours reference, ours mujoco per controller
        for label, values in table.rows.items():
            assert table_rows[(label, "paper")] == [f"{v:.2e}" for v in values]
        for task in tasks:
            if task.scenario.trajectory.kind != table.path:
                continue
            label = {"kinematic_pid": "kinematics", "dynamic_arc": "dynamics"}.get(
                task.scenario.controller.name, "proposed"
            )
            ours = table_rows[(label, f"ours, {task.scenario.plant}")]
            metrics = by_id[task.run_id]["metrics"]
            assert ours == [f"{metrics[k]:.2e}" for k in PAPER_METRIC_KEYS]
    assert "### Table 2: S type (42), 20 s (s-flat)" in text
    assert "### Table 3: figure-eight (43), 125.7 s (figure8-flat)" in text


def test_a_swept_key_names_its_rows_and_a_failed_run_is_na(tmp_path):
    (tmp_path / "b.toml").write_text(
        '[batch]\nscenarios = ["s-flat"]\ncontrollers = ["kinematic_pid"]\n'
        '[batch.set]\nplant = "reference"\n[sweep]\nlookahead_m = [0.3, 0.5]\n'
    )
    tasks = expand_batch(load_batch(tmp_path / "b.toml"))
    records = fake_records(tasks)
    records[1] = {"run_id": tasks[1].run_id, "status": "diverged at t=3 s", "metrics": {}}
    table_rows = rows(paper_section(paper_runs(tasks, records)), 2)
    assert list(table_rows) == [
        ("kinematics", "paper"),
        ("kinematics", "ours, reference, lookahead_m=0.3"),
        ("kinematics", "ours, reference, lookahead_m=0.5 (diverged at t=3 s)"),
        ("dynamics", "paper"),
        ("proposed", "paper"),
    ]
    assert (
        table_rows[("kinematics", "ours, reference, lookahead_m=0.5 (diverged at t=3 s)")]
        == ["n/a"] * 6
    )


def test_a_batch_without_the_papers_setting_has_no_section(tmp_path):
    (tmp_path / "b.toml").write_text(
        '[batch]\nscenarios = ["s-flat", "s-low-mu"]\n[batch.set]\nduration_s = 1.0\n'
    )
    tasks = expand_batch(load_batch(tmp_path / "b.toml"))
    assert paper_runs(tasks, fake_records(tasks)) == []
    assert paper_section([]) == ""


def test_results_md_of_the_paper_batch_ends_with_the_section(tmp_path):
    batch = load_batch("paper")
    tasks = expand_batch(batch)
    records = fake_records(tasks)
    files = _write_outputs(tmp_path, batch, tasks, records)
    text = files["markdown"].read_text()
    table, section = text.split(f"## {HEADING}")
    assert table.startswith("# Batch paper") and table.count("| s-flat |") == 6
    assert rows(f"## {HEADING}{section}", 3)[("proposed", "paper")][0] == "1.87e-03"
    assert paper_table("figure8").values("proposed")["e_x_rms"] == 1.87e-3

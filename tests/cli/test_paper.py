"""``ssmr paper``: a report over the paper batch (tables from its records, figures from logs)."""

import contextlib
import csv
import io
from pathlib import Path

import pytest

from ssmr_mj import cli
from ssmr_mj.batch import expand_batch, load_batch
from ssmr_mj.batch import worker as batch_worker
from ssmr_mj.cli import paper
from ssmr_mj.run.scenario_run import read_record
from ssmr_mj.task.metrics import PAPER_METRIC_KEYS
from ssmr_mj.task.paper_results import PAPER_CONTROLLERS, paper_table

QUICK_REFERENCE = ["paper", "--plant", "reference", "--quick", "--workers", "1"]
FIGURES = sorted(
    f"reference_fig{n}_{path}_{what}.png"
    for path, (paths_no, errors_no) in (("s", (7, 8)), ("figure8", (9, 10)))
    for n, what in ((paths_no, "paths"), (errors_no, "errors"), (errors_no, "rms_max"))
    + ((errors_no, "torques"),)
)
LABELS = dict(PAPER_CONTROLLERS)
KINDS = {"s-flat": "s", "figure8-flat": "figure8"}


def ssmr(argv):
    """Runs ``ssmr ARGV`` in this process; returns (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


def table_rows(stdout, caption):
    """The rows of the Markdown table under the heading ``### <caption>...``.

    Returns:
        (controller label, source) -> the six cells, as printed.
    """
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"### {caption}"))
    rows = {}
    for line in lines[start + 4 :]:
        if not line.startswith("|"):
            break
        label, source, *cells = (cell.strip() for cell in line.strip("|").split("|"))
        rows[(label, source)] = cells
    return rows


def mtimes(folder):
    return {p.name: p.stat().st_mtime_ns for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """One quick report on the reference plant (6 runs: S 5 s, figure-eight 20 s)."""
    out = tmp_path_factory.mktemp("paper") / "out"
    rc, stdout, stderr = ssmr([*QUICK_REFERENCE, "--out", str(out)])
    return out, rc, stdout, stderr


def test_quick_report_prints_both_tables_and_writes_a_log_per_run_and_the_figures(report):
    out, rc, stdout, stderr = report
    assert rc == 0, stderr
    assert stdout.startswith("batch paper-reference-quick: 6 runs (6 completed); ran 6, skipped 0")
    assert "Table 2" in stdout and "Table 3" in stdout and "plant=mujoco" not in stdout
    assert "| kinematics | paper | 3.21e-04 |" in stdout  # the paper's values sit beside ours
    assert "| proposed | paper | 1.87e-03 |" in stdout
    runs = sorted(p.stem for p in (out / "runs").glob("*.json"))
    assert len(runs) == 6
    assert sorted(p.stem for p in (out / "logs").glob("*.mcap")) == runs
    assert sorted(p.name for p in (out / paper.FIGURES_DIR).glob("*.png")) == FIGURES


def test_table_numbers_are_the_batch_records_and_results_csv(report):
    out, _, stdout, _ = report
    with (out / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    for row in rows:
        record = read_record(out, row["run_id"])
        assert record["status"] == row["status"] == "completed"
        for key in PAPER_METRIC_KEYS:
            assert float(row[key]) == record["metrics"][key]  # csv: repr, bit-exact
        table = paper_table(KINDS[row["scenario"]])
        label = LABELS[row["controller"]]
        rows = table_rows(stdout, f"Table {table.number}")
        assert rows[(label, "ours, reference")] == [
            f"{float(row[k]):.2e}" for k in PAPER_METRIC_KEYS
        ]
        assert rows[(label, "paper")] == [f"{v:.2e}" for v in table.rows[label]]


def test_second_report_resumes_and_draws_the_figures_from_the_logs(report):
    out, _, first, _ = report
    before = (mtimes(out / "runs"), mtimes(out / "logs"))
    for png in (out / paper.FIGURES_DIR).glob("*.png"):
        png.unlink()
    rc, stdout, stderr = ssmr([*QUICK_REFERENCE, "--out", str(out)])
    assert rc == 0, stderr
    assert "batch paper-reference-quick: 6 runs (6 completed); ran 0, skipped 6 in" in stdout
    assert (mtimes(out / "runs"), mtimes(out / "logs")) == before
    # Nothing ran this time, so the figures can only come from the logs.
    assert sorted(p.name for p in (out / paper.FIGURES_DIR).glob("*.png")) == FIGURES
    for caption in ("Table 2", "Table 3"):
        assert table_rows(stdout, caption) == table_rows(first, caption)


def test_other_options_are_refused_in_that_folder(report):
    out, *_ = report
    before = mtimes(out / "runs")
    rc, stdout, stderr = ssmr([*QUICK_REFERENCE, "--preset", "paper", "--out", str(out)])
    assert rc == 2 and stdout == ""
    assert stderr.count("\n") == 1
    assert "holds batch 'paper-reference-quick'" in stderr
    assert "not batch 'paper-reference-preset-paper-quick'" in stderr
    assert mtimes(out / "runs") == before


def test_no_options_is_the_paper_batch_in_make_demos_folder():
    batch = paper.paper_batch()
    ids = [t.run_id for t in expand_batch(batch)]
    assert batch.name == "paper"
    assert ids == [t.run_id for t in expand_batch(load_batch("paper"))]
    assert paper.default_out(batch) == Path("out/batch-paper")
    # An option that changes no run keeps the batch (and its folder).
    assert paper.paper_batch(lookahead_m=0.3).name == "paper"


@pytest.mark.parametrize(
    ("options", "name", "changed"),
    [
        ({"preset": "paper"}, "paper-preset-paper", {"dynamic_arc", "coordinated_arc"}),
        ({"lookahead_m": 0.5}, "paper-L0.5", set(LABELS)),
        ({"quick": True}, "paper-quick", set(LABELS)),
    ],
)
def test_options_change_the_run_ids_and_the_folder(tmp_path, options, name, changed):
    default = {t.run_id for t in expand_batch(paper.paper_batch())}
    batch = paper.paper_batch(scratch=tmp_path, **options)
    assert batch.name == name and paper.default_out(batch) == Path(f"out/batch-{name}")
    tasks = expand_batch(batch)
    assert len(tasks) == 12
    for task in tasks:  # the kinematics baseline has no chassis preset: its runs stay
        assert (task.run_id not in default) == (task.labels["controller"] in changed)


def test_plant_restricts_the_sweep_to_the_same_runs():
    tasks = expand_batch(paper.paper_batch())
    mujoco = expand_batch(paper.paper_batch(plant="mujoco"))
    assert [t.run_id for t in mujoco] == [t.run_id for t in tasks if t.scenario.plant == "mujoco"]
    assert paper.paper_batch(plant="mujoco").name == "paper-mujoco"


def test_quick_lengths(tmp_path):
    tasks = expand_batch(paper.paper_batch(quick=True, scratch=tmp_path))
    durations = {t.labels["scenario"]: t.scenario.resolved_duration_s() for t in tasks}
    assert durations == {"s-flat": 5.0, "figure8-flat": 20.0}


def test_a_failed_run_is_na_in_the_table_and_exit_1(tmp_path, monkeypatch):
    monkeypatch.setitem(paper.QUICK_DURATION_S, "s", 0.2)
    monkeypatch.setitem(paper.QUICK_DURATION_S, "figure8", 0.2)
    real = batch_worker.run_scenario

    def run_scenario(scenario, **kwargs):
        if scenario.controller.name == "coordinated_arc":
            raise RuntimeError("boom")
        return real(scenario, **kwargs)

    monkeypatch.setattr(batch_worker, "run_scenario", run_scenario)
    rc, stdout, stderr = ssmr([*QUICK_REFERENCE, "--out", str(tmp_path / "out")])
    assert rc == 1
    assert stderr == "ssmr paper: 2 of 6 runs failed or diverged (n/a in the tables)\n"
    for caption in ("Table 2", "Table 3"):
        rows = table_rows(stdout, caption)
        assert rows[("proposed", "ours, reference (failed)")] == ["n/a"] * 6
        for label in ("kinematics", "dynamics"):
            assert "n/a" not in rows[(label, "ours, reference")]
    assert stdout.count("  proposed, reference: failed: RuntimeError: boom") == 2


def test_bad_lookahead_is_one_line_before_anything_is_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, stdout, stderr = ssmr(["paper", "--lookahead", "nan"])
    assert rc == 2 and stdout == ""
    assert stderr == "ssmr paper: error: --lookahead: must be in (0, 2] m, got nan\n"
    assert list(tmp_path.iterdir()) == []

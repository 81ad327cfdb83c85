"""The batch figures: every varying dimension is readable, every point is its run's metric."""

import csv
import json
import zlib

import numpy as np
import pytest

from ssmr_mj.batch import expand_batch, load_batch, run_batch
from ssmr_mj.batch.figures import (
    FIGURE_METRICS,
    MAX_VARIANTS,
    _save,
    comparison_figure,
    figure_runs,
    layout,
    write_figures,
)

SWEPT = """
[batch]
name = "swept"
scenarios = ["s-flat", "s-low-mu"]
controllers = ["kinematic_pid", "dynamic_arc", "coordinated_arc"]

[batch.set]
duration_s = 1.5

[sweep]
plant = ["reference", "mujoco"]
seed = [0, 1]

[monte_carlo]
draws = 3
seed = 1
parameters = ["robot.drive_damping_nms"]
"""

SMALL = """
[batch]
name = "small"
scenarios = ["s-flat", "s-low-mu"]
controllers = ["kinematic_pid", "coordinated_arc"]

[batch.set]
duration_s = 1.0
plant = "reference"

[sweep]
seed = [0, 1]
"""


def fake_records(tasks, diverged=()):
    """A record per run with distinct made-up metrics (no simulation: the layout is tested)."""
    records = []
    for task in tasks:
        if task.run_id in diverged:
            records.append({"run_id": task.run_id, "status": "diverged at t=0.7 s", "metrics": {}})
            continue
        base = 1e-4 * (1 + zlib.crc32(task.run_id.encode()) % 1000)
        metrics = {m: base * (k + 1) for k, m in enumerate(FIGURE_METRICS)}
        records.append({"run_id": task.run_id, "status": "completed", "metrics": metrics})
    return records


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    folder = tmp_path_factory.mktemp("swept")
    (folder / "swept.toml").write_text(SWEPT)
    batch = load_batch(folder / "swept.toml")
    tasks = expand_batch(batch)
    diverged = {tasks[5].run_id}
    return batch, tasks, fake_records(tasks, diverged), diverged


def scatter_points(fig):
    """(gid, x, y) of every scatter point drawn, over all axes."""
    out = []
    for ax in fig.axes:
        for collection in ax.collections:
            for x, y in collection.get_offsets():
                out.append((collection.get_gid(), float(x), float(y), ax))
    return out


def test_scenario_figure_facets_the_plant_marks_the_seed_and_boxes_the_draws(swept):
    batch, tasks, records, diverged = swept
    runs = [r for r in figure_runs(tasks, records) if r.scenario == "s-low-mu"]
    assert len(runs) == 3 * 2 * 2 * 3  # controllers x plants x seeds x draws
    fig, sidecar = comparison_figure(
        runs, FIGURE_METRICS, title="t", draw_keys=["draw", "robot.drive_damping_nms"]
    )
    # Columns: one per plant, titled; rows: one per metric.
    assert sidecar["facet"] == {"key": "plant", "values": ["reference", "mujoco"]}
    assert len(fig.axes) == len(FIGURE_METRICS) * 2
    assert [ax.get_title() for ax in fig.axes[:2]] == ["plant = reference", "plant = mujoco"]
    # Markers: one per seed, named in the legend with the controllers and the draws.
    assert sidecar["variant_keys"] == ["seed"]
    assert sidecar["variants"] == [{"seed": "0"}, {"seed": "1"}]
    kinds = [entry["kind"] for entry in sidecar["legend"]]
    assert kinds == ["controller"] * 3 + ["variant"] * 2 + ["draws"]
    legend_texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend_texts[:5] == [
        "kinematic_pid",
        "dynamic_arc",
        "coordinated_arc",
        "seed=0",
        "seed=1",
    ]
    assert legend_texts[5].startswith("3 Monte Carlo draws")
    # What does not vary is in the title, not drawn; what varies is not in the title.
    assert "terrain=low-mu" in sidecar["title"] and "duration 1.5 s" in sidecar["title"]
    assert "plant=" not in sidecar["title"] and "seed=" not in sidecar["title"]
    # Every run is in every row: a point with its own metric value.
    by_id = {r.run_id: r for r in runs}
    for metric in FIGURE_METRICS:
        panels = [p for p in sidecar["panels"] if p["metric"] == metric]
        drawn = [pt["run_id"] for p in panels for pt in p["points"]]
        assert sorted(drawn) == sorted(by_id)
        for panel in panels:
            for point in panel["points"]:
                run = by_id[point["run_id"]]
                assert point["value"] == run.metrics[metric]
                assert panel["facet"] == run.dims["plant"]
                assert point["controller"] == run.controller
                assert sidecar["variants"][point["variant"]] == {"seed": str(run.dims["seed"])}
    # The artists hold exactly the sidecar's points (a box per 3 draws on one spot).
    artists = sorted((g, round(x, 12), y) for g, x, y, _ in scatter_points(fig))
    listed = sorted(
        (f"{pt['controller']}|{pt['variant']}", round(pt["x"], 12), pt["value"])
        for p in sidecar["panels"]
        for pt in p["points"]
    )
    assert artists == listed


def test_a_diverged_run_is_an_x_at_the_top_of_its_panel(swept):
    batch, tasks, records, diverged = swept
    (bad,) = diverged
    scenario = next(t for t in tasks if t.run_id == bad).labels["scenario"]
    runs = [r for r in figure_runs(tasks, records) if r.scenario == scenario]
    fig, sidecar = comparison_figure(runs, FIGURE_METRICS, title="t", draw_keys=["draw"])
    missing = [x for p in sidecar["panels"] for x in p["not_completed"]]
    assert [m["run_id"] for m in missing] == [bad] * len(FIGURE_METRICS)
    assert sidecar["legend"][-1]["kind"] == "not_completed"
    red_x = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(red_x) == len(FIGURE_METRICS)


def test_metric_figure_puts_scenarios_on_x_and_names_their_own_settings(swept):
    batch, tasks, records, _ = swept
    runs = figure_runs(tasks, records)
    fig, sidecar = comparison_figure(runs, ["e_pos_rms"], title="t", draw_keys=["draw"])
    labels = [t["label"] for t in sidecar["x_ticks"]]
    # The terrain differs between the scenarios: under each name, not in the title.
    assert labels == ["s-flat\n(terrain flat)", "s-low-mu\n(terrain low-mu)"]
    assert "terrain" not in sidecar["title"]
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == labels


def test_paper_batch_tells_the_plants_apart():
    """The complaint: e_pos_rms.png drew both plants' points alike, with nothing to tell."""
    batch = load_batch("paper")
    tasks = expand_batch(batch)
    records = fake_records(tasks)
    fig, sidecar = comparison_figure(figure_runs(tasks, records), ["e_pos_rms"], title="t")
    assert sidecar["facet"]["values"] == ["reference", "mujoco"]
    assert sidecar["variants"] == [{}]  # nothing else varies: no marker legend
    assert [e["kind"] for e in sidecar["legend"]] == ["controller"] * 3
    for panel in sidecar["panels"]:
        plants = {
            next(t for t in tasks if t.run_id == p["run_id"]).scenario.plant
            for p in panel["points"]
        }
        assert plants == {panel["facet"]} and len(panel["points"]) == 6
    assert "terrain=flat" in sidecar["title"]


def test_run_batch_writes_a_figure_per_scenario_whose_points_are_results_csv(tmp_path):
    (tmp_path / "small.toml").write_text(SMALL)
    report = run_batch(
        load_batch(tmp_path / "small.toml"), out_dir=tmp_path / "out", backend="inline"
    )
    plots = tmp_path / "out" / "plots"
    names = sorted(p.name for p in report.files["plots"])
    assert names == sorted(
        ["scenario-s-flat.png", "scenario-s-low-mu.png"] + [f"{m}.png" for m in FIGURE_METRICS]
    )
    with (tmp_path / "out" / "results.csv").open(newline="") as f:
        table = {row["run_id"]: row for row in csv.DictReader(f)}
    for name in names:
        sidecar = json.loads((plots / name).with_suffix(".json").read_text())
        # plant is the same in every run: stated, not drawn; the seed (alone) is the columns
        assert "plant=reference" in sidecar["title"] and sidecar["variant_keys"] == []
        assert sidecar["facet"] == {"key": "seed", "values": ["0", "1"]}
        for panel in sidecar["panels"]:
            for point in panel["points"]:
                row = table[point["run_id"]]
                assert point["value"] == float(row[panel["metric"]])  # csv: repr, exact
                assert point["controller"] == row["controller"]
        assert sum(len(p["points"]) for p in sidecar["panels"]) == (
            4 * len(FIGURE_METRICS) if name.startswith("scenario-") else 8
        )
    assert not list(plots.glob("*.part*"))


def test_the_written_sidecar_is_exactly_what_was_drawn(swept, tmp_path):
    # The points are streamed into the file row by row (the driver keeps no dict per point):
    # the file must parse to the same data as the sidecar, diverged runs and draws included.
    batch, tasks, records, _ = swept
    runs = figure_runs(tasks, records)
    fig, sidecar = comparison_figure(runs, FIGURE_METRICS, title="t", draw_keys=["draw"])
    written = _save(fig, sidecar, tmp_path / "all.png")
    expected = json.loads(json.dumps(sidecar, default=list))
    assert json.loads(written.with_suffix(".json").read_text()) == expected
    assert sum(len(p["points"]) for p in expected["panels"]) == (len(runs) - 1) * 4
    assert any(p["not_completed"] for p in expected["panels"])
    point = expected["panels"][0]["points"][-1]
    assert sidecar["panels"][0]["points"][-1] == point  # indexing reads the same rows


def test_write_figures_of_nothing_writes_nothing(tmp_path):
    batch = load_batch("paper")
    assert write_figures(tmp_path / "plots", batch, [], []) == []
    assert not (tmp_path / "plots").exists()


def test_jitter_keeps_draws_apart(swept):
    batch, tasks, records, _ = swept
    runs = [r for r in figure_runs(tasks, records) if r.scenario == "s-flat" and r.completed]
    fig, sidecar = comparison_figure(runs, ["e_x_rms"], title="t", draw_keys=["draw"])
    assert sum(len(p["points"]) for p in sidecar["panels"]) == len(runs) == 35
    for panel in sidecar["panels"]:
        xs = [pt["x"] for pt in panel["points"]]
        assert len(set(np.round(xs, 9))) == len(xs)  # no point on another


def test_one_scenario_writes_only_its_figure(tmp_path):
    (tmp_path / "one.toml").write_text(
        '[batch]\nname = "one"\nscenarios = ["s-flat"]\n[batch.set]\nplant = "reference"\n'
    )
    batch = load_batch(tmp_path / "one.toml")
    tasks = expand_batch(batch)
    files = write_figures(tmp_path / "plots", batch, tasks, fake_records(tasks))
    assert [p.name for p in files] == ["scenario-s-flat.png"]
    sidecar = json.loads(files[0].with_suffix(".json").read_text())
    assert [p["metric"] for p in sidecar["panels"]] == list(FIGURE_METRICS)
    assert sidecar["facet"]["key"] is None and sidecar["variants"] == [{}]
    assert "plant=reference" in sidecar["title"]


def test_a_metric_without_a_value_is_listed_not_drawn(tmp_path):
    batch = load_batch("paper")
    tasks = [
        t
        for t in expand_batch(batch)
        if t.labels["scenario"] == "s-flat" and t.scenario.plant == "reference"
    ]  # three controllers
    records = fake_records(tasks)
    records[0]["metrics"]["e_r_rms"] = float("nan")  # e.g. a metric with nothing to score
    records[1]["metrics"]["e_r_rms"] = None
    (png,) = write_figures(tmp_path / "plots", batch, tasks, records)
    sidecar = json.loads(png.with_suffix(".json").read_text())
    (panel,) = [p for p in sidecar["panels"] if p["metric"] == "e_r_rms"]
    assert panel["missing"] == [
        {"run_id": tasks[0].run_id, "value": None},
        {"run_id": tasks[1].run_id, "value": None},
    ]
    assert [p["run_id"] for p in panel["points"]] == [tasks[2].run_id]


def test_a_sweep_of_many_values_is_one_distribution_not_a_marker_each(tmp_path):
    # 40 seeds: more values than MAX_VARIANTS, so one cloud (and box) per controller instead
    # of 40 legend entries and a scatter call each (a 10,000-run sweep stays linear).
    (tmp_path / "many.toml").write_text(
        '[batch]\nscenarios = ["s-flat"]\ncontrollers = ["kinematic_pid", "dynamic_arc"]\n'
        '[batch.set]\nduration_s = 1.0\nplant = "reference"\n[sweep]\nseed = '
        f"{list(range(40))}\n"
    )
    tasks = expand_batch(load_batch(tmp_path / "many.toml"))
    runs = figure_runs(tasks, fake_records(tasks))
    lay = layout(runs)
    assert 40 > MAX_VARIANTS and lay.draw_keys == ["seed"] and lay.variants == [{}]
    fig, sidecar = comparison_figure(runs, ["e_x_rms"], title="many", draw_keys=[])
    points = scatter_points(fig)
    assert len(points) == 80  # every run still drawn
    assert len({gid for gid, *_ in points}) == 2  # in one collection per controller

"""The batch's comparison figures (``<out>/plots/``): every run's metrics, controllers side by side.

Two kinds, drawn by one function:

- ``scenario-<name>.png``: one per scenario, a row per metric of ``FIGURE_METRICS``; in each
  panel the controllers stand side by side (the x axis).
- ``<metric>.png``: one per metric, every scenario along the x axis, the controllers side by
  side within each (only for two scenarios or more).

What varies between the runs of a figure is drawn, and only that. The controller is the
colour (the same in every figure). Of the other dimensions (the batch's sweep keys, such as
``plant``, ``terrain.seed`` or a swept gain), the first with at most ``MAX_FACETS`` values is a
column of panels per value (``plant`` first, if it varies); each combination of the remaining
ones is a marker, named in the legend. Monte Carlo draws, and a dimension with more values
than ``MAX_VARIANTS``, are a distribution: their points and, from three on, a box. A run
that diverged or failed has no metric: it is an ``x`` at the top of
its panel. What does not vary (plant, terrain, seed, run length, a sweep key with one value)
is stated in the title. In the ``<metric>`` figures a scenario's own settings that differ
between scenarios (a plant, a terrain) are written under its name on the x axis.

Beside every figure, ``<name>.json`` holds exactly what is drawn (each point's run id,
controller, variant, x and value, the facets, the legend), for checking and for other tools.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import sys
import textwrap
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ssmr_mj.batch.expand import RunTask
from ssmr_mj.batch.spec import BatchSpec
from ssmr_mj.run.scenario_run import STATUS_COMPLETED, atomic_file
from ssmr_mj.scenario.core import Scenario
from ssmr_mj.task.metrics import METRIC_UNITS

FIGURE_METRICS = ("e_x_rms", "e_y_rms", "e_r_rms", "e_pos_rms")
"""Metrics of the figures: a row each in the scenario figures, a figure each otherwise."""

MAX_FACETS = 6
"""A dimension with more values than this is drawn as markers, not as columns of panels."""

MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "h", "<", ">", "p", "d", "8")
"""Marker of each variant, in order (then again, unfilled)."""

MAX_VARIANTS = 2 * len(MARKERS)
"""A dimension with more values than this is drawn as a distribution (points and a box, as
Monte Carlo draws), not as one marker per value: the figures' cost stays linear in runs."""

FACET_FIRST = "plant"
"""The dimension that becomes the columns when it varies (the plants differ most)."""

_LABEL_KEYS = ("scenario", "controller")
"""Labels that are not dimensions: the figure's own layout (files, x axis, colour)."""


@dataclass(frozen=True, slots=True)
class FigureRun:
    """One run as the figures see it (the driver holds one per run until the figures are drawn).

    Attributes:
        run_id: its id.
        scenario: the scenario's name.
        controller: the controller's name.
        dims: its sweep and draw labels (key path -> value), as the batch table has them.
        setting: what the scenario sets that a reader needs (plant, terrain, seed, length, L),
            less what ``dims`` holds; runs with the same setting share one dict.
        status: the record's status.
        metrics: the record's metrics.
    """

    run_id: str
    scenario: str
    controller: str
    dims: dict[str, Any]
    setting: dict[str, str]
    status: str
    metrics: dict[str, float] = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """The run reached its duration (it has metrics)."""
        return self.status == STATUS_COMPLETED


def scenario_setting(scenario: Scenario) -> dict[str, str]:
    """Returns the settings a figure names: plant, terrain, seed, run length, L."""
    terrain = scenario.terrain.preset or "custom"
    terrain_seed = scenario.terrain.fields.get("seed")
    if terrain_seed is not None:
        terrain = f"{terrain} (seed {terrain_seed})"
    return {
        "plant": scenario.plant,
        "terrain": terrain,
        "seed": str(scenario.seed),
        "duration": f"{scenario.resolved_duration_s():.4g} s",
        "L": f"{scenario.lookahead_m:g} m",
    }


@functools.lru_cache(maxsize=1024)
def _shared_setting(items: tuple[tuple[str, str], ...]) -> dict[str, str]:
    """Returns one dict per distinct setting, shared by the runs that have it (read only)."""
    return dict(items)


def figure_runs(tasks: Sequence[RunTask], records: Sequence[dict[str, Any]]) -> list[FigureRun]:
    """Returns the batch's runs (in table order) with what the figures need of them."""
    runs = []
    for task, record in zip(tasks, records, strict=True):
        dims = {k: v for k, v in task.labels.items() if k not in _LABEL_KEYS}
        runs.append(
            FigureRun(
                run_id=task.run_id,
                scenario=str(task.labels.get("scenario", task.scenario.name)),
                controller=str(task.labels.get("controller", task.scenario.controller.name)),
                dims=dims,
                setting=_shared_setting(
                    tuple(
                        (k, v) for k, v in scenario_setting(task.scenario).items() if k not in dims
                    )
                ),
                # interned: the records' decoded keys and status are new strings per run
                status=sys.intern(str(record.get("status", "failed"))),
                metrics={sys.intern(k): v for k, v in (record.get("metrics") or {}).items()},
            )
        )
    return runs


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str | int | bool):
        return str(value)
    return json.dumps(value)


@dataclass
class Layout:
    """Which dimension goes where in one figure.

    Attributes:
        facet: the dimension of the columns, or None (one column).
        facet_values: its values (as text), in first-seen order.
        variant_keys: the dimensions of the markers.
        variants: each combination of ``variant_keys`` (as text), in first-seen order.
        draw_keys: the Monte Carlo dimensions (a distribution, not a marker).
        constant: dimension -> the one value it has in every run of the figure.
        slot_notes: scenario -> its settings that differ between the figure's scenarios.
    """

    facet: str | None
    facet_values: list[str]
    variant_keys: list[str]
    variants: list[dict[str, str]]
    draw_keys: list[str]
    constant: dict[str, str]
    slot_notes: dict[str, str]

    def facet_of(self, run: FigureRun) -> str:
        """Returns the column value of ``run`` ("" with no facet)."""
        return "" if self.facet is None else _text(run.dims[self.facet])

    def variant_of(self, run: FigureRun) -> int:
        """Returns the index of ``run``'s marker."""
        return self.variants.index({k: _text(run.dims.get(k)) for k in self.variant_keys})


def layout(runs: Sequence[FigureRun], draw_keys: Sequence[str] = ()) -> Layout:
    """Returns how the runs' varying dimensions are drawn (see the module docstring).

    Args:
        runs: the runs of one figure.
        draw_keys: the batch's Monte Carlo keys (``draw`` and the drawn key paths).
    """
    keys = list(dict.fromkeys(k for run in runs for k in run.dims))
    values = {k: list(dict.fromkeys(_text(run.dims.get(k)) for run in runs)) for k in keys}
    varying = [k for k in keys if len(values[k]) > 1]
    # A dimension with more values than there are markers is a distribution too (a sweep of
    # 1000 seeds is one cloud per controller, not 1000 legend entries and 4000 scatter calls).
    many = [k for k in varying if len(values[k]) > MAX_VARIANTS]
    draws = [k for k in varying if k in draw_keys or k in many]
    categorical = [k for k in varying if k not in draws]
    facets = [k for k in categorical if len(values[k]) <= MAX_FACETS]
    facet = FACET_FIRST if FACET_FIRST in facets else next(iter(facets), None)
    variant_keys = [k for k in categorical if k != facet]
    variants = list(
        {
            json.dumps(v, sort_keys=False): v
            for v in ({k: _text(run.dims.get(k)) for k in variant_keys} for run in runs)
        }.values()
    )
    constant = {k: values[k][0] for k in keys if len(values[k]) == 1}
    # A scenario's own settings: constant in the figure -> the title; else under its name.
    settings = list(dict.fromkeys(k for run in runs for k in run.setting))
    per_scenario: dict[str, dict[str, str]] = {}
    for run in runs:
        per_scenario.setdefault(run.scenario, run.setting)
    notes: dict[str, list[str]] = {s: [] for s in per_scenario}
    for name in settings:
        if name in keys and name not in constant:
            continue  # a swept dimension, drawn
        seen = {run.setting.get(name) for run in runs}  # within a scenario only labels vary
        if len(seen) == 1:
            constant.setdefault(name, next(iter(seen)) or "")
        else:
            for scenario, setting in per_scenario.items():
                notes[scenario].append(f"{name} {setting.get(name)}")
    return Layout(
        facet=facet,
        facet_values=values[facet] if facet else [""],
        variant_keys=variant_keys,
        variants=variants,
        draw_keys=draws,
        constant=constant,
        slot_notes={s: ", ".join(n) for s, n in notes.items() if n},
    )


def _pyplot() -> Any:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _marker(index: int) -> tuple[str, bool]:
    """Returns (marker, filled) of variant ``index``."""
    return MARKERS[index % len(MARKERS)], (index // len(MARKERS)) % 2 == 0


def _describe(pairs: dict[str, str]) -> str:
    return ", ".join(f"{k} {v}" if k in ("duration", "L") else f"{k}={v}" for k, v in pairs.items())


def _draw_text(lay: Layout, runs: Sequence[FigureRun]) -> str:
    """Returns what the Monte Carlo points are ("" without draws)."""
    if not lay.draw_keys:
        return ""
    draws = {_text(run.dims.get("draw")) for run in runs}
    spans = []
    for key in lay.draw_keys:
        if key == "draw":
            continue
        vals = [float(run.dims[key]) for run in runs if isinstance(run.dims.get(key), int | float)]
        if vals:
            spans.append(f"{key} {min(vals):.3g}..{max(vals):.3g}")
    what = f"{len(draws)} Monte Carlo draws"
    return what + (f" ({', '.join(spans)})" if spans else "") + ": points, box from 3 on"


def comparison_figure(
    runs: Sequence[FigureRun],
    metrics: Sequence[str],
    *,
    title: str,
    draw_keys: Sequence[str] = (),
) -> tuple[Any, dict[str, Any]]:
    """Draws ``metrics`` of ``runs``: a row per metric, a column per facet value.

    The x axis holds the scenarios (one slot each), and within a slot the controllers side by
    side; a figure of one scenario labels the controllers on the x axis instead.

    Args:
        runs: the runs (table order sets the order of scenarios and controllers).
        metrics: metric keys, one row each (log scale).
        title: the figure's first title line (the constant dimensions follow).
        draw_keys: the batch's Monte Carlo keys.

    Returns:
        (the matplotlib figure, the sidecar: exactly what is drawn, as plain data).
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D

    lay = layout(runs, draw_keys)
    scenarios = list(dict.fromkeys(run.scenario for run in runs))
    controllers = list(dict.fromkeys(run.controller for run in runs))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {c: colours[i % len(colours)] for i, c in enumerate(controllers)}
    n_c, n_v = len(controllers), len(lay.variants)
    slot_w = 0.8 / n_c
    var_w = slot_w * 0.8 / n_v

    def x_of(run: FigureRun) -> float:
        s, c = scenarios.index(run.scenario), controllers.index(run.controller)
        v = lay.variant_of(run)
        return s + (c - (n_c - 1) / 2) * slot_w + (v - (n_v - 1) / 2) * var_w

    n_rows, n_cols = len(metrics), len(lay.facet_values)
    # one scenario: room for the controllers' names; more: for the scenarios' names
    slot_in = 0.9 * n_c if len(scenarios) == 1 else max(1.2, 0.3 * n_c)
    width = max(6.0, (0.8 + slot_in * len(scenarios)) * n_cols)
    fig, axes = plt.subplots(
        n_rows,
        n_cols,
        figsize=(width, 2.3 * n_rows + 1.8),
        squeeze=False,
        sharey="row",
        sharex=True,
        layout="constrained",
    )
    panels = []
    for row, metric in enumerate(metrics):
        for col, facet in enumerate(lay.facet_values):
            ax = axes[row][col]
            ax.set_yscale("log")  # before the points: autoscaling on a log axis from the start
            cell = [run for run in runs if lay.facet_of(run) == facet]
            panel = _draw_panel(ax, cell, metric, lay, x_of, colour, var_w)
            panels.append({"metric": metric, "facet": facet, "row": row, "col": col, **panel})
            if row == 0 and lay.facet is not None:
                ax.set_title(f"{lay.facet} = {facet}", fontsize=9)
            if col == 0:
                ax.set_ylabel(f"{metric} ({METRIC_UNITS.get(metric, '')})", fontsize=8)
            ax.grid(True, axis="y", alpha=0.25)
            ax.tick_params(which="both", labelsize=7)
    ticks = _x_ticks(scenarios, controllers, lay, slot_w)
    for col in range(n_cols):
        ax = axes[-1][col]
        ax.set_xticks([t["x"] for t in ticks], [t["label"] for t in ticks], fontsize=7)
        if len(scenarios) > 1:
            plt.setp(ax.get_xticklabels(), rotation=20, ha="right")
        ax.set_xlim(-0.5, len(scenarios) - 0.5)

    handles, legend = [], []
    for c in controllers:
        handles.append(Line2D([], [], ls="", marker="o", color=colour[c]))
        legend.append({"kind": "controller", "label": c, "colour": colour[c]})
    if lay.variant_keys:
        for i, variant in enumerate(lay.variants):
            marker, filled = _marker(i)
            fill = "full" if filled else "none"
            handles.append(Line2D([], [], ls="", marker=marker, color="0.3", fillstyle=fill))
            legend.append({"kind": "variant", "label": _describe(variant), "marker": marker})
    draw_text = _draw_text(lay, runs)
    if draw_text:
        handles.append(Line2D([], [], ls="", marker=".", color="0.3"))
        legend.append({"kind": "draws", "label": draw_text})
    if any(p["not_completed"] for p in panels):
        handles.append(Line2D([], [], ls="", marker="x", color="red"))
        legend.append({"kind": "not_completed", "label": "diverged or failed: no metric"})
    fig.legend(
        handles,
        [textwrap.fill(entry["label"], 40) for entry in legend],
        loc="outside lower center",
        ncol=min(4, len(legend)),
        fontsize=8,
        frameon=False,
    )
    constant = _describe(lay.constant)
    full_title = title + (f"\n{constant}" if constant else "")
    fig.suptitle(full_title, fontsize=10)
    sidecar = {
        "title": full_title,
        "constant": lay.constant,
        "facet": {"key": lay.facet, "values": lay.facet_values if lay.facet else []},
        "variant_keys": lay.variant_keys,
        "variants": lay.variants,
        "draw_keys": lay.draw_keys,
        "x_ticks": ticks,
        "legend": legend,
        "panels": panels,
    }
    return fig, sidecar


def _x_ticks(
    scenarios: list[str], controllers: list[str], lay: Layout, slot_w: float
) -> list[dict[str, Any]]:
    """Returns the x ticks: the controllers (one scenario) or the scenarios."""
    if len(scenarios) == 1:
        n_c = len(controllers)
        return [
            {"x": (c - (n_c - 1) / 2) * slot_w, "label": name} for c, name in enumerate(controllers)
        ]
    ticks = []
    for s, name in enumerate(scenarios):
        note = lay.slot_notes.get(name)
        ticks.append({"x": float(s), "label": f"{name}\n({note})" if note else name})
    return ticks


def _draw_panel(
    ax: Any,
    runs: list[FigureRun],
    metric: str,
    lay: Layout,
    x_of: Any,
    colour: dict[str, str],
    var_w: float,
) -> dict[str, Any]:
    """Draws one panel: a point per run (a box from three runs on one spot); returns its data."""
    groups: dict[tuple[str, str, int], list[FigureRun]] = {}
    not_completed = []
    missing = []
    for run in runs:
        if not run.completed:
            not_completed.append(
                {"run_id": run.run_id, "controller": run.controller, "status": run.status}
            )
            ax.plot(
                [x_of(run)],
                [0.96],
                ls="",
                marker="x",
                color="red",
                transform=ax.get_xaxis_transform(),
            )
            not_completed[-1]["x"] = x_of(run)
            continue
        value = run.metrics.get(metric)
        if value is None or not math.isfinite(value) or value <= 0:
            # no value (NaN is stored as None, as the records do), or not on a log scale
            drawable = value is not None and math.isfinite(value)
            missing.append({"run_id": run.run_id, "value": value if drawable else None})
            continue
        groups.setdefault((run.scenario, run.controller, lay.variant_of(run)), []).append(run)
    points = PanelPoints(metric)
    for (_, controller, variant), members in groups.items():
        x0 = x_of(members[0])
        values = [float(run.metrics[metric]) for run in members]
        xs = _spot_xs(x0, len(members), var_w)
        marker, filled = _marker(variant)
        if len(values) >= 3:
            ax.boxplot(
                values,
                positions=[x0],
                widths=var_w * 0.8,
                showfliers=False,
                manage_ticks=False,
                medianprops={"color": colour[controller]},
            )
        ax.scatter(
            xs,
            values,
            s=22,
            marker=marker,
            facecolors=colour[controller] if filled else "none",
            edgecolors=colour[controller],
            alpha=0.85,
            gid=f"{controller}|{variant}",
        )
        points.add_spot(members, controller, variant, x0, var_w)
    return {"points": points, "not_completed": not_completed, "missing": missing}


def _spot_xs(x0: float, count: int, var_w: float) -> list[float]:
    """Returns the x of each of ``count`` points on the spot at ``x0``.

    A deterministic jitter, so that draws on one spot stay apart.
    """
    offsets = (
        [((k * 0.618) % 1.0 - 0.5) * var_w * 0.7 for k in range(count)] if count > 1 else [0.0]
    )
    return [x0 + o for o in offsets]


class PanelPoints(Sequence[dict[str, Any]]):
    """A panel's points, read as the sidecar's rows: a dict per point, made when read.

    Rows have run_id, scenario, controller, variant, x and value. A dict per point held cost
    the driver ~260 B, four points a run:
    this holds each spot's runs and where it is drawn, and derives x and value as drawn.
    """

    def __init__(self, metric: str) -> None:
        self._metric = metric
        self._spots: list[tuple[Sequence[FigureRun], str, int, float, float]] = []
        self._count = 0

    def add_spot(
        self, members: Sequence[FigureRun], controller: str, variant: int, x0: float, var_w: float
    ) -> None:
        """Appends the points of one spot: its runs in order, drawn at ``_spot_xs(x0, ...)``."""
        self._spots.append((members, controller, variant, x0, var_w))
        self._count += len(members)

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, index: int) -> dict[str, Any]:  # type: ignore[override]
        if not -self._count <= index < self._count:
            raise IndexError(index)
        index %= self._count
        for k, row in enumerate(self):
            if k == index:
                return row
        raise AssertionError("unreachable")

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for members, controller, variant, x0, var_w in self._spots:
            xs = _spot_xs(x0, len(members), var_w)
            for run, x in zip(members, xs, strict=True):
                yield {
                    "run_id": run.run_id,
                    "scenario": run.scenario,
                    "controller": controller,
                    "variant": variant,
                    "x": x,
                    "value": float(run.metrics[self._metric]),
                }


def _save(fig: Any, sidecar: dict[str, Any], path: Path) -> Path:
    """Writes the PNG and its ``.json`` sidecar atomically; closes the figure."""
    plt = _pyplot()
    part = path.with_name(path.stem + ".part.png")
    fig.savefig(part, dpi=110)
    plt.close(fig)
    os.replace(part, path)
    # The points are streamed into the file a row at a time: an indented dump of a large
    # batch's points built as one string (and its chunks) took ~10 kB a run of the driver's
    # memory. The rest is dumped with a placeholder in each panel's place for its points.
    panels = sidecar["panels"]
    skeleton = {
        **sidecar,
        "panels": [{**p, "points": f"{_POINTS_MARK}{i}"} for i, p in enumerate(panels)],
    }
    text = json.dumps(skeleton, indent=1, allow_nan=False, default=str)
    pieces = re.split(re.escape(json.dumps(_POINTS_MARK)[:-1]) + r'(\d+)"', text)
    with atomic_file(path.with_suffix(".json")) as handle:
        handle.write(pieces[0])
        for number, after in zip(pieces[1::2], pieces[2::2], strict=True):
            handle.write("[")
            for k, row in enumerate(panels[int(number)]["points"]):
                handle.write(",\n" if k else "\n")
                handle.write(json.dumps(row, allow_nan=False))
            handle.write("\n]" if panels[int(number)]["points"] else "]")
            handle.write(after)
        handle.write("\n")
    return path


_POINTS_MARK = "\u0000points:"
"""Stands for a panel's points in the sidecar's skeleton (no label holds a NUL)."""


def write_figures(
    out_dir: Path,
    batch: BatchSpec,
    tasks: Sequence[RunTask],
    records: Sequence[dict[str, Any]],
) -> list[Path]:
    """Writes the scenario figures and (with two scenarios or more) the metric figures.

    Args:
        out_dir: the ``plots`` folder (created).
        batch: the batch (its name and Monte Carlo keys).
        tasks: its runs, in table order.
        records: their records, in the same order.

    Returns:
        The PNG files written.
    """
    return write_figure_runs(out_dir, batch, figure_runs(tasks, records))


def write_figure_runs(out_dir: Path, batch: BatchSpec, runs: Sequence[FigureRun]) -> list[Path]:
    """Writes the figures of ``runs`` (``figure_runs``, in table order); see ``write_figures``.

    The batch engine builds the runs one at a time from the records on disk.
    """
    if not runs:
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    draw_keys = ["draw", *batch.monte_carlo.ranges] if batch.monte_carlo else []
    present = {k for run in runs for k in run.metrics}
    metrics = [m for m in FIGURE_METRICS if m in present] or list(FIGURE_METRICS[:1])
    files = []
    for scenario in dict.fromkeys(run.scenario for run in runs):
        mine = [run for run in runs if run.scenario == scenario]
        fig, sidecar = comparison_figure(
            mine,
            metrics,
            title=f"batch {batch.name}, scenario {scenario}: the controllers side by side",
            draw_keys=draw_keys,
        )
        files.append(_save(fig, sidecar, out_dir / f"scenario-{scenario}.png"))
    if len(files) == 1:
        return files  # one scenario: its figure already holds every metric of every run
    for metric in metrics:
        fig, sidecar = comparison_figure(
            runs, [metric], title=f"batch {batch.name}: {metric} per scenario", draw_keys=draw_keys
        )
        files.append(_save(fig, sidecar, out_dir / f"{metric}.png"))
    return files

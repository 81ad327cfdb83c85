"""``ssmr paper``: the paper's Tables 2 and 3 and Figures 7-10, a report over the paper batch.

Runs (or resumes) the paper batch (``scenarios/paper.toml``: the S (42) and figure-eight (43)
paths x the three controllers x both plants) through the batch engine into ``--out``, one
``.mcap`` log per run, then prints our e_x, e_y (m) and e_r (m/s) next to the paper's printed
values, read from the run records (the section of ``results.md``, ``ssmr_mj.batch.paper_table``),
and draws plots in the style of Figures 7-10 (paths; errors over time; their RMS and max beside
the paper's; the four motor torques) from the run logs into ``<out>/figures/``.

With no options it runs the paper batch itself, into the folder ``make demo`` uses
(``out/batch-paper``): after ``make demo`` nothing is computed again, and the numbers are
those of ``ssmr batch paper``. ``--plant`` keeps one plant of the batch's plant sweep,
``--preset`` sets the chassis ARC preset of the two controllers that have one,
``--lookahead`` sets ``lookahead_m`` of every run, and ``--quick`` shortens the runs (S 5 s,
figure-eight 20 s). Each of these makes another batch, ``paper-<options>`` (its runs have
other ids), whose default folder is ``out/batch-paper-<options>``.

Exit codes: 0 every run completed; 1 a run failed or diverged (n/a in the table, the reason
below it); 2 bad input, or ``--out`` holds another batch or is in use; 130 interrupted (the
same command continues).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import math
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from ssmr_mj.batch import BatchSpec, RunTask, expand_batch, load_batch, run_batch
from ssmr_mj.batch.paper_table import paper_runs, paper_section
from ssmr_mj.cli.batch import add_engine_arguments, run_interruptible
from ssmr_mj.controllers.chassis_arc import ChassisArcGains
from ssmr_mj.controllers.presets import default_preset, preset_names
from ssmr_mj.errors import ConfigError, SsmrError
from ssmr_mj.replay import plots
from ssmr_mj.replay.data import load_run
from ssmr_mj.run.registry import BUILTINS, gain_presets
from ssmr_mj.run.scenario_run import STATUS_COMPLETED, log_path, read_record
from ssmr_mj.scenario.core import read_toml, scenario_from_dict
from ssmr_mj.scenario.tomlio import dumps
from ssmr_mj.task.paper_results import PAPER_CONTROLLERS, PAPER_TABLES, PaperTable, paper_table

QUICK_DURATION_S = {"s": 5.0, "figure8": 20.0}
"""Run lengths of ``--quick`` per trajectory kind (a smoke test, not the paper's runs), s."""

PAPER_BATCH = "paper"
"""The library batch this command reports on (``scenarios/paper.toml``)."""

DEFAULT_PRESET = default_preset(ChassisArcGains)
"""The chassis ARC's own default preset: asking for it changes no run."""

PRESET_CONTROLLERS = tuple(name for name in BUILTINS if "chassis" in gain_presets(name))
"""The controllers with a chassis ARC (``--preset`` sets their ``chassis.preset`` gain)."""

FIGURES_DIR = "figures"
"""Sub-folder of ``--out`` for the Figures 7-10 plots (the batch's own are in ``plots/``)."""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``paper`` sub-command."""
    p = subparsers.add_parser(
        "paper",
        help="the paper's Tables 2-3, Figures 7-10 from the paper batch",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out",
        default=None,
        help="batch folder (default out/batch-paper, or out/batch-paper-<options> with options)",
    )
    p.add_argument(
        "--plant",
        default="both",
        choices=("both", "reference", "mujoco"),
        help="run and report this plant only (restricts the batch's plant sweep)",
    )
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=preset_names(ChassisArcGains))
    p.add_argument(
        "--lookahead", type=float, default=None, help="L, m (default: the scenarios' own, 0.3)"
    )
    p.add_argument("--quick", action="store_true", help="short runs: S 5 s, figure-eight 20 s")
    p.add_argument("--no-plots", action="store_true", help="skip the Figures 7-10 plots")
    add_engine_arguments(p, force_help="rerun every run (see ssmr batch --force)")
    p.set_defaults(func=run)


# --------------------------------------------------------------------------------------------
# the batch
# --------------------------------------------------------------------------------------------
def _quick_scenarios(files: tuple[Path, ...], scratch: Path) -> tuple[Path, ...]:
    """Writes each scenario with its ``--quick`` duration into ``scratch``; returns the copies.

    ``[batch.set]`` gives every run one value, and the two paths need two lengths: the
    copies keep their file names (the table's scenario labels), and only their content goes
    into the run ids.
    """
    copies = []
    for file in files:
        raw = read_toml(file)
        kind = scenario_from_dict(raw, source=str(file), name=file.stem).trajectory.kind
        if kind not in QUICK_DURATION_S:
            raise ConfigError(f"--quick: {file} has trajectory {kind!r}, with no quick length")
        raw["duration_s"] = QUICK_DURATION_S[kind]
        copies.append(scratch / file.name)
        copies[-1].write_text(dumps(raw), encoding="utf-8")
    return tuple(copies)


def paper_batch(
    *,
    plant: str = "both",
    preset: str = DEFAULT_PRESET,
    lookahead_m: float | None = None,
    quick: bool = False,
    scratch: Path | None = None,
) -> BatchSpec:
    """Returns the paper batch, with the command's options applied.

    A batch whose runs differ from the paper batch's is renamed ``paper-<options>``, so it
    never shares a folder (manifest, tables) with the paper batch; options that change no run
    (``--lookahead 0.3``) keep the name.

    Args:
        plant: both, or the one plant the sweep keeps.
        preset: chassis ARC preset of ``PRESET_CONTROLLERS``.
        lookahead_m: L of every run, m; None: the scenarios' own.
        quick: ``QUICK_DURATION_S`` instead of the full paths.
        scratch: folder for the ``--quick`` scenario copies (must outlive the batch's run).

    Raises:
        ConfigError: a bad option (one line).
    """
    base = load_batch(PAPER_BATCH)
    changes: dict[str, Any] = {}
    parts: list[str] = []
    if plant != "both":
        changes["sweep"] = {**base.sweep, "plant": (plant,)}
        parts.append(plant)
    if preset != DEFAULT_PRESET:
        gains = copy.deepcopy(base.gains)
        for name in PRESET_CONTROLLERS:
            table = gains.setdefault(name, {})
            table["chassis"] = {**table.get("chassis", {}), "preset": preset}
        changes["gains"] = gains
        parts.append(f"preset-{preset}")
    if lookahead_m is not None:
        changes["sets"] = {**base.sets, "lookahead_m": lookahead_m}
        parts.append(f"L{lookahead_m!r}")
    if quick:
        if scratch is None:
            raise ValueError("paper_batch: quick needs a scratch folder")
        changes["scenarios"] = _quick_scenarios(base.scenarios, scratch)
        parts.append("quick")
    batch = replace(base, **changes)
    if parts and _run_ids(batch) != _run_ids(base):
        options = "-".join(parts)
        batch = replace(
            batch, name=f"{base.name}-{options}", description=f"{base.description} ({options})"
        )
    return batch


def _run_ids(batch: BatchSpec) -> list[str]:
    return [task.run_id for task in expand_batch(batch)]


def default_out(batch: BatchSpec) -> Path:
    """Returns the default ``--out``: ``out/batch-<batch name>`` (``make demo``'s for paper)."""
    return Path("out") / f"batch-{batch.name}"


# --------------------------------------------------------------------------------------------
# the tables
# --------------------------------------------------------------------------------------------
def paper_cells(tasks: list[RunTask]) -> dict[tuple[str, str], dict[str, RunTask]]:
    """Returns the batch's runs by (plant, trajectory kind), then by the paper's row label.

    Plants in the batch's order, tables in ``PAPER_TABLES`` order, rows in
    ``PAPER_CONTROLLERS`` order; runs that are none of these cells are left out.
    """
    by_key = {
        (t.scenario.plant, t.scenario.trajectory.kind, t.scenario.controller.name): t for t in tasks
    }
    plants = dict.fromkeys(t.scenario.plant for t in tasks)
    cells: dict[tuple[str, str], dict[str, RunTask]] = {}
    for plant in plants:
        for table in PAPER_TABLES:
            row = {
                label: by_key[(plant, table.path, name)]
                for name, label in PAPER_CONTROLLERS
                if (plant, table.path, name) in by_key
            }
            if row:
                cells[(plant, table.path)] = row
    return cells


def _completed(record: dict[str, Any] | None) -> bool:
    return record is not None and record.get("status") == STATUS_COMPLETED


# --------------------------------------------------------------------------------------------
# the figures
# --------------------------------------------------------------------------------------------
def _plots(
    out: Path, plant: str, table: PaperTable, runs: dict[str, Any], metrics: dict[str, dict]
) -> list[Path]:
    """Draws Figures 7/9 (paths) and 8/10 (errors, RMS and max, torques) of one plant and path.

    Args:
        out: folder of the figures (created).
        plant: plant name (in the titles and file names).
        table: the paper's table of the path.
        runs: row label -> ``ssmr_mj.replay.data.RunData`` of the run's log.
        metrics: row label -> the run record's metrics (the bars).
    """
    out.mkdir(parents=True, exist_ok=True)
    paths_no, errors_no = table.figures
    where = f"{table.caption}, {plant} plant"
    stem = f"{plant}_fig{{}}_{table.path}_{{}}.png"
    paper = {label: table.values(label) for label in metrics}
    figures = (
        (plots.path_figure(runs, title=f"Figure {paths_no} style: {where}"), paths_no, "paths"),
        (
            plots.errors_figure(runs, title=f"Figure {errors_no} style: {where}"),
            errors_no,
            "errors",
        ),
        (
            plots.metrics_bars_figure(
                metrics,
                paper,
                title=f"Figure {errors_no} / Table {table.number}: RMS and max, ours ({plant} "
                "plant, solid) and the paper's (hatched)",
            ),
            errors_no,
            "rms_max",
        ),
        (plots.torques_figure(runs, title=f"motor torques: {where}"), errors_no, "torques"),
    )
    return [plots.save_figure(fig, out / stem.format(no, what)) for fig, no, what in figures]


def _load_logs(out: Path, row: dict[str, RunTask], records: dict[str, Any]) -> dict[str, Any]:
    """Returns row label -> the log's ``RunData`` of each completed run (a bad log: a note)."""
    runs = {}
    for label, task in row.items():
        if not _completed(records[task.run_id]):
            continue
        try:
            runs[label] = load_run(log_path(out, task.run_id))
        except SsmrError as error:  # e.g. a log left on another Ray node: the table stands
            print(f"ssmr paper: no curve of {label} in the figures: {error}", file=sys.stderr)
    return runs


# --------------------------------------------------------------------------------------------
# the command
# --------------------------------------------------------------------------------------------
def run(args: argparse.Namespace) -> int:
    """Runs or resumes the paper batch, prints Tables 2 and 3, draws the figures.

    Returns:
        0 if every run completed, 1 if any failed or diverged, 130 if interrupted.
    """
    return run_interruptible("paper", lambda: _run(args), "the same command continues")


def _run(args: argparse.Namespace) -> int:
    lookahead = args.lookahead
    if lookahead is not None and not (math.isfinite(lookahead) and 0 < lookahead <= 2):
        raise ConfigError(f"--lookahead: must be in (0, 2] m, got {lookahead}")
    scratch_dir = tempfile.TemporaryDirectory(prefix="ssmr-paper-") if args.quick else None
    with scratch_dir or contextlib.nullcontext():
        batch = paper_batch(
            plant=args.plant,
            preset=args.preset,
            lookahead_m=lookahead,
            quick=args.quick,
            scratch=Path(scratch_dir.name) if scratch_dir else None,
        )
        out = Path(args.out) if args.out else default_out(batch)
        report = run_batch(
            batch,
            out_dir=out,
            backend=args.backend,
            workers=args.workers,
            address=args.address,
            resume=True,
            force=args.force,
            progress=args.progress,
        )
    counts = ", ".join(f"{n} {s}" for s, n in sorted(report.counts.items()))
    print(
        f"batch {batch.name}: {len(report.tasks)} runs ({counts}); ran {len(report.ran)}, "
        f"skipped {len(report.skipped)} in {report.wall_s:.1f} s; folder {out}\n"
    )
    records = {t.run_id: read_record(out, t.run_id) for t in report.tasks}
    scenario = report.tasks[0].scenario
    print(f"chassis preset {args.preset}, L = {scenario.lookahead_m:g} m\n")
    chosen = paper_runs(
        report.tasks, [records[t.run_id] or {} for t in report.tasks], full_length=False
    )
    print(paper_section(chosen))
    for run in chosen:
        record = run.record
        if not _completed(record):
            status = record.get("status", "no record") if record else "no record"
            reason = record.get("reason", "") if record else ""
            where = f"{run.label}, {run.task.scenario.plant}"
            print(f"  {where}: {status}: {reason} (run {run.task.run_id})")
    if not args.no_plots:
        for (plant, path), row in paper_cells(report.tasks).items():
            runs = _load_logs(out, row, records)
            if runs:
                metrics = {label: records[row[label].run_id]["metrics"] for label in runs}
                table = paper_table(path)
                assert table is not None  # paper_cells keeps the paper's paths only
                for file in _plots(out / FIGURES_DIR, plant, table, runs, metrics):
                    print(f"  wrote {file}")
        print()
    print(f"tables of every metric: {report.files['markdown']}, {report.files['csv']}")
    bad = sum(1 for record in records.values() if not _completed(record))
    if bad:
        print(
            f"ssmr paper: {bad} of {len(records)} runs failed or diverged (n/a in the tables)",
            file=sys.stderr,
        )
        return 1
    return 0

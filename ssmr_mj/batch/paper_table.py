"""The batch's runs of the paper's setting beside the paper's Tables 2 and 3 (Markdown).

``results.md`` of every batch ends with this section when some of its runs are the paper's
setting (``paper_setting``): a paper path with its own parameters, at its full length, on flat
ground, the nominal robot, no events, started on the path, and one of the paper's three
controllers. ``ssmr paper`` prints the same section for its batch (with ``full_length=False``
for ``--quick``, whose headings then say the length). Each row is one source: "paper" (as
printed, ``ssmr_mj.task.paper_results``) or "ours, <plant>" and what else distinguishes the run
(a swept key, a seed), with the same six metrics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ssmr_mj.batch.expand import RunTask
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.run.scenario_run import STATUS_COMPLETED
from ssmr_mj.scenario.core import Scenario
from ssmr_mj.task.metrics import METRIC_UNITS, PAPER_METRIC_KEYS
from ssmr_mj.task.paper_results import PAPER_CONTROLLERS, PAPER_TABLES, paper_label, paper_table
from ssmr_mj.terrain import make_terrain

HEADING = "Beside the paper's Tables 2 and 3"
"""The section's heading in ``results.md``."""

UNITS_NOTE = (
    "The paper prints no units: e_x and e_y are read as m, e_r as m/s (docs/model.md §9.3; "
    "ours is the slip a skid turn needs, so it cannot come near the paper's)."
)


@dataclass(frozen=True)
class PaperRun:
    """A run of the paper's setting.

    Attributes:
        task: the run.
        record: its record.
        label: the paper's row label of its controller.
    """

    task: RunTask
    record: dict[str, Any]
    label: str


def paper_setting(scenario: Scenario, *, full_length: bool = True) -> bool:
    """Returns whether ``scenario`` is one of the paper's runs (up to plant, L, gains, seed).

    Args:
        scenario: the resolved scenario.
        full_length: also require the path's full length (``default_duration_s``).
    """
    trajectory = scenario.trajectory
    if paper_table(trajectory.kind) is None or trajectory.params:
        return False
    if paper_label(scenario.controller.name) is None or scenario.events:
        return False
    if scenario.start.kind != "trajectory" or scenario.true_robot() != RobotParams():
        return False
    flat = make_terrain("flat").to_dict()
    terrain = scenario.terrain_params().to_dict()
    if {k: v for k, v in terrain.items() if k != "seed"} != {
        k: v for k, v in flat.items() if k != "seed"
    }:
        return False
    default = float(trajectory.build().default_duration_s)
    return not full_length or math.isclose(scenario.resolved_duration_s(), default)


def paper_runs(
    tasks: Sequence[RunTask], records: Sequence[dict[str, Any]], *, full_length: bool = True
) -> list[PaperRun]:
    """Returns the runs of the paper's setting, in table order (see ``paper_setting``)."""
    out = []
    for task, record in zip(tasks, records, strict=True):
        if paper_setting(task.scenario, full_length=full_length):
            label = paper_label(task.scenario.controller.name)
            assert label is not None
            out.append(PaperRun(task=task, record=record or {}, label=label))
    return out


def _fmt(value: Any) -> str:
    if not isinstance(value, int | float) or not math.isfinite(value):
        return "n/a"
    return f"{value:.2e}"


def _distinct(runs: Sequence[PaperRun]) -> list[str]:
    """Returns the label keys (other than scenario, controller, plant) that differ in ``runs``."""
    keys = list(dict.fromkeys(k for r in runs for k in r.task.labels))
    keys = [k for k in keys if k not in ("scenario", "controller", "plant")]
    return [k for k in keys if len({repr(r.task.labels.get(k)) for r in runs}) > 1]


def _source(run: PaperRun, keys: Sequence[str]) -> str:
    extra = "".join(f", {k}={run.task.labels.get(k)}" for k in keys)
    status = run.record.get("status", "no record")
    note = "" if status == STATUS_COMPLETED else f" ({status.split(':')[0]})"
    return f"ours, {run.task.scenario.plant}{extra}{note}"


def paper_section(runs: Sequence[PaperRun], *, level: int = 2) -> str:
    """Returns the Markdown section: per paper path and length, the paper's rows and ours.

    Args:
        runs: runs of the paper's setting (``paper_runs``); none: "".
        level: Markdown heading level of the section (its tables one below).
    """
    if not runs:
        return ""
    head = "#" * level
    units = [f"{k} ({METRIC_UNITS.get(k, '')})" for k in PAPER_METRIC_KEYS]
    lines = [f"{head} {HEADING}", "", UNITS_NOTE, ""]
    for table in PAPER_TABLES:
        mine = [r for r in runs if r.task.scenario.trajectory.kind == table.path]
        lengths = dict.fromkeys(r.task.scenario.resolved_duration_s() for r in mine)
        for length in lengths:
            group = [r for r in mine if r.task.scenario.resolved_duration_s() == length]
            scenarios = ", ".join(dict.fromkeys(str(r.task.labels.get("scenario")) for r in group))
            default = float(group[0].task.scenario.trajectory.build().default_duration_s)
            span = f"{length:.4g} s" + (
                "" if math.isclose(length, default) else f", not the full {default:.4g} s"
            )
            lines += [
                f"{head}# Table {table.number}: {table.caption}, {span} ({scenarios})",
                "",
                "| controller | source | " + " | ".join(units) + " |",
                "|" + "---|" * (2 + len(units)),
            ]
            keys = _distinct(group)
            for _, label in PAPER_CONTROLLERS:
                cells = [_fmt(v) for v in table.rows[label]]
                lines.append(f"| {label} | paper | " + " | ".join(cells) + " |")
                for run in (r for r in group if r.label == label):
                    metrics = run.record.get("metrics") or {}
                    done = run.record.get("status") == STATUS_COMPLETED
                    cells = [_fmt(metrics.get(k) if done else None) for k in PAPER_METRIC_KEYS]
                    lines.append(f"| {label} | {_source(run, keys)} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)

"""The fault table of docs/results.md, made from a ``ssmr batch faults`` results.csv.

``python -m ssmr_mj.docs_tables --faults out/faults/results.csv`` writes it into
docs/results.md between the ``faults`` markers (``--check`` only says whether it is stale).
The batch takes minutes, so the table is not rewritten by a plain ``make docs``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from pathlib import Path

CONTROLLER_COLUMNS = (
    ("kinematic_pid", "kinematics"),
    ("dynamic_arc", "dynamics"),
    ("coordinated_arc", "proposed"),
)
"""Controllers in column order, with their headers."""

LOST_M = 0.5
"""A run whose e_pos_max is above this is marked lost, m."""


def _number(value: float) -> str:
    return f"{value:.2g}"


def _float(text: str) -> float:
    return float(text) if text not in ("", "None") else math.nan


def _cell(row: dict[str, str]) -> str:
    if row["status"] != "completed":
        return row["status"]
    rms, peak = _float(row["e_pos_rms"]), _float(row["e_pos_max"])
    lost = " (lost)" if peak > LOST_M else ""
    return f"{_number(rms)} / {_number(peak)}{lost}"


def _across(by: dict, name: str, key: str, fmt: Callable[[float], str]) -> str:
    """Returns ``key`` of each controller's run of scenario ``name``, "a / b / c" ("-": none)."""
    out = []
    for controller, _ in CONTROLLER_COLUMNS:
        row = by.get((name, controller))
        ok = row is not None and row["status"] == "completed"
        out.append(fmt(_float(row[key])) if ok else "-")
    return " / ".join(out)


def _by_scenario(rows: Sequence[dict[str, str]]) -> tuple[dict, list[str]]:
    """Returns the rows by (scenario, controller), and the scenarios in first-seen order."""
    by = {(r["scenario"], r["controller"]): r for r in rows}
    return by, list(dict.fromkeys(r["scenario"] for r in rows))


def _markdown(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def _proposed_extra(row: dict[str, str] | None) -> list[str]:
    if row is None or row["status"] != "completed":
        return ["-", "-"]
    latency = _float(row["fault_detection_latency_s"])
    return [f"{_float(row['path_coverage']):.2f}", "-" if math.isnan(latency) else f"{latency:.2f}"]


def fault_table(rows: Sequence[dict[str, str]]) -> str:
    """Returns the markdown table of a fault batch, one row per scenario.

    Cells: e_pos RMS / max of each controller, the path error RMS of each, and the proposed
    controller's path coverage and detection latency.

    Args:
        rows: the batch's results.csv rows (one plant).
    """
    by, scenarios = _by_scenario(rows)
    header = ["scenario", *(h for _, h in CONTROLLER_COLUMNS)]
    header += ["path error RMS (same order)", "proposed coverage", "detection latency (s)"]
    table = []
    for name in scenarios:
        cells = [name]
        cells += [_cell(by[(name, c)]) if (name, c) in by else "-" for c, _ in CONTROLLER_COLUMNS]
        cells.append(_across(by, name, "path_error_rms", _number))
        cells += _proposed_extra(by.get((name, "coordinated_arc")))
        table.append(cells)
    return _markdown(header, table)


def effort_table(rows: Sequence[dict[str, str]]) -> str:
    """Returns the torque effort of a fault batch, one row per scenario.

    Cells, each kinematics / dynamics / proposed: motor-torque total variation per second
    (N m/s), share of wheel-samples at the torque limit, and motor energy (J).

    Args:
        rows: the batch's results.csv rows (one plant).
    """
    by, scenarios = _by_scenario(rows)
    columns = (
        ("torque_tv_per_s", "torque TV (N m/s)", _number),
        ("torque_limit_fraction", "at limit", lambda v: f"{v:.1%}"),
        ("energy_j", "energy (J)", lambda v: f"{v:.0f}"),
    )
    header = ["scenario", *(title for _, title, _ in columns)]
    table = [[name, *(_across(by, name, k, fmt) for k, _, fmt in columns)] for name in scenarios]
    return _markdown(header, table)


def read_rows(path: Path) -> list[dict[str, str]]:
    """Returns the rows of a results.csv."""
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))

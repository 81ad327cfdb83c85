"""The fault table of docs/results.md, made from a ``ssmr batch faults`` results.csv.

``python -m ssmr_mj.batch.fault_table out/faults/results.csv docs/results.md`` rewrites the
block between the ``faults`` markers (``ssmr_mj.docs_tables.markers``); ``--check`` only says
whether it is stale. The batch takes minutes, so this is not part of ``make docs``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from ssmr_mj.docs_tables import committed_table, number, replace_table

TABLE_NAME = "faults"
"""The block's name in docs/results.md."""

CONTROLLER_COLUMNS = (
    ("kinematic_pid", "kinematics"),
    ("dynamic_arc", "dynamics"),
    ("coordinated_arc", "proposed"),
)
"""Controllers in column order, with their headers."""

LOST_M = 0.5
"""A run whose e_pos_max is above this is marked lost, m."""


def _float(text: str) -> float:
    return float(text) if text not in ("", "None") else math.nan


def _cell(row: dict[str, str]) -> str:
    if row["status"] != "completed":
        return row["status"]
    rms, peak = _float(row["e_pos_rms"]), _float(row["e_pos_max"])
    lost = " (lost)" if peak > LOST_M else ""
    return f"{number(rms, 2)} / {number(peak, 2)}{lost}"


def _path_errors(by: dict, name: str) -> str:
    out = []
    for controller, _ in CONTROLLER_COLUMNS:
        row = by.get((name, controller))
        ok = row is not None and row["status"] == "completed"
        out.append(number(_float(row["path_error_rms"]), 2) if ok else "-")
    return " / ".join(out)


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
    by = {(r["scenario"], r["controller"]): r for r in rows}
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    header = ["scenario", *(h for _, h in CONTROLLER_COLUMNS)]
    header += ["path error RMS (same order)", "proposed coverage", "detection latency (s)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name in scenarios:
        cells = [name]
        cells += [_cell(by[(name, c)]) if (name, c) in by else "-" for c, _ in CONTROLLER_COLUMNS]
        cells.append(_path_errors(by, name))
        cells += _proposed_extra(by.get((name, "coordinated_arc")))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def read_rows(path: Path) -> list[dict[str, str]]:
    """Returns the rows of a results.csv."""
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrites (or checks) the fault table; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m ssmr_mj.batch.fault_table", description=__doc__
    )
    parser.add_argument("results_csv", type=Path, help="results.csv of `ssmr batch faults`")
    parser.add_argument("doc", type=Path, help="the markdown file holding the block")
    parser.add_argument("--check", action="store_true", help="only report a stale table")
    args = parser.parse_args(argv)
    try:
        table = fault_table(read_rows(args.results_csv))
        text = args.doc.read_text(encoding="utf-8")
        stale = committed_table(text, TABLE_NAME) != table
    except (OSError, KeyError, ValueError) as error:
        print(f"fault_table: error: {error}", file=sys.stderr)
        return 2
    if stale and not args.check:
        args.doc.write_text(replace_table(text, TABLE_NAME, table), encoding="utf-8")
    print(f"{args.doc}: table {TABLE_NAME} {'stale' if stale else 'up to date'}")
    return 1 if stale and args.check else 0


if __name__ == "__main__":
    sys.exit(main())

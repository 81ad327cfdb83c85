"""What a batch writes: the manifest (JSON) and the results table (CSV, Markdown).

Every file is written atomically (``<name>.part``, then a rename), so a killed batch leaves
either the previous version or the new one, never half a file. The table holds only what the
runs compute (no wall-clock times), so the same batch gives the same table byte for byte on
every backend and after ``--resume``. The figures are ``ssmr_mj.batch.figures``'.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ssmr_mj.run.scenario_run import STATUS_COMPLETED, write_text_atomic
from ssmr_mj.task.metrics import METRIC_UNITS, PAPER_METRIC_KEYS

MARKDOWN_METRICS = (*PAPER_METRIC_KEYS, "e_pos_rms", "e_pos_max")
"""Metric columns of the Markdown table (the CSV has them all)."""

_FIXED_COLUMNS = ("run_id", "scenario", "controller", "plant")


def label_columns(labels: Sequence[dict[str, Any]]) -> list[str]:
    """Returns the sweep / Monte Carlo columns in first-seen order."""
    out: list[str] = []
    for row in labels:
        for key in row:
            if key not in _FIXED_COLUMNS and key not in out:
                out.append(key)
    return out


def metric_columns(records: Sequence[dict[str, Any]]) -> list[str]:
    """Returns every metric name present, in ``METRIC_UNITS`` order, extras sorted after."""
    present = {k for r in records for k in (r.get("metrics") or {})}
    known = [k for k in METRIC_UNITS if k in present]
    return known + sorted(present - set(known))


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str | int | bool):
        return str(value)
    return json.dumps(value)


def table_rows(
    records: Sequence[dict[str, Any]], labels: Sequence[dict[str, Any]]
) -> tuple[list[str], list[list[str]]]:
    """Returns the header and the rows (strings) of the results table, one row per run."""
    extra = label_columns(labels)
    metrics = metric_columns(records)
    header = [*_FIXED_COLUMNS, *extra, "status", "reason", "final_time_s", *metrics]
    rows = []
    for record, label in zip(records, labels, strict=True):
        values = {
            "run_id": record.get("run_id"),
            "scenario": label.get("scenario"),
            "controller": label.get("controller"),
            "plant": record.get("plant"),
            **{k: label.get(k) for k in extra},
            "status": record.get("status"),
            "reason": record.get("reason", ""),
            "final_time_s": record.get("final_time_s"),
        }
        m = record.get("metrics") or {}
        rows.append([_cell(values[h]) if h in values else _cell(m.get(h)) for h in header])
    return header, rows


def write_csv(path: Path, records: Sequence[dict], labels: Sequence[dict]) -> None:
    """Writes the results table as CSV (floats with ``repr``: bit-exact)."""
    header, rows = table_rows(records, labels)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    write_text_atomic(path, buffer.getvalue())


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}" if math.isfinite(value) else str(value)
    return str(value).replace("|", "\\|")


def write_markdown(
    path: Path,
    records: Sequence[dict],
    labels: Sequence[dict],
    *,
    title: str,
    sections: Sequence[str] = (),
) -> None:
    """Writes the results table as Markdown: one row per run, the paper's metrics, status.

    Args:
        path: the ``results.md`` file.
        records: the run records, in table order.
        labels: their labels, in the same order.
        title: the heading.
        sections: more Markdown after the table (e.g. ``paper_table.paper_section``).
    """
    extra = label_columns(labels)
    metrics = [k for k in MARKDOWN_METRICS if k in metric_columns(records)]
    units = [f"{k} ({METRIC_UNITS.get(k, '')})" for k in metrics]
    header = ["scenario", "controller", "plant", *extra, "status", *units, "run_id"]
    lines = [f"# {title}", "", "| " + " | ".join(header) + " |"]
    lines.append("|" + "---|" * len(header))
    for record, label in zip(records, labels, strict=True):
        m = record.get("metrics") or {}
        status = record.get("status", "")
        if status != STATUS_COMPLETED and record.get("reason"):
            status = f"{status}: {record['reason'][:80]}"
        cells = [
            label.get("scenario"),
            label.get("controller"),
            record.get("plant", ""),
            *(label.get(k) for k in extra),
            status,
            *(m.get(k) for k in metrics),
            f"`{record.get('run_id')}`",
        ]
        lines.append("| " + " | ".join(_fmt(c) for c in cells) + " |")
    counts: dict[str, int] = {}
    for record in records:
        counts[record.get("status", "?")] = counts.get(record.get("status", "?"), 0) + 1
    lines += ["", "Runs: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())), ""]
    lines += [section for section in sections if section]
    write_text_atomic(path, "\n".join(lines))


def write_manifest(path: Path, manifest: dict[str, Any]) -> None:
    """Writes the manifest JSON atomically."""
    write_text_atomic(path, json.dumps(manifest, indent=1, allow_nan=False) + "\n")

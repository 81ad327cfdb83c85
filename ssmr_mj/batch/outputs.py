"""What a batch writes: the manifest (JSON) and the results table (CSV, Markdown).

Every file is written atomically (``<name>.part``, then a rename), so a killed batch leaves
either the previous version or the new one, never half a file. The table holds only what the
runs compute (no wall-clock times), so the same batch gives the same table byte for byte on
every backend and after ``--resume``.

Everything is written row by row from an iterator of runs (``ResultTables``,
``write_manifest``'s ``runs``): no table is held in memory, and the time is linear in runs.
The figures are ``ssmr_mj.batch.figures``'.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ssmr_mj.run.scenario_run import STATUS_COMPLETED, atomic_file
from ssmr_mj.task.metrics import METRIC_UNITS, PAPER_METRIC_KEYS

MARKDOWN_METRICS = (*PAPER_METRIC_KEYS, "e_pos_rms", "e_pos_max")
"""Metric columns of the Markdown table (the CSV has them all)."""

_FIXED_COLUMNS = ("run_id", "scenario", "controller", "plant")


def label_columns(labels: Iterable[dict[str, Any]]) -> list[str]:
    """Returns the sweep / Monte Carlo columns in first-seen order."""
    out: list[str] = []
    for row in labels:
        for key in row:
            if key not in _FIXED_COLUMNS and key not in out:
                out.append(key)
    return out


def metric_columns(records: Iterable[dict[str, Any]]) -> list[str]:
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


def _row_values(
    record: dict[str, Any], label: dict[str, Any], extra: Sequence[str]
) -> dict[str, Any]:
    return {
        "run_id": record.get("run_id"),
        "scenario": label.get("scenario"),
        "controller": label.get("controller"),
        "plant": record.get("plant"),
        **{k: label.get(k) for k in extra},
        "status": record.get("status"),
        "reason": record.get("reason", ""),
        "final_time_s": record.get("final_time_s"),
    }


def csv_header(extra: Sequence[str], metrics: Sequence[str]) -> list[str]:
    """Returns the CSV header: the fixed columns, the label columns, the outcome, the metrics."""
    return [*_FIXED_COLUMNS, *extra, "status", "reason", "final_time_s", *metrics]


def csv_row(
    header: Sequence[str], extra: Sequence[str], record: dict[str, Any], label: dict[str, Any]
) -> list[str]:
    """Returns one run's CSV cells under ``header`` (floats with ``repr``: bit-exact)."""
    values = _row_values(record, label, extra)
    m = record.get("metrics") or {}
    return [_cell(values[h]) if h in values else _cell(m.get(h)) for h in header]


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}" if math.isfinite(value) else str(value)
    return str(value).replace("|", "\\|")


class ResultTables:
    """Writes ``results.csv`` and ``results.md`` one run at a time, in table order.

    A context manager: the files appear (atomically) when the block ends without an error.

    Args:
        csv_path: the CSV table (every metric, floats with ``repr``: bit-exact).
        markdown_path: the Markdown table (the paper's metrics and e_pos, 3 digits).
        title: the Markdown heading.
        extra: the sweep / Monte Carlo label columns (``label_columns``).
        metrics: every metric column (``metric_columns`` over all the records).
    """

    def __init__(
        self,
        csv_path: Path,
        markdown_path: Path,
        *,
        title: str,
        extra: Sequence[str],
        metrics: Sequence[str],
    ) -> None:
        self._paths = (csv_path, markdown_path)
        self._title = title
        self._extra = list(extra)
        self._header = csv_header(extra, metrics)
        self._md_metrics = [k for k in MARKDOWN_METRICS if k in metrics]
        self._counts: dict[str, int] = {}
        self._stack = contextlib.ExitStack()
        self.sections: list[str] = []
        """More Markdown after the table (e.g. ``paper_table.paper_section``), set before the
        block ends."""

    def __enter__(self) -> ResultTables:
        """Opens both files (as ``.part``) and writes their headers."""
        csv_file = self._stack.enter_context(atomic_file(self._paths[0]))
        self._md = self._stack.enter_context(atomic_file(self._paths[1]))
        self._csv = csv.writer(csv_file, lineterminator="\n")
        self._csv.writerow(self._header)
        units = [f"{k} ({METRIC_UNITS.get(k, '')})" for k in self._md_metrics]
        header = ["scenario", "controller", "plant", *self._extra, "status", *units, "run_id"]
        self._md.write(f"# {self._title}\n\n| " + " | ".join(header) + " |\n")
        self._md.write("|" + "---|" * len(header) + "\n")
        return self

    def add(self, record: dict[str, Any], label: dict[str, Any]) -> None:
        """Writes one run's row to both tables."""
        self._csv.writerow(csv_row(self._header, self._extra, record, label))
        m = record.get("metrics") or {}
        status = record.get("status", "")
        self._counts[record.get("status", "?")] = self._counts.get(record.get("status", "?"), 0) + 1
        if status != STATUS_COMPLETED and record.get("reason"):
            status = f"{status}: {record['reason'][:80]}"
        cells = [
            label.get("scenario"),
            label.get("controller"),
            record.get("plant", ""),
            *(label.get(k) for k in self._extra),
            status,
            *(m.get(k) for k in self._md_metrics),
            f"`{record.get('run_id')}`",
        ]
        self._md.write("| " + " | ".join(_fmt(c) for c in cells) + " |\n")

    def __exit__(self, *exc: object) -> bool | None:
        """Ends the Markdown table with the counts and puts both files in place."""
        if exc[0] is None:
            counts = ", ".join(f"{n} {s}" for s, n in sorted(self._counts.items()))
            self._md.write(f"\nRuns: {counts}\n")
            sections = [section for section in self.sections if section]
            if sections:
                self._md.write("\n" + "\n".join(sections))
        return self._stack.__exit__(*exc)


def write_manifest(
    path: Path, manifest: dict[str, Any], runs: Iterable[dict[str, Any]] | None = None
) -> None:
    """Writes the manifest JSON atomically; ``runs`` (one entry per run) streamed as its last key.

    Without ``runs`` the manifest's own ``runs`` (if any) is written as it is.
    """
    with atomic_file(path) as handle:
        if runs is None:
            handle.write(json.dumps(manifest, indent=1, allow_nan=False) + "\n")
            return
        head = {k: v for k, v in manifest.items() if k != "runs"}
        text = json.dumps(head, indent=1, allow_nan=False)
        handle.write(text[:-1].rstrip() + (",\n" if head else "") + ' "runs": [')
        for index, entry in enumerate(runs):
            handle.write(("\n  " if index == 0 else ",\n  ") + json.dumps(entry, allow_nan=False))
        handle.write("\n ]\n}\n")

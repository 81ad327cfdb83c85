"""What a batch writes: the manifest (JSON), the results table (CSV, Markdown), summary plots.

Every file is written atomically (``<name>.part``, then a rename), so a killed batch leaves
either the previous version or the new one, never half a file. The table holds only what the
runs compute (no wall-clock times), so the same batch gives the same table byte for byte on
every backend and after ``--resume``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ssmr_mj.run.scenario_run import STATUS_COMPLETED, write_text_atomic
from ssmr_mj.task.metrics import METRIC_UNITS, PAPER_METRIC_KEYS

PLOT_METRICS = ("e_pos_rms", "e_x_rms", "e_y_rms", "e_r_rms")
"""Metrics drawn in the summary plots, one figure each."""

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
    path: Path, records: Sequence[dict], labels: Sequence[dict], *, title: str
) -> None:
    """Writes the results table as Markdown: one row per run, the paper's metrics, status."""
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
    write_text_atomic(path, "\n".join(lines))


def write_manifest(path: Path, manifest: dict[str, Any]) -> None:
    """Writes the manifest JSON atomically."""
    write_text_atomic(path, json.dumps(manifest, indent=1, allow_nan=False) + "\n")


def write_plots(out_dir: Path, records: Sequence[dict], labels: Sequence[dict]) -> list[Path]:
    """Writes one figure per metric of ``PLOT_METRICS``; returns the files.

    Each shows the metric's distribution per scenario and controller: the runs as points, and
    a box where there are at least three.
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [
        (r, lab)
        for r, lab in zip(records, labels, strict=True)
        if r.get("status") == STATUS_COMPLETED
    ]
    scenarios = list(dict.fromkeys(lab["scenario"] for _, lab in done))
    controllers = list(dict.fromkeys(lab["controller"] for _, lab in done))
    files: list[Path] = []
    if not done:
        return files
    out_dir.mkdir(parents=True, exist_ok=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    width = 0.8 / max(1, len(controllers))
    for metric in PLOT_METRICS:
        labelled: set[str] = set()
        fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(scenarios) * len(controllers)), 4.5))
        drawn = False
        for ci, controller in enumerate(controllers):
            for si, scenario in enumerate(scenarios):
                values = [
                    r["metrics"].get(metric)
                    for r, lab in done
                    if lab["scenario"] == scenario and lab["controller"] == controller
                ]
                values = [v for v in values if v is not None and v > 0]
                if not values:
                    continue
                x = si + (ci - (len(controllers) - 1) / 2) * width
                colour = colours[ci % len(colours)]
                if len(values) >= 3:
                    ax.boxplot(
                        values,
                        positions=[x],
                        widths=width * 0.8,
                        showfliers=False,
                        medianprops={"color": colour},
                    )
                # deterministic jitter so overlapping points stay visible
                offsets = [((k * 0.618) % 1.0 - 0.5) * width * 0.6 for k in range(len(values))]
                ax.scatter(
                    [x + o for o in offsets],
                    values,
                    s=14,
                    color=colour,
                    alpha=0.8,
                    label=None if controller in labelled else controller,
                )
                labelled.add(controller)
                drawn = True
        if not drawn:
            plt.close(fig)
            continue
        ax.set_xticks(range(len(scenarios)), scenarios, rotation=20, ha="right")
        ax.set_yscale("log")
        ax.set_ylabel(f"{metric} ({METRIC_UNITS.get(metric, '')})")
        ax.set_title(f"{metric} per scenario and controller")
        ax.legend(fontsize=8)
        ax.grid(True, axis="y", which="both", alpha=0.3)
        fig.tight_layout()
        path = out_dir / f"{metric}.png"
        part = path.with_name(path.stem + ".part.png")
        fig.savefig(part, dpi=110)
        plt.close(fig)
        os.replace(part, path)
        files.append(path)
    return files

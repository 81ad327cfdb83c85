"""Whether a change to the log writer left every logged message alone: two checkouts, one diff.

Runs the same short ``ssmr run`` commands in this checkout and in ``--base ROOT`` (through
``bench/checkout.py``) and compares the two logs record by record: every message in file
order (topic, log and publish time, sequence, bytes), the schemas and channels, every
attachment, and the metadata except what differs from run to run (the wall-clock times, the
git commit, the command line with its output folder). Only the chunks' compressed bytes and
where a chunk ends may differ (a chunk also closes on a wall-clock timer).

    .venv/bin/python bench/log_identity.py --base /work/main
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

if __package__ in (None, ""):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])

import ratios  # noqa: E402

RUNS: dict[str, tuple[str, ...]] = {
    "mujoco-isoc-fig8": (
        "--controller",
        "coordinated_arc",
        "--trajectory",
        "figure8",
        "--terrain",
        "iso-c",
        "--duration",
        "3",
    ),
    "mujoco-flat-s-every-period": ("--trajectory", "s", "--duration", "2", "--log-rate", "1"),
    "reference-s": ("--plant", "reference", "--trajectory", "s", "--duration", "3"),
    "scenario-events": ("--scenario", "s-belt-skip", "--duration", "8.5"),
}
"""Name -> ``ssmr run`` arguments (short runs: both plants, events, every rate)."""

VARYING_METADATA = {"wall_start_utc", "wall_end_utc", "git_commit", "command_line"}
"""Metadata keys that differ between any two runs of the same command."""


def records(path: Path) -> dict[str, Any]:
    """Returns what a log holds, minus what :data:`VARYING_METADATA` names."""
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        messages = [
            (channel.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for _, channel, m in reader.iter_messages(log_time_order=False)
        ]
        attachments = [
            (a.name, a.media_type, a.log_time, a.data) for a in reader.iter_attachments()
        ]
        metadata = [
            (m.name, {k: v for k, v in m.metadata.items() if k not in VARYING_METADATA})
            for m in reader.iter_metadata()
        ]
    assert summary is not None
    schemas = sorted((s.id, s.name, s.encoding, s.data) for s in summary.schemas.values())
    channels = sorted(
        (c.id, c.topic, c.message_encoding, c.schema_id) for c in summary.channels.values()
    )
    return {
        "schemas": schemas,
        "channels": channels,
        "messages": messages,
        "attachments": attachments,
        "metadata": metadata,
    }


def first_difference(a: dict[str, Any], b: dict[str, Any]) -> str | None:
    """Returns where two :func:`records` differ first, or None."""
    for part in a:
        if a[part] == b[part]:
            continue
        if len(a[part]) != len(b[part]):
            return f"{part}: {len(a[part])} against {len(b[part])} records"
        for i, (x, y) in enumerate(zip(a[part], b[part], strict=True)):
            if x != y:
                return f"{part}[{i}]: {str(x)[:200]} against {str(y)[:200]}"
    return None


def run_log(root: str | None, args: tuple[str, ...], out: Path) -> Path:
    """Runs ``ssmr run ARGS --out OUT`` in ``root`` and returns the log it wrote."""
    out.mkdir(parents=True)
    argv = ratios.command(root, "-m", "ssmr_mj.cli", "run", *args, "--out", str(out))
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({done.returncode}):\n{done.stderr}")
    (log,) = out.glob("*.mcap")
    return log


def main() -> None:
    """Prints one line per run: identical, or the first difference; exit 1 if any differ."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--base", metavar="ROOT", required=True, help="the other checkout")
    parser.add_argument("--only", nargs="*", choices=sorted(RUNS), help="these runs only")
    args = parser.parse_args()
    differ = False
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only or RUNS:
            before = records(run_log(args.base, RUNS[name], Path(tmp) / name / "before"))
            after = records(run_log(None, RUNS[name], Path(tmp) / name / "after"))
            where = first_difference(before, after)
            count = len(after["messages"])
            verdict = "identical" if where is None else f"DIFFERENT: {where}"
            print(f"{name}: {verdict} ({count} messages)")
            differ |= where is not None
    raise SystemExit(1 if differ else 0)


if __name__ == "__main__":
    main()

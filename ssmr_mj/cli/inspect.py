"""``ssmr inspect LOG.mcap``: a log's topics, counts, duration, metadata and attachments."""

from __future__ import annotations

import argparse
import warnings

from ssmr_mj.log.mcap import TruncatedLogWarning, open_log

_WIDTH = 100


def _short(text: str, width: int) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 3] + "..."


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"


def summary_lines(path: str) -> list[str]:
    """Returns the one-screen summary of the log at ``path``.

    Raises:
        LogFileError: the file is missing, not a regular file, empty or not MCAP.
        CorruptLogError: the file is damaged (a failed CRC: one line naming the record).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedLogWarning)
        log = open_log(path)
    size = log.path.stat().st_size
    state = (
        f"TRUNCATED ({log.stop_reason}); showing its complete chunks, "
        f"`ssmr recover {path} FIXED.mcap` makes it valid"
        if log.truncated
        else "complete"
    )
    stats = log.topic_stats()
    first, last = log.time_range_ns()
    total = sum(s.message_count for s in stats.values())
    lines = [
        f"{log.path}  {_size(size)}, {state}",
        f"{total} messages, simulated t = {first / 1e9:.3f} .. {last / 1e9:.3f} s "
        f"({(last - first) / 1e9:.3f} s)",
        "",
        f"  {'topic':<18} {'schema':<30} {'messages':>9} {'rate':>10}",
    ]
    for topic, s in stats.items():
        rate = f"{s.rate_hz:.1f} Hz" if s.rate_hz else "-"
        lines.append(f"  {topic:<18} {s.schema_name:<30} {s.message_count:>9} {rate:>10}")
    metadata = log.metadata()
    lines.append("")
    if "status" not in metadata:
        lines.append("status: none recorded (the run did not close: killed or still running)")
    for name, record in metadata.items():
        lines.append(f"metadata {name}:")
        for key, value in record.items():
            lines.append(f"  {key:<20} {_short(value, _WIDTH - 23)}")
    attachments = log.attachment_info()
    lines.append("")
    if attachments:
        listed = ", ".join(f"{name} ({media}, {_size(n)})" for name, media, n in attachments)
        lines.append(f"attachments: {listed}")
    else:
        lines.append("attachments: none")
    return lines


def run(args: argparse.Namespace) -> int:
    """Prints the summary; returns the exit code."""
    print("\n".join(summary_lines(args.log)))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers ``ssmr inspect``."""
    parser = subparsers.add_parser(
        "inspect",
        help="summarise a run log (.mcap)",
        description="Print a run log's topics, message counts, duration, metadata and "
        "attachments; truncated (killed) logs are read up to the torn end.",
    )
    parser.add_argument("log", help="the .mcap file")
    parser.set_defaults(func=run)

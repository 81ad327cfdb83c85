"""``recover``: rewrite what survives of a killed or damaged run's log as a valid MCAP file.

Nothing is dropped silently: a damaged chunk (a failed CRC, bad zstd data, a garbage length)
is skipped and counted, the reading resumes at the next record that verifies
(:func:`ssmr_mj.log.mcap.scan.resync`), so every intact chunk after the damage is kept, and the
report says how many chunks were kept and skipped and where the input ended. Schemas and
channels come from the chunks and, for a closed input, from its summary too, so messages
after a damaged first chunk keep their channel.

The output is written to a hidden temporary file next to it, synced and then linked into
place (``os.link``: fails if the name is taken) or, with ``force``, renamed over it; the
temporary file is removed on every exit path, error or interrupt included. The input is
never written.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

import ssmr_mj
from ssmr_mj.log.mcap.errors import LogFileError, decoding
from ssmr_mj.log.mcap.torn import IntactRecords

RECOVERY_METADATA = "recovery"
"""Name of the metadata record ``recover`` adds: source, messages saved, what was skipped."""

_LISTED = 10  # damage entries listed in the report (the count is always complete)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


@dataclass
class RecoveryReport:
    """What :func:`recover_log` saved and skipped.

    Attributes:
        source: the input file.
        output: the file written.
        messages: messages written to the output.
        chunks_kept: chunks of the input read whole.
        chunks_skipped: damaged chunks skipped (their messages are lost).
        messages_dropped: messages read whose channel definition was lost with a damaged
            chunk (not written).
        skipped_bytes: bytes of the input skipped over damage.
        damage: what was skipped, one entry per damaged stretch (``chunk at offset N fails
            its CRC``...).
        source_complete: the input had its footer (it was closed).
        torn_end: where and why a truncated input ends ("" if it had its footer).
    """

    source: Path
    output: Path
    messages: int = 0
    chunks_kept: int = 0
    chunks_skipped: int = 0
    messages_dropped: int = 0
    skipped_bytes: int = 0
    damage: list[str] = field(default_factory=list)
    source_complete: bool = False
    torn_end: str = ""

    def lines(self) -> list[str]:
        """Returns the report for the terminal: a summary line, then one line per damage."""
        first = (
            f"saved {self.messages} messages from {self.source} to {self.output}: "
            f"{_count(self.chunks_kept, 'chunk')} kept, "
            f"{_count(self.chunks_skipped, 'damaged chunk')} skipped"
        )
        if self.skipped_bytes:
            first += f" ({self.skipped_bytes} bytes)"
        if self.messages_dropped:
            first += f", {_count(self.messages_dropped, 'message')} without a channel dropped"
        out = [first]
        out += [f"  skipped: {text}" for text in self.damage[:_LISTED]]
        if len(self.damage) > _LISTED:
            out.append(f"  ... and {len(self.damage) - _LISTED} more damaged stretches")
        if self.torn_end:
            out.append(f"  the input ends mid-record ({self.torn_end}): its unflushed tail is lost")
        return out


class _Copier:
    """Registers schemas and channels in the output the first time they are needed."""

    def __init__(self, writer: Writer, schemas: dict[int, Schema], channels: dict[int, Channel]):
        self.writer = writer
        self.schemas = schemas
        self.channels = channels
        self.schema_ids: dict[int, int] = {}
        self.channel_ids: dict[int, int] = {}

    def schema(self, schema_id: int) -> int:
        if schema_id not in self.schema_ids:
            schema = self.schemas.get(schema_id)
            self.schema_ids[schema_id] = (
                0
                if schema is None
                else self.writer.register_schema(schema.name, schema.encoding, schema.data)
            )
        return self.schema_ids[schema_id]

    def channel(self, channel_id: int) -> int | None:
        if channel_id not in self.channel_ids:
            channel = self.channels.get(channel_id)
            if channel is None:
                return None
            self.channel_ids[channel_id] = self.writer.register_channel(
                channel.topic,
                channel.message_encoding,
                self.schema(channel.schema_id),
                dict(channel.metadata),
            )
        return self.channel_ids[channel_id]


def _definitions(broken: Path) -> tuple[dict[int, Schema], dict[int, Channel]]:
    """Returns the schemas and channels found outside chunks (a closed file's summary)."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    for record in IntactRecords(broken, salvage=True).records(chunks=False):
        if isinstance(record, Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            channels.setdefault(record.id, record)
    return schemas, channels


def _copy(broken: Path, out: Writer, report: RecoveryReport) -> None:
    """Writes every intact record of ``broken`` to ``out`` and fills in ``report``."""
    schemas, channels = _definitions(broken)
    records = IntactRecords(broken, salvage=True)
    copier = _Copier(out, schemas, channels)
    for record in records:
        if isinstance(record, Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            channels.setdefault(record.id, record)
            copier.channel(record.id)
        elif isinstance(record, Message):
            channel_id = copier.channel(record.channel_id)
            if channel_id is None:  # its channel was in a lost chunk
                report.messages_dropped += 1
                continue
            out.add_message(
                channel_id, record.log_time, record.data, record.publish_time, record.sequence
            )
            report.messages += 1
        elif isinstance(record, Metadata):
            out.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            out.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )
    for channel_id in channels:  # channels without any message surviving still exist
        copier.channel(channel_id)
    walked = records.report
    report.chunks_kept = walked.chunks_kept
    report.chunks_skipped = walked.chunks_skipped
    report.skipped_bytes = walked.skipped_bytes
    report.damage = [damage.problem for damage in walked.damage]
    report.source_complete = records.complete
    if walked.torn_at >= 0:
        report.torn_end = walked.stop_reason
    elif not records.complete and not walked.damage:
        report.torn_end = "no footer: the writer stopped between two records"


def _publish(partial: Path, fixed: Path, force: bool) -> None:
    """Puts the finished file at ``fixed``: never over an existing file unless ``force``."""
    if force:
        os.replace(partial, fixed)
        return
    try:
        os.link(partial, fixed)  # atomic, and fails if the name was taken meanwhile
    except FileExistsError:
        raise LogFileError(f"{fixed}: exists; not overwritten (--force replaces it)") from None
    except OSError:  # no hard links here (some network and FUSE file systems)
        if os.path.lexists(fixed):
            raise LogFileError(f"{fixed}: exists; not overwritten (--force replaces it)") from None
        os.replace(partial, fixed)


def recover_log(
    broken: str | os.PathLike[str], fixed: str | os.PathLike[str], *, force: bool = False
) -> RecoveryReport:
    """Copies every intact chunk's messages, the schemas, channels, metadata and attachments.

    Args:
        broken: the damaged, truncated (or complete) ``.mcap`` file; it is only read.
        fixed: where to write the valid, indexed file (must differ from ``broken``).
        force: replace ``fixed`` if it exists (never ``broken`` itself).

    Returns:
        What was saved and skipped (also written to the output as the ``recovery`` metadata).

    Raises:
        LogFileError: ``broken`` is missing, not a regular file, empty or not MCAP; ``fixed``
            is ``broken``, exists (without ``force``), or cannot be written.
    """
    broken, fixed = Path(broken), Path(fixed)
    IntactRecords(broken)  # checks the input first: a regular, non-empty MCAP file
    if fixed.resolve() == broken.resolve() or (fixed.exists() and os.path.samefile(fixed, broken)):
        raise LogFileError(f"{fixed}: the recovered file must not overwrite the broken one")
    if os.path.lexists(fixed):
        if not force:
            raise LogFileError(f"{fixed}: exists; not overwritten (--force replaces it)")
        if fixed.is_dir() or not (fixed.is_file() or fixed.is_symlink()):
            raise LogFileError(f"{fixed}: not a regular file; not replaced")
    report = RecoveryReport(broken, fixed)
    partial: Path | None = None
    try:
        fd, name = tempfile.mkstemp(dir=fixed.parent, prefix=f".{fixed.name}.", suffix=".part")
        partial = Path(name)
        os.fchmod(fd, 0o644)
        with os.fdopen(fd, "wb") as out:
            writer = Writer(out, compression=CompressionType.ZSTD, enable_data_crcs=True)
            writer.start(library=f"ssmr-mj/{ssmr_mj.__version__} recover")
            with decoding(broken):
                _copy(broken, writer, report)
            writer.add_metadata(
                RECOVERY_METADATA,
                {
                    "source": str(broken),
                    "messages_saved": str(report.messages),
                    "chunks_kept": str(report.chunks_kept),
                    "chunks_skipped": str(report.chunks_skipped),
                    "messages_dropped": str(report.messages_dropped),
                    "skipped_bytes": str(report.skipped_bytes),
                    "damage": "; ".join(report.damage[:_LISTED]),
                    "source_complete": str(report.source_complete).lower(),
                    "stopped_at": report.torn_end
                    or ("footer" if report.source_complete else "end"),
                },
            )
            writer.finish()
            out.flush()
            os.fsync(out.fileno())
        _publish(partial, fixed, force)
    except LogFileError:
        raise
    except OSError as error:
        raise LogFileError(
            f"{fixed}: cannot write the recovered log: {error.strerror or error}"
        ) from None
    finally:
        if partial is not None:
            with contextlib.suppress(OSError):
                partial.unlink(missing_ok=True)
    return report


def recover(
    broken: str | os.PathLike[str], fixed: str | os.PathLike[str], *, force: bool = False
) -> int:
    """Like :func:`recover_log`; returns the number of messages saved."""
    return recover_log(broken, fixed, force=force).messages

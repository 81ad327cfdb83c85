"""``recover``: rewrite what survives of a killed run's log as a valid, indexed MCAP file."""

from __future__ import annotations

import os
from pathlib import Path

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

import ssmr_mj
from ssmr_mj.mcaplog.errors import LogFileError
from ssmr_mj.mcaplog.torn import IntactRecords

RECOVERY_METADATA = "recovery"
"""Name of the metadata record ``recover`` adds: source, messages saved, where it stopped."""


def recover(broken: str | os.PathLike[str], fixed: str | os.PathLike[str]) -> int:
    """Copies every complete chunk's messages, the schemas, channels, metadata and attachments.

    The input is read front to back (:class:`~ssmr_mj.mcaplog.torn.IntactRecords`) up to the
    torn end; the output gets the writer's full summary and index, so ``make_reader`` and
    Foxglove open it. A ``recovery`` metadata record says what happened. The output is written
    next to ``fixed`` and renamed into place at the end, so a failure leaves no half file.
    A complete input is simply copied (its own summary is rebuilt).

    Args:
        broken: the damaged (or complete) ``.mcap`` file.
        fixed: where to write the valid file (must differ from ``broken``).

    Returns:
        The number of messages saved.

    Raises:
        LogFileError: ``broken`` is missing or not MCAP, ``fixed`` is ``broken``, or ``fixed``
            cannot be written.
    """
    broken, fixed = Path(broken), Path(fixed)
    records = IntactRecords(broken)  # checks the input first
    if fixed.resolve() == broken.resolve():
        raise LogFileError(f"{fixed}: the recovered file must not overwrite the broken one")
    partial = fixed.with_name(fixed.name + ".part")
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    saved = 0
    try:
        with open(partial, "wb") as out:
            writer = Writer(out, compression=CompressionType.ZSTD)
            writer.start(library=f"ssmr-mj/{ssmr_mj.__version__} recover")
            for record in records:
                if isinstance(record, Schema):
                    # The summary repeats schemas and channels: keep the first of each id.
                    if record.id not in schema_ids:
                        schema_ids[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data
                        )
                elif isinstance(record, Channel):
                    if record.id not in channel_ids:
                        channel_ids[record.id] = writer.register_channel(
                            record.topic,
                            record.message_encoding,
                            schema_ids.get(record.schema_id, 0),
                            dict(record.metadata),
                        )
                elif isinstance(record, Message):
                    channel_id = channel_ids.get(record.channel_id)
                    if channel_id is None:  # its channel was in a lost chunk
                        continue
                    writer.add_message(
                        channel_id,
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    saved += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    writer.add_attachment(
                        record.create_time,
                        record.log_time,
                        record.name,
                        record.media_type,
                        record.data,
                    )
            writer.add_metadata(
                RECOVERY_METADATA,
                {
                    "source": str(broken),
                    "messages_saved": str(saved),
                    "source_complete": str(records.complete).lower(),
                    "stopped_at": records.stop_reason or ("footer" if records.complete else "end"),
                },
            )
            writer.finish()
        os.replace(partial, fixed)
    except OSError as error:
        partial.unlink(missing_ok=True)
        raise LogFileError(f"{fixed}: cannot write the recovered log: {error.strerror}") from None
    return saved

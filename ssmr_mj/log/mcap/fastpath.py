"""Appending a message to ``mcap.Writer``'s open chunk for ~1 us instead of ~5 us.

``Writer.add_message`` builds a ``Message`` dataclass and writes its six fields with six
``struct.pack`` calls and a seek-back for the length; at eight messages per control step that
alone is ~40 us. :class:`MessageAppender` does the same bookkeeping (the chunk's message index
and time range, the file statistics) with one ``struct.pack``. It reaches into the writer's
private chunk builder and statistics, so it checks for them and falls back to
``Writer.add_message`` if a future mcap release renamed them;
``tests/log/test_mcaplog_writer.py`` checks that both paths write byte-identical files.
"""

from __future__ import annotations

import struct
from typing import Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

# Message record: opcode u8, record length u64, channel_id u16, sequence u32, log_time u64,
# publish_time u64, then the data (the MCAP spec's layout, as mcap's Message.write writes it).
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = 2 + 4 + 8 + 8


class _PackedMessageIndex(MessageIndex):
    """A ``MessageIndex`` that writes its entries with one ``struct.pack``.

    mcap writes each entry with two ``write8`` calls: at 8 messages a step that was a tenth
    of the logging cost. Same bytes: channel_id u16, entries length u32, (log_time u64,
    offset u64) per entry.
    """

    def write(self, stream: RecordBuilder) -> None:
        """Writes the record (same layout as ``MessageIndex.write``)."""
        flat = [value for entry in self.records for value in entry]
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write(struct.pack(f"<HI{len(flat)}Q", self.channel_id, 8 * len(flat), *flat))
        stream.finish_record()


class MessageAppender:
    """Adds messages to a started ``mcap.Writer`` with chunking enabled.

    Args:
        writer: the writer (after ``start()``).
        chunk_size: the writer's chunk size, bytes.
    """

    def __init__(self, writer: Writer, chunk_size: int) -> None:
        self._writer = writer
        self._chunk_size = chunk_size
        builder = getattr(writer, "_Writer__chunk_builder", None)
        stats = getattr(writer, "_Writer__statistics", None)
        finalize = getattr(writer, "_Writer__finalize_chunk", None)
        buffer = getattr(getattr(builder, "record_writer", None), "_buffer", None)
        self.fast = (
            builder is not None
            and stats is not None
            and callable(finalize)
            and buffer is not None
            and all(
                hasattr(builder, name)
                for name in ("message_indices", "message_start_time", "num_messages")
            )
            and hasattr(stats, "channel_message_counts")
        )
        self._builder: Any = builder
        self._stats: Any = stats
        self._finalize: Any = finalize

    def add(self, channel_id: int, log_time: int, data: bytes) -> None:
        """Adds one message (publish time = log time, sequence 0)."""
        if not self.fast:
            self._writer.add_message(channel_id, log_time, data, log_time)
            return
        builder = self._builder
        stats = self._stats
        if stats.message_count == 0:
            stats.message_start_time = log_time
        elif log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1

        if builder.num_messages == 0:
            builder.message_start_time = log_time
        elif log_time < builder.message_start_time:
            builder.message_start_time = log_time
        if log_time > builder.message_end_time:
            builder.message_end_time = log_time
        # The buffer is replaced at every chunk reset: look it up each time.
        buffer = builder.record_writer._buffer
        index = builder.message_indices.get(channel_id)
        if index is None:
            index = builder.message_indices[channel_id] = _PackedMessageIndex(channel_id, [])
        offset = buffer.tell()
        index.records.append((log_time, offset))
        builder.num_messages += 1
        buffer.write(
            _MESSAGE.pack(
                Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, 0, log_time, log_time
            )
        )
        buffer.write(data)
        if offset + 9 + _MESSAGE_FIXED + len(data) > self._chunk_size:
            self._finalize()

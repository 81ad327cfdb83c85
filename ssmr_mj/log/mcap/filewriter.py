"""The MCAP file writer under ``RunLogger``: mcap's records, a message path of ~1 us.

``mcap.Writer.add_message`` builds a ``Message`` dataclass, writes its six fields with six
``struct.pack`` calls and a seek-back for the length, and keeps its message index as a list of
tuples: about 6 us a message, at three to eight messages a control period a few per cent of
the closed loop. :class:`McapWriter` writes the same file: every record but the messages and
their indexes through mcap's own record classes (``mcap.records``, ``mcap.data_stream``), and
the messages with one ``struct.pack`` each into a ``bytearray`` chunk. It needs no private
part of mcap; ``tests/log/test_mcap_filewriter.py`` checks that it writes the bytes
``mcap.Writer`` writes for the same calls (chunking, zstd, CRCs, summary, indexes).
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from typing import IO

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

# Message record: opcode u8, record length u64, channel_id u16, sequence u32, log_time u64,
# publish_time u64, then the data (the MCAP spec's layout, as mcap's Message.write writes it).
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_MESSAGE_OPCODE = int(Opcode.MESSAGE)
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel_id, entries' length
_NO_START = 1 << 64  # above every u64 log time: the span of no message yet
_NO_END = -1


class McapWriter:
    """Writes a chunked, zstd-compressed MCAP file with CRCs, indexes and a summary.

    The calls are ``mcap.writer.Writer``'s (the ones ``RunLogger`` uses), with its defaults
    for everything else: every index, repeated schemas and channels, statistics, summary
    offsets. Schemas and channels go into the open chunk, as mcap's writer puts them.

    Args:
        stream: the binary file to write (left open: the caller closes it).
        chunk_size: uncompressed bytes after which a chunk is compressed and written.
        enable_data_crcs: write the CRC of the whole data section in DataEnd.
        compression_level: the zstd level of the chunks; the default, 3, is zstandard's and
            mcap.Writer's (the same bytes). Any level decompresses with the same zstd call.
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        chunk_size: int,
        enable_data_crcs: bool = True,
        compression_level: int = 3,
    ):
        self._stream = stream
        # One compressor for the file: zstandard.compress builds a context per call, 0.9 ms
        # of a 512 KiB chunk's 3.9 ms here (the same bytes at the same level).
        self._compress = zstandard.ZstdCompressor(level=compression_level).compress
        self._chunk_size = int(chunk_size)
        self._data_crcs = enable_data_crcs
        self._data_crc = 0
        self._records = RecordBuilder()
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        # Message counts and the time span are summed from each chunk's index when it closes,
        # not per message (the message path is the log's hottest code).
        self._counts: defaultdict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start_time = _NO_START
        self._end_time = _NO_END
        self._chunk_count = 0
        self._new_chunk()

    # -- the open chunk -----------------------------------------------------------------------
    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._chunk_start = _NO_START
        self._chunk_end = _NO_END
        self._indexes: dict[int, list[int]] = {}  # channel -> log_time, offset, log_time, ...

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        """Adds a message to the open chunk (``mcap.Writer.add_message``'s arguments)."""
        if log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        chunk = self._chunk
        index = self._indexes.get(channel_id)
        if index is None:
            index = self._indexes[channel_id] = []
        index += (log_time, len(chunk))
        chunk += _MESSAGE.pack(
            _MESSAGE_OPCODE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time,
            publish_time,
        )  # fmt: skip
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finalize_chunk()

    def _finalize_chunk(self) -> None:
        if not self._indexes:  # no message (schemas and channels wait for one)
            return
        self._chunk_count += 1
        for channel_id, entries in self._indexes.items():
            self._counts[channel_id] += len(entries) // 2
            self._message_count += len(entries) // 2
        self._start_time = min(self._start_time, self._chunk_start)
        self._end_time = max(self._end_time, self._chunk_end)
        raw = bytes(self._chunk)
        chunk = Chunk(
            compression="zstd",
            data=self._compress(raw),
            message_start_time=self._chunk_start,
            message_end_time=self._chunk_end,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        self._flush()
        start = self._stream.tell()
        chunk.write(self._records)
        index = ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time,
            chunk_start_offset=start,
            chunk_length=self._records.count,
            message_index_offsets={},
            message_index_length=0,
            compression=chunk.compression,
            compressed_size=len(chunk.data),
            uncompressed_size=chunk.uncompressed_size,
        )
        self._flush()
        indexes_start = self._stream.tell()
        parts = []
        at = 0
        for channel_id, entries in self._indexes.items():
            index.message_index_offsets[channel_id] = indexes_start + at
            size = 8 * len(entries)
            parts.append(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + size, channel_id, size))
            parts.append(struct.pack(f"<{len(entries)}Q", *entries))
            at += _INDEX_HEAD.size + size
        index.message_index_length = at
        self._write(b"".join(parts))
        self._chunk_indexes.append(index)
        self._new_chunk()

    # -- the rest of mcap.Writer's calls -----------------------------------------------------------
    def _write(self, data: bytes) -> None:
        if self._data_crcs:
            self._data_crc = zlib.crc32(data, self._data_crc)
        self._stream.write(data)

    def _flush(self) -> None:
        self._write(self._records.end())

    def start(self, profile: str = "", library: str = "") -> None:
        """Writes the magic and the header."""
        self._write(MCAP0_MAGIC)
        Header(profile, library).write(self._records)
        self._flush()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Adds a schema (into the open chunk); returns its id."""
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas[schema.id] = schema
        self._add_to_chunk(schema)
        return schema.id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: dict[str, str] | None = None,
    ) -> int:
        """Adds a channel (into the open chunk); returns its id."""
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata or {}),
        )
        self._channels[channel.id] = channel
        self._add_to_chunk(channel)
        return channel.id

    def _add_to_chunk(self, record: Schema | Channel) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._chunk += builder.end()
        if len(self._chunk) > self._chunk_size:
            self._finalize_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Writes a metadata record (outside the chunks) and indexes it."""
        self._flush()
        offset = self._stream.tell()
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indexes.append(
            MetadataIndex(offset=offset, length=self._records.count, name=name)
        )
        self._flush()

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        """Writes an attachment record (outside the chunks) and indexes it."""
        self._flush()
        offset = self._stream.tell()
        attachment = Attachment(
            create_time=create_time, log_time=log_time, name=name, media_type=media_type,
            data=data,
        )  # fmt: skip
        attachment.write(self._records)
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=self._records.count,
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._flush()

    def flush(self) -> None:
        """Writes the open chunk (if it has messages) and flushes the stream (not fsync)."""
        self._finalize_chunk()
        self._flush()
        self._stream.flush()

    def finish(self) -> None:
        """Writes the last chunk, DataEnd, the summary, its offsets, the footer and the magic."""
        self._finalize_chunk()
        DataEnd(self._data_crc).write(self._records)
        self._flush()
        summary_start = self._stream.tell()
        summary = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: list) -> None:
            begin = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(opcode, summary_start + begin, summary.count - begin))

        statistics = Statistics(
            attachment_count=len(self._attachment_indexes),
            channel_count=len(self._channels),
            channel_message_counts=dict(self._counts),
            chunk_count=self._chunk_count,
            message_count=self._message_count,
            metadata_count=len(self._metadata_indexes),
            message_start_time=0 if self._message_count == 0 else self._start_time,
            message_end_time=0 if self._message_count == 0 else self._end_time,
            schema_count=len(self._schemas),
        )
        group(Opcode.SCHEMA, list(self._schemas.values()))
        group(Opcode.CHANNEL, list(self._channels.values()))
        group(Opcode.STATISTICS, [statistics])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        summary_at = 0 if not data else summary_start
        crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_at, offset_start),
            zlib.crc32(data),
        )
        self._stream.write(data)
        Footer(summary_start=summary_at, summary_offset_start=offset_start, summary_crc=crc).write(
            self._records
        )
        self._stream.write(self._records.end())
        self._stream.write(MCAP0_MAGIC)

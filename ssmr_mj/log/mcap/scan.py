"""Walking an MCAP file record by record with every length checked against the bytes present.

``mcap.stream_reader.StreamReader`` trusts the lengths it reads: a flipped bit can make it
ask for gigabytes, hand ``Message.read`` a negative length (which then reads the rest of the
file) or stop at the first damaged chunk without saying whether the file was torn or damaged.
Here every record is read through :class:`Source`, which never reads past the size the file
had when it was opened; chunks are decompressed to at most their stated size and checked
against their CRC; problems raise :class:`Damage` with the offset and whether the record
merely runs past the end of the file (a torn end: the writer was killed) or is damaged.

:func:`check_closed` checks a closed file's footer, summary CRC and data-section CRC without
decompressing anything; :func:`walk` yields the records front to back, and in salvage mode
skips damage by :func:`resync`-ing to the next record that verifies.
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts and (when closed properly) ends with."""

MAX_CHUNK_BYTES = 256 * 2**20
"""Largest decompressed chunk accepted, bytes (the writer's chunks are ~0.5 MB)."""

_HEAD = struct.Struct("<BQ")  # opcode, record length
_CHUNK_FIXED = struct.Struct("<QQQII")  # start, end, uncompressed size, CRC, name length
_MESSAGE_FIXED = struct.Struct("<HIQQ")  # channel, sequence, log time, publish time
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4
_DATA_END_SIZE = 1 + 8 + 4
_BLOCK = 1 << 20
_OPCODES = frozenset(int(op) for op in Opcode)
_NAMES = {int(op): op.name.lower().replace("_", " ") for op in Opcode}
_READERS: dict[int, type] = {
    Opcode.HEADER: Header,
    Opcode.FOOTER: Footer,
    Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel,
    Opcode.MESSAGE_INDEX: MessageIndex,
    Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.STATISTICS: Statistics,
    Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex,
    Opcode.SUMMARY_OFFSET: SummaryOffset,
    Opcode.DATA_END: DataEnd,
}
# A plausible record start for resync: a known opcode and a length below 4 GiB.
_CANDIDATE = re.compile(rb"(?=[\x01-\x0f][\s\S]{4}\x00\x00\x00\x00)")


class Damage(Exception):
    """A record that cannot be read.

    Attributes:
        offset: where the record starts (-1: somewhere in the data section).
        problem: what is wrong, with the offset (``chunk at offset 1234 fails its CRC``).
        torn: the record runs past the end of the file, as a killed writer leaves it.
        opcode: the record's type if its header was readable, else 0.
    """

    def __init__(self, offset: int, problem: str, *, torn: bool = False, opcode: int = 0):
        super().__init__(problem)
        self.offset = offset
        self.problem = problem
        self.torn = torn
        self.opcode = opcode


class Source:
    """Reads byte ranges of an open file, never beyond the size it had when opened.

    Args:
        handle: the file, open for binary reading.
        size: its size, bytes.
    """

    def __init__(self, handle: BinaryIO, size: int) -> None:
        self.handle = handle
        self.size = size

    def read(self, offset: int, n: int) -> bytes:
        """Returns ``n`` bytes at ``offset``, or raises a torn :class:`Damage` if short."""
        if offset < 0 or n < 0 or offset + n > self.size:
            raise Damage(offset, f"the file ends inside the record at offset {offset}", torn=True)
        self.handle.seek(offset)
        data = self.handle.read(n)
        if len(data) != n:  # the file shrank since it was opened
            raise Damage(offset, f"the file ends inside the record at offset {offset}", torn=True)
        return data

    def crc(self, start: int, stop: int) -> int:
        """Returns the CRC32 of bytes ``[start, stop)``, read in 1 MiB blocks."""
        value = 0
        pos = start
        while pos < stop:
            n = min(_BLOCK, stop - pos)
            value = zlib.crc32(self.read(pos, n), value)
            pos += n
        return value


@dataclass(frozen=True)
class Raw:
    """One record's header and body bytes.

    Attributes:
        offset: file offset of its opcode byte.
        opcode: its type.
        body: the bytes after the 9-byte header.
    """

    offset: int
    opcode: int
    body: bytes

    @property
    def end(self) -> int:
        """File offset just after the record."""
        return self.offset + 9 + len(self.body)

    @property
    def name(self) -> str:
        """The record type in words (``chunk``, ``metadata``...)."""
        return _NAMES.get(self.opcode, f"type 0x{self.opcode:02x}")


class _Strict(ReadDataStream):
    """A ``ReadDataStream`` over one record body that refuses short reads."""

    def __init__(self, body: bytes) -> None:
        super().__init__(BytesIO(body))
        self._size = len(body)

    def read(self, length: int) -> bytes:
        if length > self._size - self.count:
            raise McapError("field runs past the end of its record")
        return super().read(length)

    @property
    def left(self) -> int:
        return self._size - self.count


def read_raw(src: Source, offset: int, end: int) -> Raw:
    """Reads the record at ``offset`` (it must end by ``end``).

    Raises:
        Damage: an unknown record type (damage) or a record running past ``end`` (torn).
    """
    if end - offset < 9:
        raise Damage(offset, f"the file ends inside a record header at offset {offset}", torn=True)
    opcode, length = _HEAD.unpack(src.read(offset, 9))
    if opcode not in _OPCODES:
        raise Damage(offset, f"unknown record type 0x{opcode:02x} at offset {offset}")
    if length > end - offset - 9:
        name = _NAMES[opcode]
        raise Damage(
            offset,
            f"{name} record at offset {offset} runs past the end of the file",
            torn=True,
            opcode=opcode,
        )
    return Raw(offset, opcode, src.read(offset + 9, length))


def _parse_message(body: bytes, where: str) -> Message:
    if len(body) < _MESSAGE_FIXED.size:
        raise McapError(f"{where}: message record shorter than its fixed fields")
    channel_id, sequence, log_time, publish_time = _MESSAGE_FIXED.unpack_from(body)
    return Message(channel_id, log_time, body[_MESSAGE_FIXED.size :], publish_time, sequence)


def _attachment_crc_ok(body: bytes) -> bool:
    (stored,) = struct.unpack_from("<I", body, len(body) - 4)
    return stored == 0 or zlib.crc32(memoryview(body)[:-4]) == stored


def parse(raw: Raw, *, exact: bool = False) -> McapRecord:
    """Decodes a record other than a chunk (attachments are CRC-checked).

    Args:
        raw: the record.
        exact: the fields must fill the body exactly (no padding): used when resyncing.

    Raises:
        Damage: the record does not parse, or an attachment fails its CRC.
    """
    where = f"{raw.name} record at offset {raw.offset}"
    try:
        if raw.opcode == Opcode.MESSAGE:
            return _parse_message(raw.body, where)
        stream = _Strict(raw.body)
        if raw.opcode == Opcode.ATTACHMENT:
            if len(raw.body) < 4 or not _attachment_crc_ok(raw.body):
                raise Damage(raw.offset, f"attachment at offset {raw.offset} fails its CRC")
            record = Attachment.read(stream)
        elif raw.opcode in _READERS:
            record = _READERS[raw.opcode].read(stream)
        else:
            raise Damage(raw.offset, f"{where} is not expected here")
        if exact and stream.left:
            raise McapError("fields do not fill the record")
    except Damage:
        raise
    except (McapError, struct.error, ValueError, OverflowError) as error:
        raise Damage(raw.offset, f"{where} does not parse ({error})", opcode=raw.opcode) from None
    return record


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        declared = zstandard.get_frame_parameters(data).content_size
        if declared not in (size, zstandard.CONTENTSIZE_UNKNOWN):
            raise ValueError(f"its zstd frame holds {declared} bytes, its header says {size}")
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-not-found]

        return lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size)
    raise ValueError(f"unknown compression {compression[:16]!r}")


def chunk_bytes(raw: Raw) -> bytes:
    """Returns the decompressed records of a chunk record after checking its CRC.

    Raises:
        Damage: the chunk's fields do not add up, it does not decompress, or fails its CRC.
    """
    where = f"chunk at offset {raw.offset}"
    body = raw.body
    if len(body) < _CHUNK_FIXED.size:
        raise Damage(raw.offset, f"{where} is shorter than a chunk header", opcode=raw.opcode)
    _, _, size, crc, name_length = _CHUNK_FIXED.unpack_from(body)
    pos = _CHUNK_FIXED.size
    if name_length > 16 or pos + name_length + 8 > len(body):
        raise Damage(raw.offset, f"{where} has a damaged header", opcode=raw.opcode)
    try:
        compression = body[pos : pos + name_length].decode("ascii")
    except UnicodeDecodeError:
        raise Damage(raw.offset, f"{where} has a damaged header", opcode=raw.opcode) from None
    pos += name_length
    (data_length,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if data_length > len(body) - pos:
        raise Damage(raw.offset, f"{where}: its data runs past the record", opcode=raw.opcode)
    if size > MAX_CHUNK_BYTES:
        raise Damage(
            raw.offset, f"{where} claims {size} bytes uncompressed (damaged)", opcode=raw.opcode
        )
    try:
        records = _decompress(compression, body[pos : pos + data_length], size)
    except Exception as error:  # noqa: BLE001 - zstd/lz4 raise their own types
        raise Damage(
            raw.offset, f"{where} does not decompress ({error})", opcode=raw.opcode
        ) from None
    if len(records) != size:
        raise Damage(
            raw.offset,
            f"{where} decompresses to {len(records)} bytes, its header says {size}",
            opcode=raw.opcode,
        )
    if crc != 0 and zlib.crc32(records) != crc:
        raise Damage(raw.offset, f"{where} fails its CRC", opcode=raw.opcode)
    return records


def chunk_records(raw: Raw) -> list[McapRecord]:
    """Returns the schemas, channels and messages of a chunk (all or nothing).

    Raises:
        Damage: see :func:`chunk_bytes`; or a record inside does not parse.
    """
    data = chunk_bytes(raw)
    out: list[McapRecord] = []
    pos = 0
    try:
        while pos < len(data):
            if len(data) - pos < 9:
                raise McapError("a record header is cut off")
            opcode, length = _HEAD.unpack_from(data, pos)
            if length > len(data) - pos - 9:
                raise McapError(f"a record runs past the chunk's end at {pos}")
            body = data[pos + 9 : pos + 9 + length]
            if opcode == Opcode.MESSAGE:
                out.append(_parse_message(body, "message"))
            elif opcode == Opcode.SCHEMA:
                out.append(Schema.read(_Strict(body)))
            elif opcode == Opcode.CHANNEL:
                out.append(Channel.read(_Strict(body)))
            # Anything else inside a chunk is skipped, as the MCAP spec says.
            pos += 9 + length
    except (McapError, struct.error, ValueError) as error:
        raise Damage(
            raw.offset, f"chunk at offset {raw.offset}: a record inside is damaged ({error})"
        ) from None
    return out


@dataclass(frozen=True)
class Closed:
    """Where a closed file's sections are (see :func:`check_closed`).

    Attributes:
        data_end: offset of the DataEnd record (the data section is ``[8, data_end)``).
        summary_start: offset of the summary section (0: none).
        data_crc: the data-section CRC stored (0: the writer did not compute one).
    """

    data_end: int
    summary_start: int
    data_crc: int


def check_closed(src: Source, *, data_crc: bool = True) -> Closed:
    """Checks a file that ends with the magic: footer, summary CRC and data-section CRC.

    Args:
        src: the file.
        data_crc: also read the whole data section and compare its CRC (if one was written).

    Raises:
        Damage: a damaged footer, DataEnd record or summary, or the data section fails its
            CRC (``offset`` -1: :func:`walk` locates the damaged record).
    """
    size = src.size
    footer_at = size - len(MAGIC) - _FOOTER_SIZE
    if footer_at < len(MAGIC):
        raise Damage(0, "the file is too short for its footer")
    opcode, length = _HEAD.unpack(src.read(footer_at, 9))
    if opcode != Opcode.FOOTER or length != _FOOTER_SIZE - 9:
        raise Damage(footer_at, f"the footer at offset {footer_at} is damaged")
    summary_start, _, summary_crc = struct.unpack("<QQI", src.read(footer_at + 9, 20))
    if summary_start:
        if not len(MAGIC) + _DATA_END_SIZE <= summary_start <= footer_at:
            raise Damage(footer_at, f"the footer at offset {footer_at} points outside the file")
        if summary_crc and src.crc(summary_start, footer_at + 9 + 16) != summary_crc:
            raise Damage(summary_start, f"the summary at offset {summary_start} fails its CRC")
        data_end = summary_start - _DATA_END_SIZE
    else:
        data_end = footer_at - _DATA_END_SIZE
    if data_end < len(MAGIC):
        raise Damage(footer_at, "the file is too short for its data section")
    opcode, length = _HEAD.unpack(src.read(data_end, 9))
    if opcode != Opcode.DATA_END or length != 4:
        raise Damage(data_end, f"the data end record at offset {data_end} is damaged")
    (stored,) = struct.unpack("<I", src.read(data_end + 9, 4))
    if data_crc and stored and src.crc(0, data_end) != stored:
        raise Damage(-1, "the data section fails its CRC")
    return Closed(data_end, summary_start, stored)


def _chunk_header_plausible(src: Source, offset: int, length: int) -> bool:
    """Whether a chunk header at ``offset`` adds up, read without its data (cheap filter)."""
    fixed = _CHUNK_FIXED.size
    if length < fixed + 8:
        return False
    head = src.read(offset + 9, min(length, fixed + 16 + 8))
    _, _, size, _, name_length = _CHUNK_FIXED.unpack_from(head)
    if name_length > 16 or size > MAX_CHUNK_BYTES or len(head) < fixed + name_length + 8:
        return False
    if head[fixed : fixed + name_length] not in (b"", b"zstd", b"lz4"):
        return False
    (data_length,) = struct.unpack_from("<Q", head, fixed + name_length)
    return length == fixed + name_length + 8 + data_length


def _intact_at(src: Source, offset: int, depth: int = 2) -> bool:
    """Whether a record that verifies starts at ``offset`` (resync candidate check).

    Chunks and attachments verify by their CRC; other records must fill their body exactly
    and be followed by a record that verifies in turn (at most ``depth`` more), or be the
    footer followed by the closing magic.
    """
    try:
        if src.size - offset < 9:
            return False
        opcode, length = _HEAD.unpack(src.read(offset, 9))
        if opcode == Opcode.HEADER or length > src.size - offset - 9:
            return False
        # Look at the header before reading a body that a garbage length makes huge.
        if opcode == Opcode.CHUNK and not _chunk_header_plausible(src, offset, length):
            return False
        if opcode not in (Opcode.CHUNK, Opcode.ATTACHMENT) and length > _BLOCK:
            return False  # the writer's other records are small
        raw = read_raw(src, offset, src.size)
        if raw.opcode == Opcode.CHUNK:
            chunk_records(raw)
            if _CHUNK_FIXED.unpack_from(raw.body)[3] != 0:
                return True
        else:
            parse(raw, exact=True)
            if raw.opcode == Opcode.ATTACHMENT and raw.body[-4:] != bytes(4):
                return True
            if raw.opcode == Opcode.FOOTER:
                return src.size - raw.end == len(MAGIC) and src.read(raw.end, 8) == MAGIC
    except (Damage, struct.error):
        return False
    if raw.end >= src.size:
        return False  # only a footer may end the file
    return depth > 0 and _intact_at(src, raw.end, depth - 1)


def resync(src: Source, start: int) -> int | None:
    """Returns the offset of the next record at or after ``start`` that verifies, or None."""
    pos = start
    while pos < src.size - 9:
        n = min(_BLOCK + 9, src.size - pos)
        window = src.read(pos, n)
        for match in _CANDIDATE.finditer(window, 0, max(1, n - 8)):
            offset = pos + match.start()
            if _intact_at(src, offset):
                return offset
        pos += max(1, n - 8)
    return None


@dataclass
class WalkReport:
    """What a :func:`walk` found.

    Attributes:
        complete: it reached the footer and the closing magic.
        stop_reason: why it stopped before the footer ("" if it did not).
        torn_at: offset of the record the file ends inside (-1: none).
        damage: the damaged stretches skipped (salvage mode), in file order.
        skipped_bytes: bytes skipped over damage.
        bad_chunks: offsets of damaged chunk records.
        indexed_chunks: chunk offsets the summary's chunk index lists.
        kept_chunk_offsets: offsets of the chunks read whole.
    """

    complete: bool = False
    stop_reason: str = ""
    torn_at: int = -1
    damage: list[Damage] = field(default_factory=list)
    skipped_bytes: int = 0
    bad_chunks: set[int] = field(default_factory=set)
    indexed_chunks: set[int] = field(default_factory=set)
    kept_chunk_offsets: set[int] = field(default_factory=set)

    @property
    def chunks_kept(self) -> int:
        """Chunks read whole."""
        return len(self.kept_chunk_offsets)

    @property
    def chunks_skipped(self) -> int:
        """Damaged chunks plus indexed chunks that were never reached whole."""
        lost = self.indexed_chunks - self.kept_chunk_offsets
        return len(self.bad_chunks | lost)


def walk(
    src: Source, report: WalkReport, *, salvage: bool = False, chunks: bool = True
) -> Iterator[McapRecord]:
    """Yields the records after the magic in file order, chunk contents in place of chunks.

    A record running past the end of the file ends the walk (a torn end, ``report.torn_at``)
    unless a record that verifies follows it (then the length was damaged). Without
    ``salvage`` any damage raises; with it, the damaged stretch is recorded in
    ``report.damage`` and the walk resumes at the next record that verifies.

    Args:
        src: the file (its magic already checked).
        report: filled in as the walk goes.
        salvage: skip damage instead of raising.
        chunks: decompress chunks (False: skip them, e.g. to collect the summary only).

    Raises:
        Damage: damage, without ``salvage``.
    """
    pos = len(MAGIC)
    while pos < src.size:
        try:
            raw = read_raw(src, pos, src.size)
            if raw.opcode == Opcode.CHUNK:
                if chunks:
                    records = chunk_records(raw)
                    report.kept_chunk_offsets.add(raw.offset)
                    yield from records
            elif raw.opcode == Opcode.FOOTER:
                footer = parse(raw)
                if src.size - raw.end < len(MAGIC) or src.read(raw.end, len(MAGIC)) != MAGIC:
                    raise Damage(raw.end, f"the closing magic at offset {raw.end} is damaged")
                yield footer
                report.complete = True
                end = raw.end + len(MAGIC)
                if end < src.size:  # the writer never writes past the closing magic
                    extra = Damage(
                        end,
                        f"{src.size - end} stray bytes after the closing magic, at offset {end}",
                    )
                    if not salvage:
                        raise extra
                    report.damage.append(extra)
                    report.skipped_bytes += src.size - end
                return
            else:
                record = parse(raw)
                if isinstance(record, ChunkIndex):
                    report.indexed_chunks.add(record.chunk_start_offset)
                yield record
            pos = raw.end
        except Damage as damage:
            following = resync(src, pos + 1) if damage.torn or salvage else None
            if damage.torn and following is None:  # the torn end: not damage
                report.torn_at = pos
                report.stop_reason = damage.problem
                return
            if damage.opcode == Opcode.CHUNK:
                report.bad_chunks.add(damage.offset)
            if not salvage:
                if damage.torn:  # a record "past the end" with intact records after it
                    damage.problem = damage.problem.replace(
                        "runs past the end of the file", "has a damaged length"
                    )
                    damage.torn = False
                raise damage
            report.damage.append(damage)
            if following is None:
                report.skipped_bytes += src.size - pos
                report.stop_reason = damage.problem
                return
            report.skipped_bytes += following - pos
            pos = following

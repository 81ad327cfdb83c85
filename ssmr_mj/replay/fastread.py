"""Reading whole topics of a run log quickly: the message index, one ``json.loads`` per topic.

``LogFile.series`` (``ssmr_mj.log.mcap``) parses every record of every chunk and decodes each
message on its own, about 10 us a message; re-scoring a 126 s run (4 topics x 12,600
messages in 126,000) that way takes longer than the 50x-faster-than-simulating goal allows.
Here each chunk is decompressed once, the per-chunk message indexes (written uncompressed
after each chunk) give the wanted messages' offsets, their JSON bodies are joined into one
array and decoded with a single ``json.loads``. A truncated file (no summary) is read front to
back with ``ssmr_mj.log.mcap.torn.IntactRecords`` up to its torn end. A damaged file raises
``CorruptLogError`` (one line); any library error while decoding becomes that error too.
"""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata

from ssmr_mj.log.mcap.errors import CorruptLogError, decoding
from ssmr_mj.log.mcap.files import open_for_reading
from ssmr_mj.log.mcap.integrity import verify_log
from ssmr_mj.log.mcap.scan import Damage, Source, chunk_bytes, parse, read_raw
from ssmr_mj.log.mcap.torn import IntactRecords

_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log and publish time


@dataclass
class TopicData:
    """One topic's messages, decoded.

    Attributes:
        t_ns: (n,) log times, ns, ascending.
        messages: the n decoded JSON messages (their bodies as bytes for a topic read
            ``undecoded``).
    """

    t_ns: np.ndarray
    messages: list[Any]


@dataclass
class TopicsRead:
    """What :func:`read_topics` found.

    Attributes:
        topics: topic -> its data (only the topics asked for that the log has).
        truncated: the file had no summary (killed run): only its complete chunks were read.
        stop_reason: why reading stopped early ("" if it did not).
        attachments: name -> content of the attachments asked for that the log has
            (CRC-checked).
        metadata: the metadata records by name, if asked for (``LogFile.metadata``'s dict).
    """

    topics: dict[str, TopicData]
    truncated: bool
    stop_reason: str = ""
    attachments: dict[str, bytes] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def _joined(buffer: bytes, offsets: np.ndarray, channel_id: int, times: np.ndarray) -> list[bytes]:
    """Returns the data of the message records starting at ``offsets`` in ``buffer``.

    Each offset must point at a message record of ``channel_id`` with the indexed log time
    (the message index is not CRC-protected); otherwise :class:`Damage` is raised.
    """
    if offsets.size == 0:
        return []
    raw = np.frombuffer(buffer, dtype=np.uint8)
    if offsets.min() < 0 or offsets.max() > len(buffer) - _MESSAGE_HEAD:
        raise Damage(-1, "a message index points outside its chunk")
    heads = raw[offsets[:, None] + np.arange(_MESSAGE_HEAD)]
    lengths = heads[:, 1:9].copy().view("<u8").ravel()
    channels = heads[:, 9:11].copy().view("<u2").ravel()
    log_times = heads[:, 15:23].copy().view("<u8").ravel()
    ends = offsets + 9 + lengths.astype(np.int64)
    if (
        np.any(heads[:, 0] != Opcode.MESSAGE)
        or np.any(channels != channel_id)
        or np.any(log_times != times)
        or np.any(lengths < _MESSAGE_HEAD - 9)
        or np.any(ends > len(buffer))
    ):
        raise Damage(-1, f"the message index of channel {channel_id} does not match its chunk")
    starts = (offsets + _MESSAGE_HEAD).tolist()
    return [buffer[s:e] for s, e in zip(starts, ends.tolist(), strict=True)]


def _decode(times: list[int], bodies: list[bytes], parse: bool = True) -> TopicData:
    t_ns = np.array(times, dtype=np.int64)
    if not parse:
        messages: list[Any] = bodies
    else:
        messages = json.loads(b"[" + b",".join(bodies) + b"]") if bodies else []
    if t_ns.size > 1 and np.any(np.diff(t_ns) < 0):
        order = np.argsort(t_ns, kind="stable")
        t_ns = t_ns[order]
        messages = [messages[i] for i in order.tolist()]
    return TopicData(t_ns, messages)


def _indexed_record(src: Source, offset: int, opcode: int, size: int) -> Any:
    """Returns the record at ``offset`` (an index points at it), parsed and CRC-checked."""
    raw = read_raw(src, offset, size)
    if raw.opcode != opcode:
        raise Damage(raw.offset, f"no {Opcode(opcode).name.lower()} at offset {offset}, as indexed")
    return parse(raw)


def _read_indexed(path: Path, topics: set[str], undecoded: set[str], extras: _Extras) -> bool:
    """Reads a closed, indexed file into ``extras``; False if it has no summary after all."""
    handle, size = open_for_reading(path)
    with handle:
        summary = make_reader(handle).get_summary()
        if summary is None:
            return False
        src = Source(handle, size)
        # The attachments and metadata asked for, through the same summary (in index order,
        # as mcap's iter_attachments / iter_metadata read them).
        for entry in summary.attachment_indexes:
            if entry.name in extras.attachment_names:
                record = _indexed_record(src, entry.offset, Opcode.ATTACHMENT, size)
                extras.attachments[record.name] = record.data
        if extras.want_metadata:
            for entry in summary.metadata_indexes:
                record = _indexed_record(src, entry.offset, Opcode.METADATA, size)
                extras.metadata[record.name] = dict(record.metadata)
        wanted = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in topics}
        times: dict[int, list[int]] = {cid: [] for cid in wanted}
        bodies: dict[int, list[bytes]] = {cid: [] for cid in wanted}
        for index in summary.chunk_indexes:
            ids = [cid for cid in index.message_index_offsets if cid in wanted]
            if not ids:
                continue
            chunk = read_raw(src, index.chunk_start_offset, size)
            if chunk.opcode != Opcode.CHUNK:
                raise Damage(chunk.offset, f"no chunk at offset {chunk.offset}, as indexed")
            buffer = chunk_bytes(chunk)  # decompressed to its stated size, CRC-checked
            for cid in ids:
                # Message index record: channel u16, array length u32, then
                # (log_time u64, offset u64) pairs.
                record = read_raw(src, index.message_index_offsets[cid], size)
                body = record.body
                if record.opcode != Opcode.MESSAGE_INDEX or len(body) < 6:
                    raise Damage(record.offset, f"no message index at offset {record.offset}")
                (count,) = struct.unpack_from("<I", body, 2)
                if count % 16 or 6 + count > len(body):
                    raise Damage(
                        record.offset, f"message index at offset {record.offset} is damaged"
                    )
                pairs = np.frombuffer(body, dtype="<u8", count=count // 8, offset=6).reshape(-1, 2)
                where = pairs[:, 1].astype(np.int64)
                times[cid] += pairs[:, 0].tolist()
                bodies[cid] += _joined(buffer, where, cid, pairs[:, 0])
    extras.topics = {
        topic: _decode(times[cid], bodies[cid], topic not in undecoded)
        for cid, topic in wanted.items()
    }
    return True


def _read_stream(path: Path, topics: set[str], undecoded: set[str], extras: _Extras) -> str:
    """Reads a file front to back into ``extras``; returns why it stopped."""
    records = IntactRecords(path)
    channels: dict[int, str] = {}
    times: dict[str, list[int]] = {}
    bodies: dict[str, list[bytes]] = {}
    for record in records:
        if isinstance(record, Channel):
            channels.setdefault(record.id, record.topic)
        elif isinstance(record, Message):
            topic = channels.get(record.channel_id)
            if topic in topics:
                times.setdefault(topic, []).append(record.log_time)
                bodies.setdefault(topic, []).append(record.data)
        elif isinstance(record, Attachment) and record.name in extras.attachment_names:
            extras.attachments[record.name] = record.data
        elif isinstance(record, Metadata) and extras.want_metadata:
            extras.metadata[record.name] = dict(record.metadata)
    extras.topics = {
        topic: _decode(times[topic], bodies[topic], topic not in undecoded) for topic in times
    }
    return records.stop_reason or "no footer"


@dataclass
class _Extras:
    """What one read collects besides the topics (filled by the two readers)."""

    attachment_names: frozenset[str]
    want_metadata: bool
    topics: dict[str, TopicData] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def read_topics(
    path: str | os.PathLike[str],
    topics: Iterable[str],
    *,
    undecoded: Iterable[str] = (),
    attachments: Iterable[str] = (),
    metadata: bool = False,
) -> TopicsRead:
    """Reads and decodes every message of ``topics``.

    The file's integrity is checked first (``ssmr_mj.log.mcap.integrity.verify_log``); every
    chunk read is CRC-checked again and every message index entry matched to its record.
    The attachments and metadata asked for come from the same pass (``ssmr replay`` opens
    and checks the file once).

    Args:
        path: an ``.mcap`` run log (complete or truncated).
        topics: the topics to read; ones the log does not have are left out of the result.
        undecoded: topics among them whose message bodies are returned as bytes, not parsed
            (the caller knows their layout: ``ssmr_mj.replay.data`` for ``/replay``).
        attachments: names of attachments to read too (CRC-checked).
        metadata: read the metadata records too.

    Returns:
        The decoded topics and whether the file was truncated.

    Raises:
        LogFileError: missing, not a regular file, empty or not an MCAP file.
        CorruptLogError: the file is damaged (one line naming the damaged record).
    """
    path = Path(path)
    wanted = set(topics)
    raw = set(undecoded)
    names = frozenset(attachments)
    integrity = verify_log(path, walk_truncated=False)
    with decoding(path):
        try:
            extras = _Extras(names, metadata)
            if integrity.indexed and _read_indexed(path, wanted, raw, extras):
                return TopicsRead(extras.topics, False, "", extras.attachments, extras.metadata)
            extras = _Extras(names, metadata)
            reason = _read_stream(path, wanted, raw, extras)
        except Damage as damage:
            raise CorruptLogError(path, damage.problem, damage.offset) from None
    return TopicsRead(
        extras.topics,
        truncated=True,
        stop_reason=integrity.stop_reason or reason,
        attachments=extras.attachments,
        metadata=extras.metadata,
    )

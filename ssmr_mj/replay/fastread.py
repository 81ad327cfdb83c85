"""Reading whole topics of a run log quickly: the message index, one ``json.loads`` per topic.

``LogFile.series`` (``ssmr_mj.mcaplog``) parses every record of every chunk and decodes each
message on its own, about 10 us a message; re-scoring a 126 s run (4 topics x 12,600
messages in 126,000) that way takes longer than the 50x-faster-than-simulating goal allows.
Here each chunk is decompressed once, the per-chunk message indexes (written uncompressed
after each chunk) give the wanted messages' offsets, their JSON bodies are joined into one
array and decoded with a single ``json.loads``. A truncated file (no summary) is read front to
back with ``ssmr_mj.mcaplog.torn.IntactRecords`` up to its torn end.
"""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel, Message

from ssmr_mj.mcaplog.errors import LogFileError
from ssmr_mj.mcaplog.torn import TORN_ERRORS, IntactRecords, check_mcap

_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, length, start, end, uncompressed size, crc
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log and publish time


@dataclass
class TopicData:
    """One topic's messages, decoded.

    Attributes:
        t_ns: (n,) log times, ns, ascending.
        messages: the n decoded JSON messages.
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
    """

    topics: dict[str, TopicData]
    truncated: bool
    stop_reason: str = ""


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-not-found]

        return lz4.frame.decompress(data)
    raise LogFileError(f"unsupported chunk compression {compression!r}")


def _joined(buffer: bytes, offsets: np.ndarray) -> list[bytes]:
    """Returns the data of the message records starting at ``offsets`` in ``buffer``."""
    if offsets.size == 0:
        return []
    raw = np.frombuffer(buffer, dtype=np.uint8)
    lengths = raw[(offsets + 1)[:, None] + np.arange(8)].copy().view("<u8").ravel()
    starts = (offsets + _MESSAGE_HEAD).tolist()
    ends = (offsets + 9 + lengths.astype(np.int64)).tolist()
    return [buffer[s:e] for s, e in zip(starts, ends, strict=True)]


def _decode(times: list[int], bodies: list[bytes]) -> TopicData:
    t_ns = np.array(times, dtype=np.int64)
    messages = json.loads(b"[" + b",".join(bodies) + b"]") if bodies else []
    if t_ns.size > 1 and np.any(np.diff(t_ns) < 0):
        order = np.argsort(t_ns, kind="stable")
        t_ns = t_ns[order]
        messages = [messages[i] for i in order.tolist()]
    return TopicData(t_ns, messages)


def _read_indexed(path: Path, topics: set[str]) -> dict[str, TopicData] | None:
    with open(path, "rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except TORN_ERRORS:
            return None
        if summary is None:
            return None
        wanted = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in topics}
        times: dict[int, list[int]] = {cid: [] for cid in wanted}
        bodies: dict[int, list[bytes]] = {cid: [] for cid in wanted}
        for index in summary.chunk_indexes:
            ids = [cid for cid in index.message_index_offsets if cid in wanted]
            if not ids:
                continue
            f.seek(index.chunk_start_offset)
            record = f.read(index.chunk_length)
            pos = _CHUNK_HEAD.size
            (name_len,) = struct.unpack_from("<I", record, pos)
            compression = record[pos + 4 : pos + 4 + name_len].decode()
            pos += 4 + name_len
            (records_len,) = struct.unpack_from("<Q", record, pos)
            pos += 8
            buffer = _decompress(
                compression, record[pos : pos + records_len], index.uncompressed_size
            )
            for cid in ids:
                # Message index record: opcode u8, length u64, channel u16, array length u32,
                # then (log_time u64, offset u64) pairs.
                f.seek(index.message_index_offsets[cid] + 1)
                (length,) = struct.unpack("<Q", f.read(8))
                body = f.read(length)
                (count,) = struct.unpack_from("<I", body, 2)
                pairs = np.frombuffer(body, dtype="<u8", count=count // 8, offset=6).reshape(-1, 2)
                times[cid] += pairs[:, 0].tolist()
                bodies[cid] += _joined(buffer, pairs[:, 1].astype(np.int64))
    return {wanted[cid]: _decode(times[cid], bodies[cid]) for cid in wanted}


def _read_stream(path: Path, topics: set[str]) -> tuple[dict[str, TopicData], str]:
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
    out = {topic: _decode(times[topic], bodies[topic]) for topic in times}
    return out, records.stop_reason or "no footer"


def read_topics(path: str | os.PathLike[str], topics: Iterable[str]) -> TopicsRead:
    """Reads and decodes every message of ``topics``.

    Args:
        path: an ``.mcap`` run log (complete or truncated).
        topics: the topics to read; ones the log does not have are left out of the result.

    Returns:
        The decoded topics and whether the file was truncated.

    Raises:
        LogFileError: missing or not an MCAP file.
    """
    path = Path(path)
    wanted = set(topics)
    if check_mcap(path):
        found = _read_indexed(path, wanted)
        if found is not None:
            return TopicsRead(found, truncated=False)
    found, reason = _read_stream(path, wanted)
    return TopicsRead(found, truncated=True, stop_reason=reason)

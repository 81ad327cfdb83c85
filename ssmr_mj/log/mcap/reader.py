"""``open_log``: a run log's topics, metadata, attachments and numpy time series.

Opening checks the file's integrity first (:func:`ssmr_mj.log.mcap.integrity.verify_log`: its
CRCs, or its chunks up to a torn end). A complete file is then read through its index
(``mcap.reader.make_reader``, chunk CRCs checked again); a truncated one (the run was killed)
front to back up to the torn end, with a :class:`~ssmr_mj.log.mcap.errors.TruncatedLogWarning`
and ``truncated = True``. A damaged file raises
:class:`~ssmr_mj.log.mcap.errors.CorruptLogError` (one line naming the damage); whatever a
library raises while decoding is turned into that error too (:func:`~ssmr_mj.log.mcap.errors.
decoding`).
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, MessageIndex, Metadata, Schema

from ssmr_mj.log.mcap.errors import LogFileError, TruncatedLogWarning, decoding
from ssmr_mj.log.mcap.files import open_for_reading
from ssmr_mj.log.mcap.integrity import verify_log
from ssmr_mj.log.mcap.torn import IntactRecords


@dataclass(frozen=True)
class TopicStats:
    """What a log holds on one topic.

    Attributes:
        topic: the topic.
        schema_name: its schema's name (``foxglove.PoseInFrame``, ``ssmr_mj.WheelStates``...).
        message_encoding: ``json`` for everything this project writes.
        message_count: number of messages.
        first_ns: log time of the first message, ns (0 if none).
        last_ns: log time of the last message, ns (0 if none).
    """

    topic: str
    schema_name: str
    message_encoding: str
    message_count: int
    first_ns: int
    last_ns: int

    @property
    def rate_hz(self) -> float:
        """Mean message rate, Hz (0 for fewer than two messages)."""
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.message_count - 1) / span if self.message_count > 1 and span > 0 else 0.0


def _flatten(value: Any, prefix: str, out: dict[str, Any]) -> None:
    """Flattens nested dicts to dotted names; number lists stay whole, other lists get [i]."""
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(item, f"{prefix}.{key}" if prefix else key, out)
    elif isinstance(value, list) and not all(
        item is None or (isinstance(item, int | float) and not isinstance(item, bool))
        for item in value
    ):
        for index, item in enumerate(value):
            _flatten(item, f"{prefix}[{index}]", out)
    else:
        out[prefix] = value


def _column(values: list[Any]) -> np.ndarray:
    """Turns one field's values (one per message) into the tightest numpy array."""

    def number(v: Any) -> bool:
        return v is None or (isinstance(v, int | float) and not isinstance(v, bool))

    if all(number(v) for v in values):
        return np.array([np.nan if v is None else v for v in values], dtype=float)
    if all(isinstance(v, list) for v in values) and len({len(v) for v in values}) == 1:
        try:
            return np.array([[np.nan if x is None else x for x in v] for v in values], dtype=float)
        except (TypeError, ValueError):
            pass
    column = np.empty(len(values), dtype=object)
    column[:] = values
    return column


class LogFile:
    """A run log opened for reading (see :func:`open_log`).

    Attributes:
        path: the file.
        truncated: the file ends mid-record (killed run); only complete chunks are read.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        integrity = verify_log(self.path)
        self.truncated = not integrity.indexed
        self.stop_reason = integrity.stop_reason
        if self.truncated:
            warnings.warn(
                f"{self.path} is truncated ({self.stop_reason}); reading its complete chunks "
                "only (`ssmr recover` rewrites it as a valid file)",
                TruncatedLogWarning,
                stacklevel=3,
            )

    def _open(self) -> BinaryIO:
        # Checked again at each read: a regular file, never a FIFO swapped in since.
        return open_for_reading(self.path)[0]

    # -- raw iteration -----------------------------------------------------------------------

    def _iter(
        self, topics: set[str] | None = None
    ) -> Iterator[tuple[Schema | None, Channel, Message]]:
        """Yields (schema, channel, message) in log-time order (file order if truncated)."""
        if not self.truncated:
            with self._open() as f:
                reader = make_reader(f, validate_crcs=True)
                yield from reader.iter_messages(topics=topics, log_time_order=True)
            return
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in IntactRecords(self.path):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None or (topics is not None and channel.topic not in topics):
                    continue
                yield schemas.get(channel.schema_id), channel, record

    def _records(self, kind: type) -> list[Any]:
        with decoding(self.path):
            if not self.truncated:
                with self._open() as f:
                    reader = make_reader(f, validate_crcs=True)
                    return list(
                        reader.iter_metadata() if kind is Metadata else reader.iter_attachments()
                    )
            return [record for record in IntactRecords(self.path) if isinstance(record, kind)]

    # -- what the log holds ------------------------------------------------------------------

    def topic_stats(self) -> dict[str, TopicStats]:
        """Returns, per topic, its schema, message count and time span (sorted by topic)."""
        with decoding(self.path):
            return self._topic_stats()

    def _topic_stats(self) -> dict[str, TopicStats]:
        if not self.truncated:
            with self._open() as f:
                summary = make_reader(f).get_summary()
            if summary is None:
                raise LogFileError(f"{self.path}: the summary vanished since the log was opened")
            counts = summary.statistics.channel_message_counts if summary.statistics else {}
            spans = self._spans_from_message_indexes(summary.chunk_indexes)
            out = {}
            for channel_id, channel in summary.channels.items():
                schema = summary.schemas.get(channel.schema_id)
                first, last = spans.get(channel_id, [0, 0])
                out[channel.topic] = TopicStats(
                    channel.topic,
                    schema.name if schema else "",
                    channel.message_encoding,
                    counts.get(channel_id, 0),
                    first,
                    last,
                )
            return dict(sorted(out.items()))
        found: dict[str, list[Any]] = {}
        for schema, channel, message in self._iter():
            entry = found.setdefault(
                channel.topic,
                [schema.name if schema else "", channel.message_encoding, 0, message.log_time, 0],
            )
            entry[2] += 1
            entry[3] = min(entry[3], message.log_time)
            entry[4] = max(entry[4], message.log_time)
        return {topic: TopicStats(topic, *entry) for topic, entry in sorted(found.items())}

    def _spans_from_message_indexes(self, chunk_indexes: list[Any]) -> dict[int, list[int]]:
        """Returns channel id -> [first, last] log time from the per-chunk message indexes.

        The message indexes sit after each chunk, uncompressed: reading them is exact and
        does not decompress any chunk.
        """
        spans: dict[int, list[int]] = {}
        with self._open() as f:
            stream = ReadDataStream(f)
            for index in chunk_indexes:
                for channel_id, offset in index.message_index_offsets.items():
                    f.seek(offset + 9)  # skip the record's opcode (1 byte) and length (8)
                    times = [t for t, _ in MessageIndex.read(stream).records]
                    if not times:
                        continue
                    span = spans.setdefault(channel_id, [min(times), max(times)])
                    span[0] = min(span[0], min(times))
                    span[1] = max(span[1], max(times))
        return spans

    def topics(self) -> list[str]:
        """Returns the topics that have at least one message, sorted."""
        return [t for t, stats in self.topic_stats().items() if stats.message_count]

    def time_range_ns(self) -> tuple[int, int]:
        """Returns the log times of the first and last message, ns ((0, 0) if none)."""
        stats = [s for s in self.topic_stats().values() if s.message_count]
        if not stats:
            return 0, 0
        return min(s.first_ns for s in stats), max(s.last_ns for s in stats)

    @property
    def duration_s(self) -> float:
        """Simulated time covered by the messages, s."""
        first, last = self.time_range_ns()
        return (last - first) / 1e9

    def metadata(self) -> dict[str, dict[str, str]]:
        """Returns the metadata records by name: ``run`` (at open) and ``status`` (at close)."""
        return {record.name: dict(record.metadata) for record in self._records(Metadata)}

    def attachments(self) -> dict[str, bytes]:
        """Returns the attachments, name -> content."""
        return {record.name: record.data for record in self._records(Attachment)}

    def attachment_info(self) -> list[tuple[str, str, int]]:
        """Returns (name, media type, size in bytes) of each attachment."""
        return [(a.name, a.media_type, len(a.data)) for a in self._records(Attachment)]

    # -- messages and series -----------------------------------------------------------------

    def messages(self, topic: str) -> Iterator[tuple[int, dict[str, Any]]]:
        """Yields ``(log_time_ns, decoded JSON message)`` of one topic.

        Raises:
            LogFileError: the topic is not in the log or is not JSON.
        """
        stats = self.topic_stats()
        if topic not in stats:
            raise LogFileError(
                f"{self.path}: no topic {topic!r}; have: {', '.join(stats) or 'none'}"
            )
        if stats[topic].message_encoding != "json":
            raise LogFileError(
                f"{self.path}: {topic} is {stats[topic].message_encoding!r}, only json is decoded"
            )
        with decoding(self.path):
            for _, _, message in self._iter({topic}):
                yield message.log_time, json.loads(message.data)

    def series(self, topic: str, field: str | None = None) -> Any:
        """Returns a topic's fields as numpy arrays, one row per message.

        Nested fields get dotted names (``pose.position.x``), lists of objects an index
        (``transforms[0].translation.x``); a list of numbers is one (n x k) array; ``null``
        (a non-finite value when logged) reads as NaN; ``t`` is the log time in seconds.

        Args:
            topic: the topic, e.g. ``/tracking``.
            field: return only this field's array.

        Returns:
            ``{"t": (n,), field: (n,) or (n x k), ...}``, or one array if ``field`` is given.

        Raises:
            LogFileError: unknown topic or field.
        """
        times: list[int] = []
        rows: list[dict[str, Any]] = []
        for t_ns, message in self.messages(topic):
            flat: dict[str, Any] = {}
            _flatten(message, "", flat)
            times.append(t_ns)
            rows.append(flat)
        names: dict[str, None] = {}
        for row in rows:
            names.update(dict.fromkeys(row))
        out: dict[str, Any] = {"t": np.array(times, dtype=np.int64) / 1e9}
        for name in names:
            out[name] = _column([row.get(name) for row in rows])
        if field is None:
            return out
        if field not in out:
            raise LogFileError(
                f"{self.path}: {topic} has no field {field!r}; have: {', '.join(out)}"
            )
        return out[field]


def open_log(path: str | os.PathLike[str]) -> LogFile:
    """Opens a run log for reading.

    Args:
        path: an ``.mcap`` file written by :class:`~ssmr_mj.log.mcap.RunLogger` (or any MCAP
            file with JSON channels).

    Returns:
        The :class:`LogFile`; on a truncated file, a warning is issued and ``truncated`` set.

    Raises:
        LogFileError: missing, not a regular file, empty, unreadable or not an MCAP file.
        CorruptLogError: the file is damaged (a failed CRC, a record that does not parse).
    """
    return LogFile(path)

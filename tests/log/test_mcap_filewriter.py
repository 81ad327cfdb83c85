"""McapWriter writes the bytes mcap.Writer writes for the same calls, and mcap reads them."""

import io
import json

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from ssmr_mj.log.mcap.filewriter import McapWriter


def _write(writer, flush_at):
    writer.start(profile="", library="test")
    writer.add_metadata("run", {"seed": "7"})
    writer.add_attachment(5, 0, "a.txt", "text/plain", b"attached")
    schema = writer.register_schema("s", "jsonschema", b"{}")
    channels = [writer.register_channel(f"/t{i}", "json", schema) for i in range(3)]
    for k in range(700):
        data = json.dumps({"k": k, "pad": "x" * (k % 17)}).encode()
        t = (k * 7919) % 1000  # out of order on purpose
        writer.add_message(channels[k % 3], t, data, t)
        if k in flush_at:
            writer.flush()
    late = writer.register_channel("/late", "json", schema)
    writer.add_message(late, 2000, b"{}", 2000)
    writer.add_metadata("status", {"status": "completed"})
    writer.finish()


@pytest.mark.parametrize("chunk_size", [300, 2000, 1 << 20])
def test_same_bytes_as_mcap_writer(chunk_size):
    ours, theirs = io.BytesIO(), io.BytesIO()
    flush_at = {0, 123, 124, 500}
    _write(McapWriter(ours, chunk_size=chunk_size), flush_at)
    reference = Writer(
        theirs,
        chunk_size=chunk_size,
        compression=CompressionType.ZSTD,
        enable_crcs=True,
        enable_data_crcs=True,
    )
    _write(reference, flush_at)
    assert ours.getvalue() == theirs.getvalue()


def test_mcap_reads_every_message_back():
    stream = io.BytesIO()
    _write(McapWriter(stream, chunk_size=1000), set())
    stream.seek(0)
    reader = make_reader(stream)
    messages = [(c.topic, m.log_time) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert len(messages) == 701
    assert reader.get_summary().statistics.message_count == 701
    assert sorted(t for _, t in messages)[-1] == 2000


def test_a_file_without_messages_is_mcaps_too():
    ours, theirs = io.BytesIO(), io.BytesIO()
    for writer in (McapWriter(ours, chunk_size=1000), Writer(theirs, enable_data_crcs=True)):
        writer.start(profile="", library="test")
        writer.register_channel("/t", "json", writer.register_schema("s", "jsonschema", b"{}"))
        writer.finish()
    assert ours.getvalue() == theirs.getvalue()


def test_another_zstd_level_holds_the_same_records():
    """Run logs use level 1 (docs/performance.md): only the compressed chunk bytes differ."""

    def read(level):
        stream = io.BytesIO()
        _write(McapWriter(stream, chunk_size=2000, compression_level=level), {123})
        stream.seek(0)
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        messages = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages()]
        chunks = [(i.message_start_time, i.message_end_time) for i in summary.chunk_indexes]
        return messages, summary.statistics, chunks, list(reader.iter_attachments())

    assert read(1) == read(3)

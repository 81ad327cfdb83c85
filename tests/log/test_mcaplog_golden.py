"""The golden log decodes to its JSON, and today's writer still writes the same records."""

import importlib.util
import json
from pathlib import Path

from ssmr_mj.log.mcap import open_log

GOLDEN = Path(__file__).parents[1] / "data" / "golden"


def _make_golden():
    spec = importlib.util.spec_from_file_location("make_golden", GOLDEN / "make_golden.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_golden_file_decodes_to_its_json():
    expected = json.loads((GOLDEN / "golden.json").read_text())
    assert _make_golden().decode(GOLDEN / "golden.mcap") == expected


def test_writer_still_writes_the_golden_records(tmp_path):
    make_golden = _make_golden()
    make_golden.write_golden(tmp_path / "again.mcap")
    expected = json.loads((GOLDEN / "golden.json").read_text())
    assert make_golden.decode(tmp_path / "again.mcap") == expected


def test_reader_gives_the_golden_messages():
    expected = json.loads((GOLDEN / "golden.json").read_text())
    log = open_log(GOLDEN / "golden.mcap")
    for topic in {m["topic"] for m in expected["messages"]}:
        want = [(m["log_time_ns"], m["data"]) for m in expected["messages"] if m["topic"] == topic]
        assert list(log.messages(topic)) == want, topic
    assert log.metadata()["status"]["status"] == "completed"
    assert log.attachments()["blob.bin"] == b"\x00\x01\x02"
    # The NaN logged at step 1 reads back as NaN; the other steps are numbers.
    heading = log.series("/tracking", "heading_rad")
    assert heading[0] == 0.0 and heading[1] != heading[1] and heading[2] == 0.0

"""``ssmr inspect`` and ``ssmr recover``: what they print, and one-line errors on bad input."""

from pathlib import Path

import pytest

from ssmr_mj.cli import main
from ssmr_mj.log.mcap import RunLogger

GOLDEN = Path(__file__).parents[1] / "data" / "golden" / "golden.mcap"


def test_inspect_prints_the_summary(capsys):
    assert main(["inspect", str(GOLDEN)]) == 0
    out = capsys.readouterr().out
    for text in (
        "complete",
        "/wheels",
        "ssmr_mj.WheelStates",
        "/tf ",
        "foxglove.FrameTransforms",
        "0.020 s",
        "controller           golden",
        "status               completed",
        "robot.xml (application/xml",
    ):
        assert text in out, text
    assert len(out.splitlines()) < 60  # one screen


def test_inspect_and_recover_a_truncated_log(tmp_path, capsys):
    whole = tmp_path / "whole.mcap"
    with RunLogger(whole, metadata={}, chunk_size=2000) as log:
        # Enough data that half the file lies well before the summary (which repeats the
        # schemas: 26 kB with Foxglove's published ones).
        for k in range(3000):
            log.log_command(k * 10_000_000, [0.1 * k] * 4)
            log.log_tracking(k * 10_000_000, {"cross_track_m": 0.01 * k})
    data = whole.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: len(data) // 2])  # well inside the data section
    assert main(["inspect", str(torn)]) == 0
    out = capsys.readouterr().out
    assert "TRUNCATED" in out and "ssmr recover" in out and "status: none recorded" in out
    fixed = tmp_path / "fixed.mcap"
    code = main(["recover", str(torn), str(fixed)])
    out = capsys.readouterr().out
    assert out.startswith("saved ") and " messages from " in out
    saved = int(out.split()[1])
    assert (code == 0) == (saved > 0)
    assert main(["inspect", str(fixed)]) == 0
    assert "complete" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["inspect", "recover"])
@pytest.mark.parametrize("content", [None, b"", b"not an mcap file at all"])
def test_bad_input_is_one_line_and_nonzero(tmp_path, capsys, command, content):
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    args = [command, str(path)] + ([str(tmp_path / "out.mcap")] if command == "recover" else [])
    assert main(args) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f"ssmr {command}: error: ")
    assert len(captured.err.strip().splitlines()) == 1 and "Traceback" not in captured.err

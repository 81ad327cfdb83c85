"""Crash safety: a SIGKILLed run is recoverable, a SIGINTed one closes as interrupted."""

import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import pytest
from mcap.reader import make_reader

from ssmr_mj.log.mcap import LogFileError, TruncatedLogWarning, open_log, recover

# A run loop that logs forever, a control step at a time, and says when it has flushed.
CHILD = textwrap.dedent(
    """
    import sys
    import numpy as np
    from ssmr_mj.log.mcap import RunLogger, Transform, run_metadata

    metadata = run_metadata(seed=1, controller="child", gains={}, plant="none")
    with RunLogger(sys.argv[1], metadata=metadata, attachments={"robot.xml": "<mujoco/>"},
                   chunk_size=32 * 1024, flush_every_s=0.05) as log:
        k = 0
        while True:
            t_ns = k * 10_000_000
            pose = Transform("world", "base_link", [k * 1e-3, 0, 0], [1, 0, 0, 0])
            log.log_transforms(t_ns, [pose])
            log.log_pose(t_ns, [k * 1e-3, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
            log.log_command(t_ns, np.array([0.1, 0.2, 0.3, 0.4]) * k)
            log.log_tracking(t_ns, {"cross_track_m": 1e-4 * k})
            k += 1
            if k == 3000:
                print("ready", flush=True)
    """
)


def _start(path):
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True
    )
    assert child.stdout.readline().strip() == "ready"
    time.sleep(0.3)  # keep logging past several flushes, then strike mid-stream
    return child


def test_sigkill_then_recover(tmp_path):
    broken = tmp_path / "killed.mcap"
    child = _start(broken)
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=10)
    assert child.returncode == -signal.SIGKILL
    with open(broken, "rb") as f, pytest.raises(Exception):  # noqa: B017 - any error will do
        make_reader(f).get_summary()

    with pytest.warns(TruncatedLogWarning):
        log = open_log(broken)
    assert log.truncated
    assert "status" not in log.metadata() and log.metadata()["run"]["controller"] == "child"
    read = sum(s.message_count for s in log.topic_stats().values())

    fixed = tmp_path / "fixed.mcap"
    saved = recover(broken, fixed)
    assert saved > 4 * 3000 and saved == read
    with open(fixed, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == saved
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the recovered file is not truncated
        fixed_log = open_log(fixed)
    assert not fixed_log.truncated
    meta = fixed_log.metadata()
    assert meta["recovery"]["messages_saved"] == str(saved)
    assert fixed_log.attachments() == {"robot.xml": b"<mujoco/>"}
    commands = fixed_log.series("/command", "motor_torque_cmd_nm")
    # Every saved step is intact and in order: torque[0] = 0.1 k exactly as written.
    assert commands[:, 3].tolist() == [0.4 * k for k in range(len(commands))]


def test_sigint_closes_the_log_as_interrupted(tmp_path):
    path = tmp_path / "interrupted.mcap"
    child = _start(path)
    child.send_signal(signal.SIGINT)
    child.wait(timeout=20)
    assert child.returncode != 0  # the KeyboardInterrupt propagates after the log is closed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = open_log(path)
    assert log.metadata()["status"]["status"] == "interrupted"


def test_recover_rejects_bad_input(tmp_path):
    with pytest.raises(LogFileError, match="no such file"):
        recover(tmp_path / "missing.mcap", tmp_path / "out.mcap")
    text = tmp_path / "text.mcap"
    text.write_text("hello")
    with pytest.raises(LogFileError, match="not an MCAP file"):
        recover(text, tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists()


def test_recover_of_a_header_only_file_saves_nothing(tmp_path):
    header_only = tmp_path / "h.mcap"
    header_only.write_bytes(b"\x89MCAP0\r\n")
    assert recover(header_only, tmp_path / "out.mcap") == 0
    with open(tmp_path / "out.mcap", "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 0


def test_recover_same_path_refused(tmp_path):
    path = tmp_path / "a.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(LogFileError, match="overwrite"):
        recover(path, tmp_path / "." / "a.mcap")
    assert os.path.getsize(path) == 8

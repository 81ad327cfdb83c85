"""Log integrity: damage is one line, recover keeps what is intact, names never clash.

Covers the reliability issue's log cases: a flipped byte in a chunk gives one line naming the
chunk (through the real CLI), ``ssmr recover`` skips a damaged chunk, keeps the ones after it
and says how many it skipped, leaves no ``.part`` file on any exit path and never overwrites;
a FIFO (or folder, device, empty or huge file) given as a log is refused at once; concurrent
runs get distinct, complete logs; a SIGKILLed real run loses at most its open chunk. The
property test at the end mutates a small log at random and checks that every reader either
succeeds or raises the project's one-line error, under a time and memory bound.

``python tests/log/test_log_integrity.py --measure N`` SIGKILLs N real ``ssmr run`` processes at
random moments and prints what each lost (the numbers in docs/reliability.md).
"""

import contextlib
import io
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import threading
import time
import tracemalloc
import warnings
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from ssmr_mj import cli
from ssmr_mj.cli.inspect import summary_lines
from ssmr_mj.errors import SsmrError
from ssmr_mj.log.mcap import (
    CorruptLogError,
    LogFileError,
    RunLogger,
    TruncatedLogWarning,
    open_log,
    recover_log,
    run_metadata,
)
from ssmr_mj.log.mcap import files as log_files
from ssmr_mj.log.mcap.recover import recover
from ssmr_mj.log.mcap.torn import IntactRecords
from ssmr_mj.replay.data import load_run
from ssmr_mj.replay.fastread import read_topics
from ssmr_mj.replay.metrics import metrics_from_run

REPO = Path(__file__).resolve().parents[2]
METADATA = run_metadata(seed=1, controller="integrity", gains={}, plant="none")


# --------------------------------------------------------------------------------------------
# small logs, built once per module
# --------------------------------------------------------------------------------------------
def _write_small_log(path, steps=300, chunk_size=2000):
    """A RunLogger log with ~20 chunks: /command and /tracking each step, two attachments."""
    with RunLogger(
        path,
        metadata=METADATA,
        attachments={"robot.xml": "<mujoco/>", "blob.bin": b"\x00\x01\x02"},
        chunk_size=chunk_size,
    ) as log:
        for k in range(steps):
            log.log_command(k * 10_000_000, [0.1 * k, -0.1 * k, 1.0, 0.0])
            log.log_tracking(k * 10_000_000, {"cross_track_m": 0.001 * k})
    return path


def _write_run_log(folder):
    """A short ``ssmr run`` log (reference plant, 0.5 s) with small chunks, for replay."""
    defaults = RunLogger.__init__.__kwdefaults__
    saved = defaults["chunk_size"]
    defaults["chunk_size"] = 4096  # many chunks in a small file
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            code = cli.main(
                [
                    "run",
                    "--controller",
                    "kinematic_pid",
                    "--trajectory",
                    "line",
                    "--plant",
                    "reference",
                    "--duration",
                    "0.5",
                    "--log-rate",
                    "1",
                    "--out",
                    str(folder),
                ]
            )
    finally:
        defaults["chunk_size"] = saved
    assert code == 0
    (path,) = Path(folder).glob("*.mcap")
    return path


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    return _write_small_log(tmp_path_factory.mktemp("small") / "small.mcap")


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    return _write_run_log(tmp_path_factory.mktemp("run"))


def _chunks(path):
    """The chunk indexes of a complete log, in file order."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


def _messages(path):
    """(log time, data) of every message, in file order (a complete file)."""
    with open(path, "rb") as f:
        return [
            (m.log_time, m.data) for _, _, m in make_reader(f).iter_messages(log_time_order=False)
        ]


def _damaged(source, target, edits):
    """Writes ``source`` with ``edits`` ({offset: byte}) applied to ``target``."""
    data = bytearray(Path(source).read_bytes())
    for offset, value in edits.items():
        data[offset] = value
    Path(target).write_bytes(bytes(data))
    return target


def _crc_flip(path, chunk):
    """Edits that flip one bit of a chunk's stored CRC: the chunk must fail its CRC."""
    at = chunk.chunk_start_offset + 9 + 8 + 8 + 8  # opcode, length, start, end, size
    return {at: Path(path).read_bytes()[at] ^ 0x01}


def _data_flip(path, chunk):
    """Edits that flip one bit in the middle of a chunk's compressed data."""
    at = chunk.chunk_start_offset + chunk.chunk_length // 2
    return {at: Path(path).read_bytes()[at] ^ 0x10}


def _cli(capsys, *argv):
    code = cli.main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _assert_one_line(code, err, command):
    assert code == 2, err
    assert "Traceback" not in err
    assert err.startswith(f"ssmr {command}: error: ")
    assert err.endswith("\n") and err.count("\n") == 1, err


# --------------------------------------------------------------------------------------------
# a flipped byte: one line naming the chunk, from every reader
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv", [["inspect"], ["replay", "--metrics"], ["replay", "--json"], ["replay", "--verify"]]
)
def test_flipped_chunk_crc_is_one_line_naming_the_chunk(run_log, tmp_path, capsys, argv):
    chunk = _chunks(run_log)[3]
    bad = _damaged(run_log, tmp_path / "bad.mcap", _crc_flip(run_log, chunk))
    code, out, err = _cli(capsys, *argv, str(bad))
    _assert_one_line(code, err, argv[0])
    assert f"chunk at offset {chunk.chunk_start_offset} fails its CRC" in err
    assert f"ssmr recover {bad}" in err
    assert "status" not in out  # nothing was printed as if the log were fine


@pytest.mark.parametrize("argv", [["inspect"], ["replay", "--metrics"]])
def test_flipped_byte_in_compressed_data_is_one_line(run_log, tmp_path, capsys, argv):
    chunk = _chunks(run_log)[2]
    bad = _damaged(run_log, tmp_path / "bad.mcap", _data_flip(run_log, chunk))
    code, _, err = _cli(capsys, *argv, str(bad))
    _assert_one_line(code, err, argv[0])
    assert f"chunk at offset {chunk.chunk_start_offset} " in err and "ssmr recover" in err


def test_every_reader_api_raises_the_one_error(run_log, tmp_path):
    chunk = _chunks(run_log)[1]
    bad = _damaged(run_log, tmp_path / "bad.mcap", _crc_flip(run_log, chunk))
    readers = {
        "open_log": lambda: open_log(bad),
        "read_topics": lambda: read_topics(bad, ["/replay"]),
        "load_run": lambda: load_run(bad),
        "IntactRecords": lambda: list(IntactRecords(bad)),
    }
    for name, read in readers.items():
        with pytest.raises(CorruptLogError) as caught:
            read()
        assert caught.value.offset == chunk.chunk_start_offset, name
        assert "\n" not in str(caught.value)


def test_a_byte_outside_the_chunks_is_caught_by_the_data_crc(small_log, tmp_path):
    # A message index record has no CRC of its own: the data-section CRC covers it.
    chunk = _chunks(small_log)[4]
    at = next(iter(chunk.message_index_offsets.values())) + 9 + 2 + 4  # first log time
    bad = _damaged(small_log, tmp_path / "bad.mcap", {at: small_log.read_bytes()[at] ^ 0x04})
    with pytest.raises(CorruptLogError, match="data section fails its CRC"):
        open_log(bad)


def test_damage_before_a_torn_end_is_not_taken_for_the_tear(small_log, tmp_path):
    data = small_log.read_bytes()
    chunks = _chunks(small_log)
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: chunks[-3].chunk_start_offset + 20])  # killed mid-chunk
    with pytest.warns(TruncatedLogWarning):
        assert open_log(torn).truncated
    both = _damaged(torn, tmp_path / "both.mcap", _crc_flip(small_log, chunks[2]))
    with pytest.raises(CorruptLogError, match=f"offset {chunks[2].chunk_start_offset}"):
        open_log(both)


def test_bytes_after_the_closing_magic_are_damage_not_a_tear(small_log, tmp_path):
    extra = tmp_path / "extra.mcap"
    extra.write_bytes(small_log.read_bytes() + b"junk")
    with pytest.raises(CorruptLogError, match="4 stray bytes after the closing magic"):
        open_log(extra)
    report = recover_log(extra, tmp_path / "fixed.mcap")
    assert report.messages == len(_messages(small_log)) and report.chunks_skipped == 0


# --------------------------------------------------------------------------------------------
# ssmr recover: skips and counts, keeps what follows, no .part, never overwrites
# --------------------------------------------------------------------------------------------
def test_recover_skips_a_damaged_chunk_and_keeps_the_ones_after(small_log, tmp_path, capsys):
    chunks = _chunks(small_log)
    k = len(chunks) // 2
    bad = _damaged(small_log, tmp_path / "bad.mcap", _crc_flip(small_log, chunks[k]))
    fixed = tmp_path / "fixed.mcap"
    code, out, err = _cli(capsys, "recover", str(bad), str(fixed))
    assert code == 0 and err == ""
    assert f"{len(chunks) - 1} chunks kept, 1 damaged chunk skipped" in out
    assert f"chunk at offset {chunks[k].chunk_start_offset} fails its CRC" in out
    lost = {(t, d) for t, d in _messages(small_log)} - {(t, d) for t, d in _messages(fixed)}
    assert lost and all(
        chunks[k].message_start_time <= t <= chunks[k].message_end_time for t, _ in lost
    )
    kept_after = [t for t, _ in _messages(fixed) if t > chunks[k].message_end_time]
    assert max(kept_after) == chunks[-1].message_end_time  # the last chunk survived
    meta = open_log(fixed).metadata()["recovery"]
    assert meta["chunks_skipped"] == "1" and meta["chunks_kept"] == str(len(chunks) - 1)
    assert int(meta["messages_saved"]) == len(_messages(small_log)) - len(lost)


def test_recover_resyncs_past_a_garbage_length(small_log, tmp_path):
    chunks = _chunks(small_log)
    k = 3
    length_at = chunks[k].chunk_start_offset + 1
    edits = {length_at + 5: 0x7F}  # the record now claims to be ~0.5 PB long
    bad = _damaged(small_log, tmp_path / "bad.mcap", edits)
    with pytest.raises(CorruptLogError, match="has a damaged length"):
        open_log(bad)
    report = recover_log(bad, tmp_path / "fixed.mcap")
    assert report.chunks_skipped == 1 and report.chunks_kept == len(chunks) - 1
    times = [t for t, _ in _messages(tmp_path / "fixed.mcap")]
    assert max(times) == chunks[-1].message_end_time


def test_recover_of_a_damaged_first_chunk_keeps_the_channels(small_log, tmp_path):
    # The schemas and channels travel in the first chunk; the summary repeats them.
    chunks = _chunks(small_log)
    bad = _damaged(small_log, tmp_path / "bad.mcap", _crc_flip(small_log, chunks[0]))
    report = recover_log(bad, tmp_path / "fixed.mcap")
    assert report.chunks_skipped == 1 and report.messages_dropped == 0
    fixed = open_log(tmp_path / "fixed.mcap")
    assert fixed.series("/command", "motor_torque_cmd_nm").shape[0] == 300


def test_recover_of_a_killed_run_says_where_it_was_torn(small_log, tmp_path, capsys):
    data = small_log.read_bytes()
    cut = _chunks(small_log)[-4].chunk_start_offset + 30
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[:cut])
    code, out, _ = _cli(capsys, "recover", str(torn), str(tmp_path / "fixed.mcap"))
    assert code == 0
    assert "chunks kept, 0 damaged chunks skipped" in out  # a tear is not damage
    assert f"ends mid-record (chunk record at offset {cut - 30} runs past" in out


def _parts(folder):
    return sorted(p.name for p in Path(folder).iterdir() if p.name.endswith(".part"))


def test_recover_leaves_no_part_file_on_any_exit(small_log, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    assert recover(small_log, out / "ok.mcap") > 0
    assert _parts(out) == []

    from mcap.writer import Writer

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as m:
        m.setattr(Writer, "add_message", disk_full)
        with pytest.raises(LogFileError, match="No space left on device"):
            recover(small_log, out / "full.mcap")
    assert _parts(out) == [] and not (out / "full.mcap").exists()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(Writer, "add_attachment", interrupted)
        with pytest.raises(KeyboardInterrupt):
            recover(small_log, out / "int.mcap")
    assert _parts(out) == [] and not (out / "int.mcap").exists()

    bad = _damaged(small_log, tmp_path / "bad.mcap", _crc_flip(small_log, _chunks(small_log)[1]))
    with monkeypatch.context() as m:
        m.setattr(os, "fsync", disk_full)
        with pytest.raises(LogFileError, match="cannot write the recovered log"):
            recover(bad, out / "nosync.mcap")
    assert _parts(out) == [] and not (out / "nosync.mcap").exists()
    with pytest.raises(LogFileError, match="cannot write"):
        recover(small_log, tmp_path / "missing" / "x.mcap")
    assert sorted(p.name for p in out.iterdir()) == ["ok.mcap"]


def test_recover_never_overwrites_unless_forced(small_log, tmp_path, capsys):
    taken = tmp_path / "taken.mcap"
    taken.write_bytes(b"precious")
    code, _, err = _cli(capsys, "recover", str(small_log), str(taken))
    _assert_one_line(code, err, "recover")
    assert "exists; not overwritten (--force replaces it)" in err
    assert taken.read_bytes() == b"precious"
    code, out, _ = _cli(capsys, "recover", "--force", str(small_log), str(taken))
    assert code == 0 and out.startswith("saved 602 messages")
    assert not open_log(taken).truncated
    # The input itself, under any name, is refused even with --force.
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(small_log.read_bytes())
    os.link(copy, tmp_path / "alias.mcap")
    before = copy.read_bytes()
    for target in (copy, tmp_path / "alias.mcap"):
        code, _, err = _cli(capsys, "recover", "--force", str(copy), str(target))
        _assert_one_line(code, err, "recover")
        assert "must not overwrite the broken one" in err
    assert copy.read_bytes() == before


def test_recover_with_nothing_to_save_says_so_on_stderr(tmp_path, capsys):
    header_only = tmp_path / "h.mcap"
    header_only.write_bytes(b"\x89MCAP0\r\n")
    code, out, err = _cli(capsys, "recover", str(header_only), str(tmp_path / "o.mcap"))
    assert code == 1 and out.startswith("saved 0 messages")
    assert err.count("\n") == 1 and "no message" in err


# --------------------------------------------------------------------------------------------
# not a regular file: a FIFO must not hang
# --------------------------------------------------------------------------------------------
FIFO_CHILD = textwrap.dedent(
    """
    import contextlib, io, sys
    from ssmr_mj import cli
    from ssmr_mj.log.mcap import RunLogger, LogFileError
    fifo, out = sys.argv[1], sys.argv[2]
    for argv in (["inspect", fifo], ["replay", "--metrics", fifo], ["recover", fifo, out],
                 ["recover", "--force", out + ".src", fifo]):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = cli.main(argv)
        print(code, err.getvalue().strip())
    try:
        RunLogger(fifo, metadata={})
    except LogFileError as error:
        print("writer", error)
    """
)


def test_a_fifo_given_as_a_log_does_not_hang(small_log, tmp_path):
    fifo = tmp_path / "fifo.mcap"
    os.mkfifo(fifo)
    (tmp_path / "o.mcap.src").write_bytes(small_log.read_bytes())
    result = subprocess.run(
        [sys.executable, "-c", FIFO_CHILD, str(fifo), str(tmp_path / "o.mcap")],
        capture_output=True,
        text=True,
        timeout=120,  # a blocking open() would wait forever for a writer
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 5
    for line in lines[:3]:
        assert line.startswith("2 ssmr ") and line.endswith(f"{fifo}: not a regular file (a FIFO)")
    assert lines[3].startswith("2 ") and f"{fifo}: not a regular file" in lines[3]
    assert lines[4] == f"writer {fifo}: not a regular file (a FIFO)"


@pytest.mark.parametrize("kind", ["folder", "device", "empty", "huge", "text"])
@pytest.mark.parametrize("argv", [["inspect"], ["replay", "--metrics"], ["recover"]])
def test_non_log_inputs_are_one_line(tmp_path, capsys, monkeypatch, kind, argv):
    path = tmp_path / "in.mcap"
    if kind == "folder":
        path.mkdir()
    elif kind == "device":
        path = Path(os.devnull)
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "huge":
        path.write_bytes(b"\x89MCAP0\r\n" + bytes(2000))
        monkeypatch.setattr(log_files, "MAX_LOG_BYTES", 1000)
    else:
        path.write_text("hello")
    extra = [str(tmp_path / "out.mcap")] if argv == ["recover"] else []
    code, _, err = _cli(capsys, *argv, str(path), *extra)
    _assert_one_line(code, err, argv[0])
    expected = {
        "folder": "not a regular file (a folder)",
        "device": "not a regular file (a character device)",
        "empty": "empty file (0 bytes)",
        "huge": "2008 bytes is more than the 1000 bytes a log may have",
        "text": "not an MCAP file",
    }[kind]
    assert f"{path}: {expected}" in err
    assert not (tmp_path / "out.mcap").exists()


# --------------------------------------------------------------------------------------------
# log names: unique under concurrency, nothing overwritten
# --------------------------------------------------------------------------------------------
NAMING_CHILD = textwrap.dedent(
    """
    import datetime, os, sys, time
    import ssmr_mj.log.run as run_logging
    from ssmr_mj.log.mcap import RunLogger

    class Frozen(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return cls(2026, 1, 2, 3, 4, 5)

    run_logging.datetime = Frozen  # every process starts "in the same second"
    out, go, me = sys.argv[1], sys.argv[2], sys.argv[3]
    while not os.path.exists(go):
        time.sleep(0.001)
    path = run_logging.default_log_path("coordinated_arc", "s-flat", out)
    with RunLogger(path, metadata={"writer": me}, chunk_size=4096) as log:
        for k in range(400):
            log.log_tracking(k * 10_000_000, {"writer": int(me), "k": k})
    print(path)
    """
)


def test_concurrent_runs_in_one_second_get_distinct_complete_logs(tmp_path):
    out = tmp_path / "logs"
    out.mkdir()
    existing = out / "20260102-030405_coordinated_arc_s-flat.mcap"
    existing.write_bytes(b"an earlier run's log")
    go = tmp_path / "go"
    children = [
        subprocess.Popen(
            [sys.executable, "-c", NAMING_CHILD, str(out), str(go), str(i)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(5)
    ]
    go.touch()
    printed = {}
    for i, child in enumerate(children):
        stdout, stderr = child.communicate(timeout=120)
        assert child.returncode == 0, stderr
        printed[i] = Path(stdout.strip())
    assert len(set(printed.values())) == 5
    assert existing.read_bytes() == b"an earlier run's log"
    stem = "20260102-030405_coordinated_arc_s-flat"
    assert {p.name for p in printed.values()} == {f"{stem}-{n}.mcap" for n in range(1, 6)}
    for i, path in printed.items():
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # complete: not truncated
            log = open_log(path)
        assert log.metadata()["run"]["writer"] == str(i)
        writers = {m["writer"] for _, m in log.messages("/tracking")}
        assert writers == {i} and len(list(log.messages("/tracking"))) == 400


def test_threads_reserving_one_name_get_distinct_files(tmp_path):
    names = []
    barrier = threading.Barrier(16)

    def reserve():
        barrier.wait()
        names.append(log_files.reserve_unique(tmp_path, "same"))

    threads = [threading.Thread(target=reserve) for _ in range(16)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(set(names)) == 16
    assert {p.name for p in names} == {"same.mcap"} | {f"same-{n}.mcap" for n in range(1, 16)}


def test_default_log_path_skips_taken_names(tmp_path, monkeypatch):
    import ssmr_mj.log.run as run_logging

    class Frozen(datetime):
        @classmethod
        def now(cls, tz=None):
            return cls(2026, 1, 2, 3, 4, 5)

    monkeypatch.setattr(run_logging, "datetime", Frozen)
    first = run_logging.default_log_path("ctl", "traj", tmp_path)
    second = run_logging.default_log_path("ctl", "traj", tmp_path)
    assert (first.name, second.name) == (
        "20260102-030405_ctl_traj.mcap",
        "20260102-030405_ctl_traj-1.mcap",
    )
    assert first.stat().st_size == 0  # reserved: the run's logger writes into it


def test_a_log_with_data_is_never_overwritten(small_log, tmp_path):
    path = tmp_path / "kept.mcap"
    path.write_bytes(small_log.read_bytes())
    before = path.read_bytes()
    with pytest.raises(LogFileError, match="exists and is not empty; a log is never overwritten"):
        RunLogger(path, metadata=METADATA)
    assert path.read_bytes() == before
    # replace=True (a batch rerun) swaps in a new file; a reader of the old one is unharmed.
    with open(path, "rb") as old:
        with RunLogger(path, metadata=METADATA, replace=True) as log:
            log.log_command(0, [1.0] * 4)
        assert old.read() == before
    assert len(list(open_log(path).messages("/command"))) == 1


def test_a_second_writer_of_one_file_is_refused(tmp_path):
    path = tmp_path / "one.mcap"
    with RunLogger(path, metadata=METADATA) as first:
        for replace in (False, True):
            with pytest.raises(LogFileError, match="not empty|another process is writing"):
                RunLogger(path, metadata=METADATA, replace=replace)
        first.log_command(0, [2.0] * 4)
    assert [m["motor_torque_cmd_nm"] for _, m in open_log(path).messages("/command")] == [[2.0] * 4]


# --------------------------------------------------------------------------------------------
# SIGKILL of a real `ssmr run`: at most the open chunk is lost
# --------------------------------------------------------------------------------------------
PROGRESS_MODULE = textwrap.dedent(
    """
    import os
    import time

    from ssmr_mj.controllers.coordinated_arc import CoordinatedArc

    _FD = os.open(os.environ["SSMR_PROGRESS"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)


    class Progress(CoordinatedArc):
        '''coordinated_arc that appends (sim time, wall time) to $SSMR_PROGRESS each step.'''

        def step(self, t, obs):
            os.write(_FD, b"%.6f %.9f\\n" % (t, time.monotonic()))
            return super().step(t, obs)
    """
)
CHUNK_SIZE = 512 * 1024  # RunLogger's default


def _ssmr_run(folder, out, progress, duration_s):
    (folder / "ssmr_progress.py").write_text(PROGRESS_MODULE)
    env = {**os.environ, "SSMR_PROGRESS": str(progress), "PYTHONPATH": str(folder)}
    argv = [sys.executable, "-m", "ssmr_mj.cli", "--import-controller", "ssmr_progress:Progress"]
    argv += ["run", "--controller", "ssmr_progress:Progress", "--trajectory", "s"]
    argv += ["--duration", str(duration_s), "--out", str(out)]
    return subprocess.Popen(
        argv, env=env, cwd=folder, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )


def _progress(path):
    rows = [line.split() for line in Path(path).read_text().splitlines() if line.count(" ") == 1]
    return [(float(t), float(wall)) for t, wall in rows]


def _last_progress_s(path):
    """The simulated time of the last progress line (-1 if none): reads only the tail."""
    try:
        with open(path, "rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - 64))
            lines = f.read().split(b"\n")
    except FileNotFoundError:
        return -1.0
    complete = [line for line in lines[:-1] if line.count(b" ") == 1]
    return float(complete[-1].split()[0]) if complete else -1.0


def kill_and_recover(folder, kill_at_s, duration_s=20.0, reference=None):
    """Runs ``ssmr run``, SIGKILLs it once it passes ``kill_at_s`` simulated, recovers.

    Returns:
        dict: the reference (complete) and recovered messages and what the kill lost.
    """
    folder = Path(folder)
    if reference is None:
        ref = _ssmr_run(folder, folder / "ref", folder / "ref.progress", duration_s)
        assert ref.wait(timeout=300) == 0, ref.stderr.read()
        (reference,) = (folder / "ref").glob("*.mcap")
    killed_out = folder / f"killed-{kill_at_s:.3f}"
    progress = folder / f"killed-{kill_at_s:.3f}.progress"
    child = _ssmr_run(folder, killed_out, progress, duration_s)
    try:
        while True:
            assert child.poll() is None, "the run ended before it was killed"
            if _last_progress_s(progress) >= kill_at_s:
                break
            time.sleep(0.002)
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    rows = _progress(progress)
    (broken,) = killed_out.glob("*.mcap")
    fixed = broken.with_name("fixed.mcap")
    report = recover_log(broken, fixed)
    want = _messages(reference)
    got = sorted(_messages(fixed))
    t_kill_ns = round(rows[-1][0] * 1e9)
    produced = [m for m in want if m[0] <= t_kill_ns]
    last_ns = max(t for t, _ in got)
    step_walls = {round(t * 1e9): wall for t, wall in rows}
    saved = set(got)
    lost = [m for m in produced if m not in saved]
    return {
        "reference": reference,
        "report": report,
        "got": got,
        "produced": produced,
        "lost_messages": len(lost),
        "lost_bytes": sum(len(d) + 31 for _, d in lost),  # record sizes, uncompressed
        "lost_sim_s": (t_kill_ns - last_ns) / 1e9,
        "lost_wall_ms": 1e3 * (rows[-1][1] - step_walls.get(last_ns, rows[-1][1])),
        "file_bytes": broken.stat().st_size,
    }


@pytest.mark.slow
def test_sigkill_of_a_real_run_loses_at_most_the_open_chunk(tmp_path):
    found = kill_and_recover(tmp_path, kill_at_s=7.3)
    report = found["report"]
    assert report.chunks_skipped == 0 and report.messages > 0 and report.torn_end
    got, produced = found["got"], found["produced"]
    # What survived is exactly what the run wrote (same bytes, same order of time) ...
    assert sorted(set(got)) == got and set(got) <= set(_messages(found["reference"]))
    # ... and what was lost is the tail (a step's messages may straddle two chunks), no more
    # than one chunk of records (+ the step in progress).
    assert {m for m in produced if m[0] < got[-1][0]} <= set(got)
    biggest = max(len(d) + 31 for _, d in produced)
    assert found["lost_bytes"] <= CHUNK_SIZE + 10 * biggest


# --------------------------------------------------------------------------------------------
# property: any mutation of a small log reads, or fails with the one-line error
# --------------------------------------------------------------------------------------------
MAX_PEAK_BYTES = 64 * 1024 * 1024
"""Traced allocation peak one mutated case may reach (the logs are ~50-80 kB)."""


class _Bases(dict):
    def __repr__(self):  # hypothesis prints the arguments of a failing case: keep it short
        return f"<bases {sorted(self)}>"


@pytest.fixture(scope="module")
def bases(tmp_path_factory):
    """The two small valid logs the mutations start from, as bytes."""
    folder = tmp_path_factory.mktemp("bases")
    return _Bases(
        writer=_write_small_log(folder / "w.mcap", steps=120, chunk_size=1500).read_bytes(),
        run=_write_run_log(folder / "run").read_bytes(),
    )


mutation = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 2**31), st.integers(0, 7)),
    st.tuples(st.just("set"), st.integers(0, 2**31), st.integers(0, 255)),
    st.tuples(st.just("truncate"), st.integers(0, 2**31), st.just(0)),
    st.tuples(st.just("insert"), st.integers(0, 2**31), st.binary(min_size=1, max_size=24)),
    st.tuples(st.just("delete"), st.integers(0, 2**31), st.integers(1, 64)),
)


def _mutate(data, edits):
    data = bytearray(data)
    for kind, where, what in edits:
        if not data:
            break
        at = where % len(data)
        if kind == "flip":
            data[at] ^= 1 << what
        elif kind == "set":
            data[at] = what
        elif kind == "truncate":
            del data[at:]
        elif kind == "insert":
            data[at:at] = what
        else:
            del data[at : at + what]
    return bytes(data)


def _read_like_the_commands(path, fixed):
    """What ``ssmr inspect``, ``ssmr replay --metrics`` and ``ssmr recover`` read."""
    outcomes = []
    for read in (
        lambda: summary_lines(str(path)),
        lambda: metrics_from_run(load_run(path)),
        lambda: [open_log(path).series(t) for t in ("/command", "/tracking", "/events")],
        lambda: recover_log(path, fixed, force=True),
    ):
        try:
            read()
            outcomes.append("ok")
        except SsmrError as error:
            assert "\n" not in str(error), str(error)
            outcomes.append(type(error).__name__)
    return outcomes


@settings(
    max_examples=320,
    deadline=10000,  # a hang guard (a damaged length must not make a reader spin)
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    base=st.sampled_from(["writer", "run"]),
    edits=st.lists(mutation, min_size=1, max_size=4),
)
def test_mutated_logs_read_or_fail_with_the_one_line_error(bases, tmp_path, base, edits):
    data = _mutate(bases[base], edits)
    path = tmp_path / "mutated.mcap"
    path.write_bytes(data)
    fixed = tmp_path / "fixed.mcap"
    fixed.unlink(missing_ok=True)
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # any other warning would be a second stderr line
            warnings.simplefilter("ignore", TruncatedLogWarning)
            outcomes = _read_like_the_commands(path, fixed)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    event(f"{base}: inspect/replay/series/recover = {'/'.join(outcomes)}")
    assert peak < MAX_PEAK_BYTES, f"{peak / 2**20:.0f} MiB"
    assert _parts(tmp_path) == []
    if fixed.exists():  # what recover writes is always a valid, complete log
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            recovered = open_log(fixed)
            assert not recovered.truncated
            recovered.topic_stats()


# --------------------------------------------------------------------------------------------
# measurement (not a test): python tests/log/test_log_integrity.py --measure N
# --------------------------------------------------------------------------------------------
def _measure(trials):  # pragma: no cover - run by hand for docs/reliability.md
    import tempfile

    rng = random.Random(0)
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        reference = None
        rows = []
        for _ in range(trials):
            kill_at = rng.uniform(1.0, 18.0)
            found = kill_and_recover(folder, kill_at, reference=reference)
            reference = found["reference"]
            r = found["report"]
            rows.append(found)
            print(
                f"kill at t={kill_at:6.3f} s: file {found['file_bytes']:>8} B, "
                f"saved {r.messages:>5} msgs in {r.chunks_kept} chunks, lost "
                f"{found['lost_messages']:>4} msgs / {found['lost_bytes']:>6} B / "
                f"{found['lost_sim_s']:.3f} s sim / {found['lost_wall_ms']:.0f} ms wall"
            )
        lost = np.array([[f["lost_messages"], f["lost_sim_s"], f["lost_wall_ms"]] for f in rows])
        print(
            json.dumps(
                {
                    "trials": trials,
                    "lost_messages_mean_max": [lost[:, 0].mean(), lost[:, 0].max()],
                    "lost_sim_s_mean_max": [lost[:, 1].mean(), lost[:, 1].max()],
                    "lost_wall_ms_mean_max": [lost[:, 2].mean(), lost[:, 2].max()],
                }
            )
        )


if __name__ == "__main__":  # pragma: no cover
    if len(sys.argv) == 3 and sys.argv[1] == "--measure":
        _measure(int(sys.argv[2]))
    else:
        sys.exit("usage: python tests/log/test_log_integrity.py --measure N")

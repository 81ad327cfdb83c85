"""Replay from a log alone: exact metrics, plots, video, killed runs (--verify: test_verify.py)."""

import contextlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from ssmr_mj import cli
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.replay import load_run, metrics_from_log, verify_run
from ssmr_mj.replay.plots import describe_run, write_plots
from ssmr_mj.replay.video import ffmpeg_executable, frame_times
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

SSMR = [sys.executable, "-m", "ssmr_mj.cli"]


def _main(argv):
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        rc = cli.main(argv)
    return rc, buffer.getvalue()


@pytest.fixture(scope="module")
def figure8(tmp_path_factory):
    """A 2.5 s MuJoCo figure-eight through `ssmr run --json`: (log path, printed metrics)."""
    out = tmp_path_factory.mktemp("logs")
    rc, text = _main(
        ["run", "--controller", "coordinated_arc", "--trajectory", "figure8", "--duration", "2.5"]
        + ["--json", "--out", str(out)]
    )
    assert rc == 0
    printed = json.loads(text)
    return Path(printed["log"]), printed


def test_replay_metrics_equal_the_printed_ones_exactly(figure8):
    path, printed = figure8
    rc, text = _main(["replay", str(path), "--metrics", "--json"])
    assert rc == 0
    replayed = json.loads(text)
    assert replayed["equal_to_recorded"] is True and replayed["status"] == "completed"
    keys = [k for k in printed if k.startswith(("e_", "slip", "energy", "torque", "duration"))]
    assert len(keys) > 15
    for key in keys:
        assert replayed[key] == printed[key], key  # JSON floats round-trip: bit for bit


def test_replay_metrics_imports_only_what_it_needs(figure8):
    # `ssmr replay --metrics` reads a log and scores it: no simulator, renderer, plotting or
    # batch engine (their imports were most of its time: docs/performance.md).
    path, _ = figure8
    code = (
        "import sys\n"
        "from ssmr_mj import cli\n"
        f"assert cli.main(['replay', {str(path)!r}, '--metrics']) == 0\n"
        "heavy = ('mujoco', 'matplotlib', 'numpy.ma', 'ssmr_mj.batch', 'ssmr_mj.plants.mujoco',\n"
        "         'ssmr_mj.log.mcap.writer', 'ssmr_mj.log.run', 'ssmr_mj.terrain')\n"
        "below = tuple(h + '.' for h in heavy)\n"
        "print(sorted(m for m in sys.modules if m in heavy or m.startswith(below)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_replay_rows_in_any_json_layout_decode_the_same(figure8):
    from ssmr_mj.replay.data import _columns
    from ssmr_mj.replay.fastread import read_topics

    path, _ = figure8
    bodies = read_topics(path, ["/replay"], undecoded=["/replay"]).topics["/replay"].messages
    assert bodies[0].startswith(b'{"f64le_base64":"')  # the writer's layout: cut, not parsed
    fast = _columns(bodies)
    spaced = [json.dumps(json.loads(b), indent=1).encode() for b in bodies]  # parsed instead
    slow = _columns(spaced)
    assert fast.keys() == slow.keys() and len(fast["t_s"]) == len(bodies) > 200
    for name in fast:
        assert np.array_equal(fast[name], slow[name]), name


@pytest.mark.parametrize("cut", [False, True])
def test_one_pass_read_gives_what_open_log_gives(figure8, tmp_path, cut):
    """load_run reads run.json and the metadata in its one pass: the same as open_log's."""
    from ssmr_mj.log.mcap import open_log
    from ssmr_mj.log.mcap.errors import TruncatedLogWarning

    path, _ = figure8
    if cut:  # a killed run's file: torn 5 bytes after its last chunk (the first: channels)
        with open(path, "rb") as f:
            last = make_reader(f).get_summary().chunk_indexes[-1]
        end = last.chunk_start_offset + last.chunk_length + last.message_index_length
        path = tmp_path / "cut.mcap"
        path.write_bytes(figure8[0].read_bytes()[: end + 5])
    run = load_run(path)
    assert run._log is None and run.truncated is cut  # open_log only when asked for
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedLogWarning)
        log = open_log(path)
    assert run.metadata == log.metadata() and "run" in run.metadata
    assert run.settings == json.loads(log.attachments()["run.json"])
    assert run.log.attachments().keys() == log.attachments().keys()


def test_metrics_api_equals_the_run_result(tmp_path):
    scenario = load_scenario(
        "s-flat", ["plant=reference", "duration_s=1.5", "controller.name=dynamic_arc"]
    )
    outcome = run_scenario(scenario, logger_factory=scenario_logger(tmp_path / "s.mcap"))
    result = outcome.result
    assert metrics_from_log(tmp_path / "s.mcap") == result.metrics
    run = load_run(tmp_path / "s.mcap")
    assert (run.t_s == result.series["t_s"]).all()
    assert (run.motor_torque_nm == result.series["motor_torque_nm"]).all()
    assert verify_run(run).identical  # tests/replay/test_verify.py covers --verify


def test_plots_are_written(figure8, tmp_path):
    path, _ = figure8
    rc, text = _main(["replay", str(path), "--plot", str(tmp_path / "fig")])
    assert rc == 0
    names = sorted(p.name for p in (tmp_path / "fig").glob("*.png"))
    assert names == ["errors.png", "estimates.png", "path.png", "wheel_torques.png"]
    assert all((tmp_path / "fig" / n).stat().st_size > 10_000 for n in names)


def test_gif_video_has_one_frame_per_step_of_the_log(figure8, tmp_path):
    from PIL import Image

    path, _ = figure8
    gif = tmp_path / "run.gif"
    rc, text = _main(["replay", str(path), "--video", str(gif), "--fps", "8"])
    rc, text = rc, text
    assert rc == 0, text
    expected = frame_times(load_run(path).t_s, 8.0, 1.0).size
    assert expected == 20  # t = 0 .. 2.49 s at 8 frames/s
    with Image.open(gif) as image:
        assert image.n_frames == expected and image.size == (640, 480)
    assert f"({expected} frames" in text


@pytest.mark.skipif(ffmpeg_executable() is None, reason="no ffmpeg (pip install imageio-ffmpeg)")
def test_mp4_video_has_the_right_frame_count(figure8, tmp_path):
    path, _ = figure8
    mp4 = tmp_path / "run.mp4"
    rc, _ = _main(["replay", str(path), "--video", str(mp4), "--fps", "4", "--width", "320"])
    assert rc == 0
    probe = subprocess.run(
        [ffmpeg_executable(), "-i", str(mp4), "-map", "0:v:0", "-c", "copy", "-f", "null", "-"],
        capture_output=True,
        text=True,
    )
    frames = int(re.findall(r"frame=\s*(\d+)", probe.stderr)[-1])
    assert frames == frame_times(load_run(path).t_s, 4.0, 1.0).size == 10


@pytest.mark.skipif(ffmpeg_executable() is None, reason="no ffmpeg (pip install imageio-ffmpeg)")
def test_mp4_encoder_failure_is_one_line(figure8, tmp_path, monkeypatch, capsys):
    path, _ = figure8
    # An "ffmpeg" that exits at once: imageio-ffmpeg's writer meets a broken pipe.
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", shutil.which("false"))
    argv = ["replay", str(path), "--video", str(tmp_path / "x.mp4"), "--width", "320"]
    assert cli.main([*argv, "--fps", "4"]) == 2
    err = capsys.readouterr().err
    assert "--video: ffmpeg failed writing" in err and err.count("\n") == 1, err


def test_bad_video_name_is_one_line(figure8, capsys):
    path, _ = figure8
    assert cli.main(["replay", str(path), "--video", "x.avi"]) == 2
    err = capsys.readouterr().err
    assert "must end in .gif or .mp4" in err and err.count("\n") == 1


def test_sigkill_mid_run_then_recover_then_replay(tmp_path):
    out = tmp_path / "logs"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    child = subprocess.Popen(
        [*SSMR, "run", "--scenario", "figure8-flat", "--set", "duration_s=120"]
        + ["--out", str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until a few chunks (1 s flushes) are on disk
            files = list(out.glob("*.mcap"))
            if files and files[0].stat().st_size > 1_500_000:
                break
            time.sleep(0.1)
        assert child.poll() is None, child.stderr.read()
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == -signal.SIGKILL
    (broken,) = files
    fixed = tmp_path / "fixed.mcap"

    done = subprocess.run(
        [*SSMR, "recover", str(broken), str(fixed)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    saved = int(re.search(r"saved (\d+) messages", done.stdout).group(1))
    assert saved > 5000

    # The broken file itself: replay says it is truncated and scores what it can read.
    done = subprocess.run([*SSMR, "replay", str(broken)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "is truncated" in done.stdout and "e_x_rms" in done.stdout
    # ... and plots what it can read, saying where the log was cut.
    cut = load_run(broken)
    files = write_plots(cut, tmp_path / "fig")
    assert [p.name for p in files][:3] == ["path.png", "errors.png", "wheel_torques.png"]
    assert "log cut at t =" in describe_run(cut)
    # The recovered one is complete, has no recorded metrics (the run never finished) and
    # re-simulates exactly as far as it goes.
    done = subprocess.run(
        [*SSMR, "replay", str(fixed), "--metrics", "--verify"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "status none recorded" in done.stdout and "e_x_rms" in done.stdout
    assert "bit-identical" in done.stdout
    run = load_run(fixed)
    assert not run.truncated and run.n > 500 and run.recorded_metrics is None

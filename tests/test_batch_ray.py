"""The same batch on a real local Ray cluster (``ray start --head``) gives the serial results.

The test starts its own head node in its own session, points ``ssmr batch --backend ray
--address`` at it, and stops it again (SIGTERM to the ``ray start --block`` process it started,
which shuts its raylet and GCS down; SIGKILL to that session only if that hangs).
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the Ray backend needs the extra: pip install 'ssmr-mj[ray]'")

from ssmr_mj.batch import load_batch, run_batch  # noqa: E402

pytestmark = pytest.mark.slow

BATCH = """
[batch]
name = "ray-check"
scenarios = ["s-encoder-noise", "s-lost-wheel"]
controllers = ["kinematic_pid", "coordinated_arc"]

[batch.set]
duration_s = 1.0
"events[0].t_s" = 0.4

[sweep]
plant = ["reference", "mujoco"]
"""

START_TIMEOUT_S = 40.0
RAY_BATCH_TIMEOUT_S = 60.0


def _free_port():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture
def ray_head(tmp_path):
    """Yields the address of a fresh local Ray head node with 2 CPUs."""
    ray_cli = Path(sys.executable).with_name("ray")
    port = _free_port()
    log = tmp_path / "ray-start.log"
    temp_dir = Path("/tmp") / f"ssmr_ray_{port}"  # Ray's socket paths must stay short
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    with open(log, "w") as handle:
        process = subprocess.Popen(
            [
                str(ray_cli),
                "start",
                "--head",
                "--block",
                f"--port={port}",
                "--num-cpus=2",
                "--include-dashboard=false",
                "--disable-usage-stats",
                f"--temp-dir={temp_dir}",
            ],
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=env,
        )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while "Ray runtime started" not in log.read_text():
            assert process.poll() is None, log.read_text()[-2000:]
            assert time.monotonic() < deadline, "ray start timed out:\n" + log.read_text()[-2000:]
            time.sleep(0.2)
        yield f"127.0.0.1:{port}"
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)  # the session this fixture started
            process.wait()
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_ray_cluster_gives_the_serial_and_process_results(tmp_path, ray_head):
    path = tmp_path / "batch.toml"
    path.write_text(BATCH)
    batch = load_batch(path)
    serial = run_batch(batch, out_dir=tmp_path / "serial", backend="inline")
    run_batch(batch, out_dir=tmp_path / "pool", backend="process", workers=2)
    # The Ray batch runs through the CLI in a child process so that the test is bounded in
    # time even if the cluster stalls (subprocess.run kills the child at the timeout).
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "ssmr_mj.cli",
            "batch",
            str(path),
            "--backend",
            "ray",
            "--address",
            ray_head,
            "--out",
            str(tmp_path / "ray"),
        ],
        capture_output=True,
        text=True,
        timeout=RAY_BATCH_TIMEOUT_S,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith("batch ray-check: 8 runs (8 completed)"), result.stdout
    assert serial.counts == {"completed": 8}
    table = (tmp_path / "serial" / "results.csv").read_text()
    assert (tmp_path / "pool" / "results.csv").read_text() == table
    assert (tmp_path / "ray" / "results.csv").read_text() == table
    manifest = json.loads((tmp_path / "ray" / "manifest.json").read_text())
    assert manifest["backend"] == "ray" and manifest["address"] == ray_head

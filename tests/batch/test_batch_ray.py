"""The same batch on a real local Ray cluster (``ray start --head``) gives the serial results.

The test starts its own head node and stops it again (SIGTERM to the ``ray start --block``
process it started, which shuts its raylet and GCS down; SIGKILL to that process group only if
that hangs). Two things make the cluster what a user should run:

- **Token authentication** (on by default since Ray 2.61): the fixture writes a random token to
  a file only its owner can read and passes ``RAY_AUTH_TOKEN_PATH`` to the head node and to the
  client, as Ray documents for ``ray start``.
- **Loopback only.** ``ray start`` replaces 127.0.0.1 by the machine's own address and its GCS,
  raylet and agents bind every interface, so a flag cannot keep it local. The head node runs in
  a network namespace of its own (``unshare --net``) whose only interface is ``lo``, and the
  client joins it (``nsenter --net``). There Ray takes 127.0.0.1 as the node address. The test
  lists the sockets the cluster's processes listen on and checks that each is on loopback.
"""

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the Ray backend needs the extra: pip install 'ssmr-mj[ray]'")

from proctools import interfaces, listeners  # noqa: E402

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


def _can_make_network_namespace() -> bool:
    if not (shutil.which("unshare") and shutil.which("nsenter") and shutil.which("ip")):
        return False
    probe = subprocess.run(
        ["unshare", "--net", "ip", "link", "set", "lo", "up"], capture_output=True, timeout=10
    )
    return probe.returncode == 0


@pytest.fixture
def ray_head(tmp_path):
    """Yields (address, env, head pid) of a fresh loopback-only Ray head node with 2 CPUs."""
    if not _can_make_network_namespace():
        pytest.skip("needs unshare/nsenter/ip and the right to make a network namespace (root)")
    ray_cli = Path(sys.executable).with_name("ray")
    port = 6379  # the namespace is new and empty: Ray's default port is free in it
    token = tmp_path / "ray-auth-token"
    token.touch(mode=0o600)
    token.write_text(secrets.token_hex(32))
    log = tmp_path / "ray-start.log"
    temp_dir = Path("/tmp") / f"ssmr_ray_{secrets.token_hex(4)}"  # socket paths stay short
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_TOKEN_PATH": str(token)}
    command = [
        "unshare",
        "--net",
        "sh",
        "-c",
        'ip link set lo up && exec "$@"',
        "sh",
        str(ray_cli),
        "start",
        "--head",
        "--block",
        f"--port={port}",
        "--node-ip-address=127.0.0.1",
        "--num-cpus=2",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={temp_dir}",
    ]
    with open(log, "w") as handle:
        process = subprocess.Popen(
            command, stdout=handle, stderr=subprocess.STDOUT, start_new_session=True, env=env
        )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while "Ray runtime started" not in log.read_text():
            assert process.poll() is None, log.read_text()[-2000:]
            assert time.monotonic() < deadline, "ray start timed out:\n" + log.read_text()[-2000:]
            time.sleep(0.2)
        yield f"127.0.0.1:{port}", env, process.pid
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)  # the session this fixture started
            process.wait()
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_ray_cluster_listens_on_loopback_only(ray_head):
    _, _, pid = ray_head
    assert interfaces(pid) == ["lo"]
    found = listeners(pid)
    print("\n".join(f"{x.command} (pid {x.pid}) listens on {x.address}:{x.port}" for x in found))
    commands = {x.command for x in found}
    assert "gcs_server" in commands and "raylet" in commands, found
    # With lo as its only interface Ray takes 127.0.0.1 as the node address and binds every
    # socket to it (no wildcard binds): nothing listens beyond loopback.
    assert {x.address for x in found} <= {"127.0.0.1", "::1", "::ffff:127.0.0.1"}, found


def test_ray_cluster_refuses_a_client_without_the_token(ray_head, tmp_path):
    address, env, pid = ray_head
    wrong = tmp_path / "wrong-token"
    wrong.write_text(secrets.token_hex(32))
    code = f"import ray; ray.init(address={address!r}); print('connected')"
    result = subprocess.run(
        ["nsenter", f"--net=/proc/{pid}/ns/net", sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=RAY_BATCH_TIMEOUT_S,
        env={**env, "RAY_AUTH_TOKEN_PATH": str(wrong)},
    )
    assert result.returncode != 0 and "connected" not in result.stdout


def test_ray_cluster_gives_the_serial_and_process_results(tmp_path, ray_head):
    address, env, pid = ray_head
    path = tmp_path / "batch.toml"
    path.write_text(BATCH)
    batch = load_batch(path)
    serial = run_batch(batch, out_dir=tmp_path / "serial", backend="inline")
    run_batch(batch, out_dir=tmp_path / "pool", backend="process", workers=2)
    # The Ray batch runs through the CLI in a child process so that the test is bounded in
    # time even if the cluster stalls (subprocess.run kills the child at the timeout).
    result = subprocess.run(
        [
            "nsenter",
            f"--net=/proc/{pid}/ns/net",
            sys.executable,
            "-m",
            "ssmr_mj.cli",
            "batch",
            str(path),
            "--backend",
            "ray",
            "--address",
            address,
            "--out",
            str(tmp_path / "ray"),
        ],
        capture_output=True,
        text=True,
        timeout=RAY_BATCH_TIMEOUT_S,
        env=env,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith("batch ray-check: 8 runs (8 completed)"), result.stdout
    assert serial.counts == {"completed": 8}
    table = (tmp_path / "serial" / "results.csv").read_text()
    assert (tmp_path / "pool" / "results.csv").read_text() == table
    assert (tmp_path / "ray" / "results.csv").read_text() == table
    manifest = json.loads((tmp_path / "ray" / "manifest.json").read_text())
    assert manifest["backend"] == "ray" and manifest["address"] == address


SLOW_BATCH = """
[batch]
name = "ray-interrupt"
scenarios = ["s-flat"]
controllers = ["kinematic_pid", "coordinated_arc"]

[batch.set]
plant = "mujoco"
duration_s = 60.0

[sweep]
seed = [0, 1]
"""


def test_an_interrupted_ray_batch_stops_its_tasks_and_resumes(tmp_path, ray_head):
    address, env, pid = ray_head
    path = tmp_path / "slow.toml"
    path.write_text(SLOW_BATCH)
    out = tmp_path / "out"
    argv = ["nsenter", f"--net=/proc/{pid}/ns/net", sys.executable, "-m", "ssmr_mj.cli"]
    argv += ["batch", str(path), "--backend", "ray", "--address", address, "--out", str(out)]
    driver = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        deadline = time.monotonic() + RAY_BATCH_TIMEOUT_S
        # the runs are in flight once their logs are open (a 60 s MuJoCo run takes seconds)
        while not list(out.rglob("*.mcap*")):
            assert driver.poll() is None, driver.communicate()[1][-2000:]
            assert time.monotonic() < deadline, "no run started"
            time.sleep(0.2)
        driver.send_signal(signal.SIGTERM)  # nsenter passes it on to the driver it execs
        _, err = driver.communicate(timeout=RAY_BATCH_TIMEOUT_S)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.communicate()
    assert driver.returncode == 130, err[-2000:]
    assert err.strip().splitlines()[-1] == (
        f"ssmr batch: interrupted by SIGTERM: {out / 'manifest.json'} says interrupted; "
        "--resume continues the batch"
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["backend"] == "ray"
    assert not (out / "results.csv").exists()
    # the runs in flight are stopped (cancelled, and Ray ends a dead driver's tasks anyway):
    # nothing writes into the folder any more, not even their own logs
    left = {p: p.stat().st_size for p in out.rglob("*") if p.is_file()}
    time.sleep(3.0)
    assert {p: p.stat().st_size for p in out.rglob("*") if p.is_file()} == left
    assert json.loads((out / "manifest.json").read_text()) == manifest
    result = subprocess.run(
        [*argv, "--resume"],
        capture_output=True,
        text=True,
        timeout=4 * RAY_BATCH_TIMEOUT_S,
        env=env,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith("batch ray-interrupt: 4 runs (4 completed)"), result.stdout
    assert json.loads((out / "manifest.json").read_text())["status"] == "finished"
    assert not list(out.rglob("*.part"))

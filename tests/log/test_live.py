"""``ssmr run --live``: a real WebSocket client on loopback gets the log's channels and messages.

The client speaks the Foxglove WebSocket protocol as Foxglove and Lichtblick do: it offers the
subprotocols ``foxglove.websocket.v1`` and ``foxglove.sdk.v1`` (foxglove-sdk accepts only the
second), reads ``serverInfo`` and ``advertise`` (JSON), subscribes, and decodes the binary
frames (op 1: subscription id u32, log time u64, payload; op 2: time u64), all little-endian.
"""

import asyncio
import json
import os
import struct
import subprocess
import sys

import pytest
import websockets
from mcap.reader import make_reader

from ssmr_mj.errors import ConfigError
from ssmr_mj.log.live import LiveServer, parse_address
from ssmr_mj.log.mcap import open_log, schemas

SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
WANTED = ("/tf", "/pose", "/robot", "/events")


async def _session(url, wanted, *, until_closed=True, on_subscribed=None, timeout_s=30.0):
    """Connects, subscribes to ``wanted``; returns (server info, advertised, messages, times).

    ``messages`` are (topic, log time ns, payload bytes); ``times`` the broadcast times, ns.
    """
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, open_timeout=10) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        info = json.loads(await asyncio.wait_for(ws.recv(), timeout_s))
        advertised = {}
        while not set(wanted) <= set(advertised):
            message = json.loads(await asyncio.wait_for(ws.recv(), timeout_s))
            if message["op"] == "advertise":
                advertised.update({c["topic"]: c for c in message["channels"]})
        subscriptions = [
            {"id": k, "channelId": advertised[topic]["id"]} for k, topic in enumerate(wanted)
        ]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
        if on_subscribed is not None:
            await asyncio.sleep(0.3)  # the server notes the subscription in its own thread
            on_subscribed()
        messages, times = [], []
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while loop.time() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), deadline - loop.time())
            except (websockets.ConnectionClosed, TimeoutError):
                break
            if isinstance(frame, str):
                continue  # e.g. a later advertise or status
            if frame[0] == 1:
                sub, t_ns = struct.unpack_from("<IQ", frame, 1)
                messages.append((wanted[sub], t_ns, bytes(frame[13:])))
            elif frame[0] == 2:
                times.append(struct.unpack_from("<Q", frame, 1)[0])
            if not until_closed and {m[0] for m in messages} >= set(wanted):
                break
        return info, advertised, messages, times


def test_a_live_run_serves_the_logs_channels_to_a_real_client(tmp_path):
    out = tmp_path / "logs"
    argv = [sys.executable, "-m", "ssmr_mj.cli", "run", "--plant", "reference"]
    argv += ["--duration", "3", "--live", "127.0.0.1:0", "--live-speed", "2"]
    argv += ["--out", str(out), "--json"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        line = proc.stderr.readline()
        assert line.startswith("live: ws://127.0.0.1:"), line
        url = line.split()[1]
        assert "Open connection" in line
        info, advertised, messages, times = asyncio.run(_session(url, WANTED))
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 0, stderr
    assert "time" in info["capabilities"]
    log_path = json.loads(stdout)["log"]
    log = open_log(log_path)
    # The same channels as the log, with the same schemas.
    with open(log_path, "rb") as f:
        registered = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert set(advertised) == registered
    for spec in schemas.CHANNELS:
        assert json.loads(advertised[spec.topic]["schema"]) == spec.schema
        assert advertised[spec.topic]["schemaName"] == spec.schema_name
    # /tf and /pose arrive and decode; each is the logged message of its log time.
    by_topic = {t: [(ns, json.loads(p)) for top, ns, p in messages if top == t] for t in WANTED}
    assert len(by_topic["/tf"]) >= 20 and len(by_topic["/pose"]) >= 20
    for topic in ("/tf", "/pose", "/robot"):
        logged = dict(log.messages(topic))
        for t_ns, message in by_topic[topic]:
            assert message == logged[t_ns], (topic, t_ns)
    frames = [t["child_frame_id"] for t in by_topic["/tf"][-1][1]["transforms"]]
    assert frames[0] == "chassis" and "fl_wheel" in frames
    assert by_topic["/pose"][-1][1]["pose"]["position"]["x"] > 0.5  # the robot drove
    # The scene reached the client whenever it subscribed; the clock is simulation time.
    assert by_topic["/robot"], "no /robot: a late subscriber must be sent the scene again"
    assert times == sorted(times) and 2.5e9 <= times[-1] <= 3.0e9
    assert any("run completed" in m["message"] for _, m in by_topic["/events"])


def test_a_late_subscriber_gets_the_scene_written_before_it_came():
    with LiveServer(port=0) as live:  # the run log's channels, advertised from the start
        scene = json.dumps({"deletions": [], "entities": []}).encode()
        live.write("/robot", 0, scene)  # before any client
        tf = b'{"transforms":[]}'
        _, _, messages, _ = asyncio.run(
            _session(
                live.url,
                ("/robot", "/tf"),
                until_closed=False,
                on_subscribed=lambda: live.write("/tf", 5_000_000, tf),
                timeout_s=10,
            )
        )
    assert ("/robot", 0, scene) in messages
    assert ("/tf", 5_000_000, tf) in messages


def test_without_the_live_extra_live_is_a_one_line_error(tmp_path):
    code = (
        "import sys; sys.modules['foxglove'] = None\n"  # as if foxglove-sdk were not installed
        "from ssmr_mj.cli import main\n"
        f"sys.exit(main(['run', '--live', '--duration', '0.1', '--out', {str(tmp_path)!r}]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert "'live' extra" in done.stderr and "ssmr-mj[live]" in done.stderr
    assert list(tmp_path.iterdir()) == []  # refused before the run: no log


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("127.0.0.1:9000", ("127.0.0.1", 9000)),
        ("9001", ("127.0.0.1", 9001)),
        ("0.0.0.0", ("0.0.0.0", 8765)),
        ("[::1]:9002", ("::1", 9002)),
        ("localhost:0", ("localhost", 0)),
    ],
)
def test_addresses(text, expected):
    assert parse_address(text) == expected


@pytest.mark.parametrize("text", ["example.org:80", "127.0.0.1:70000", "1.2.3.4:x", "[::1"])
def test_bad_addresses_name_the_option(text):
    with pytest.raises(ConfigError, match=r"^--live .*expected HOST:PORT"):
        parse_address(text)


def test_a_taken_port_is_a_one_line_error():
    with LiveServer(port=0) as first:
        with pytest.raises(ConfigError, match=rf"--live 127.0.0.1:{first.port}: cannot listen"):
            LiveServer(port=first.port).start()

"""The cost of the 3D scene and of the live view, as ratios against a plain logged run.

1. Live view: the same logged run (``ssmr run``'s path, default log rate) without and with a
   ``LiveServer`` (``ssmr run --live --live-speed 0``: unpaced), with no client connected,
   alternated and repeated in this one process; the best CPU time (this process's, the
   server's threads included) of each is compared. Goal: at most 1.05. With ``--client``, a
   third variant has a WebSocket client (another process) subscribed to every channel.
   As the whole-run ratios are within the machines' noise, the cost per message of the
   server with no client (one ``LiveServer.write``; the ``RunLogger`` sink loop adds about
   0.05 us) is also timed alone, and scaled by the messages a period logs (3.4 by default).
2. The scene, written once at the start: the CPU time of building and encoding the robot
   (``/robot``, the reference plant's model compile included), the terrain mesh and the path,
   against the same plain run.

    python bench/live_view.py [--duration 10] [--repeats 3] [--client]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

from ssmr_mj.log.live import LiveServer
from ssmr_mj.log.mcap import jsonsafe, scene
from ssmr_mj.log.robot_scene import robot_scene_update
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.robot import names
from ssmr_mj.robot.params import WHEELS, RobotParams
from ssmr_mj.robot.scene import build_spec, compile_spec
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import scenario_from_dict
from ssmr_mj.terrain import height_grid, make_terrain

PLANTS = ("mujoco", "reference")


def one_run(plant: str, duration: float, path: Path, live: LiveServer | None) -> float:
    """Runs the figure-eight once with its log (and the live server); returns CPU seconds."""
    scenario = scenario_from_dict(
        {"duration_s": duration, "trajectory": {"kind": "figure8"}, "plant": plant}
    )
    path.unlink(missing_ok=True)
    factory = scenario_logger(path, sinks=() if live is None else (live,))
    start = time.process_time()
    outcome = run_scenario(scenario, logger_factory=factory)
    seconds = time.process_time() - start
    assert outcome.status == "completed", outcome.reason
    return seconds


def client_main(url: str) -> None:
    """Subscribes to every channel of ``url`` and reads until the server closes."""
    import websockets  # noqa: PLC0415 - only the client process needs it

    async def session() -> None:
        protocols = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
        async with websockets.connect(url, subprotocols=protocols) as ws:
            print("connected", flush=True)  # the bench starts the run on this line
            subscribed = 0
            async for frame in ws:
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message.get("op") == "advertise":
                        subs = [
                            {"id": subscribed + k, "channelId": c["id"]}
                            for k, c in enumerate(message["channels"])
                        ]
                        subscribed += len(subs)
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    try:
        asyncio.run(session())
    except Exception:  # noqa: BLE001, S110 - the server closing ends the client
        pass


def with_client(plant: str, duration: float, path: Path) -> float:
    """One run served to a client in another process (its CPU is not counted)."""
    with LiveServer(port=0) as live:
        argv = [sys.executable, __file__, "--client-of", live.url]
        client = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
        if client.stdout.readline().strip() != "connected":
            raise RuntimeError("the client did not connect")
        seconds = one_run(plant, duration, path, live)  # it subscribes as channels appear
    client.wait(timeout=30)
    return seconds


def live_view(duration: float, repeats: int, client: bool, folder: Path) -> None:
    """Part 1: plain vs live (no client) [vs live with a client], alternated."""
    print(f"1. live view, {duration:g} s figure-eight, best CPU of {repeats}, alternated:")
    for plant in PLANTS:
        best: dict[str, float] = {}
        variants = {
            "plain": partial(one_run, plant, duration, folder / "plain.mcap", None),
            "live": partial(_live_run, plant, duration, folder / "live.mcap"),
        }
        if client:
            variants["client"] = partial(with_client, plant, duration, folder / "client.mcap")
        for _ in range(repeats):
            for label, run in variants.items():
                best[label] = min(best.get(label, float("inf")), run())
        line = f"   {plant:<9} plain {best['plain']:.3f} s, live (no client) {best['live']:.3f} s"
        line += f", ratio {best['live'] / best['plain']:.3f}"
        if client:
            line += f"; with a client subscribed to everything {best['client'] / best['plain']:.3f}"
        print(line)


def per_message(duration: float, folder: Path) -> None:
    """Part 1b: one ``write`` with no client, and what it adds to a period."""
    tf = b'{"transforms":[' + b",".join([b'{"x":0.123456789}'] * 9) + b"]}"
    n = 100_000
    with LiveServer(port=0) as live:
        start = time.process_time()
        for k in range(n):
            live.write("/command", k, tf)
        per_write = (time.process_time() - start) / n
    messages = 2 + 7 / 5  # /command, /replay every period; 7 plotting channels every 5th
    print(f"   one message, no client: {per_write * 1e6:.2f} us ({n} writes)")
    for plant in PLANTS:
        run_s = min(one_run(plant, duration, folder / "pm.mcap", None) for _ in range(2))
        period = run_s / round(duration / 0.01)
        print(
            f"   {plant:<9} {messages:.1f} messages a period add {messages * per_write * 1e6:.1f}"
            f" us to {period * 1e6:.0f} us: ratio {1 + messages * per_write / period:.3f}"
        )


def _live_run(plant: str, duration: float, path: Path) -> float:
    with LiveServer(port=0) as live:
        return one_run(plant, duration, path, live)


def _cpu_ms(work, repeats: int = 5) -> float:  # noqa: ANN001
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        work()
        best = min(best, time.process_time() - start)
    return best * 1e3


def scene_cost(duration: float, folder: Path) -> None:
    """Part 2: the once-written scene against the plain run."""
    frames = [names.CHASSIS] + [names.arm(w) for w in WHEELS] + [names.wheel(w) for w in WHEELS]
    planar = [names.CHASSIS] + [names.wheel(w) for w in WHEELS]
    model = Simulation().model
    robot = RobotParams()
    iso = make_terrain("iso-d")
    xs, ys, z = height_grid(iso)
    parts = {
        "robot, MuJoCo plant": lambda: jsonsafe.dumps(robot_scene_update(model, frames)[0]),
        "robot, reference plant (compile incl.)": lambda: jsonsafe.dumps(
            robot_scene_update(compile_spec(build_spec(robot)[0]), planar)[0]
        ),
        "terrain, ISO class D (16,384 vertices)": lambda: jsonsafe.dumps(
            scene.terrain_update(0, xs, ys, z)[0]
        ),
        "reference path (2000 points)": lambda: jsonsafe.dumps(
            scene.path_update(0, np.random.default_rng(0).random((2000, 2)))
        ),
    }
    plain = {p: one_run(p, duration, folder / "scene.mcap", None) for p in PLANTS}
    print(f"2. the scene, once per run (best of 5), against a plain {duration:g} s run:")
    for label, work in parts.items():
        ms = _cpu_ms(work)
        base = plain["reference" if "reference" in label else "mujoco"]
        print(f"   {label:<40} {ms:8.2f} ms  = {ms / 1e3 / base:.4f} of the run")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0, help="s of simulated time")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--client", action="store_true", help="also time a connected client")
    parser.add_argument("--client-of", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.client_of:
        client_main(args.client_of)
        return
    with tempfile.TemporaryDirectory() as tmp:
        live_view(args.duration, args.repeats, args.client, Path(tmp))
        per_message(args.duration, Path(tmp))
        scene_cost(args.duration, Path(tmp))


if __name__ == "__main__":
    main()

"""``ssmr run``: one run. Every run is a scenario: a base and overrides on it.

The base is ``--scenario`` (a library name, a scenario file, or a run's ``.mcap`` log, which
holds its scenario) or, without it, the default scenario. Each flag is an override of one
scenario key (``FLAG_KEYS``; ``--help`` names it), applied before the ``--set`` items, and the
result is validated as any scenario file is. So a flag run and the same scenario written as a
file are the same run, with the same run id, metrics and log.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import ipaddress
import json
import math
import signal
import sys
from pathlib import Path
from typing import Any

from ssmr_mj.errors import ConfigError
from ssmr_mj.log.live import DEFAULT_HOST, DEFAULT_PORT, LiveServer, parse_address
from ssmr_mj.log.live import EXTRA as LIVE_EXTRA
from ssmr_mj.log.scenario import SCENARIO_ATTACHMENT
from ssmr_mj.paths import check_output_dir
from ssmr_mj.plants.factory import PLANTS
from ssmr_mj.run.registry import gain_presets
from ssmr_mj.run.scenario_run import run_and_report
from ssmr_mj.scenario.core import (
    Scenario,
    apply_sets,
    find_scenario_file,
    parse_toml,
    read_toml,
    scenario_from_dict,
    set_key_path,
)
from ssmr_mj.task.trajectories import TRAJECTORIES

__all__ = ["FLAG_KEYS", "add_parser", "resolve_scenario", "run"]

FLAG_KEYS = {
    "controller": "controller.name",
    "trajectory": "trajectory.kind",
    "traj_param": "trajectory.<field>",
    "plant": "plant",
    "terrain": "terrain.preset",
    "duration": "duration_s",
    "lookahead": "lookahead_m",
    "preset": "controller.gains.chassis.preset",
    "gains": "controller.gains.<field>",
    "start": "start.kind",
    "friction": "robot.tyre_friction",
    "assumed_friction": "controller.assumed_friction",
    "physics_timestep": "physics_timestep_s",
    "control_period": "control_period_s",
    "seed": "seed",
}
"""Each ``ssmr run`` flag (its argparse ``dest``) -> the scenario key it overrides."""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``run`` sub-command."""
    p = subparsers.add_parser(
        "run",
        help="run one scenario (the default one, a file, a log's) with overrides",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )

    def flag(name: str, help_text: str, **kwargs: Any) -> None:
        dest = name.removeprefix("--").replace("-", "_")
        p.add_argument(name, default=None, help=f"{help_text} [{FLAG_KEYS[dest]}]", **kwargs)

    p.add_argument(
        "--scenario",
        default=None,
        metavar="NAME|PATH|LOG.mcap",
        help="the base scenario: a library name (ssmr scenarios), a file, or a run's log "
        "(re-runs that run); default: the default scenario",
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY.PATH=VALUE", help="scenario override"
    )
    flag("--controller", "registry name (a module:Class path needs ssmr --import-controller)")
    flag("--trajectory", f"one of: {', '.join(TRAJECTORIES)}")
    flag("--traj-param", "a field of the trajectory, KEY=JSON", action="append", metavar="KEY=J")
    flag("--plant", f"one of: {', '.join(PLANTS)}")
    flag("--terrain", "terrain preset (MuJoCo plant)")
    flag("--duration", "s (default: the trajectory's)", type=float)
    flag("--lookahead", "L, m", type=float)
    flag("--preset", "chassis ARC preset: tuned or paper")
    flag("--gains", "JSON object of gains fields", metavar="JSON")
    flag("--start", "trajectory or rest", choices=("trajectory", "rest"))
    flag("--friction", "true tyre-ground friction f_k of the base ground", type=float)
    flag("--assumed-friction", "f_k the controller is told (default: the true one)", type=float)
    flag("--physics-timestep", "s", type=float)
    flag("--control-period", "s", type=float)
    flag("--seed", "seeds the controller and the encoder noise", type=int)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_log_arguments(p)
    p.add_argument(
        "--live",
        nargs="?",
        const=f"{DEFAULT_HOST}:{DEFAULT_PORT}",
        default=None,
        metavar="HOST:PORT",
        help="serve the run over the Foxglove WebSocket protocol while it runs (the log's "
        f"channels; Foxglove or Lichtblick: Open connection, ws://HOST:PORT); default "
        f"{DEFAULT_HOST}:{DEFAULT_PORT}, port 0 picks a free one; needs the '{LIVE_EXTRA}' extra",
    )
    p.add_argument(
        "--live-speed",
        type=float,
        default=None,
        metavar="X",
        help="with --live: run at X times real time so it can be watched (default 1; "
        "0: as fast as it goes)",
    )
    p.set_defaults(func=run)


def add_log_arguments(p: argparse.ArgumentParser) -> None:
    """Adds --out, --no-log and --log-rate."""
    p.add_argument(
        "--out", default="logs", metavar="DIR", help="folder of the run's .mcap log (default logs)"
    )
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument(
        "--log-rate",
        type=int,
        default=5,
        metavar="K",
        help="log the plotting channels (/tf, /pose, /wheels, /body, /controller, /tracking...) "
        "every K-th control period; /command and /replay (exact) stay every period "
        "(default 5: 20 Hz at 10 ms; 1 costs ~45%% of the run, 5 ~3%%)",
    )


def parse_json_object(text: str, what: str) -> dict[str, Any]:
    """Returns the dict in ``text``; raises ConfigError on bad JSON or another JSON type."""
    try:
        value = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as error:
        reason = error.msg if isinstance(error, json.JSONDecodeError) else "nested too deeply"
        raise ConfigError(f"{what}: not valid JSON ({reason})") from None
    if not isinstance(value, dict):
        raise ConfigError(f"{what}: expected a JSON object")
    return value


def trajectory_params(items: list[str]) -> dict[str, Any]:
    """Parses KEY=JSON items (bare strings allowed) into a dict."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--traj-param {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(text)
        except (json.JSONDecodeError, RecursionError):
            out[key] = text
    return out


def base_tables(name_or_path: str | None) -> tuple[dict[str, Any], str, str | None]:
    """Returns (tables, source for messages, default name) of the base scenario.

    Raises:
        ConfigError: no such file or library name, a log without its scenario, bad TOML.
    """
    if name_or_path is None:
        return {}, "command line", None
    if name_or_path.endswith(".mcap"):
        # Only a log as the base reads one: the reader's imports are 8-9 ms of every run.
        from ssmr_mj.log.mcap.reader import open_log

        text = open_log(name_or_path).attachments().get(SCENARIO_ATTACHMENT)
        if text is None:
            raise ConfigError(f"{name_or_path}: the log holds no {SCENARIO_ATTACHMENT}")
        raw = parse_toml(text.decode("utf-8", errors="replace"), f"{name_or_path}:scenario.toml")
        return raw, f"{name_or_path} (its scenario)", None
    path = find_scenario_file(name_or_path)
    return read_toml(path), str(path), path.stem


def flag_overrides(args: argparse.Namespace, raw: dict[str, Any]) -> dict[str, Any]:
    """Returns ``raw`` with every given flag applied as the override of its scenario key.

    A flag that changes the controller (or the trajectory kind, or the terrain preset) starts
    that table anew, as a batch does: the base's gains belong to its own controller.
    """
    out = copy.deepcopy(raw)
    controller = out.setdefault("controller", {})
    if args.controller is not None and args.controller != controller.get("name"):
        out["controller"] = controller = {"name": args.controller}
    if args.trajectory is not None:
        trajectory = out.get("trajectory", {})
        if args.trajectory != trajectory.get("kind", "s"):
            out["trajectory"] = {"kind": args.trajectory}
        else:
            out["trajectory"] = {**trajectory, "kind": args.trajectory}
    for key, value in trajectory_params(args.traj_param or []).items():
        out.setdefault("trajectory", {})[key] = value
    if args.terrain is not None:
        out["terrain"] = {"preset": args.terrain}
    if args.start is not None:
        out["start"] = {"kind": args.start}
    if args.gains is not None:
        for key, value in parse_json_object(args.gains, "--gains").items():
            controller.setdefault("gains", {})[key] = value
    if args.preset is not None:
        gains = controller.setdefault("gains", {})
        chassis = gains.get("chassis")
        gains["chassis"] = (
            {**chassis, "preset": args.preset}
            if isinstance(chassis, dict)
            else {"preset": args.preset}
        )
    scalars = (
        "plant",
        "duration",
        "lookahead",
        "friction",
        "assumed_friction",
        "physics_timestep",
        "control_period",
        "seed",
    )
    for dest in scalars:
        value = getattr(args, dest)
        if value is not None:
            set_key_path(out, FLAG_KEYS[dest], value)
    return out


def _given_flags(args: argparse.Namespace) -> list[str]:
    return [dest for dest in FLAG_KEYS if getattr(args, dest) not in (None, [])]


def _name_the_flag(message: str, given: list[str]) -> str:
    """Returns the message with its leading key path named by the flag that set it, if any."""
    key = message.split(":", 1)[0]
    rest = message[len(key) :]
    for dest in given:
        path = FLAG_KEYS[dest]
        base = path.removesuffix(".<field>")
        if key == base or key.startswith((base + ".", base + "[")):
            option = "--" + dest.replace("_", "-")
            if path.endswith(".<field>") and key != base:
                return f"{option} {key.removeprefix(base + '.')}{rest}"
            return f"{option}{rest}"
    return message


def resolve_scenario(args: argparse.Namespace) -> Scenario:
    """Returns the validated scenario that ``ssmr run``'s arguments mean.

    Raises:
        ConfigError: one line naming the flag (or the file, ``--set`` and key path) and what
            is allowed.
    """
    raw, source, stem = base_tables(args.scenario)
    given = _given_flags(args)
    if args.preset is not None:
        _check_has_chassis(args.controller or raw.get("controller", {}).get("name"))
    try:
        raw = flag_overrides(args, raw)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    if args.set:
        try:
            raw = apply_sets(raw, args.set)
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
    if stem is None and "name" not in raw:
        kind = raw.get("trajectory", {}).get("kind", "s")
        stem = kind if isinstance(kind, str) and kind in TRAJECTORIES else "run"
    label = source if not args.set else f"{source} (with --set)"
    try:
        return scenario_from_dict(raw, source="", name=stem)
    except ConfigError as error:
        message = str(error).removeprefix(": ")
        named = _name_the_flag(message, given)
        if named != message:  # a flag set the bad value: name the flag alone
            raise ConfigError(named) from None
        raise ConfigError(f"{label}: {message}") from None


def _check_has_chassis(name: Any) -> None:
    """Refuses ``--preset`` for a controller without a chassis ARC (names the flag)."""
    if not isinstance(name, str):
        name = "coordinated_arc"  # the default scenario's controller
    try:
        blocks = gain_presets(name)
    except ConfigError:
        return  # an unknown name is reported as --controller's error
    if "chassis" not in blocks:
        raise ConfigError(f"--preset: controller {name!r} has no chassis ARC")


def _sigterm_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def run(args: argparse.Namespace) -> int:
    """Resolves the scenario, runs it and prints the outcome (SIGTERM ends it like Ctrl-C).

    Returns:
        0 if the run completed, 1 if it diverged or failed.
    """
    if args.log_rate < 1:
        raise ConfigError(f"--log-rate: must be >= 1, got {args.log_rate}")
    live = _live_server(args)
    scenario = resolve_scenario(args)
    out_dir = None if args.no_log else Path(check_output_dir(args.out))
    try:
        previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    except ValueError:  # not the main thread: leave signals alone
        previous = None
    try:
        with live if live is not None else contextlib.nullcontext():
            if live is not None:
                _announce(live)
            return run_and_report(
                scenario,
                as_json=args.json,
                out_dir=out_dir,
                log_rate=args.log_rate,
                sinks=() if live is None else (live,),
            )
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _live_server(args: argparse.Namespace) -> LiveServer | None:
    """Returns the (not yet started) server that ``--live`` asks for, or None.

    Raises:
        ConfigError: a bad address or speed, ``--live-speed`` or ``--no-log`` with or without
            ``--live`` as they do not fit, or foxglove-sdk missing (the ``live`` extra).
    """
    if args.live is None:
        if args.live_speed is not None:
            raise ConfigError("--live-speed: only with --live")
        return None
    if args.no_log:
        raise ConfigError("--live: serves what the run logs; drop --no-log")
    speed = 1.0 if args.live_speed is None else args.live_speed
    if not (speed >= 0 and math.isfinite(speed)):
        raise ConfigError(f"--live-speed: must be >= 0 (0: as fast as it goes), got {speed}")
    host, port = parse_address(args.live)
    return LiveServer(host, port, speed=speed or None)


def _announce(live: LiveServer) -> None:
    """Says on stderr where to connect (stdout stays the run's table or JSON)."""
    pace = "as fast as it runs" if live.speed is None else f"at {live.speed:g}x real time"
    print(
        f"live: {live.url} (Foxglove or Lichtblick: Open connection, Foxglove WebSocket, "
        f"{live.url}); the run goes {pace}",
        file=sys.stderr,
        flush=True,
    )
    if not ipaddress.ip_address("127.0.0.1" if live.host == "localhost" else live.host).is_loopback:
        print(f"live: listening on {live.host}: other machines can connect", file=sys.stderr)

"""``ssmr run``: one closed-loop run, printed as a metrics table or one JSON object."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import signal
from typing import Any

from ssmr_mj.errors import ConfigError
from ssmr_mj.metrics import METRIC_UNITS
from ssmr_mj.params import RobotParams
from ssmr_mj.plant_factory import PLANTS, make_plant
from ssmr_mj.registry import create_controller, get_controller_class
from ssmr_mj.runner import RunResult, run_closed_loop
from ssmr_mj.trajectories import TRAJECTORIES, make_trajectory


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``run`` sub-command."""
    p = subparsers.add_parser(
        "run", help="run one controller on one trajectory", description=__doc__
    )
    p.add_argument(
        "--controller",
        default=None,
        help="registry name (a module:Class path needs ssmr --import-controller)",
    )
    p.add_argument("--trajectory", default=None, help=f"one of: {', '.join(TRAJECTORIES)}")
    p.add_argument(
        "--scenario", default=None, metavar="NAME|PATH", help="run a scenario (ssmr scenarios)"
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY.PATH=VALUE", help="scenario override"
    )
    p.add_argument(
        "--plant", default="mujoco", help=f"one of: {', '.join(PLANTS)} (default mujoco)"
    )
    p.add_argument("--terrain", default=None, help="terrain name (MuJoCo plant)")
    p.add_argument("--duration", type=float, default=None, help="s (default: the trajectory's)")
    p.add_argument("--lookahead", type=float, default=0.3, help="L, m (default 0.3)")
    p.add_argument("--preset", default=None, help="chassis ARC preset: tuned or paper")
    p.add_argument("--gains", default=None, help="JSON object of gains fields")
    p.add_argument(
        "--traj-param", action="append", default=[], metavar="KEY=JSON", help="trajectory field"
    )
    p.add_argument("--start", default="trajectory", choices=("trajectory", "rest"))
    p.add_argument(
        "--friction",
        type=float,
        default=None,
        help="true tyre-ground friction f_k (MuJoCo: of the whole ground)",
    )
    p.add_argument(
        "--assumed-friction",
        type=float,
        default=None,
        help="f_k the controllers are told (default: the true one)",
    )
    p.add_argument("--physics-timestep", type=float, default=None, help="s")
    p.add_argument("--control-period", type=float, default=0.01, help="s (default 0.01)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_log_arguments(p)
    p.set_defaults(func=run)


def add_log_arguments(p: argparse.ArgumentParser) -> None:
    """Adds --out, --no-log and --log-rate (shared with the batch commands)."""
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


def parse_json_object(text: str | None, what: str) -> dict[str, Any]:
    """Returns the dict in ``text`` (None: empty); raises ConfigError on bad JSON."""
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"{what}: not valid JSON ({error.msg})") from None
    if not isinstance(value, dict):
        raise ConfigError(f"{what}: expected a JSON object")
    return value


def controller_gains(name: str, preset: str | None, gains: dict[str, Any]) -> dict[str, Any]:
    """Merges a chassis ``preset`` into ``gains`` for controllers that have a chassis block."""
    if preset is None:
        return gains
    cls = get_controller_class(name)
    gains_type = getattr(cls, "gains_type", None)
    names = {f.name for f in dataclasses.fields(gains_type)} if gains_type else set()
    if "chassis" not in names:
        raise ConfigError(f"--preset: controller {name!r} has no chassis ARC")
    chassis = dict(gains.get("chassis", {}))
    chassis["preset"] = preset
    return {**gains, "chassis": chassis}


def preset_of(controller: Any) -> str | None:
    """Returns the chassis preset a controller instance uses, or None."""
    chassis = getattr(getattr(controller, "gains", None), "chassis", None)
    return getattr(chassis, "preset", None)


def trajectory_params(items: list[str]) -> dict[str, Any]:
    """Parses KEY=JSON items (bare strings allowed) into a dict."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--traj-param {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


def finite_or_none(value: float) -> float | None:
    """Returns ``value`` or None if it is not finite (JSON has no NaN)."""
    return value if math.isfinite(value) else None


PLAIN_FLAG_KEYS = {
    "controller": "controller.name",
    "trajectory": "trajectory.kind",
    "traj_param": "trajectory.<field>",
    "plant": "plant",
    "terrain": "terrain.preset",
    "duration": "duration_s",
    "lookahead": "lookahead_m",
    "preset": "controller.gains.chassis.preset",
    "gains": "controller.gains",
    "start": "start.kind",
    "friction": "robot.tyre_friction",
    "assumed_friction": "controller.assumed_friction",
    "physics_timestep": "physics_timestep_s",
    "control_period": "control_period_s",
    "seed": "seed",
}
"""Flags of a plain ``ssmr run`` -> the scenario key whose validation (bounds, types) they get."""


def scenario_tables(args: argparse.Namespace) -> dict[str, Any]:
    """Returns the scenario tables a plain ``ssmr run``'s flags mean (``PLAIN_FLAG_KEYS``)."""
    gains = parse_json_object(args.gains, "--gains")
    if args.preset is not None:
        chassis = gains.get("chassis", {})
        gains = (
            {**gains, "chassis": {**chassis, "preset": args.preset}}
            if isinstance(chassis, dict)
            else gains
        )
    controller: dict[str, Any] = {"name": args.controller, "gains": gains}
    if args.assumed_friction is not None:
        controller["assumed_friction"] = args.assumed_friction
    tables: dict[str, Any] = {
        "name": "command-line",
        "plant": args.plant,
        "seed": args.seed,
        "lookahead_m": args.lookahead,
        "control_period_s": args.control_period,
        "trajectory": {"kind": args.trajectory, **trajectory_params(args.traj_param)},
        "start": {"kind": args.start},
        "terrain": {} if args.terrain is None else {"preset": args.terrain},
        "controller": controller,
    }
    if args.duration is not None:
        tables["duration_s"] = args.duration
    if args.physics_timestep is not None:
        tables["physics_timestep_s"] = args.physics_timestep
    if args.friction is not None:
        tables["robot"] = {"tyre_friction": args.friction}
    return tables


def _flag_for(message: str) -> str:
    """Returns the message with its leading scenario key path named by the flag that set it."""
    key = message.split(":", 1)[0]
    for flag, path in PLAIN_FLAG_KEYS.items():
        base = path.removesuffix(".<field>")
        if key == base or key.startswith(base + ".") or key.startswith(base + "["):
            option = "--" + flag.replace("_", "-")
            if flag == "traj_param" and key.startswith("trajectory."):
                return f"{option} {key.removeprefix('trajectory.')}{message[len(key) :]}"
            if flag == "gains" and key.startswith("controller.gains."):
                return f"{option} {key.removeprefix('controller.gains.')}{message[len(key) :]}"
            return f"{option}{message[len(key) :]}"
    return message


def check_plain_flags(args: argparse.Namespace) -> None:
    """Validates a plain run's flags as the scenario they mean, before anything runs.

    The scenario schema is the one source of every bound and type, so ``--seed -1``,
    ``--duration inf`` or ``--gains '{"chassis": 5}'`` get the same one-line error as the
    same value in a scenario file, naming the flag.

    Raises:
        ConfigError: one line naming the flag and what is allowed.
    """
    from ssmr_mj.scenario import scenario_from_dict

    if args.log_rate < 1:
        raise ConfigError(f"--log-rate: must be >= 1, got {args.log_rate}")
    if args.preset is not None:
        controller_gains(args.controller, args.preset, {})  # names --preset if it cannot apply
    try:
        scenario_from_dict(scenario_tables(args), source="command line")
    except ConfigError as error:
        raise ConfigError(_flag_for(str(error).removeprefix("command line: "))) from None


def execute(args: argparse.Namespace) -> tuple[RunResult, dict[str, Any]]:
    """Builds everything from ``args`` and runs; returns the result and its description."""
    trajectory = make_trajectory(args.trajectory, **trajectory_params(args.traj_param))
    gains = controller_gains(args.controller, args.preset, parse_json_object(args.gains, "--gains"))
    controller = create_controller(args.controller, gains)
    nominal = RobotParams()
    true_robot = nominal if args.friction is None else nominal.replace(tyre_friction=args.friction)
    assumed = args.assumed_friction if args.assumed_friction is not None else args.friction
    if assumed is not None:
        nominal = nominal.replace(tyre_friction=assumed)
    terrain = args.terrain
    if args.friction is not None and args.plant == "mujoco":
        # In MuJoCo the ground's friction is what a tyre feels (the ground has priority).
        from ssmr_mj.terrain import make_terrain

        base = make_terrain(terrain or "flat")
        terrain = dataclasses.replace(base, friction_mu=args.friction)
    plant = make_plant(
        args.plant,
        robot=true_robot,
        terrain=terrain,
        physics_timestep_s=args.physics_timestep,
        control_period_s=args.control_period,
    )
    duration = args.duration if args.duration is not None else trajectory.default_duration_s
    run_kwargs: dict[str, Any] = {
        "duration_s": duration,
        "lookahead_m": args.lookahead,
        "start": args.start,
        "seed": args.seed,
        "controller_robot": nominal,
        "record_internals": False,
    }
    log_path = None
    if getattr(args, "no_log", True):
        result = run_closed_loop(plant, controller, trajectory, **run_kwargs)
    else:
        from ssmr_mj.run_logging import default_log_path, log_run

        if args.log_rate < 1:
            raise ConfigError(f"--log-rate: must be >= 1, got {args.log_rate}")
        log_path = default_log_path(args.controller, args.trajectory, args.out)
        settings = {"cli": {k: v for k, v in vars(args).items() if k != "func"}}
        try:
            result = log_run(
                log_path,
                plant,
                controller,
                trajectory,
                plot_every=args.log_rate,
                settings_extra=settings,
                **run_kwargs,
            )
        except BaseException:
            # default_log_path reserved the name with an empty file: drop it if nothing was
            # written (a log with data stays, with its failure status).
            if log_path.exists() and log_path.stat().st_size == 0:
                log_path.unlink()
            raise
    about = {
        "controller": args.controller,
        "trajectory": args.trajectory,
        "plant": args.plant,
        "terrain": args.terrain,
        "preset": preset_of(controller),
        "lookahead_m": args.lookahead,
    }
    if log_path is not None:
        about["log"] = str(log_path)
    return result, about


def _sigterm_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def run(args: argparse.Namespace) -> int:
    """Runs and prints the metrics (SIGTERM ends the run like Ctrl-C: the log closes)."""
    if args.scenario is None:
        if args.set:
            raise ConfigError("--set: only with --scenario")
        if args.controller is None or args.trajectory is None:
            raise ConfigError("--controller and --trajectory are required without --scenario")
        check_plain_flags(args)
    if not args.no_log:
        from ssmr_mj.paths import check_output_dir

        check_output_dir(args.out)
    try:
        previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    except ValueError:  # not the main thread: leave signals alone
        previous = None
    try:
        if args.scenario is not None:
            from ssmr_mj.scenario_run import run_from_cli_args

            return run_from_cli_args(args)
        result, about = execute(args)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if args.json:
        out = {**about, **{k: finite_or_none(v) for k, v in result.metrics.items()}}
        print(json.dumps(out, sort_keys=False))
        return 0
    print(", ".join(f"{k}={v}" for k, v in about.items() if v is not None))
    for key, value in result.metrics.items():
        print(f"  {key:<28} {value:12.4e}  {METRIC_UNITS.get(key, '')}")
    return 0

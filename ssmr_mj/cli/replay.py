"""``ssmr replay LOG.mcap``: metrics, figures, video and exact re-simulation from a run log.

Every action works from the log alone: ``--metrics`` recomputes the metrics from the logged
series (and says whether they equal the ones the run recorded), ``--plot [DIR]`` draws the
Figures 7-10 style plots (the path, e_x, e_y and e_r over time, the four motor torques, with
the scenario's events marked) and the parameter estimates, ``--video FILE`` renders
the run offscreen (.gif, or .mp4 with ffmpeg), ``--verify`` re-runs the logged scenario
(events and faults included) with the logged commands and reports whether the plant is
bit-identical to the log or the first period that differs (exit 1). With no action,
``--metrics``. A truncated (killed) log is used as far as it goes.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from pathlib import Path
from typing import Any

from ssmr_mj.paths import check_output_dir
from ssmr_mj.replay.data import load_run
from ssmr_mj.replay.metrics import metrics_from_run, same_metrics
from ssmr_mj.task.metrics import METRIC_UNITS

DEFAULT_PLOT_DIR = "<log>-plots"
"""``--plot`` without a folder: ``logs/run.mcap`` -> ``logs/run-plots/``."""


def plot_dir(log: str, value: str) -> Path:
    """Returns the folder of ``--plot``: ``value``, or the default beside the log."""
    if value != DEFAULT_PLOT_DIR:
        return Path(value)
    path = Path(log)
    return path.with_name(f"{path.stem}-plots")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Registers the ``replay`` sub-command."""
    p = subparsers.add_parser(
        "replay",
        help="metrics, plots, video and exact re-simulation from a run log",
        description=__doc__,
    )
    p.add_argument("log", help="the run's .mcap file")
    p.add_argument("--metrics", action="store_true", help="recompute the metrics (default)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument(
        "--plot",
        metavar="DIR",
        nargs="?",
        const=DEFAULT_PLOT_DIR,
        default=None,
        help="write the Figures 7-10 style plots into DIR (default: <log>-plots beside the log)",
    )
    p.add_argument("--video", metavar="FILE", default=None, help="render FILE.gif or FILE.mp4")
    p.add_argument("--fps", type=float, default=20.0, help="video frames per second (20)")
    p.add_argument("--width", type=int, default=640, help="video width, pixels (640)")
    p.add_argument("--height", type=int, default=480, help="video height, pixels (480)")
    p.add_argument(
        "--speed", type=float, default=1.0, help="simulated seconds per video second (1)"
    )
    p.add_argument(
        "--verify",
        action="store_true",
        help="re-run the logged scenario with the logged commands and compare bit for bit",
    )
    p.set_defaults(func=run)


def _finite(value: float) -> float | None:
    return value if value == value and abs(value) != float("inf") else None


def run(args: argparse.Namespace) -> int:
    """Runs the asked-for actions; exit code 1 if --verify finds a difference."""
    # With --json, stdout holds the one JSON object; everything else goes to stderr.
    say = functools.partial(print, file=sys.stderr) if args.json else print
    # Outputs are checked before the log is read, so a bad one fails at once.
    if args.plot is not None:
        args.plot = plot_dir(args.log, args.plot)
        check_output_dir(args.plot, "--plot")
    if args.video:
        check_output_dir(Path(args.video).parent, "--video")
    run_data = load_run(args.log)
    plotting = args.plot is not None
    do_metrics = args.metrics or args.json or not (plotting or args.video or args.verify)
    notes: list[str] = []
    if run_data.truncated:
        notes.append(
            f"{args.log} is truncated ({run_data.stop_reason}): using its {run_data.n} complete "
            f"control periods (t = 0 .. {run_data.t_s[-1] if run_data.n else 0:.3f} s); "
            f"`ssmr recover` makes it a valid file"
        )
    rc = 0
    if do_metrics:
        metrics = metrics_from_run(run_data)
        recorded = run_data.recorded_metrics
        same: bool | None = None if recorded is None else same_metrics(metrics, recorded)
        if args.json:
            out: dict[str, Any] = {
                "log": str(args.log),
                "status": run_data.status,
                "truncated": run_data.truncated,
                "periods": run_data.n,
                "equal_to_recorded": same,
                **{k: _finite(v) for k, v in metrics.items()},
            }
            for line in notes:
                say(f"note: {line}")
            print(json.dumps(out))
        else:
            for line in notes:
                print(f"note: {line}")
            print(f"{args.log}: status {run_data.status}, {run_data.n} control periods")
            for key, value in metrics.items():
                print(f"  {key:<28} {value:12.4e}  {METRIC_UNITS.get(key, '')}")
            if same is None:
                print("the run recorded no metrics (it did not complete): nothing to compare")
            else:
                verdict = "equal (bit for bit)" if same else "DIFFERENT"
                print(f"recomputed metrics vs the run's recorded metrics: {verdict}")
        notes = []
    for line in notes:
        say(f"note: {line}")
    if plotting:
        from ssmr_mj.replay.plots import write_plots

        for path in write_plots(run_data, args.plot):
            say(f"wrote {path}")
    if args.video:
        from ssmr_mj.replay.video import render_video

        frames = render_video(
            args.log,
            args.video,
            fps=args.fps,
            width=args.width,
            height=args.height,
            speed=args.speed,
        )
        say(f"wrote {args.video} ({frames} frames at {args.fps:g} fps)")
    if args.verify:
        from ssmr_mj.replay.verify import verify_run

        result = verify_run(run_data)
        say(result.summary())
        rc = 0 if result.identical else 1
    return rc

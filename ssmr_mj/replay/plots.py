"""Figures of logged runs in the style of the paper's Figures 7-10.

``ssmr replay LOG --plot DIR`` draws one run (``write_plots``); ``ssmr paper`` draws the three
controllers of a path together with the same functions. Each takes runs by label and returns
a matplotlib figure (Agg backend: headless):

- ``path_figure`` (Figures 7 and 9): the desired path o_d and each run's tracked point o_z.
- ``errors_figure`` (Figures 8 and 10): e_x, e_y (o_z - o_d, world frame, m) and e_r (the
  wheel-speed error of docs/model.md (M21), m/s) over time, with each run's RMS and maximum.
- ``torques_figure``: the four motor torques, a panel per wheel: the command after the motor
  limit (what the metrics score), the limit dotted; in a run with scenario events, also what
  the plant applied (``/wheels``, every logged period), so a lost or limited motor shows.
- ``estimates_figure``: the controller's parameter estimates (``/controller`` internals whose
  name contains ``hat``).
- ``metrics_bars_figure``: RMS and max of e_x, e_y, e_r per run, beside the paper's values.

Every time axis marks the run's scenario events and controller notices (``/events``) with a
labelled vertical line; a run that did not complete says so in the title. Each drawn line
carries a ``gid`` (``"<quantity>|<label>"``), so tests and tools can read back what is drawn.
"""

from __future__ import annotations

import math
import os
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.log.scenario import EVENT_LOG_NAME
from ssmr_mj.replay.data import RunData
from ssmr_mj.robot.params import WHEELS
from ssmr_mj.task.metrics import PAPER_METRIC_KEYS, wheel_speed_error_mps

FILES = {
    "path": "path.png",
    "errors": "errors.png",
    "torques": "wheel_torques.png",
    "estimates": "estimates.png",
}
"""The files ``write_plots`` writes (estimates only if the controller logs any)."""


def _pyplot() -> Any:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# --------------------------------------------------------------------------------------------
# what a run says about itself
# --------------------------------------------------------------------------------------------
def run_errors(run: RunData) -> dict[str, np.ndarray]:
    """Returns the run's (n,) e_x, e_y (m) and e_r (m/s): the series its metrics score."""
    err = run.tracked_point_m - run.reference_pos_m
    e_r = wheel_speed_error_mps(
        run.wheel_speed_radps, run.reference_vel_mps, run.reference_acc_mps2, run.robot
    )
    return {"e_x": err[:, 0], "e_y": err[:, 1], "e_r": e_r}


ERROR_UNITS = {"e_x": "m", "e_y": "m", "e_r": "m/s"}
"""Unit of each error series."""


def run_events(run: RunData) -> list[tuple[float, str]]:
    """Returns the run's scenario events and controller notices: (t, s; text), in time order."""
    if "/events" not in run.log.topics():
        return []
    events = []
    for t_ns, message in run.log.messages("/events"):
        if message.get("name") == EVENT_LOG_NAME:
            events.append((t_ns / 1e9, str(message.get("message", "")).removeprefix("event: ")))
    return events


def describe_run(run: RunData) -> str:
    """Returns one line naming the run: controller, path, plant, terrain, length, status."""
    settings = run.settings
    trajectory = settings.get("trajectory", {})
    terrain = settings.get("terrain", {})
    parts = [
        f"{settings.get('controller', '?')} on {trajectory.get('name', '?')}",
        f"{settings.get('plant', '?')} plant",
        f"terrain {terrain.get('kind', '?')}" if isinstance(terrain, dict) else "",
    ]
    if settings.get("scenario"):
        parts.insert(0, f"scenario {settings['scenario']}:")
    text = " ".join(parts[:1]) + " " + ", ".join(p for p in parts[1:] if p)
    status = run.metadata.get("status", {}).get("status")
    end = f"{run.t_s[-1]:.3g}" if run.n else "0"
    if run.truncated:
        text += f" (log cut at t = {end} s)"
    elif status and status != "completed":
        text += f" ({status})"
    return text.strip()


def _check_plottable(run: RunData) -> None:
    if run.n == 0:
        raise ConfigError(f"{run.path}: the log holds no complete control period; nothing to plot")
    run.robot  # noqa: B018 -- raises the one-line error of a log without run.json


def _mark_events(ax: Any, events: list[tuple[float, str]], *, label: bool) -> None:
    """Draws a dotted vertical line per event, numbered at the top if ``label``.

    The numbers are those of ``_list_events``; events closer than 2% of the time axis share
    one label ("1,2"), so that they stay readable.
    """
    groups: list[tuple[float, list[int]]] = []
    left, right = ax.dataLim.intervalx if ax.dataLim.width > 0 else (0.0, 1.0)
    for k, (t, text) in enumerate(events, start=1):
        ax.axvline(t, color="0.35", lw=0.8, ls=":", gid=f"event|{text}")
        if groups and t - groups[-1][0] < 0.02 * (right - left):
            groups[-1][1].append(k)
        else:
            groups.append((t, [k]))
    if label:
        for t, numbers in groups:
            ax.annotate(
                ",".join(map(str, numbers)),
                (t, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, -2),
                textcoords="offset points",
                fontsize=7,
                color="0.2",
                va="top",
            )


def _list_events(fig: Any, events: list[tuple[float, str]]) -> None:
    """Writes the numbered events under the figure (constrained layout makes the room)."""
    if events:
        lines = [
            f"{k}: t = {t:.2f} s, {textwrap.shorten(text, 90)}"
            for k, (t, text) in enumerate(events, start=1)
        ]
        fig.supxlabel("\n".join(["events:", *lines]), fontsize=7, ha="left", x=0.02)


def _all_events(runs: Mapping[str, RunData]) -> list[tuple[float, str]]:
    return sorted({e for run in runs.values() for e in run_events(run)})


def _title(runs: Mapping[str, RunData], what: str, title: str | None) -> str:
    if title is not None:
        return title
    if len(runs) == 1:
        return f"{what}: {describe_run(next(iter(runs.values())))}"
    return what


# --------------------------------------------------------------------------------------------
# the figures
# --------------------------------------------------------------------------------------------
def path_figure(runs: Mapping[str, RunData], *, title: str | None = None) -> Any:
    """Figures 7 / 9: the desired path o_d (first run's) and each run's tracked point o_z."""
    plt = _pyplot()
    fig, (ax, zoom) = plt.subplots(
        1, 2, figsize=(11, 5.2), width_ratios=(1.7, 1), layout="constrained"
    )
    events = _all_events(runs)
    ref = next(iter(runs.values())).reference_pos_m
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1.5, label="desired o_d", gid="path|desired")
    for label, run in runs.items():
        oz = run.tracked_point_m
        ax.plot(oz[:, 0], oz[:, 1], lw=1, label=f"{label}: tracked point o_z", gid=f"path|{label}")
    ax.plot(ref[:1, 0], ref[:1, 1], "ko", ms=4, label="start")
    first = next(iter(runs.values()))
    for k, (t, text) in enumerate(events, start=1):
        i = min(int(np.searchsorted(first.t_s, t)), first.n - 1)
        ax.plot(*first.tracked_point_m[i], "rx", ms=7, gid=f"event|{text}")
        ax.annotate(
            str(k),
            first.tracked_point_m[i],
            xytext=(3, 3),
            textcoords="offset points",
            fontsize=7,
            color="r",
        )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(_title(runs, "path (Figures 7 / 9)", title), fontsize=10)
    _zoom_on_largest_error(ax, zoom, runs)
    _list_events(fig, events)
    return fig


def _zoom_on_largest_error(ax: Any, zoom: Any, runs: Mapping[str, RunData]) -> None:
    """Draws into ``zoom`` the paths around the largest position error of any run.

    Errors are millimetres on a path of metres: the window is square, centred on o_d there,
    four times that error wide (at least 2 cm), and outlined on ``ax``.
    """
    from matplotlib.patches import Rectangle  # after _pyplot() chose the Agg backend

    worst = max(
        (
            (label, run, np.linalg.norm(run.tracked_point_m - run.reference_pos_m, axis=1))
            for label, run in runs.items()
        ),
        key=lambda item: np.nanmax(item[2]) if item[2].size else -1.0,
    )
    _, run, distance = worst
    if not distance.size or not np.isfinite(np.nanmax(distance)):
        return
    i = int(np.nanargmax(distance))
    half = max(2.0 * float(distance[i]), 0.01)
    centre = run.reference_pos_m[i]
    ref = next(iter(runs.values())).reference_pos_m
    zoom.plot(ref[:, 0], ref[:, 1], "k--", lw=1.2, gid="zoom|desired")
    for label, other in runs.items():
        oz = other.tracked_point_m
        zoom.plot(oz[:, 0], oz[:, 1], lw=1, gid=f"zoom|{label}")
    zoom.set_xlim(centre[0] - half, centre[0] + half)
    zoom.set_ylim(centre[1] - half, centre[1] + half)
    zoom.set_aspect("equal")
    zoom.tick_params(labelsize=7)
    zoom.grid(alpha=0.3)
    zoom.set_xlabel("x (m)")
    zoom.set_title(f"zoom: the largest error, t = {run.t_s[i]:.2f} s", fontsize=9)
    ax.add_patch(
        Rectangle(
            (centre[0] - half, centre[1] - half), 2 * half, 2 * half, fill=False, ec="r", lw=1.2
        )
    )


def errors_figure(runs: Mapping[str, RunData], *, title: str | None = None) -> Any:
    """Figures 8 / 10: e_x, e_y and e_r over time, each run's RMS and max in its legend."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 8), sharex=True, layout="constrained")
    events = _all_events(runs)
    for ax, name in zip(axes, ERROR_UNITS, strict=True):
        unit = ERROR_UNITS[name]
        for label, run in runs.items():
            values = run_errors(run)[name]
            rms, peak = _rms(values), _max_abs(values)
            ax.plot(
                run.t_s,
                values,
                lw=0.8,
                gid=f"{name}|{label}",
                label=f"{label}: RMS {rms:.2e}, max {peak:.2e} {unit}",
            )
        ax.axhline(0.0, color="k", lw=0.4)
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
        _mark_events(ax, events, label=ax is axes[0])
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(_title(runs, "tracking errors (Figures 8 / 10)", title), fontsize=10)
    _list_events(fig, events)
    return fig


def torques_figure(runs: Mapping[str, RunData], *, title: str | None = None) -> Any:
    """The four motor torques, one panel per wheel; the plant's own with scenario events."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True, sharey=True, layout="constrained")
    events = _all_events(runs)
    first = next(iter(runs.values()))
    lim = first.robot.motor_torque_limit_nm
    for i, (ax, wheel) in enumerate(zip(axes.flat, WHEELS, strict=True)):
        for label, run in runs.items():
            ax.plot(run.t_s, run.motor_torque_nm[:, i], lw=0.7, label=label, gid=f"{wheel}|{label}")
            applied = _plant_torque(run) if run.settings.get("events") else None
            if applied is not None:
                t_w, tau_w = applied
                ax.plot(
                    t_w,
                    tau_w[:, i],
                    "k-",
                    lw=0.6,
                    alpha=0.6,
                    label=f"{label}: applied by the plant (/wheels)",
                    gid=f"{wheel}|{label}|applied",
                )
        ax.axhline(lim, color="k", lw=0.5, ls=":")
        ax.axhline(-lim, color="k", lw=0.5, ls=":", label=f"limit +-{lim:g} N m")
        ax.set_title(f"{wheel} motor", fontsize=9)
        ax.grid(alpha=0.3)
        _mark_events(ax, events, label=True)
        if i % 2 == 0:
            ax.set_ylabel("torque (N m)")
        if i >= 2:
            ax.set_xlabel("t (s)")
    axes.flat[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(
        _title(runs, "motor torques (command after the limit)", title), fontsize=10, wrap=True
    )
    _list_events(fig, events)
    return fig


def _plant_torque(run: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    """Returns (t, s; (m, 4) N m): the torque the plant applied from t over one period.

    ``/wheels`` at time t holds the observation's torque, applied over the period before t;
    it is drawn at that period's start, where the command it answers is.
    """
    if "/wheels" not in run.log.topics():
        return None
    wheels = run.series("/wheels")
    if "motor_torque_nm" not in wheels or len(wheels["t"]) == 0:
        return None
    t = np.asarray(wheels["t"], float) - float(run.settings.get("control_period_s", 0.0))
    keep = t >= -1e-12
    return t[keep], np.asarray(wheels["motor_torque_nm"], float)[keep]


def estimates_figure(run: RunData, *, title: str | None = None) -> Any | None:
    """The controller's parameter estimates over time; None if it logs none."""
    internals = run.series("/controller") if "/controller" in run.log.topics() else {}
    estimates = {k: v for k, v in internals.items() if "hat" in k and k != "t"}
    if not estimates:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(estimates), 1, figsize=(8, 2.2 * len(estimates)), sharex=True, layout="constrained"
    )
    axes = np.atleast_1d(axes)
    events = run_events(run)
    for ax, (name, values) in zip(axes, estimates.items(), strict=True):
        values = np.asarray(values, dtype=float)
        ax.plot(internals["t"], values.reshape(len(values), -1), lw=0.8, gid=f"{name}|run")
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.3)
        _mark_events(ax, events, label=ax is axes[0])
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title or f"parameter estimates: {describe_run(run)}", fontsize=10)
    _list_events(fig, events)
    return fig


def metrics_bars_figure(
    metrics: Mapping[str, Mapping[str, float]],
    paper: Mapping[str, Mapping[str, float]] | None = None,
    *,
    title: str,
) -> Any:
    """RMS and max of e_x, e_y, e_r per run (bars, log scale), the paper's hatched beside.

    Args:
        metrics: label -> the run's metrics.
        paper: label -> the paper's values of that row (``PaperTable.values``), or None.
        title: the figure's title.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    labels = list(metrics)
    x = np.arange(len(PAPER_METRIC_KEYS))
    bars = [(label, "ours", metrics[label]) for label in labels]
    if paper:
        bars += [(label, "paper", paper[label]) for label in labels if label in paper]
    width = 0.8 / max(1, len(bars))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, (label, source, values) in enumerate(bars):
        heights = [_or_nan(values.get(k)) for k in PAPER_METRIC_KEYS]
        ax.bar(
            x + (j - (len(bars) - 1) / 2) * width,
            heights,
            width,
            color=colours[labels.index(label) % len(colours)],
            hatch="//" if source == "paper" else None,
            alpha=0.55 if source == "paper" else 1.0,
            label=f"{label}, {source}",
            gid=f"{source}|{label}",
        )
    ax.set_xticks(x, PAPER_METRIC_KEYS, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("e_x, e_y: m; e_r: m/s")
    ax.grid(True, axis="y", which="both", alpha=0.25)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else math.nan


def _max_abs(values: np.ndarray) -> float:
    return float(np.max(np.abs(values))) if values.size else math.nan


def _or_nan(value: float | None) -> float:
    return math.nan if value is None else float(value)


def save_figure(fig: Any, path: Path) -> Path:
    """Saves ``fig`` as ``path`` (PNG, written to a ``.part`` file first) and closes it."""
    plt = _pyplot()
    part = path.with_name(path.stem + ".part.png")
    fig.savefig(part, dpi=120)
    plt.close(fig)
    os.replace(part, path)
    return path


def write_plots(run: RunData, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Writes one run's figures (``FILES``) into ``out_dir`` (created); returns their paths.

    Raises:
        ConfigError: the log holds no control period, or no run settings (``run.json``).
    """
    _check_plottable(run)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = {str(run.settings.get("controller", "run")): run}
    files = [
        save_figure(path_figure(runs), out / FILES["path"]),
        save_figure(errors_figure(runs), out / FILES["errors"]),
        save_figure(torques_figure(runs), out / FILES["torques"]),
    ]
    estimates = estimates_figure(run)
    if estimates is not None:
        files.append(save_figure(estimates, out / FILES["estimates"]))
    return files

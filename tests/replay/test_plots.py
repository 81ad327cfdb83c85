"""``ssmr replay --plot``: the Figures 7-10 style figures draw exactly the log's series."""

import contextlib
import io
import math

import numpy as np
import pytest

from ssmr_mj import cli
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.replay import load_run, plots
from ssmr_mj.robot.params import WHEELS
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

FAULT_T_S = 1.0
"""When the lost-wheel log's front-left motor loses its torque, s."""

EVENT_GID = "event|wheel_torque_loss wheel=fl, factor=0.0"
"""The line of that event on each time axis."""


def _log(tmp_path_factory, name, sets):
    path = tmp_path_factory.mktemp("plots") / f"{name}.mcap"
    run_scenario(load_scenario(name, sets), logger_factory=scenario_logger(path))
    return load_run(path)


@pytest.fixture(scope="module")
def lost_wheel(tmp_path_factory):
    """2.5 s on the reference plant; the front-left motor's torque is lost at 1 s."""
    sets = ["plant=reference", "duration_s=2.5", f"events[0].t_s={FAULT_T_S}"]
    return _log(tmp_path_factory, "s-lost-wheel", sets)


@pytest.fixture(scope="module")
def mujoco_s(tmp_path_factory):
    """2 s of the S path on MuJoCo, the dynamics baseline, no events."""
    return _log(tmp_path_factory, "s-flat", ["duration_s=2.0", "controller.name=dynamic_arc"])


def all_axes(fig):
    """The figure's axes and their insets."""
    return [a for ax in fig.axes for a in (ax, *ax.child_axes)]


def lines(fig, gid):
    """Every line whose gid is ``gid``, over all axes of ``fig`` (insets included)."""
    return [line for ax in all_axes(fig) for line in ax.get_lines() if line.get_gid() == gid]


def ssmr(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("name", ["lost_wheel", "mujoco_s"])
def test_path_figure_draws_the_reference_and_the_tracked_point(request, name):
    run = request.getfixturevalue(name)
    fig = plots.path_figure({"run": run})
    (desired, zoom_desired) = lines(fig, "path|desired") + lines(fig, "zoom|desired")
    assert np.array_equal(desired.get_xydata(), run.reference_pos_m)
    (tracked,) = lines(fig, "path|run")
    assert np.array_equal(tracked.get_xydata(), run.tracked_point_m)
    assert np.array_equal(zoom_desired.get_xydata(), run.reference_pos_m)
    # The inset is centred on the largest error and holds it: window >= 4x that error.
    inset = next(ax for ax in all_axes(fig) if any(ln.get_gid() == "zoom|run" for ln in ax.lines))
    distance = np.linalg.norm(run.tracked_point_m - run.reference_pos_m, axis=1)
    i = int(np.argmax(distance))
    (x0, x1), (y0, y1) = inset.get_xlim(), inset.get_ylim()
    assert x0 < run.tracked_point_m[i, 0] < x1 and y0 < run.tracked_point_m[i, 1] < y1
    assert x1 - x0 == pytest.approx(max(4 * distance[i], 0.02))
    plots._pyplot().close(fig)


@pytest.mark.parametrize("name", ["lost_wheel", "mujoco_s"])
def test_errors_figure_draws_the_series_the_metrics_score(request, name):
    run = request.getfixturevalue(name)
    fig = plots.errors_figure({"run": run})
    recorded = run.recorded_metrics
    err = run.tracked_point_m - run.reference_pos_m
    for key, expected in (("e_x", err[:, 0]), ("e_y", err[:, 1]), ("e_r", None)):
        (line,) = lines(fig, f"{key}|run")
        x, y = line.get_data()
        assert np.array_equal(x, run.t_s)
        if expected is not None:
            assert np.array_equal(y, expected)
        # The plotted series is the one the run's metrics came from.
        assert math.sqrt(np.mean(np.square(y))) == pytest.approx(recorded[f"{key}_rms"], rel=1e-12)
        assert np.max(np.abs(y)) == pytest.approx(recorded[f"{key}_max"], rel=1e-12)
        assert f"RMS {recorded[f'{key}_rms']:.2e}" in line.get_label()
    assert 0.05 < recorded["e_r_rms"] < 1.0  # e_r is the slip speed: m/s, not mm
    plots._pyplot().close(fig)


def test_torques_figure_has_a_panel_per_wheel_and_shows_the_lost_motor(lost_wheel):
    run = lost_wheel
    fig = plots.torques_figure({"run": run})
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == [f"{w} motor" for w in WHEELS]
    for i, wheel in enumerate(WHEELS):
        (command,) = lines(fig, f"{wheel}|run")
        assert np.array_equal(command.get_ydata(), run.motor_torque_nm[:, i])
        (event,) = [ln for ln in fig.axes[i].get_lines() if ln.get_gid() == EVENT_GID]
        assert event.get_xdata()[0] == pytest.approx(FAULT_T_S)
        assert sum((ln.get_gid() or "").startswith("event|") for ln in fig.axes[i].lines) == 2
    # The events are numbered on the axes (the fault and the controller's detection 30 ms
    # later share a label) and listed under the figure.
    listed = fig.get_supxlabel()
    assert "1: t = 1.00 s, wheel_torque_loss wheel=fl, factor=0.0" in listed
    assert "2: t = 1.03 s, controller: wheel fault: fl gives no torque" in listed
    assert [t.get_text() for t in fig.axes[0].texts] == ["1,2"]
    (applied,) = lines(fig, "fl|run|applied")
    t, tau = applied.get_data()
    after = t >= FAULT_T_S + 0.011
    # The plant applies nothing on the lost wheel, whatever the controller asks.
    assert np.all(tau[after] == 0.0) and np.max(np.abs(tau[~after])) > 0.02
    commanded = run.motor_torque_nm[run.t_s >= FAULT_T_S + 0.011, 0]
    assert np.max(np.abs(commanded)) > 0.1
    # Before the fault the plant applies the command (drawn at the period it answers).
    (fr,) = lines(fig, "fr|run|applied")
    t_fr, tau_fr = fr.get_data()
    index = np.round(t_fr / 0.01).astype(int)
    assert np.allclose(tau_fr, run.motor_torque_nm[index, 1], atol=1e-9)
    plots._pyplot().close(fig)


def test_a_run_without_events_draws_no_plant_torque_and_no_event_lines(mujoco_s):
    fig = plots.torques_figure({"run": mujoco_s})
    gids = [line.get_gid() or "" for ax in fig.axes for line in ax.get_lines()]
    assert not any(g.endswith("|applied") or g.startswith("event|") for g in gids)
    plots._pyplot().close(fig)


def test_replay_plot_writes_the_files_beside_the_log_by_default(lost_wheel):
    rc, out, err = ssmr(["replay", str(lost_wheel.path), "--plot"])
    assert rc == 0, err
    folder = lost_wheel.path.with_name("s-lost-wheel-plots")
    names = sorted(p.name for p in folder.glob("*.png"))
    assert names == sorted(plots.FILES.values())
    assert out.count("wrote ") == 4 and "e_x_rms" not in out  # --plot alone: no metrics


@pytest.mark.parametrize(
    ("content", "message"),
    [(b"not an mcap file at all", "not an MCAP file"), (b"", "empty")],
)
def test_a_bad_log_is_one_line_and_nothing_is_drawn(tmp_path, content, message):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    rc, out, err = ssmr(["replay", str(bad), "--plot", str(tmp_path / "fig")])
    assert rc == 2 and out == ""
    assert err.startswith("ssmr replay: error:") and str(bad) in err and err.count("\n") == 1
    assert message in err
    assert not (tmp_path / "fig").exists()


def test_a_cut_log_without_a_complete_period_is_one_line(lost_wheel, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(lost_wheel.path.read_bytes()[:4000])
    rc, _, err = ssmr(["replay", str(cut), "--plot", str(tmp_path / "fig")])
    assert rc == 2 and err.count("\n") == 1 and str(cut) in err

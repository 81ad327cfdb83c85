import math

import numpy as np
import pytest

from ssmr_mj.errors import ConfigError
from ssmr_mj.task.trajectories import (
    TRAJECTORIES,
    Circle,
    FigureEight,
    Spline,
    STrajectory,
    initial_state_on_trajectory,
    make_trajectory,
    reference_yaw_rate,
)

TIMES = np.linspace(0.13, 37.7, 23)


@pytest.mark.parametrize("name", list(TRAJECTORIES))
def test_derivatives_match_central_differences(name):
    traj = make_trajectory(name)
    h = 1e-5
    for t in TIMES:
        p, v, a = traj.sample(t)
        pp, vp, _ = traj.sample(t + h)
        pm, vm, _ = traj.sample(t - h)
        scale_v = 1.0 + np.abs(v).max()
        scale_a = 1.0 + np.abs(a).max()
        # central difference error ~ h^2 |p'''|: far below a sign or factor-of-two error
        np.testing.assert_allclose((pp - pm) / (2 * h), v, atol=1e-6 * scale_v)
        if name == "spline" and any(abs(t - k) < 2 * h for k in traj._knots):
            continue  # acceleration is only C0 across a knot
        np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-5 * scale_a)


def test_s_path_is_the_papers_42():
    traj = STrajectory()
    for t in (0.0, 1.0, 7.5):
        p, v, a = traj.sample(t)
        np.testing.assert_allclose(p, [t, math.sin(0.8 * t) + 0.5 * t])
        np.testing.assert_allclose(v, [1.0, 0.8 * math.cos(0.8 * t) + 0.5])
        np.testing.assert_allclose(a, [0.0, -0.64 * math.sin(0.8 * t)])
    speeds = [np.linalg.norm(traj.sample(t)[1]) for t in np.linspace(0, 20, 2001)]
    assert min(speeds) == pytest.approx(1.0, abs=2e-3)  # docs/model.md §9.1: 1.0-1.64 m/s
    assert max(speeds) == pytest.approx(math.hypot(1.0, 1.3), abs=1e-6)


def test_figure_eight_is_the_papers_43():
    traj = FigureEight()
    t = 3.3
    p, _, _ = traj.sample(t)
    np.testing.assert_allclose(
        p, [2.5 * math.sin(t / 20 - math.pi / 2) + 2.5, 2.5 * math.cos(t / 10 - math.pi / 2)]
    )
    np.testing.assert_allclose(traj.sample(0.0)[0], traj.sample(40 * math.pi)[0], atol=1e-12)
    speeds = [np.linalg.norm(traj.sample(t)[1]) for t in np.linspace(0, 40 * math.pi, 5001)]
    assert max(speeds) <= 0.28
    # crosses itself at (2.5, 0) at t = 10 pi and t = 30 pi, in different directions
    for t in (10 * math.pi, 30 * math.pi):
        np.testing.assert_allclose(traj.sample(t)[0], [2.5, 0.0], atol=1e-12)
    v1, v2 = traj.sample(10 * math.pi)[1], traj.sample(30 * math.pi)[1]
    assert abs(v1[0] * v2[1] - v1[1] * v2[0]) > 1e-3


def test_circle_radius_speed_and_yaw_rate():
    c = Circle(center_m=(1.0, 2.0), radius_m=1.5, speed_mps=0.6)
    for t in TIMES:
        p, v, a = c.sample(t)
        assert np.linalg.norm(p - [1.0, 2.0]) == pytest.approx(1.5)
        assert np.linalg.norm(v) == pytest.approx(0.6)
        assert np.linalg.norm(a) == pytest.approx(0.6**2 / 1.5)
        assert reference_yaw_rate(v, a) == pytest.approx(0.6 / 1.5)  # curvature x speed
    cw = Circle(speed_mps=-0.6, radius_m=1.5)
    _, v, a = cw.sample(1.0)
    assert reference_yaw_rate(v, a) == pytest.approx(-0.4)


def test_spline_passes_through_timed_waypoints_with_c2_continuity():
    pts = ((0.0, 0.0), (1.0, 2.0), (3.0, 1.0), (4.0, -1.0))
    sp = Spline(waypoints_m=pts, times_s=(0.0, 2.0, 5.0, 7.0), start_velocity_mps=(0.5, 0.0))
    for t, p in zip((0.0, 2.0, 5.0, 7.0), pts, strict=True):
        np.testing.assert_allclose(sp.sample(t)[0], p, atol=1e-12)
    np.testing.assert_allclose(sp.sample(0.0)[1], [0.5, 0.0], atol=1e-12)
    for knot in (2.0, 5.0):
        lo, hi = sp.sample(knot - 1e-9), sp.sample(knot + 1e-9)
        np.testing.assert_allclose(lo[1], hi[1], atol=1e-6)
        np.testing.assert_allclose(lo[2], hi[2], atol=1e-6)
    # after the end: constant velocity
    p_end, v_end, _ = sp.sample(7.0)
    p, v, a = sp.sample(8.0)
    np.testing.assert_allclose(p, p_end + v_end, atol=1e-9)
    np.testing.assert_allclose(a, 0.0)


def test_make_trajectory_errors():
    with pytest.raises(ConfigError, match="allowed: s, figure8, line, circle, lemniscate, spline"):
        make_trajectory("octagon")
    with pytest.raises(ConfigError, match="unknown parameter"):
        make_trajectory("circle", radius=2)
    with pytest.raises(ConfigError):
        make_trajectory("circle", radius_m=-1.0)
    assert make_trajectory("spline", waypoints_m=[[0, 0], [1, 1]]).default_duration_s > 0


@pytest.mark.parametrize("name", ["s", "figure8", "circle", "lemniscate"])
def test_initial_state_puts_the_tracked_point_on_the_reference(name):
    traj = make_trajectory(name)
    L = 0.3
    init = initial_state_on_trajectory(traj, L)
    p, v, a = traj.sample(0.0)
    oz = [init.x_m + L * math.cos(init.yaw_rad), init.y_m + L * math.sin(init.yaw_rad)]
    np.testing.assert_allclose(oz, p, atol=1e-12)
    assert init.yaw_rad == pytest.approx(math.atan2(v[1], v[0]))
    assert init.v_x_mps == pytest.approx(np.linalg.norm(v))
    assert init.omega_radps == pytest.approx(reference_yaw_rate(v, a))
    rest = initial_state_on_trajectory(traj, L, at_rest=True)
    assert rest.v_x_mps == 0.0 and rest.omega_radps == 0.0 and rest.yaw_rad == init.yaw_rad


def test_matched_start_gives_the_tracked_point_the_reference_velocity():
    traj = Circle(radius_m=1.0, speed_mps=0.5)
    L = 0.3
    init = initial_state_on_trajectory(traj, L, match_point_velocity=True)
    h = np.array([math.cos(init.yaw_rad), math.sin(init.yaw_rad)])
    n = np.array([-h[1], h[0]])
    np.testing.assert_allclose(
        init.v_x_mps * h + L * init.omega_radps * n, traj.sample(0.0)[1], atol=1e-12
    )

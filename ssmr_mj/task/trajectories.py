"""Reference trajectories for the tracked point o_z, each with analytic derivatives.

Every trajectory implements the ``Trajectory`` protocol of ``ssmr_mj.task.controller``:
``sample(t)`` returns the position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 of the
reference point o_d at time t s, computed in closed form (no finite differences).

| name         | class                | what                                               |
|--------------|----------------------|----------------------------------------------------|
| ``s``        | ``STrajectory``      | the paper's S type (42), 1.0-1.64 m/s              |
| ``figure8``  | ``FigureEight``      | the paper's "inverted octagonal" (43), <= 0.28 m/s |
| ``line``     | ``Line``             | straight line at constant speed                    |
| ``circle``   | ``Circle``           | circle at constant speed                           |
| ``lemniscate`` | ``Lemniscate``     | lemniscate of Bernoulli                            |
| ``spline``   | ``Spline``           | clamped cubic spline through timed waypoints       |

``initial_state_on_trajectory`` gives the start of docs/model.md (M19): o_z(0) = o_d(0), heading
along the reference velocity, v_x = |odot_d|, omega = curvature x speed.
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.base import InitialState

Sample = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(position (2,) m, velocity (2,) m/s, acceleration (2,) m/s^2)."""


def _sample(px: float, py: float, vx: float, vy: float, ax: float, ay: float) -> Sample:
    return np.array((px, py)), np.array((vx, vy)), np.array((ax, ay))


def _remembers_last(sample: Callable[[Any, float], Sample]) -> Callable[[Any, float], Sample]:
    """Makes ``sample`` hand back its last sample when asked at the same time again.

    The controller's governor and the runner sample the reference at the same t each period
    (the governor at t - lag, lag 0 unless it slowed); a sample is a function of t alone, so
    the second call returns the first's arrays (the same objects: callers read them). t = 0
    is not remembered (0.0 == -0.0, whose samples may differ in the sign of a zero).
    """

    @functools.wraps(sample)
    def remembering(self: Any, t: float) -> Sample:
        last = self.__dict__.get("_last_sample")
        if last is not None and last[0] == t and t != 0.0:
            return last[1]
        out = sample(self, t)
        object.__setattr__(self, "_last_sample", (t, out))  # (frozen: not a field)
        return out

    return remembering


@dataclass(frozen=True)
class STrajectory:
    """The paper's S type path (42): o_d(t) = [v t, a sin(w t) + c t].

    Attributes:
        forward_speed_mps: v, speed along x, m/s (paper: 1).
        amplitude_m: a, amplitude of the sine, m (paper: 1).
        frequency_radps: w, angular frequency of the sine, rad/s (paper: 0.8).
        drift_mps: c, steady speed along y, m/s (paper: 0.5).
        default_duration_s: run length when none is given, s (the paper gives none:
            docs/model.md §9.1).
    """

    forward_speed_mps: float = 1.0
    amplitude_m: float = 1.0
    frequency_radps: float = 0.8
    drift_mps: float = 0.5
    default_duration_s: float = 20.0

    @_remembers_last
    def sample(self, t: float) -> Sample:
        """Returns position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 at t s."""
        a, w = self.amplitude_m, self.frequency_radps
        sw, cw = math.sin(w * t), math.cos(w * t)
        return _sample(
            self.forward_speed_mps * t,
            a * sw + self.drift_mps * t,
            self.forward_speed_mps,
            a * w * cw + self.drift_mps,
            0.0,
            -a * w * w * sw,
        )

    def bounds(
        self, duration_s: float | None = None
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Returns the path's extent ((x_min, x_max), (y_min, y_max)) for t in [0, duration], m.

        Exact, not sampled: x is linear in t, and y's extremes lie at the ends or where
        ydot = a w cos(w t) + c = 0.

        Args:
            duration_s: end of the path, s; None: ``default_duration_s``.
        """
        end = self.default_duration_s if duration_s is None else duration_s
        a, w, c = self.amplitude_m, self.frequency_radps, self.drift_mps
        times = [0.0, end]
        if a * w != 0.0 and abs(c / (a * w)) <= 1.0:
            phase = math.acos(-c / (a * w))
            turns = abs(w) * end / (2 * math.pi)
            for k in range(-1, math.ceil(turns) + 2):
                for root in (phase, -phase):
                    t = (root + 2 * math.pi * k) / abs(w)
                    if 0.0 <= t <= end:
                        times.append(t)
        xs = [self.forward_speed_mps * t for t in times]
        ys = [a * math.sin(w * t) + c * t for t in times]
        return (min(xs), max(xs)), (min(ys), max(ys))


@dataclass(frozen=True)
class FigureEight:
    """The paper's "inverted octagonal" path (43): a sideways figure-eight ("inverted 8").

    o_d(t) = [a sin(t/T1 - pi/2) + a, a cos(t/T2 - pi/2)] with T1 = 20 s, T2 = 10 s.

    Attributes:
        amplitude_m: a, m (paper: 2.5).
        slow_time_constant_s: T1, s (paper: 20).
        fast_time_constant_s: T2, s (paper: 10).
        default_duration_s: one full period 2 pi T1, s.
    """

    amplitude_m: float = 2.5
    slow_time_constant_s: float = 20.0
    fast_time_constant_s: float = 10.0
    default_duration_s: float = 40.0 * math.pi

    @_remembers_last
    def sample(self, t: float) -> Sample:
        """Returns position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 at t s."""
        a = self.amplitude_m
        w1, w2 = 1.0 / self.slow_time_constant_s, 1.0 / self.fast_time_constant_s
        u1, u2 = w1 * t - math.pi / 2, w2 * t - math.pi / 2
        s1, c1, s2, c2 = math.sin(u1), math.cos(u1), math.sin(u2), math.cos(u2)
        return _sample(
            a * s1 + a, a * c2, a * w1 * c1, -a * w2 * s2, -a * w1 * w1 * s1, -a * w2 * w2 * c2
        )


@dataclass(frozen=True)
class Line:
    """Straight line at constant speed: o_d(t) = p0 + speed t [cos heading, sin heading].

    Attributes:
        start_m: p0, (x, y) at t = 0, m.
        heading_rad: direction of travel, rad.
        speed_mps: speed, m/s.
        default_duration_s: run length when none is given, s.
    """

    start_m: tuple[float, float] = (0.0, 0.0)
    heading_rad: float = 0.0
    speed_mps: float = 1.0
    default_duration_s: float = 10.0

    @_remembers_last
    def sample(self, t: float) -> Sample:
        """Returns position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 at t s."""
        vx = self.speed_mps * math.cos(self.heading_rad)
        vy = self.speed_mps * math.sin(self.heading_rad)
        return _sample(self.start_m[0] + vx * t, self.start_m[1] + vy * t, vx, vy, 0.0, 0.0)


@dataclass(frozen=True)
class Circle:
    """Circle at constant speed, counter-clockwise for ``speed_mps`` > 0.

    o_d(t) = c + R [cos(u), sin(u)], u = phase + (speed / R) t.

    Attributes:
        center_m: c, m.
        radius_m: R, m.
        speed_mps: tangential speed, m/s (negative: clockwise).
        phase_rad: angle of the start point seen from the centre, rad.
        default_duration_s: run length when none is given, s.
    """

    center_m: tuple[float, float] = (0.0, 2.0)
    radius_m: float = 2.0
    speed_mps: float = 0.5
    phase_rad: float = -math.pi / 2
    default_duration_s: float = 30.0

    def __post_init__(self) -> None:
        """Rejects a non-positive radius."""
        if self.radius_m <= 0:
            raise ConfigError(f"circle.radius_m: must be > 0, got {self.radius_m}")

    @_remembers_last
    def sample(self, t: float) -> Sample:
        """Returns position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 at t s."""
        rad = self.radius_m
        w = self.speed_mps / rad
        u = self.phase_rad + w * t
        su, cu = math.sin(u), math.cos(u)
        return _sample(
            self.center_m[0] + rad * cu,
            self.center_m[1] + rad * su,
            -rad * w * su,
            rad * w * cu,
            -rad * w * w * cu,
            -rad * w * w * su,
        )


@dataclass(frozen=True)
class Lemniscate:
    """Lemniscate of Bernoulli: o_d = c + a [cos u, sin u cos u] / (1 + sin^2 u), u = w t + phase.

    Derivatives come from the quotient rule written as f D = N: f' = (N' - f D') / D and
    f'' = (N'' - 2 f' D' - f D'') / D.

    Attributes:
        center_m: c, m.
        half_width_m: a, distance from the centre to the far tip, m.
        frequency_radps: w, rad/s (one loop of both lobes takes 2 pi / w s).
        phase_rad: phase at t = 0, rad (0 starts at the right tip moving up-left; the path
            crosses the centre at u = pi/2).
        default_duration_s: run length when none is given, s.
    """

    center_m: tuple[float, float] = (0.0, 0.0)
    half_width_m: float = 2.0
    frequency_radps: float = 0.2
    phase_rad: float = 0.0
    default_duration_s: float = 10.0 * math.pi

    @_remembers_last
    def sample(self, t: float) -> Sample:
        """Returns position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 at t s."""
        a, w = self.half_width_m, self.frequency_radps
        u = w * t + self.phase_rad
        su, cu = math.sin(u), math.cos(u)
        s2, c2 = 2.0 * su * cu, cu * cu - su * su
        den, den1, den2 = 1.0 + su * su, s2, 2.0 * c2
        out = []
        for num, num1, num2 in ((a * cu, -a * su, -a * cu), (0.5 * a * s2, a * c2, -2.0 * a * s2)):
            f = num / den
            f1 = (num1 - f * den1) / den
            f2 = (num2 - 2.0 * f1 * den1 - f * den2) / den
            out.append((f, f1 * w, f2 * w * w))
        (x, vx, ax), (y, vy, ay) = out
        return _sample(self.center_m[0] + x, self.center_m[1] + y, vx, vy, ax, ay)


MAX_SPLINE_WAYPOINTS = 1000
"""Most waypoints a spline takes: its knots are solved as one dense n x n system."""


@dataclass(frozen=True)
class Spline:
    """Clamped cubic spline through timed waypoints (C2, analytic derivatives).

    Knot times come from ``times_s`` or, if omitted, from the chord lengths at ``speed_mps``.
    The end velocities are ``start_velocity_mps`` / ``end_velocity_mps`` or, if omitted, the
    chord velocity of the first / last segment (so a default spline starts moving and has a
    heading). Time t = 0 is the first knot. After the last knot the reference continues at the
    end velocity (C1).

    Attributes:
        waypoints_m: ((x, y), ...) at least two points, m.
        times_s: knot times, strictly increasing, s; None: from chord length / speed.
        speed_mps: mean speed used when ``times_s`` is None, m/s.
        start_velocity_mps: velocity at the first knot, m/s; None: first chord velocity.
        end_velocity_mps: velocity at the last knot, m/s; None: last chord velocity.
    """

    waypoints_m: tuple[tuple[float, float], ...] = ((0.0, 0.0), (2.0, 1.0), (4.0, -1.0), (6.0, 0.0))
    times_s: tuple[float, ...] | None = None
    speed_mps: float = 0.5
    start_velocity_mps: tuple[float, float] | None = None
    end_velocity_mps: tuple[float, float] | None = None
    _knots: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _coefs: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Computes the knot times and the per-segment cubic coefficients."""
        if len(self.waypoints_m) > MAX_SPLINE_WAYPOINTS:
            raise ConfigError(
                f"spline.waypoints_m: at most {MAX_SPLINE_WAYPOINTS} points, "
                f"got {len(self.waypoints_m)}"
            )
        pts = np.asarray(self.waypoints_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ConfigError("spline.waypoints_m: need at least two (x, y) points")
        if self.times_s is None:
            if self.speed_mps <= 0:
                raise ConfigError(f"spline.speed_mps: must be > 0, got {self.speed_mps}")
            chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            if np.any(chords <= 0):
                raise ConfigError("spline.waypoints_m: consecutive waypoints must differ")
            knots = np.concatenate(([0.0], np.cumsum(chords) / self.speed_mps))
        else:
            knots = np.asarray(self.times_s, dtype=float)
            if knots.shape != (len(pts),) or np.any(np.diff(knots) <= 0):
                raise ConfigError("spline.times_s: one strictly increasing time per waypoint")
        dt = np.diff(knots)
        v0 = (
            (pts[1] - pts[0]) / dt[0]
            if self.start_velocity_mps is None
            else self.start_velocity_mps
        )
        v1 = (
            (pts[-1] - pts[-2]) / dt[-1] if self.end_velocity_mps is None else self.end_velocity_mps
        )
        vel = _clamped_cubic_slopes(pts, dt, np.asarray(v0, float), np.asarray(v1, float))
        # Hermite form per segment: p(tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3, tau = t - t_k.
        p0, p1, m0, m1 = pts[:-1], pts[1:], vel[:-1], vel[1:]
        h = dt[:, None]
        c2 = (3 * (p1 - p0) / h - 2 * m0 - m1) / h
        c3 = (2 * (p0 - p1) / h + m0 + m1) / h**2
        coefs = np.stack((p0, m0, c2, c3), axis=1)  # (nseg, 4, 2)
        object.__setattr__(self, "_knots", tuple(float(k) for k in knots))
        object.__setattr__(self, "_coefs", coefs)

    @property
    def default_duration_s(self) -> float:
        """Time of the last knot, s."""
        return self._knots[-1] - self._knots[0]

    @_remembers_last
    def sample(self, t: float) -> Sample:
        """Returns position (2,) m, velocity (2,) m/s and acceleration (2,) m/s^2 at t s."""
        knots = self._knots
        t = t + knots[0]
        if t >= knots[-1]:
            c0, c1, c2, c3 = self._coefs[-1]
            h = knots[-1] - knots[-2]
            pos = c0 + h * (c1 + h * (c2 + h * c3))
            vel = c1 + h * (2 * c2 + 3 * h * c3)
            return pos + vel * (t - knots[-1]), vel.copy(), np.zeros(2)
        k = max(0, bisect.bisect_right(knots, t) - 1)
        tau = t - knots[k]
        c0, c1, c2, c3 = self._coefs[k]
        pos = c0 + tau * (c1 + tau * (c2 + tau * c3))
        vel = c1 + tau * (2.0 * c2 + 3.0 * tau * c3)
        acc = 2.0 * c2 + 6.0 * tau * c3
        return pos, vel, acc


def _clamped_cubic_slopes(
    pts: np.ndarray, dt: np.ndarray, v_start: np.ndarray, v_end: np.ndarray
) -> np.ndarray:
    """Returns the knot velocities (n, 2) of the C2 cubic with the given end velocities."""
    n = len(pts)
    vel = np.zeros((n, 2))
    vel[0], vel[-1] = v_start, v_end
    if n == 2:
        return vel
    # Continuity of the second derivative at interior knot k (standard tridiagonal system):
    # h_k m_{k-1} + 2 (h_{k-1} + h_k) m_k + h_{k-1} m_{k+1}
    #   = 3 (h_k (p_k - p_{k-1}) / h_{k-1} + h_{k-1} (p_{k+1} - p_k) / h_k)
    size = n - 2
    mat = np.zeros((size, size))
    rhs = np.zeros((size, 2))
    for j in range(size):
        k = j + 1
        h0, h1 = dt[k - 1], dt[k]
        mat[j, j] = 2.0 * (h0 + h1)
        rhs[j] = 3.0 * (h1 * (pts[k] - pts[k - 1]) / h0 + h0 * (pts[k + 1] - pts[k]) / h1)
        if j > 0:
            mat[j, j - 1] = h1
        else:
            rhs[j] -= h1 * v_start
        if j < size - 1:
            mat[j, j + 1] = h0
        else:
            rhs[j] -= h0 * v_end
    vel[1:-1] = np.linalg.solve(mat, rhs)
    return vel


TRAJECTORIES: dict[str, type] = {
    "s": STrajectory,
    "figure8": FigureEight,
    "line": Line,
    "circle": Circle,
    "lemniscate": Lemniscate,
    "spline": Spline,
}
"""Trajectory classes by the name ``make_trajectory`` and the CLI accept."""


def make_trajectory(name: str, **params: Any) -> Any:
    """Builds a trajectory by name.

    Args:
        name: one of ``TRAJECTORIES`` (s, figure8, line, circle, lemniscate, spline).
        **params: fields of that trajectory's dataclass (lists are turned into tuples).

    Returns:
        The trajectory (it implements ``ssmr_mj.task.controller.Trajectory``).

    Raises:
        ConfigError: unknown name or unknown parameter.
    """
    try:
        cls = TRAJECTORIES[name]
    except KeyError:
        raise ConfigError(
            f"unknown trajectory {name!r}; allowed: {', '.join(TRAJECTORIES)}"
        ) from None
    allowed = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ConfigError(f"trajectory {name}: unknown parameter(s) {unknown}; allowed: {allowed}")
    clean = {k: _as_tuple(v) for k, v in params.items()}
    try:
        return cls(**clean)
    except (TypeError, ValueError) as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"trajectory {name}: {error}") from None


def _as_tuple(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(_as_tuple(v) for v in value)
    return value


def reference_yaw_rate(vel: np.ndarray, acc: np.ndarray) -> float:
    """Returns omega_ref = curvature x speed = (v x a) / |v|^2 of a reference, rad/s.

    Args:
        vel: (2,) reference velocity, m/s.
        acc: (2,) reference acceleration, m/s^2.
    """
    speed2 = float(vel[0] * vel[0] + vel[1] * vel[1])
    if speed2 < 1e-12:
        return 0.0
    return float(vel[0] * acc[1] - vel[1] * acc[0]) / speed2


def initial_state_on_trajectory(
    trajectory: Any,
    lookahead_m: float,
    *,
    t0_s: float = 0.0,
    at_rest: bool = False,
    match_point_velocity: bool = False,
) -> InitialState:
    """Returns the start of docs/model.md (M19): the tracked point on the reference, moving with it.

    o_z(0) = o_d(0) with the CoM at o_d - L h, heading phi along odot_d, v_x = |odot_d|,
    v_y = 0, omega = curvature x speed, wheels at their kinematic speeds.

    Args:
        trajectory: the reference (``sample(t)``).
        lookahead_m: L, offset of the tracked point ahead of the CoM, m.
        t0_s: time on the trajectory where the run starts, s.
        at_rest: start with zero speeds (same pose): the "start at rest" scenario.
        match_point_velocity: instead of heading along odot_d, turn the heading so that the
            tracked point's velocity v_x h + L omega n equals odot_d exactly (a refinement of
            docs/model.md (M19); the difference is L omega, 7.5 mm/s at the figure-eight's start).

    Returns:
        The initial state; where the reference speed is zero the heading comes from the
        acceleration (or 0 if that is zero too).
    """
    pos, vel, acc = trajectory.sample(t0_s)
    speed = math.hypot(vel[0], vel[1])
    if speed > 1e-9:
        yaw = math.atan2(vel[1], vel[0])
        omega = reference_yaw_rate(vel, acc)
    else:
        yaw = math.atan2(acc[1], acc[0]) if math.hypot(acc[0], acc[1]) > 1e-12 else 0.0
        omega = 0.0
    v_x = speed
    if match_point_velocity and speed > abs(lookahead_m * omega):
        v_x = math.sqrt(speed * speed - (lookahead_m * omega) ** 2)
        yaw -= math.atan2(lookahead_m * omega, v_x)
    if at_rest:
        v_x, omega = 0.0, 0.0
    return InitialState(
        x_m=float(pos[0]) - lookahead_m * math.cos(yaw),
        y_m=float(pos[1]) - lookahead_m * math.sin(yaw),
        yaw_rad=yaw,
        v_x_mps=v_x,
        v_y_mps=0.0,
        omega_radps=omega,
        wheel_speed_radps=None,
    )

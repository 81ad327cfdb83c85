"""Every run metric, computed from time series alone (so a log can be re-scored).

Definitions (see docs/metrics.md for the why):

- e = o_z - o_d, the tracked point's error in world x and y, m: ``e_x_*``, ``e_y_*``
  (RMS over the run and maximum absolute value), ``e_pos_*`` its norm.
- lateral / along-track error: e projected on the reference's unit normal / tangent, m.
- heading error: phi minus the reference tangent's direction, wrapped to (-pi, pi], rad.
- e_r (docs/model.md (M21)): at each sample the RMS over the four wheels of
  r (thetadot_i - thetadot_ref,i), thetadot_ref,i = (v + sigma_i (b/2) omega_ref) / r with
  v = |odot_d| and omega_ref = curvature x speed; a speed, m/s.
- longitudinal slip s_xi = r thetadot_i - v_x - sigma_i (b/2) omega and lateral slip
  s_yi = -(v_y + x_i omega), m/s: RMS and max over wheels and samples.
- torque chattering: total variation of each motor torque per second, averaged over the
  wheels, N m/s.
- energy: integral of sum_i max(tau_mi omega_mi, 0) dt (what the motors deliver, no
  regeneration), J; net work: the same without the max, J.
- time at the torque limit: fraction of wheel-samples with |tau_mi| >= (1 - tol) tau_max, and
  fraction of samples where any wheel is there.
- distance to the geometric path: the distance from o_z to the nearest point of the polyline
  through the run's reference points, whatever its timing, m: ``path_error_rms`` /
  ``path_error_max`` (a reference governor gives up timing to keep the path, so the timed e
  no longer says whether the path was kept).
- path coverage: the share of the path's length whose points o_z came within
  ``PATH_TOLERANCE_M`` of at some time (1: the whole path was driven).
- fault detection latency (``event_metrics``, from the run's events, not its series): the
  time from a fault event's start to the controller's first detection notice after it, s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ssmr_mj.robot.params import CHI, SIGMA, RobotParams

PATH_TOLERANCE_M = 0.05
"""How close o_z must come to a point of the path for that point to count as covered, m."""

_PATH_SEGMENT_M = 0.01
"""Reference points closer than this along the path are thinned before the distance search."""

_COARSE_STRIDE = 5
"""Every this many thinned vertices pick the neighbourhood searched exactly (5 cm apart)."""

PAPER_METRIC_KEYS = ("e_x_rms", "e_x_max", "e_y_rms", "e_y_max", "e_r_rms", "e_r_max")
"""The six columns of the paper's Tables 2 and 3."""


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


def median(x: np.ndarray) -> float:
    """Returns ``np.median(x)`` of a 1-D array, bit for bit, without importing ``numpy.ma``.

    ``np.median`` imports ``numpy.ma`` on its first call (~50 ms, a sixth of what
    ``ssmr replay --metrics`` costs); this is its computation (partition, then the mean of
    the middle one or two values) without that import.
    """
    n = x.size
    if n == 0 or np.isnan(x).any():
        return math.nan
    half = n // 2
    if n % 2:
        return float(np.partition(x, half)[half])
    middle = np.partition(x, (half - 1, half))[half - 1 : half + 1]
    return float(np.mean(middle))


def path_metrics(
    tracked_m: np.ndarray, path_m: np.ndarray, tolerance_m: float = PATH_TOLERANCE_M
) -> tuple[np.ndarray, float]:
    """Returns the distance of each tracked point to a polyline, and the polyline's coverage.

    The path is thinned to segments of about ``_PATH_SEGMENT_M``; each tracked point's nearest
    vertex among every ``_COARSE_STRIDE``-th one picks the neighbourhood whose segments are
    searched exactly. That is exact whenever the nearest segment lies within that
    neighbourhood, which holds for distances below the coarse spacing (5 cm); farther off
    (a lost run) it can overestimate by a fraction of the spacing.

    Args:
        tracked_m: (n, 2) the tracked point o_z, m.
        path_m: (k, 2) the path's points in order, m.
        tolerance_m: a segment is covered if some o_z came this close, m.

    Returns:
        (distances (n,) m, coverage): coverage is the share of the path's length whose
        segments were covered; NaN for a path of no length.
    """
    tracked = np.asarray(tracked_m, float)
    path = np.asarray(path_m, float)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    length = float(np.sum(steps))
    if tracked.size == 0 or len(path) < 2 or length <= 0:
        return np.full(len(tracked), np.nan), math.nan
    stride = max(1, int(_PATH_SEGMENT_M / (length / len(steps))))
    # every stride-th vertex and the last (what np.unique of both gives, without the
    # numpy.ma import np.unique costs on its first call: ssmr replay --metrics)
    keep = np.arange(0, len(path), stride)
    if keep[-1] != len(path) - 1:
        keep = np.r_[keep, len(path) - 1]
    pts = path[keep]
    a, seg = pts[:-1], np.diff(pts, axis=0)
    seg2 = np.maximum(np.sum(seg * seg, axis=1), 1e-18)
    n_seg = len(seg)
    coarse = pts[::_COARSE_STRIDE]
    coarse_x, coarse_y = coarse[:, 0].copy(), coarse[:, 1].copy()
    offsets = np.arange(-_COARSE_STRIDE, _COARSE_STRIDE)
    dist = np.empty(len(tracked))
    covered = np.zeros(n_seg, bool)
    # cells as large as the widest coarse spacing: a point on the path has a vertex that near
    spacing = np.linalg.norm(np.diff(coarse, axis=0), axis=1)
    grid = _VertexGrid(coarse_x, coarse_y, float(np.max(spacing)) if spacing.size else 0.0)
    # x and y apart: a sum (or norm) over an axis of two is x + y (sqrt(x x + y y)) bit for
    # bit, and numpy's reduction over such an axis is slow (a quarter of a long run's metrics)
    ax, ay, sx, sy = a[:, 0].copy(), a[:, 1].copy(), seg[:, 0].copy(), seg[:, 1].copy()
    for lo in range(0, len(tracked), 1024):  # chunks: memory stays (1024 x coarse vertices)
        p = tracked[lo : lo + 1024]
        near = grid.nearest(p) * _COARSE_STRIDE
        cand = np.clip(near[:, None] + offsets[None, :], 0, n_seg - 1)  # (m, 2 stride)
        rx, ry = p[:, 0, None] - ax[cand], p[:, 1, None] - ay[cand]
        cx, cy = sx[cand], sy[cand]
        u = np.clip((rx * cx + ry * cy) / seg2[cand], 0.0, 1.0)
        dx, dy = rx - u * cx, ry - u * cy
        d = np.sqrt(dx * dx + dy * dy)
        dist[lo : lo + 1024] = np.min(d, axis=1)
        covered[cand[d <= tolerance_m]] = True
    seg_len = np.sqrt(seg2)
    return dist, float(np.sum(seg_len[covered]) / np.sum(seg_len))


def _squared_distances(p: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Returns |p_i - v_j|^2 (m, j) for points p (m, 2) and vertices (xs, ys).

    This is np.sum(np.square(p[:, None, :] - v), axis=2) bit for bit, without numpy's slow
    reduction over an axis of two (3x the whole path_metrics on a long run).
    """
    dx = p[:, 0, None] - xs
    dy = p[:, 1, None] - ys
    return dx * dx + dy * dy


class _VertexGrid:
    """The nearest of many vertices to many points, exactly as a brute-force argmin finds it.

    The vertices are binned in square cells of side ``cell_m``. A point whose nearest vertex
    is within ``cell_m`` has it in its own cell or one of the eight around, so those few
    candidates decide; the rare point farther from every vertex (a run far off its path)
    falls back to all vertices. Ties go to the lowest index, as ``np.argmin`` gives them.
    """

    _MAX_CELLS = 1 << 22
    """A path spread over more cells than this (km-long paths) searches every vertex."""

    def __init__(self, xs: np.ndarray, ys: np.ndarray, cell_m: float) -> None:
        self.xs, self.ys = xs, ys
        # one vertex at infinity past the end: what the table's empty slots point to
        self._padded_x, self._padded_y = np.r_[xs, np.inf], np.r_[ys, np.inf]
        self.cell = max(cell_m, 1e-9)
        self.x0, self.y0 = float(np.min(xs)) - self.cell, float(np.min(ys)) - self.cell
        ix, iy = self._cells(xs, ys)
        self.nx, self.ny = int(np.max(ix)) + 2, int(np.max(iy)) + 2
        self.table: np.ndarray | None = None
        if self.nx * self.ny > self._MAX_CELLS:
            return
        key = ix * self.ny + iy
        order = np.argsort(key, kind="stable")  # within a cell: ascending vertex index
        counts = np.bincount(key, minlength=self.nx * self.ny)
        first = np.cumsum(counts) - counts
        rank = np.arange(len(key)) - first[key[order]]
        table = np.full((self.nx * self.ny, int(np.max(counts))), len(xs), dtype=np.intp)
        table[key[order], rank] = order
        self.table = table

    def _cells(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ix = np.floor((xs - self.x0) / self.cell).astype(np.intp)
        iy = np.floor((ys - self.y0) / self.cell).astype(np.intp)
        return ix, iy

    def nearest(self, p: np.ndarray) -> np.ndarray:
        """Returns, for each point (m, 2), the index of its nearest vertex."""
        if self.table is None:
            return np.argmin(_squared_distances(p, self.xs, self.ys), axis=1)
        ix, iy = self._cells(p[:, 0], p[:, 1])
        inside = (ix >= 1) & (ix <= self.nx - 2) & (iy >= 1) & (iy <= self.ny - 2)
        ix, iy = np.clip(ix, 1, self.nx - 2), np.clip(iy, 1, self.ny - 2)
        keys = [(ix + di) * self.ny + (iy + dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)]
        cand = np.concatenate([self.table[k] for k in keys], axis=1)  # (m, 9 K), pad = len
        dx = p[:, 0, None] - self._padded_x[cand]
        dy = p[:, 1, None] - self._padded_y[cand]
        d2 = dx * dx + dy * dy
        best = np.min(d2, axis=1)
        # the lowest index among the candidates at the smallest distance
        idx = np.min(np.where(d2 == best[:, None], cand, len(self.xs)), axis=1)
        far = ~(inside & (best <= self.cell * self.cell))
        if np.any(far):
            idx[far] = np.argmin(_squared_distances(p[far], self.xs, self.ys), axis=1)
        return idx


def _is_detection(message: str) -> bool:
    """Whether an event message is a controller's fault detection ("controller: x fault: y")."""
    return message.startswith("controller: ") and " fault: " in message


def event_metrics(events: list[tuple[float, str]]) -> dict[str, float]:
    """Returns the fault detection latency of a run's events (NaN if nothing to measure).

    Args:
        events: (t_s, message) in time order: the faults' "event: ..." records and the
            controller's "controller: ... fault: ..." notices (``run_scenario`` keeps both).

    Returns:
        ``fault_detection_latency_s``: from the first fault event to the first detection
        after it, s; ``fault_detections``: how many detection notices the run has.
    """
    # in whole ns, as the log stores event times: a log re-scores to the same bits
    faults = [round(t * 1e9) for t, m in events if m.startswith("event: ")]
    found = [round(t * 1e9) for t, m in events if _is_detection(m)]
    latency = math.nan
    if faults:
        after = [t for t in found if t >= faults[0]]
        if after:
            latency = (after[0] - faults[0]) / 1e9
    return {"fault_detection_latency_s": latency, "fault_detections": float(len(found))}


def derived_series(
    series: Mapping[str, np.ndarray], robot: RobotParams, lookahead_m: float
) -> dict[str, np.ndarray]:
    """Returns what follows from the per-period record: the applied torque, o_z and its error.

    Args:
        series: the record's series by name (``ssmr_mj.task.record.split``).
        robot: parameters (the torque limit).
        lookahead_m: L, m.

    Returns:
        ``motor_torque_nm`` (n, 4), the command after the limit; ``tracked_point_m`` (n, 2),
        o_z; ``error_m`` (n, 2), o_z - o_d.
    """
    lim = robot.motor_torque_limit_nm
    pose = series["pose"]
    phi = pose[:, 2]
    tracked = pose[:, :2] + lookahead_m * np.stack((np.cos(phi), np.sin(phi)), axis=1)
    return {
        "motor_torque_nm": np.clip(series["motor_torque_cmd_nm"], -lim, lim),
        "tracked_point_m": tracked,
        "error_m": tracked - series["reference_pos_m"],
    }


def metrics_of_series(
    series: Mapping[str, np.ndarray], robot: RobotParams, lookahead_m: float, **options: Any
) -> dict[str, float]:
    """Returns ``compute_metrics`` of a run's series (the record's names, ``ssmr_mj.task.record``).

    The one place that maps the record to the metrics' inputs: the runner and ``ssmr replay``
    both call it, so a log re-scores to the run's own metrics bit for bit.
    """
    applied = series.get("motor_torque_nm")
    if applied is None:
        applied = derived_series(series, robot, lookahead_m)["motor_torque_nm"]
    return compute_metrics(
        t_s=series["t_s"],
        pose=series["pose"],
        body_velocity=series["body_velocity"],
        wheel_speed_radps=series["wheel_speed_radps"],
        motor_torque_nm=applied,
        reference_pos_m=series["reference_pos_m"],
        reference_vel_mps=series["reference_vel_mps"],
        reference_acc_mps2=series["reference_acc_mps2"],
        robot=robot,
        lookahead_m=lookahead_m,
        motor_speed_radps=series["motor_speed_radps"],
        **options,
    )


def reference_yaw_rate_radps(
    reference_vel_mps: np.ndarray, reference_acc_mps2: np.ndarray
) -> np.ndarray:
    """Returns (n,) omega_ref (docs/model.md (M20)): the path's curvature times its speed, rad/s."""
    odd, oddd = reference_vel_mps, reference_acc_mps2
    speed = np.linalg.norm(odd, axis=1)
    safe = np.where(speed > 1e-9, speed, 1.0)
    return np.where(speed > 1e-9, (odd[:, 0] * oddd[:, 1] - odd[:, 1] * oddd[:, 0]) / safe**2, 0.0)


def wheel_speed_error_mps(
    wheel_speed_radps: np.ndarray,
    reference_vel_mps: np.ndarray,
    reference_acc_mps2: np.ndarray,
    robot: RobotParams,
) -> np.ndarray:
    """Returns (n,) e_r (docs/model.md (M21)), m/s: per sample, the RMS over the wheels.

    Of r (thetadot_i - thetadot_ref,i), thetadot_ref,i = (|odot_d| + sigma_i (b/2) omega_ref) / r:
    (40) evaluated on the reference.
    """
    r, half_b = robot.wheel_radius_m, robot.track_m / 2
    speed = np.linalg.norm(reference_vel_mps, axis=1)
    omega_ref = reference_yaw_rate_radps(reference_vel_mps, reference_acc_mps2)
    wheel_ref = (speed[:, None] + np.asarray(SIGMA)[None, :] * half_b * omega_ref[:, None]) / r
    return np.sqrt(np.mean(np.square(r * (wheel_speed_radps - wheel_ref)), axis=1))


def compute_metrics(
    *,
    t_s: np.ndarray,
    pose: np.ndarray,
    body_velocity: np.ndarray,
    wheel_speed_radps: np.ndarray,
    motor_torque_nm: np.ndarray,
    reference_pos_m: np.ndarray,
    reference_vel_mps: np.ndarray,
    reference_acc_mps2: np.ndarray,
    robot: RobotParams,
    lookahead_m: float,
    motor_speed_radps: np.ndarray | None = None,
    torque_limit_tolerance: float = 1e-3,
    skip_s: float = 0.0,
) -> dict[str, float]:
    """Returns every metric of a run, by name (units in docs/metrics.md).

    Args:
        t_s: (n,) sample times, s (uniform: one control period apart).
        pose: (n, 3) x m, y m, phi rad.
        body_velocity: (n, 3) v_x m/s, v_y m/s, omega rad/s.
        wheel_speed_radps: (n, 4) wheel encoder speeds, rad/s.
        motor_torque_nm: (n, 4) motor torque applied from each sample to the next, N m.
        reference_pos_m: (n, 2) o_d, m.
        reference_vel_mps: (n, 2) odot_d, m/s.
        reference_acc_mps2: (n, 2) oddot_d, m/s^2.
        robot: parameters (r, b, l, k, tau_max).
        lookahead_m: L, m.
        motor_speed_radps: (n, 4) motor speeds, rad/s; None: k times the wheel speeds.
        torque_limit_tolerance: relative tolerance of "at the limit".
        skip_s: ignore samples before this time (transient), s.

    Returns:
        Floats by name; see the module docstring.
    """
    t = np.asarray(t_s, dtype=float)
    keep = t >= t[0] + skip_s - 1e-12 if t.size else np.zeros(0, bool)
    t = t[keep]
    pose = np.asarray(pose, float)[keep]
    vel = np.asarray(body_velocity, float)[keep]
    wheel = np.asarray(wheel_speed_radps, float)[keep]
    tau = np.asarray(motor_torque_nm, float)[keep]
    od = np.asarray(reference_pos_m, float)[keep]
    odd = np.asarray(reference_vel_mps, float)[keep]
    oddd = np.asarray(reference_acc_mps2, float)[keep]
    if motor_speed_radps is None:
        motor = wheel * robot.drive_ratio
    else:
        motor = np.asarray(motor_speed_radps, float)[keep]
    r, half_b = robot.wheel_radius_m, robot.track_m / 2
    sigma, chi = np.asarray(SIGMA), np.asarray(CHI)
    x_i = chi * robot.wheelbase_m / 2

    phi = pose[:, 2]
    oz = pose[:, :2] + lookahead_m * np.stack((np.cos(phi), np.sin(phi)), axis=1)
    err = oz - od
    speed = np.linalg.norm(odd, axis=1)
    safe = np.where(speed > 1e-9, speed, 1.0)
    tangent = odd / safe[:, None]
    normal = np.stack((-tangent[:, 1], tangent[:, 0]), axis=1)
    lateral = np.sum(err * normal, axis=1)
    along = np.sum(err * tangent, axis=1)
    heading = np.angle(np.exp(1j * (phi - np.arctan2(odd[:, 1], odd[:, 0]))))
    omega_ref = reference_yaw_rate_radps(odd, oddd)
    e_r = wheel_speed_error_mps(wheel, odd, oddd, robot)
    v_x, v_y, omega = vel[:, 0], vel[:, 1], vel[:, 2]
    slip_x = r * wheel - v_x[:, None] - sigma[None, :] * half_b * omega[:, None]
    slip_y = -(v_y[:, None] + x_i[None, :] * omega[:, None])

    n = len(t)
    dt = median(np.diff(t)) if n > 1 else 0.0
    duration = round(n * dt, 9)  # n samples one period apart, s
    tv = np.sum(np.abs(np.diff(tau, axis=0)), axis=0) if n > 1 else np.zeros(4)
    power = np.sum(tau * motor, axis=1)
    path_dist, coverage = path_metrics(oz, od)
    lim = robot.motor_torque_limit_nm * (1.0 - torque_limit_tolerance)
    at_lim = np.abs(tau) >= lim

    return {
        "duration_s": duration,
        "e_x_rms": _rms(err[:, 0]),
        "e_x_max": _max_abs(err[:, 0]),
        "e_y_rms": _rms(err[:, 1]),
        "e_y_max": _max_abs(err[:, 1]),
        "e_pos_rms": _rms(np.linalg.norm(err, axis=1)),
        "e_pos_max": _max_abs(np.linalg.norm(err, axis=1)),
        "e_r_rms": _rms(e_r),
        "e_r_max": _max_abs(e_r),
        "lateral_error_rms": _rms(lateral),
        "lateral_error_max": _max_abs(lateral),
        "along_track_error_rms": _rms(along),
        "heading_error_rms": _rms(heading),
        "heading_error_max": _max_abs(heading),
        "yaw_rate_error_rms": _rms(omega - omega_ref),
        "v_y_max": _max_abs(v_y),
        "slip_long_rms": _rms(slip_x),
        "slip_long_max": _max_abs(slip_x),
        "slip_lat_rms": _rms(slip_y),
        "slip_lat_max": _max_abs(slip_y),
        "torque_tv_per_s": float(np.mean(tv)) / duration if duration > 0 else math.nan,
        "energy_j": float(np.sum(np.maximum(tau * motor, 0.0)) * dt),
        "net_work_j": float(np.sum(power) * dt),
        "torque_limit_fraction": float(np.mean(at_lim)) if n else math.nan,
        "torque_limit_any_fraction": float(np.mean(np.any(at_lim, axis=1))) if n else math.nan,
        "path_error_rms": _rms(path_dist),
        "path_error_max": _max_abs(path_dist),
        "path_coverage": coverage,
    }


METRIC_UNITS = {
    "duration_s": "s",
    "e_x_rms": "m",
    "e_x_max": "m",
    "e_y_rms": "m",
    "e_y_max": "m",
    "e_pos_rms": "m",
    "e_pos_max": "m",
    "e_r_rms": "m/s",
    "e_r_max": "m/s",
    "lateral_error_rms": "m",
    "lateral_error_max": "m",
    "along_track_error_rms": "m",
    "heading_error_rms": "rad",
    "heading_error_max": "rad",
    "yaw_rate_error_rms": "rad/s",
    "v_y_max": "m/s",
    "slip_long_rms": "m/s",
    "slip_long_max": "m/s",
    "slip_lat_rms": "m/s",
    "slip_lat_max": "m/s",
    "torque_tv_per_s": "N m/s",
    "energy_j": "J",
    "net_work_j": "J",
    "torque_limit_fraction": "1",
    "torque_limit_any_fraction": "1",
    "path_error_rms": "m",
    "path_error_max": "m",
    "path_coverage": "1",
    "fault_detection_latency_s": "s",
    "fault_detections": "1",
}
"""Unit of each metric."""

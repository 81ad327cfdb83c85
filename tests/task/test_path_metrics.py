"""Distance to the geometric path, path coverage and detection latency (task/metrics.py)."""

import math

import numpy as np
import pytest

from ssmr_mj.task.metrics import PATH_TOLERANCE_M, event_metrics, path_metrics


def _line(n: int = 401, length: float = 2.0) -> np.ndarray:
    x = np.linspace(0.0, length, n)
    return np.stack((x, np.zeros(n)), axis=1)


def test_a_parallel_offset_is_the_distance_whatever_the_timing():
    path = _line()
    # 3 cm to the side, driven at half the speed (only the first half of the path)
    tracked = np.stack((np.linspace(0.0, 1.0, 300), np.full(300, 0.03)), axis=1)
    dist, coverage = path_metrics(tracked, path)
    assert np.allclose(dist, 0.03, atol=1e-12)
    assert coverage == pytest.approx(0.5 + PATH_TOLERANCE_M / 2.0, abs=0.01)


def test_the_distance_is_to_the_segments_not_only_the_vertices():
    path = np.array([[0.0, 0.0], [1.0, 0.0]])
    dist, _ = path_metrics(np.array([[0.5, 0.2], [-0.3, -0.4], [1.0, 0.1]]), path)
    assert dist == pytest.approx([0.2, 0.5, 0.1])


def test_an_off_path_run_covers_nothing_and_an_on_path_run_all():
    path = _line()
    assert path_metrics(path + [0.0, 2 * PATH_TOLERANCE_M], path)[1] == 0.0
    assert path_metrics(path, path)[1] == 1.0


def test_a_path_of_no_length_has_no_coverage():
    dist, coverage = path_metrics(np.zeros((3, 2)), np.zeros((5, 2)))
    assert math.isnan(coverage) and np.isnan(dist).all()


def test_latency_runs_from_the_first_fault_to_the_first_detection_after_it():
    events = [
        (0.5, "controller: encoder fault: rl jump"),  # before the fault: not its detection
        (8.0, "event: wheel_torque_loss wheel=fl"),
        (8.03, "controller: wheel fault: fl gives no torque"),
        (9.0, "controller: wheel recovered: fl"),
    ]
    m = event_metrics(events)
    assert m["fault_detection_latency_s"] == pytest.approx(0.03, abs=1e-12)
    assert m["fault_detections"] == 2
    assert math.isnan(event_metrics([(1.0, "event: push")])["fault_detection_latency_s"])


@pytest.mark.parametrize("offset_m", [0.0, 0.003, 0.04, 0.3, 5.0])
def test_the_vertex_grid_finds_the_brute_force_nearest_vertex(offset_m):
    from ssmr_mj.task.metrics import _squared_distances, _VertexGrid

    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2 * np.pi, 600)
    # a figure-eight: the crossing puts several vertices in one cell
    path = np.stack((2 * np.sin(t), np.sin(2 * t)), axis=1)
    # a grid of its own points doubles every vertex: ties must go to the lower index
    xs, ys = np.r_[path[:, 0], path[:, 0]], np.r_[path[:, 1], path[:, 1]]
    grid = _VertexGrid(xs, ys, 0.03)
    points = path[rng.integers(0, len(path), 2000)] + rng.normal(0, offset_m, (2000, 2))
    brute = np.argmin(_squared_distances(points, xs, ys), axis=1)
    assert np.array_equal(grid.nearest(points), brute)

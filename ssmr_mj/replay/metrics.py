"""A run's metrics recomputed from its log alone (``ssmr replay --metrics``)."""

from __future__ import annotations

import math
import os

from ssmr_mj.replay.data import RunData, load_run
from ssmr_mj.task.metrics import event_metrics, metrics_of_series


def metrics_from_run(run: RunData) -> dict[str, float]:
    """Returns the metrics of the logged record (``ssmr_mj.task.metrics.metrics_of_series``).

    The inputs are the bit-exact per-period channels and ``run.json``'s robot and lookahead,
    arranged exactly as ``run_closed_loop`` arranges its own arrays, so a completed run's
    result equals the metrics it printed (``==``, not approximately). The event metrics come
    from ``/events``, whose times are whole ns like ``event_metrics`` rounds them.
    """
    metrics = metrics_of_series(run.record, run.robot, run.lookahead_m)
    metrics.update(event_metrics(run.events))
    return metrics


def metrics_from_log(path: str | os.PathLike[str]) -> dict[str, float]:
    """Returns the metrics of the run logged at ``path`` (see :func:`metrics_from_run`)."""
    return metrics_from_run(load_run(path))


def same_metrics(a: dict[str, float], b: dict[str, float]) -> bool:
    """Whether two metric dicts are identical (NaN equals NaN; same keys, same bits)."""
    if a.keys() != b.keys():
        return False
    return all(
        x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
        for x, y in ((a[k], b[k]) for k in a)
    )

"""Batch -> runs: every scenario x controller x sweep point x Monte Carlo draw, resolved.

Each run is a validated ``Scenario`` with its content-hash id (``Scenario.run_id``). The order
is fixed (scenarios, then controllers, then the sweep grid in file order, then the draws), and
nothing depends on the process, so the same batch file always gives the same runs and ids.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssmr_mj.batch.spec import MAX_RUNS, BatchSpec
from ssmr_mj.errors import ConfigError
from ssmr_mj.run.registry import allowed_imports
from ssmr_mj.scenario.core import Scenario, read_toml, scenario_from_dict, set_key_path


@dataclass(frozen=True)
class RunTask:
    """One run of a batch.

    Attributes:
        run_id: content hash of the resolved scenario.
        scenario: the resolved scenario.
        labels: what distinguishes it in the table: scenario, controller, the sweep's key
            paths and the drawn values (key path -> value), and ``draw`` (its index).
    """

    run_id: str
    scenario: Scenario
    labels: dict[str, Any] = field(default_factory=dict)

    def payload(self) -> dict[str, Any]:
        """Returns what a worker needs, as plain data (cheap to pickle, for every backend).

        ``allowed_imports`` carries the ``module:Class`` paths the user allowed on the
        command line, so a worker process resolves the same controller names as the driver.
        """
        return {
            "run_id": self.run_id,
            "scenario": self.scenario.to_dict(),
            "allowed_imports": list(allowed_imports()),
        }


def monte_carlo_draw(seed: int, index: int, ranges: dict[str, tuple[float, float]]) -> dict:
    """Returns draw ``index``: key path -> value, uniform in each range (sorted key order)."""
    rng = np.random.default_rng([seed, index])
    return {key: float(rng.uniform(*ranges[key])) for key in sorted(ranges)}


def count_runs(batch: BatchSpec) -> tuple[int, str]:
    """Returns the number of runs ``batch`` expands to (before duplicates go) and how.

    Only the lengths are multiplied: nothing is built, so a huge sweep is counted at once.

    Returns:
        (count, ``"2 scenarios x 3 controllers x 40 sweep points x 5 draws"``).
    """
    scenarios = len(batch.scenarios)
    controllers = max(1, len(batch.controllers))  # none listed: each scenario's own
    points = math.prod(len(values) for values in batch.sweep.values())
    draws = 1 if batch.monte_carlo is None else batch.monte_carlo.draws
    how = (
        f"{scenarios} scenarios x {controllers} controllers x {points} sweep points x {draws} draws"
    )
    return scenarios * controllers * points * draws, how


def expand_batch(batch: BatchSpec) -> list[RunTask]:
    """Returns every run of the batch, in a fixed order, with duplicates (same id) removed.

    Raises:
        ConfigError: the batch has more than ``MAX_RUNS`` runs (counted first, before any
            is built), or a run's scenario is invalid (the message names the batch file, the
            run and the key path).
    """
    count, how = count_runs(batch)
    if count > MAX_RUNS:
        raise ConfigError(
            f"{batch.source}: {count} runs ({how}); at most {MAX_RUNS} per batch: "
            "split it into smaller batches"
        )
    keys = list(batch.sweep)
    grid = list(itertools.product(*(batch.sweep[k] for k in keys)))
    mc = batch.monte_carlo
    draws = [None] if mc is None else list(range(mc.draws))
    base_raws = [(path, read_toml(path)) for path in batch.scenarios]
    draw_values = {k: monte_carlo_draw(mc.seed, k, mc.ranges) for k in draws if mc is not None}
    tasks: list[RunTask] = []
    seen: set[str] = set()
    for path, base in base_raws:
        own = base.get("controller", {}) if isinstance(base.get("controller"), dict) else {}
        controllers = batch.controllers or (str(own.get("name", "coordinated_arc")),)
        for controller in controllers:
            for point in grid:
                for draw in draws:
                    raw = copy.deepcopy(base)
                    labels: dict[str, Any] = {"scenario": path.stem, "controller": controller}
                    where = f"run {path.stem}/{controller}"
                    try:
                        _set_controller(raw, controller, batch.gains.get(controller), own)
                        for key, value in batch.sets.items():
                            set_key_path(raw, key, copy.deepcopy(value))
                        for key, value in zip(keys, point, strict=True):
                            set_key_path(raw, key, copy.deepcopy(value))
                            labels[key] = value
                        if draw is not None:
                            labels["draw"] = draw
                            for key, value in draw_values[draw].items():
                                set_key_path(raw, key, value)
                                labels[key] = value
                    except ConfigError as error:
                        raise ConfigError(f"{batch.source}: {where}: {error}") from None
                    suffix = ", ".join(
                        f"{k}={v}" for k, v in labels.items() if k not in ("scenario", "controller")
                    )
                    source = f"{batch.source} ({where}{': ' + suffix if suffix else ''})"
                    scenario = scenario_from_dict(raw, source=source, name=path.stem)
                    run_id = scenario.run_id()
                    if run_id in seen:
                        continue
                    seen.add(run_id)
                    tasks.append(RunTask(run_id=run_id, scenario=scenario, labels=labels))
    return tasks


def _set_controller(
    raw: dict[str, Any], name: str, gains: dict[str, Any] | None, own: dict[str, Any]
) -> None:
    """Puts controller ``name`` into ``raw``.

    Its gains: the batch's for it, else the scenario's own if it is the scenario's controller,
    else the defaults.
    """
    table: dict[str, Any] = {"name": name}
    if gains is not None:
        table["gains"] = copy.deepcopy(gains)
    elif own.get("name", "coordinated_arc") == name and "gains" in own:
        table["gains"] = copy.deepcopy(own["gains"])
    raw["controller"] = table

"""Batch -> runs: every scenario x controller x sweep point x Monte Carlo draw, resolved.

Each run is a validated ``Scenario`` with its content-hash id (``Scenario.run_id``). The order
is fixed (scenarios, then controllers, then the sweep grid in file order, then the draws), and
nothing depends on the process, so the same batch file always gives the same runs and ids.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator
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


class BatchPlan:
    """Every run of a batch by its index in the full product, built one at a time.

    Index ``k`` counts scenarios, then controllers, then the sweep grid (its last key fastest),
    then the draws, the table's order. ``task(k)`` builds and validates run ``k``; ``labels(k)``
    gives its table labels without building it. Nothing per run is kept, so a batch of any size
    costs the same memory to plan (the engine keeps only the ids).

    Args:
        batch: the parsed batch file.

    Raises:
        ConfigError: more than ``MAX_RUNS`` runs (counted before anything is read), or a
            scenario file that cannot be read.
    """

    def __init__(self, batch: BatchSpec) -> None:
        count, how = count_runs(batch)
        if count > MAX_RUNS:
            raise ConfigError(
                f"{batch.source}: {count} runs ({how}); at most {MAX_RUNS} per batch: "
                "split it into smaller batches"
            )
        self.batch = batch
        self.count = count
        self._keys = list(batch.sweep)
        self._values = [batch.sweep[k] for k in self._keys]
        self._points = math.prod(len(v) for v in self._values)
        mc = batch.monte_carlo
        self._draws = 1 if mc is None else mc.draws
        self._bases = []
        for path in batch.scenarios:
            base = read_toml(path)
            own = base.get("controller", {}) if isinstance(base.get("controller"), dict) else {}
            controllers = batch.controllers or (str(own.get("name", "coordinated_arc")),)
            self._bases.append((path, base, own, controllers))
        self._per_scenario = max(1, len(batch.controllers)) * self._points * self._draws

    def _parts(self, index: int) -> tuple[int, str, tuple[Any, ...], int | None]:
        """Returns (scenario position, controller, sweep point, draw or None) of ``index``."""
        scenario, rest = divmod(index, self._per_scenario)
        controllers = self._bases[scenario][3]
        controller, rest = divmod(rest, self._points * self._draws)
        point_index, draw = divmod(rest, self._draws)
        point = []
        for values in reversed(self._values):  # the last key varies fastest
            point_index, position = divmod(point_index, len(values))
            point.append(values[position])
        return (
            scenario,
            controllers[controller],
            tuple(reversed(point)),
            None if self.batch.monte_carlo is None else draw,
        )

    def _draw(self, draw: int) -> dict[str, float]:
        mc = self.batch.monte_carlo
        assert mc is not None
        return monte_carlo_draw(mc.seed, draw, mc.ranges)

    def labels(self, index: int) -> dict[str, Any]:
        """Returns the table labels of run ``index`` (scenario, controller, sweep, draw)."""
        scenario, controller, point, draw = self._parts(index)
        labels: dict[str, Any] = {"scenario": self._bases[scenario][0].stem}
        labels["controller"] = controller
        labels.update(zip(self._keys, point, strict=True))
        if draw is not None:
            labels["draw"] = draw
            labels.update(self._draw(draw))
        return labels

    def task(self, index: int) -> RunTask:
        """Builds and validates run ``index``.

        Raises:
            ConfigError: its scenario is invalid (the message names the batch file, the run
                and the key path).
        """
        batch = self.batch
        position, controller, point, draw = self._parts(index)
        path, base, own, _ = self._bases[position]
        raw = copy.deepcopy(base)
        labels: dict[str, Any] = {"scenario": path.stem, "controller": controller}
        where = f"run {path.stem}/{controller}"
        try:
            _set_controller(raw, controller, batch.gains.get(controller), own)
            for key, value in batch.sets.items():
                set_key_path(raw, key, copy.deepcopy(value))
            for key, value in zip(self._keys, point, strict=True):
                set_key_path(raw, key, copy.deepcopy(value))
                labels[key] = value
            if draw is not None:
                labels["draw"] = draw
                for key, value in self._draw(draw).items():
                    set_key_path(raw, key, value)
                    labels[key] = value
        except ConfigError as error:
            raise ConfigError(f"{batch.source}: {where}: {error}") from None
        suffix = ", ".join(
            f"{k}={v}" for k, v in labels.items() if k not in ("scenario", "controller")
        )
        source = f"{batch.source} ({where}{': ' + suffix if suffix else ''})"
        scenario = scenario_from_dict(raw, source=source, name=path.stem)
        return RunTask(run_id=scenario.run_id(), scenario=scenario, labels=labels)

    def tasks(self) -> Iterator[tuple[int, RunTask]]:
        """Yields (index, task) of every run in table order, duplicates (same id) left out.

        Raises:
            ConfigError: a run's scenario is invalid.
        """
        seen: set[str] = set()
        for index in range(self.count):
            task = self.task(index)
            if task.run_id not in seen:
                seen.add(task.run_id)
                yield index, task


def expand_batch(batch: BatchSpec) -> list[RunTask]:
    """Returns every run of the batch, in a fixed order, with duplicates (same id) removed.

    Raises:
        ConfigError: the batch has more than ``MAX_RUNS`` runs (counted first, before any
            is built), or a run's scenario is invalid (the message names the batch file, the
            run and the key path).
    """
    return [task for _, task in BatchPlan(batch).tasks()]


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

"""The batch file: which scenarios, which controllers, and a grid of overrides.

::

    [batch]
    name = "paper"
    description = "The paper's comparison: both paths, three controllers, both plants"
    scenarios = ["s-flat", "figure8-flat"]        # library names or paths (from this file)
    controllers = ["kinematic_pid", "dynamic_arc", "coordinated_arc"]   # default: the scenario's

    [batch.set]                                   # key path = value, for every run
    "control_period_s" = 0.01

    [batch.gains.dynamic_arc]                     # gains of a controller named above
    chassis = { preset = "tuned" }

    [sweep]                                       # key path = list: every combination
    plant = ["reference", "mujoco"]
    "terrain.seed" = [0, 1, 2]

    [monte_carlo]                                 # draws of the uncertain parameters
    draws = 8
    seed = 1
    parameters = "drivetrain"                     # or a list of robot.* key paths
    [monte_carlo.ranges]                          # optional narrower ranges
    "robot.drive_damping_nms" = [0.07, 0.11]

Dotted keys may be written quoted (``"terrain.seed" = ...``) or bare (``terrain.seed = ...``,
which TOML reads as nested tables): both mean the same key path.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ssmr_mj.errors import ConfigError
from ssmr_mj.scenario.core import (
    MAX_NAME_LENGTH,
    NAME_PATTERN,
    UNCERTAIN_PARAMETERS,
    check_override_bounds,
    find_scenario_file,
    parse_toml,
)
from ssmr_mj.scenario.tomlio import check_bounds, short_repr

MAX_RUNS = 100_000
"""Largest batch ``expand_batch`` builds (a typo in a sweep should not eat the machine): the
runs are counted before any is built, and a batch above this is refused."""


@dataclass(frozen=True)
class MonteCarlo:
    """Random draws of uncertain robot parameters, uniform within their bounds.

    Attributes:
        draws: number of draws (each run of the grid is repeated once per draw).
        seed: seed of the draws; draw k uses ``numpy.random.default_rng([seed, k])``, so the
            same draws meet every scenario and controller (common random numbers).
        ranges: key path -> (low, high); within the parameter's bounds (docs/model.md §2.2).
    """

    draws: int
    seed: int
    ranges: dict[str, tuple[float, float]]


@dataclass(frozen=True)
class BatchSpec:
    """One batch file, validated.

    Attributes:
        name: batch name (default: the file's stem).
        description: one line for ``ssmr scenarios``.
        source: the batch file.
        scenarios: scenario files, resolved.
        controllers: controller names; empty: each scenario's own.
        sets: key path -> value applied to every run.
        gains: controller name -> gains table for the runs of that controller.
        sweep: key path -> values; the grid is their product, in file order.
        monte_carlo: the random draws, or None.
        text_sha256: hash of the file's text (for the manifest).
    """

    name: str
    description: str
    source: Path
    scenarios: tuple[Path, ...]
    controllers: tuple[str, ...] = ()
    sets: dict[str, Any] = field(default_factory=dict)
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    sweep: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    monte_carlo: MonteCarlo | None = None
    text_sha256: str = ""

    def spec_sha256(self) -> str:
        """Returns the hash of what the batch runs: its file and every setting over it.

        A batch changed in code (``dataclasses.replace`` with other sets, gains or sweeps, as
        ``ssmr paper`` does for its options) has another hash than its file alone, so the
        output-folder check never mixes the two.
        """
        content = {
            "file_sha256": self.text_sha256,
            "name": self.name,
            # by content: the same scenarios from another folder (a temporary copy) are the same
            "scenarios": [_file_sha256(p) for p in self.scenarios],
            "controllers": list(self.controllers),
            "sets": self.sets,
            "gains": self.gains,
            "sweep": {k: list(v) for k, v in self.sweep.items()},
            "monte_carlo": None
            if self.monte_carlo is None
            else dataclasses.asdict(self.monte_carlo),
        }
        text = json.dumps(content, sort_keys=True, default=str, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _file_sha256(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return f"unreadable: {path}"


def flatten_key_paths(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Returns ``{"a": {"b": 1}}`` as ``{"a.b": 1}`` (leaves: anything but a table)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and value:
            out.update(flatten_key_paths(value, path))
        else:
            out[path] = value
    return out


def _strings(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{where}: must be a list of strings, got {short_repr(value)}")
    return tuple(value)


def _parse(raw: dict[str, Any], source: Path) -> BatchSpec:
    unknown = sorted(set(raw) - {"batch", "sweep", "monte_carlo"})
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown table; allowed: batch, sweep, monte_carlo")
    batch = raw.get("batch")
    if not isinstance(batch, Mapping):
        raise ConfigError("batch: a batch file needs a [batch] table")
    allowed = ("name", "description", "scenarios", "controllers", "set", "gains")
    unknown = sorted(set(batch) - set(allowed))
    if unknown:
        raise ConfigError(f"batch.{unknown[0]}: unknown key; allowed: {', '.join(allowed)}")
    name = batch.get("name", source.stem)
    description = batch.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            raise ConfigError(f"batch.{key}: must be a string, got {short_repr(value)}")
    # The name is the default output folder (out/<name>): the scenario name's rule keeps it
    # one plain path part.
    check_bounds(name, {"pattern": NAME_PATTERN, "max_len": MAX_NAME_LENGTH}, "batch.name")
    check_bounds(description, {"max_len": 500}, "batch.description")
    names = _strings(batch.get("scenarios"), "batch.scenarios")
    if not names:
        raise ConfigError("batch.scenarios: needs at least one scenario")
    scenarios = []
    for index, item in enumerate(names):
        relative = source.parent / item
        try:
            scenarios.append(relative if relative.is_file() else find_scenario_file(item))
        except ConfigError as error:
            raise ConfigError(f"batch.scenarios[{index}]: {error}") from None
    controllers = _strings(batch.get("controllers", []), "batch.controllers")
    sets = batch.get("set", {})
    if not isinstance(sets, Mapping):
        raise ConfigError(f"batch.set: must be a table, got {short_repr(sets)}")
    gains = batch.get("gains", {})
    if not isinstance(gains, Mapping) or not all(isinstance(v, Mapping) for v in gains.values()):
        raise ConfigError("batch.gains: must be tables [batch.gains.<controller>]")
    for key in gains:
        if controllers and key not in controllers:
            raise ConfigError(
                f"batch.gains.{key}: not one of batch.controllers ({', '.join(controllers)})"
            )
    sweep_raw = raw.get("sweep", {})
    if not isinstance(sweep_raw, Mapping):
        raise ConfigError(f"sweep: must be a table, got {short_repr(sweep_raw)}")
    sweep = {}
    for path, values in flatten_key_paths(sweep_raw).items():
        if not isinstance(values, list) or not values:
            raise ConfigError(
                f"sweep.{path}: must be a non-empty list of values, got {short_repr(values)}"
            )
        sweep[path] = tuple(values)
    return BatchSpec(
        name=name,
        description=description,
        source=source,
        scenarios=tuple(scenarios),
        controllers=controllers,
        sets=flatten_key_paths(sets),
        gains={k: dict(v) for k, v in gains.items()},
        sweep=sweep,
        monte_carlo=_parse_monte_carlo(raw.get("monte_carlo"), sweep),
    )


def _parse_monte_carlo(raw: Any, sweep: Mapping[str, Any]) -> MonteCarlo | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise ConfigError(f"monte_carlo: must be a table, got {short_repr(raw)}")
    unknown = sorted(set(raw) - {"draws", "seed", "parameters", "ranges"})
    if unknown:
        raise ConfigError(
            f"monte_carlo.{unknown[0]}: unknown key; allowed: draws, seed, parameters, ranges"
        )
    draws = raw.get("draws", 1)
    seed = raw.get("seed", 0)
    for key, value, low in (("draws", draws, 1), ("seed", seed, 0)):
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise ConfigError(f"monte_carlo.{key}: must be an integer >= {low}, got {value!r}")
    parameters = raw.get("parameters", "drivetrain")
    if parameters == "drivetrain":
        keys = [f"robot.{name}" for name in UNCERTAIN_PARAMETERS]
    else:
        keys = list(_strings(parameters, "monte_carlo.parameters"))
    ranges_raw = raw.get("ranges", {})
    if not isinstance(ranges_raw, Mapping):
        raise ConfigError(f"monte_carlo.ranges: must be a table, got {short_repr(ranges_raw)}")
    ranges_raw = flatten_key_paths(ranges_raw)
    ranges: dict[str, tuple[float, float]] = {}
    for key in sorted(set(keys) | set(ranges_raw)):
        where = f"monte_carlo.ranges.{key}" if key in ranges_raw else f"monte_carlo.{key}"
        try:
            check_override_bounds(key, None)
        except ConfigError as error:
            raise ConfigError(f"monte_carlo: {error}") from None
        if key in sweep:
            raise ConfigError(f"{where}: also in [sweep]; a key is swept or drawn, not both")
        if key in ranges_raw:
            pair = ranges_raw[key]
            if (
                not isinstance(pair, list)
                or len(pair) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in pair)
                or not pair[0] <= pair[1]
            ):
                raise ConfigError(f"{where}: must be [low, high] with low <= high, got {pair!r}")
            low, high = float(pair[0]), float(pair[1])
            check_override_bounds(key, low)
            check_override_bounds(key, high)
        else:
            name = key.removeprefix("robot.")
            if name not in UNCERTAIN_PARAMETERS:
                raise ConfigError(
                    f"{where}: has no default range; give one in [monte_carlo.ranges]"
                )
            low, high = UNCERTAIN_PARAMETERS[name]
        ranges[key] = (low, high)
    return MonteCarlo(draws=draws, seed=seed, ranges=ranges)


def load_batch(path: str | Path) -> BatchSpec:
    """Reads and validates a batch file (a path, or a library name such as ``paper``).

    Raises:
        ConfigError: one line, ``<file>: <key path>: <what is allowed>``.
    """
    file = find_scenario_file(str(path))
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{file}: cannot read ({error})") from None
    raw = parse_toml(text, str(file))
    try:
        spec = _parse(raw, file)
    except ConfigError as error:
        raise ConfigError(f"{file}: {error}") from None
    digest = hashlib.sha256(text.encode()).hexdigest()
    return BatchSpec(**{**spec.__dict__, "text_sha256": digest})

"""Every library scenario's short run is bit-identical to the one from before the faults redesign.

``tests/data/event_baseline.json`` holds, per (scenario, plant), the run id, the metrics, the
event records and a digest of every recorded series of a 3 s run with every event moved to
t = 1 s (plus two made-up scenarios with every kind, ending inside the run). It was written by
the code before the faults redesign (commit 7709acb) with::

    .venv/bin/python tests/faults/test_event_baseline.py --write

Do not regenerate it to make this test pass: a difference is a change of behaviour.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ssmr_mj.errors import ConfigError
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import list_library, load_scenario

BASELINE = Path(__file__).parents[1] / "data" / "event_baseline.json"

# Every event kind with an end inside the run, on top of the library's one-event scenarios.
_ALL_EVENTS = (
    "events=["
    '{kind="payload_step", t_s=0.5, mass_kg=4.0},'
    '{kind="friction_change", t_s=0.7, friction_mu=0.4},'
    '{kind="push", t_s=0.9, force_n=[20.0, 40.0], torque_nm=3.0, duration_s=0.4},'
    '{kind="wheel_torque_loss", t_s=1.1, wheel="rl", factor=0.3, duration_s=0.5},'
    '{kind="torque_saturation", t_s=1.2, limit_nm=0.08, wheel="fr", duration_s=0.6},'
    '{kind="encoder_dropout", t_s=1.3, wheel="fl", mode="zero", duration_s=0.3},'
    '{kind="encoder_noise", t_s=1.5, speed_std_radps=0.3, angle_std_rad=0.01, duration_s=1.0}'
    "]"
)
_MUJOCO_EVENTS = (
    "events=["
    '{kind="payload_step", t_s=0.5, mass_kg=3.0, offset_m=[0.1, 0.05, 0.1]},'
    '{kind="belt_tooth_skip", t_s=0.8, wheel="fl", teeth=2},'
    '{kind="belt_slip", t_s=1.0, wheel="rr", stiffness_scale=0.05, duration_s=0.8},'
    '{kind="weak_damper", t_s=1.2, wheel="fr", damping_scale=0.2}'
    "]"
)
EXTRA_CASES = {
    "all-events": ["s-flat", _ALL_EVENTS],
    "mujoco-events": ["s-iso-b", _MUJOCO_EVENTS],
}


def _cases() -> list[tuple[str, str, list[str]]]:
    """Returns (case name, base scenario, --set items) of every case, without the plant."""
    cases = []
    for name, kind, _ in list_library():
        if kind != "scenario":
            continue
        events = load_scenario(name).events
        cases.append((name, name, [f"events[{i}].t_s=1" for i in range(len(events))]))
    cases += [(case, base, [sets]) for case, (base, sets) in EXTRA_CASES.items()]
    return cases


def _run(base: str, sets: list[str], plant: str) -> dict[str, Any] | None:
    try:
        scenario = load_scenario(base, ["duration_s=3", f"plant={plant}", *sets])
    except ConfigError:
        return None  # this plant cannot run this scenario
    outcome = run_scenario(scenario)
    assert outcome.result is not None, outcome.reason
    return {
        "run_id": outcome.run_id,
        "status": outcome.status,
        "metrics": dict(outcome.result.metrics),
        "events": [[t, message] for t, message in outcome.events],
        "series_sha256": _digest(outcome.result.series),
    }


def _digest(series: dict[str, np.ndarray]) -> str:
    """Returns the SHA-256 of every recorded series (bit-identical runs, not just metrics)."""
    h = hashlib.sha256()
    for name in sorted(series):
        h.update(name.encode())
        h.update(np.ascontiguousarray(series[name], dtype=float).tobytes())
    return h.hexdigest()


def _compute() -> dict[str, Any]:
    out = {}
    for case, base, sets in _cases():
        for plant in ("mujoco", "reference"):
            result = _run(base, sets, plant)
            if result is not None:
                out[f"{case}/{plant}"] = result
    return out


def _expected() -> dict[str, Any]:
    if not BASELINE.exists():  # only while --write makes it
        return {}
    return json.loads(BASELINE.read_text())["runs"]


@pytest.mark.parametrize("key", sorted(_expected()))
def test_short_run_is_unchanged(key):
    case, plant = key.split("/")
    base, sets = next((b, s) for c, b, s in _cases() if c == case)
    got = json.loads(json.dumps(_run(base, sets, plant)))  # the same float round trip
    assert got == _expected()[key]


def test_baseline_covers_every_case_and_plant_that_runs():
    keys = set(_expected())
    for case, _base, _sets in _cases():
        assert f"{case}/mujoco" in keys
    assert {k for k in keys if k.endswith("/reference")} >= {
        "s-flat/reference",
        "s-payload-step/reference",
        "s-push/reference",
        "all-events/reference",
    }


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/faults/test_event_baseline.py --write")
    doc = {
        "_comment": "written by `python tests/faults/test_event_baseline.py --write` at commit "
        "7709acb, "
        "before faults became objects; 3 s runs, events at t = 1 s; rewritten with numpy's "
        "AVX-512 loops off (ssmr_mj/__init__.py), which moved only the iso terrains' runs and "
        "the heading metrics' last bits: the same numbers on every x86-64 machine",
        "runs": _compute(),
    }
    BASELINE.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(doc['runs'])} runs to {BASELINE}")

"""Offline replay of run logs: series, metrics, figures, video and exact re-simulation.

| what | function | module |
|---|---|---|
| per-period arrays, settings, metadata | ``load_run(path) -> RunData`` | ``replay.data`` |
| metrics recomputed from the log | ``metrics_from_log(path)`` | ``replay.metrics`` |
| Figures 7-10 style plots | ``write_plots(run, out_dir)`` | ``replay.plots`` |
| offscreen video (.gif, .mp4) | ``render_video(path, out)`` | ``replay.video`` |
| bit-exact re-simulation | ``verify_run(path) -> VerifyResult`` | ``replay.verify`` |

The names are imported lazily, so ``python -m ssmr_mj.replay.video`` can set ``MUJOCO_GL``
before anything imports MuJoCo.
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = {
    "RunData": "ssmr_mj.replay.data",
    "load_run": "ssmr_mj.replay.data",
    "metrics_from_log": "ssmr_mj.replay.metrics",
    "metrics_from_run": "ssmr_mj.replay.metrics",
    "write_plots": "ssmr_mj.replay.plots",
    "render_video": "ssmr_mj.replay.video",
    "VerifyResult": "ssmr_mj.replay.verify",
    "verify_run": "ssmr_mj.replay.verify",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'ssmr_mj.replay' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)

"""The tracking task as a ``dm_env.Environment``: for agents and tools of the dm_control world.

A thin adapter over ``ssmr_mj.envs.task.TrackingTask`` (observation, action, reward and
termination are documented there). A lost path or a divergence ends the episode with discount
0; the scenario's duration ends it with discount 1. Each episode's seed is drawn from the
adapter's own generator (seeded with ``seed``, default the scenario's), so a fresh adapter
with the same seed repeats its episodes bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence

import dm_env
import numpy as np
from dm_env import specs

from ssmr_mj.envs.task import OBSERVATION_SHAPES, TrackingTask
from ssmr_mj.scenario.core import Scenario

_SEED_LIMIT = 2**63
"""Episode seeds are drawn from [0, this)."""


class TrackingEnvironment(dm_env.Environment):
    """Follow a scenario's reference path with the tracked point o_z, L ahead of the CoM."""

    def __init__(
        self,
        scenario: Scenario | str = "s-flat",
        *,
        overrides: Sequence[str] = (),
        action: str = "torque",
        residual_limit_nm: float | None = None,
        max_error_m: float = 1.0,
        seed: int | None = None,
    ) -> None:
        """Builds the task (arguments as ``TrackingTask``'s).

        Args:
            scenario: a ``Scenario``, a library name or a TOML file.
            overrides: ``key.path=value`` changes, as ``ssmr run --set``.
            action: ``"torque"`` or ``"residual"``.
            residual_limit_nm: the torque of a residual action of 1, N m (None: motor limit).
            max_error_m: the tracking error at which the path counts as lost, m.
            seed: seeds the generator of the episode seeds (None: the scenario's seed).

        Raises:
            ConfigError: a bad scenario, override or option (one line).
        """
        self.task = TrackingTask(
            scenario,
            overrides=overrides,
            action=action,
            residual_limit_nm=residual_limit_nm,
            max_error_m=max_error_m,
        )
        self._seeds = np.random.default_rng(self.task.scenario.seed if seed is None else seed)
        self._needs_reset = True

    def reset(self) -> dm_env.TimeStep:
        """Starts an episode (docs/model.md (M19): on the trajectory) and returns its first step."""
        self._needs_reset = False
        return dm_env.restart(self.task.reset(int(self._seeds.integers(_SEED_LIMIT))))

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        """Holds ``action`` (4,) in [-1, 1] for one control period."""
        if self._needs_reset:
            return self.reset()
        result = self.task.step(action)
        if result.terminated:
            self._needs_reset = True
            return dm_env.termination(result.reward, result.observation)
        if result.truncated:
            self._needs_reset = True
            return dm_env.truncation(result.reward, result.observation)
        return dm_env.transition(result.reward, result.observation)

    def observation_spec(self) -> dict[str, specs.Array]:
        """Returns the shapes of the observation dictionary (float64)."""
        return {k: specs.Array((n,), np.float64, name=k) for k, n in OBSERVATION_SHAPES.items()}

    def action_spec(self) -> specs.BoundedArray:
        """Returns four actions in [-1, 1] (fl, fr, rl, rr; their torque: ``TrackingTask``)."""
        return specs.BoundedArray((4,), np.float64, -1.0, 1.0, name="action")

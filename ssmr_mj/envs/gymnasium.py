"""The tracking task as a Gymnasium environment, registered as ``ssmr/Tracking-v0``.

A thin adapter over ``ssmr_mj.envs.task.TrackingTask`` (observation, action, reward and
termination are documented there, and in docs/envs.md). ``reset(seed=s)`` runs the episode
with seed ``s`` (the scenario's ``seed``: controller and encoder noise); ``reset()`` draws the
next seed from the environment's ``np_random``, so a seeded sequence of episodes repeats.

    import gymnasium, ssmr_mj.envs
    env = gymnasium.make("ssmr/Tracking-v0", scenario="s-encoder-noise", action="residual")
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ssmr_mj.envs.task import OBSERVATION_SHAPES, TrackingTask
from ssmr_mj.scenario.core import Scenario

_SEED_LIMIT = 2**63
"""Episode seeds drawn by ``reset()`` lie in [0, this)."""


class TrackingEnv(gymnasium.Env[dict[str, np.ndarray], np.ndarray]):
    """Follow a scenario's reference path with the tracked point o_z, L ahead of the CoM.

    | | space | unit |
    |---|---|---|
    | action | Box(-1, 1, (4,), float64): fl, fr, rl, rr | of tau_max (or the residual limit) |
    | observation | Dict of Box(-inf, inf, (n,), float64) | SI (``ssmr_mj.envs.task``) |
    | reward | -abs(o_z - o_d) per step | m |

    ``dt`` is the scenario's control period (``physics_timestep_s`` x an integer).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str = "s-flat",
        *,
        overrides: Sequence[str] = (),
        action: str = "torque",
        residual_limit_nm: float | None = None,
        max_error_m: float = 1.0,
        render_mode: str | None = None,
    ) -> None:
        """Builds the task (arguments as ``TrackingTask``'s; no render modes).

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
        self.render_mode = render_mode
        self.dt = self.task.control_period_s
        self.observation_space = spaces.Dict(
            {
                k: spaces.Box(-np.inf, np.inf, (n,), np.float64)
                for k, n in OBSERVATION_SHAPES.items()
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Starts an episode; ``info`` holds its ``seed``."""
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(_SEED_LIMIT))
        return self.task.reset(episode_seed), {"seed": episode_seed}

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Holds ``action`` for one control period."""
        result = self.task.step(action)
        return result.observation, result.reward, result.terminated, result.truncated, result.info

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
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.view import RobotView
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

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: Scenario | str = "s-flat",
        *,
        overrides: Sequence[str] = (),
        action: str = "torque",
        residual_limit_nm: float | None = None,
        max_error_m: float = 1.0,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
    ) -> None:
        """Builds the task (arguments as ``TrackingTask``'s).

        Args:
            scenario: a ``Scenario``, a library name or a TOML file.
            overrides: ``key.path=value`` changes, as ``ssmr run --set``.
            action: ``"torque"`` or ``"residual"``.
            residual_limit_nm: the torque an action of 1 adds in ``residual`` mode, N m.
            max_error_m: the tracking error at which the path counts as lost, m.
            render_mode: None, or ``"rgb_array"``: ``render()`` returns the robot now as an
                (height, width, 3) uint8 frame, the camera following the chassis
                (``ssmr_mj.robot.view``; MuJoCo plant only; needs ``MUJOCO_GL=egl`` on a
                machine without a display).
            render_size: (width, height) of the frames, px.

        Raises:
            ConfigError: a bad scenario, override or option (one line).
        """
        # the render options first: they are refused before a plant is built
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"render_mode: None or 'rgb_array', got {render_mode!r}")
        width, height = render_size
        if not (0 < width <= 4096 and 0 < height <= 4096):
            raise ConfigError(f"render_size: (width, height) in px, 1-4096, got {render_size}")
        self.task = TrackingTask(
            scenario,
            overrides=overrides,
            action=action,
            residual_limit_nm=residual_limit_nm,
            max_error_m=max_error_m,
        )
        if render_mode is not None and self.task.scenario.plant != "mujoco":
            raise ConfigError("render_mode: the reference plant has no MuJoCo model to draw")
        self.render_mode = render_mode
        self._render_size = (int(width), int(height))
        self._view: RobotView | None = None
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

    def render(self) -> np.ndarray | None:
        """Returns the robot's current frame (``rgb_array``), or None without a render mode."""
        if self.render_mode is None:
            return None
        model, data = self.task.mujoco_model_and_data()
        if self._view is None:
            self._view = RobotView(model, *self._render_size)
        self._view.update(data)
        return self._view.render()

    def close(self) -> None:
        """Frees the renderer, if one was made."""
        if self._view is not None:
            self._view.close()
            self._view = None

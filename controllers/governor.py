"""Reference governor: slows the timed reference while the allocation cannot deliver it.

With a wheel lost, skid steering keeps too little force to follow the reference at its
timing: the remaining wheel of the faulty side sits at its bound for the yaw moment alone.
The governor then runs the reference on its own clock tau, tau' = rho, and scales it:

    o_d(tau),   odot_d = rho o_d'(tau),   oddot_d = rho^2 o_d''(tau) + rho' o_d'(tau)

with rho' = -``slow_rate_1ps`` while the previous allocation clipped a force or could not
meet the yaw moment, +``recover_rate_1ps`` otherwise, and ``min_scale`` <= rho <= 1. The path
is kept; its timing is given up (docs/controllers.md, "Wheel faults"). The clock lags t by
an integral of (1 - rho), so while rho has stayed 1 the reference is the timed one bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.task.controller import Trajectory

GOVERNOR_MODES = ("on_fault", "always", "off")
"""When the governor may slow the reference: after a wheel fault is detected, always, never."""


@dataclass(frozen=True)
class GovernorSettings:
    """Settings of the reference governor.

    Attributes:
        mode: one of GOVERNOR_MODES. "on_fault" (default): only while a wheel is lost; the
            nominal allocation also clips now and then (6.6% of the nominal S path), and
            slowing there would trade the paper's timed tracking for nothing.
        slow_rate_1ps: how fast rho falls while the allocation saturates, 1/s.
        recover_rate_1ps: how fast rho returns to 1 otherwise, 1/s.
        min_scale: the lowest rho (the reference never stops).
        trusted_min_scale: the lowest rho while the controller keeps trusting its tyre model
            through a wheel fault (``FidelitySettings.fault_trust_hold``). That model's lateral
            force is S_f(a) = (2/pi) atan(k_s a): linear in the slip below 1/k_s = 11 mm/s,
            Coulomb above. The S path asks for up to 0.57 rad/s, so at rho = 0.1 the axles'
            lateral slip (l/2) rho omega_r reaches 17 mm/s and the friction moment the three
            wheels must beat is 63% of its Coulomb value; at 0.02 it is 3.4 mm/s and 19%, which
            leaves the three wheels the yaw authority to follow the turn (docs/results.md).
    """

    mode: str = "on_fault"
    slow_rate_1ps: float = 2.0
    recover_rate_1ps: float = 0.3
    min_scale: float = 0.1
    trusted_min_scale: float = 0.02

    def __post_init__(self) -> None:
        """Rejects an unknown mode, non-positive rates and a scale outside (0, 1]."""
        if self.mode not in GOVERNOR_MODES:
            allowed = ", ".join(GOVERNOR_MODES)
            raise ConfigError(f"governor.mode: one of {allowed}, got {self.mode!r}")
        if not (self.slow_rate_1ps > 0 and self.recover_rate_1ps > 0):
            raise ConfigError("governor: slow_rate_1ps and recover_rate_1ps must be > 0")
        if not 0 < self.min_scale <= 1:
            raise ConfigError(f"governor.min_scale: must be in (0, 1], got {self.min_scale}")
        if not 0 < self.trusted_min_scale <= 1:
            raise ConfigError(
                f"governor.trusted_min_scale: must be in (0, 1], got {self.trusted_min_scale}"
            )


class ReferenceGovernor:
    """The reference clock tau and scale rho.

    Attributes:
        scale: rho, dimensionless.
        scale_rate_1ps: rho' of the last step, 1/s.
        lag_s: t - tau, s.
    """

    def __init__(self, settings: GovernorSettings) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Restarts with the timed reference (rho = 1, no lag)."""
        self.scale = 1.0
        self.scale_rate_1ps = 0.0
        self.lag_s = 0.0
        self._last_t: float | None = None

    def sample(
        self,
        trajectory: Trajectory,
        t: float,
        saturated: bool,
        degraded: bool,
        min_scale: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns (o_d, odot_d, oddot_d) of the governed reference at time ``t``.

        Args:
            trajectory: the timed reference.
            t: time, s.
            saturated: the previous allocation clipped a force or missed the yaw moment.
            degraded: a wheel is lost (the "on_fault" mode slows only then).
            min_scale: the lowest rho for this step; None: the settings' ``min_scale``.
        """
        st = self.settings
        if self._last_t is not None:
            dt = t - self._last_t
            slow = saturated and (st.mode == "always" or (st.mode == "on_fault" and degraded))
            if not slow and self.scale == 1.0 and dt > 0:
                # rho stays 1 and the lag grows by (1 - 1) dt = 0: what the lines below give
                self.scale_rate_1ps = 0.0
                self._last_t = t
                return trajectory.sample(t - self.lag_s)
            floor = st.min_scale if min_scale is None else min_scale
            rate = -st.slow_rate_1ps if slow else st.recover_rate_1ps
            # a floor raised above rho (a lowered one lifted) stops the fall but does not jump
            new = min(max(self.scale + rate * dt, min(floor, self.scale)), 1.0)
            self.scale_rate_1ps = (new - self.scale) / dt if dt > 0 else 0.0
            # tau advances by the mean rho over the step; lag grows by what it misses
            self.lag_s += (1.0 - 0.5 * (self.scale + new)) * dt
            self.scale = new
        self._last_t = t
        pos, vel, acc = trajectory.sample(t - self.lag_s)
        if self.scale == 1.0 and self.scale_rate_1ps == 0.0:
            return pos, vel, acc
        rho, rate = self.scale, self.scale_rate_1ps
        return pos, rho * vel, rho * rho * acc + rate * vel

"""Baseline 2: the traditional dynamics controller (docs/model.md §8, paper Section 4.2).

The chassis ARC of docs/model.md §5 followed by the paper's direct torque allocation (41) with
its units fixed (docs/model.md (41)),

    F_xi = u_x / 4 + sigma_i u_phi / (2 b),   u_ri = r F_xi,   tau_mi = u_ri / k   (open loop)

with no lateral-friction compensation, no friction clip (only the motor limit: a demand above
f_k N spins the wheel, the weakness the paper describes) and no drive model: the wheels'
reflected inertia and the drive friction act on the chassis as disturbances, left to the
feedback and to the d_x / d_phi adaptation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import SIGMA
from ssmr_mj.task.controller import ControlContext, Controller


@dataclass(frozen=True)
class DynamicArcGains:
    """Gains of the dynamics baseline.

    Attributes:
        chassis: the chassis ARC gains (preset "tuned" unless changed).
    """

    chassis: ChassisArcGains = field(default_factory=ChassisArcGains)


class DynamicArc(Controller):
    """Chassis ARC + direct torque allocation (41), open-loop motor torques."""

    name: ClassVar[str] = "dynamic_arc"
    description: ClassVar[str] = "chassis ARC + direct torque allocation (41), open-loop torques"
    gains_type: ClassVar[type[DynamicArcGains]] = DynamicArcGains
    gains: DynamicArcGains

    def __init__(self, gains: DynamicArcGains | None = None) -> None:
        self.gains = gains if gains is not None else DynamicArcGains()
        self._ctx: ControlContext | None = None

    def reset(self, context: ControlContext) -> None:
        """Prepares for a new run; called before the first ``step``."""
        self._ctx = context
        rb = context.robot
        self.chassis = ChassisArc(
            self.gains.chassis, rb, context.lookahead_m, context.control_period_s
        )
        self._b, self._r, self._k = rb.track_m, rb.wheel_radius_m, rb.drive_ratio
        self._lim = rb.motor_torque_limit_nm
        self._force = [0.0] * 4
        self._tau = [0.0] * 4
        self._sat = [False] * 4

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns (4,) motor torques, N m (fl, fr, rl, rr) for the observation at t s."""
        if self._ctx is None:
            raise RuntimeError("DynamicArc.step before reset")
        pos, vel, acc = self._ctx.trajectory.sample(t)
        u_x, u_phi = self.chassis.step(obs.pose, obs.body_velocity, pos, vel, acc)
        lim = self._lim
        for i in range(4):
            f = 0.25 * u_x + SIGMA[i] * u_phi / (2.0 * self._b)
            tau = self._r * f / self._k
            self._force[i] = f
            self._sat[i] = abs(tau) > lim
            self._tau[i] = min(max(tau, -lim), lim)
        return np.array(self._tau)

    def internals(self) -> dict[str, float | np.ndarray]:
        """Returns estimates, sliding variables, forces and saturation of the last step."""
        ch = self.chassis
        return {
            "e_x_m": ch.error_m[0],
            "e_y_m": ch.error_m[1],
            "s_x_mps": ch.sliding_mps[0],
            "s_y_mps": ch.sliding_mps[1],
            "u_x_n": ch.force_n[0],
            "u_phi_nm": ch.force_n[1],
            "theta_hat": np.array(ch.adaptation.estimate),
            "force_ref_n": np.array(self._force),
            "wheel_saturated": np.array(self._sat, dtype=float),
        }

"""Baseline 1: kinematics controller with per-wheel PI speed loops (paper Section 4.2).

docs/model.md §8, equations (M17), (40), (M18)::

    odot_c = odot_d - K_p e - K_i int e              (feedforward odot_d is essential)
    v_xc = h^T odot_c,   omega_c = n^T odot_c / L
    thetadot_ref,i = (v_xc + sigma_i (b/2) omega_c) / r            (the paper's (40))
    u_ri = k_p (thetadot_ref,i - thetadot_i) + k_i int (...)        (anti-windup)
    tau_mi = u_ri / k

The wheel speeds come from the motor encoders divided by k (collocated with the actuator).
Equation (40) ignores the skid a turn needs, so the robot under-steers: the position integral
and the speed loops fight the tyres. That is the point of the comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import SIGMA
from ssmr_mj.task.controller import ControlContext, Controller


@dataclass(frozen=True)
class KinematicPidGains:
    """Gains of the kinematics baseline (the paper's values).

    Attributes:
        k_p_1ps: K_p (scalar times identity) on the tracked-point error, 1/s.
        k_i_1ps2: K_i on its integral, 1/s^2.
        k_d: K_d (the paper: 0; kept for completeness), dimensionless.
        wheel_k_p_nmsprad: k_p of the wheel speed loops, N m s/rad at the wheel.
        wheel_k_i_nmprad: k_i of the wheel speed loops, N m/rad at the wheel.
        encoder: "motor" (default, collocated) or "wheel".
    """

    k_p_1ps: float = 10.0
    k_i_1ps2: float = 20.0
    k_d: float = 0.0
    wheel_k_p_nmsprad: float = 5.0
    wheel_k_i_nmprad: float = 50.0
    encoder: str = "motor"

    def __post_init__(self) -> None:
        """Rejects an unknown encoder."""
        if self.encoder not in ("motor", "wheel"):
            raise ConfigError(f"gains.encoder: 'motor' or 'wheel', got {self.encoder!r}")


class KinematicPid(Controller):
    """Kinematics PID on the tracked point + wheel PI loops (the paper's kinematics baseline)."""

    name: ClassVar[str] = "kinematic_pid"
    description: ClassVar[str] = "kinematics PID on o_z, wheel speeds by (40), wheel PI loops"
    gains_type: ClassVar[type[KinematicPidGains]] = KinematicPidGains
    gains: KinematicPidGains

    def __init__(self, gains: KinematicPidGains | None = None) -> None:
        self.gains = gains if gains is not None else KinematicPidGains()
        self._ctx: ControlContext | None = None

    def reset(self, context: ControlContext) -> None:
        """Prepares for a new run; called before the first ``step``."""
        if context.lookahead_m <= 0:
            raise ConfigError(f"lookahead_m: must be > 0, got {context.lookahead_m}")
        self._ctx = context
        rb = context.robot
        self._r, self._half_b, self._k = rb.wheel_radius_m, rb.track_m / 2, rb.drive_ratio
        self._wheel_limit = rb.wheel_torque_limit_nm
        self._int_e = [0.0, 0.0]
        self._prev_e: tuple[float, float] | None = None
        self._int_w = [0.0] * 4
        self._e = (0.0, 0.0)
        self._cmd = (0.0, 0.0)
        self._wref = [0.0] * 4
        self._tau = [0.0] * 4
        self._sat = [False] * 4

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns (4,) motor torques, N m (fl, fr, rl, rr) for the observation at t s."""
        ctx, g = self._ctx, self.gains
        if ctx is None:
            raise RuntimeError("KinematicPid.step before reset")
        ts, L = ctx.control_period_s, ctx.lookahead_m
        pos, vel, _ = ctx.trajectory.sample(t)
        x, y, phi = obs.pose.tolist()
        c, s = math.cos(phi), math.sin(phi)
        ex, ey = x + L * c - float(pos[0]), y + L * s - float(pos[1])
        self._int_e[0] += ex * ts
        self._int_e[1] += ey * ts
        if self._prev_e is None or g.k_d == 0.0:
            dex = dey = 0.0
        else:
            dex, dey = (ex - self._prev_e[0]) / ts, (ey - self._prev_e[1]) / ts
        self._prev_e = (ex, ey)
        ocx = float(vel[0]) - g.k_p_1ps * ex - g.k_i_1ps2 * self._int_e[0] - g.k_d * dex
        ocy = float(vel[1]) - g.k_p_1ps * ey - g.k_i_1ps2 * self._int_e[1] - g.k_d * dey
        v_c = c * ocx + s * ocy
        w_c = (-s * ocx + c * ocy) / L
        if g.encoder == "motor":
            speed = (obs.motor_speed_radps * (1.0 / self._k)).tolist()
        else:
            speed = obs.wheel_speed_radps.tolist()
        lim, k = self._wheel_limit, self._k
        for i in range(4):
            wref = (v_c + SIGMA[i] * self._half_b * w_c) / self._r
            err = wref - speed[i]
            u = g.wheel_k_p_nmsprad * err + g.wheel_k_i_nmprad * self._int_w[i]
            # conditional integration (anti-windup): freeze while saturated outward
            sat = abs(u) >= lim
            if not sat or u * err < 0:
                self._int_w[i] += err * ts
            self._wref[i] = wref
            self._sat[i] = sat
            self._tau[i] = min(max(u, -lim), lim) / k
        self._e = (ex, ey)
        self._cmd = (v_c, w_c)
        return np.array(self._tau)

    def internals(self) -> dict[str, float | np.ndarray]:
        """Returns the last step's errors, commands, wheel references and saturation."""
        return {
            "e_x_m": self._e[0],
            "e_y_m": self._e[1],
            "v_xc_mps": self._cmd[0],
            "omega_c_radps": self._cmd[1],
            "wheel_speed_ref_radps": np.array(self._wref),
            "wheel_saturated": np.array(self._sat, dtype=float),
        }

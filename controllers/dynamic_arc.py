"""Baseline 2: the traditional dynamics controller (docs/model.md §8, paper Section 4.2).

The chassis ARC of docs/model.md §5 followed by the paper's direct torque allocation (41) with
its units fixed (docs/model.md (41)),

    F_xi = u_x / 4 + sigma_i u_phi / (2 b),   u_ri = r F_xi,   tau_mi = u_ri / k   (open loop)

with no lateral-friction compensation, no friction clip (only the motor limit: a demand above
f_k N spins the wheel, the weakness the paper describes) and no drive model: the wheels'
reflected inertia and the drive friction act on the chassis as disturbances, left to the
feedback and to the d_x / d_phi adaptation.

``DynamicArcGains.model_feedforward`` (all off by default: the paper's baseline) adds, one flag
per term, the model terms the proposed controller has, computed by the same code (a fair
baseline, docs/results.md "A fair dynamics baseline"):

- ``lateral_friction``: u_phi - M_y in place of u_phi in (41), M_y = (l/2) sum chi_i Fhat_yi
  the lateral-friction yaw moment that ``ControlAllocation`` solves for (docs/model.md (M10));
  the forces stay (41)'s equal split, unclipped;
- ``reflected_inertia``: + J_eq thetaddot_di at each wheel, thetaddot_di the chassis command's
  wheel acceleration (u_x / m + omega v_y + sigma_i (b/2) u_phi / J) / r, as the belt ARC's
  default ``accel_reference="command"``;
- ``drive_friction``: + c_eq thetadot_i + A_f (2/pi) atan(thetadot_i / w0) at the measured
  wheel speed (motor encoder / k), the drive model (10) with the robot's nominal values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ssmr_mj.controllers.allocation import AllocationSettings, ControlAllocation
from ssmr_mj.controllers.belt_arc import BeltArcGains
from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains
from ssmr_mj.controllers.tyre import TWO_OVER_PI
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot.params import SIGMA
from ssmr_mj.task.controller import ControlContext, Controller


def _static_load_allocation() -> AllocationSettings:
    # the baseline has no load sensing: M_y at m g / 4 per wheel, which keeps (41)'s equal split
    return AllocationSettings(use_measured_loads=False)


@dataclass(frozen=True)
class ModelFeedforward:
    """Model terms of the proposed controller, offered to the dynamics baseline (all off).

    Attributes:
        lateral_friction: subtract the lateral-friction yaw moment M_y from u_phi before (41).
        reflected_inertia: add J_eq thetaddot_di (the chassis command's wheel acceleration).
        drive_friction: add c_eq thetadot_i + A_f (2/pi) atan(thetadot_i / w0) (measured speed).
        allocation: settings of the allocation that evaluates M_y (static loads by default).
        shaft_speed_scale_radps: w0 of the Coulomb term, rad/s (the belt ARC's default).
    """

    lateral_friction: bool = False
    reflected_inertia: bool = False
    drive_friction: bool = False
    allocation: AllocationSettings = field(default_factory=_static_load_allocation)
    shaft_speed_scale_radps: float = BeltArcGains.shaft_speed_scale_radps

    @property
    def any(self) -> bool:
        """True if at least one term is on."""
        return self.lateral_friction or self.reflected_inertia or self.drive_friction


@dataclass(frozen=True)
class DynamicArcGains:
    """Gains of the dynamics baseline.

    Attributes:
        chassis: the chassis ARC gains (preset "tuned" unless changed).
        model_feedforward: which of the proposed controller's model terms to add (none: the
            paper's "traditional dynamics" baseline).
    """

    chassis: ChassisArcGains = field(default_factory=ChassisArcGains)
    model_feedforward: ModelFeedforward = field(default_factory=ModelFeedforward)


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
        ff = self.gains.model_feedforward
        self._ff = ff if ff.any else None
        self.allocation = (
            ControlAllocation(ff.allocation, rb, context.control_period_s)
            if ff.lateral_friction
            else None
        )
        self._half_b, self._inv_k = 0.5 * rb.track_m, 1.0 / rb.drive_ratio
        self._j_eq, self._c_eq = rb.reflected_inertia_kgm2, rb.drive_damping_nms
        self._a_f = rb.shaft_friction_nm
        self.lateral_moment_nm = 0.0
        self.drive_torque_nm = [0.0] * 4

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns (4,) motor torques, N m (fl, fr, rl, rr) for the observation at t s."""
        if self._ctx is None:
            raise RuntimeError("DynamicArc.step before reset")
        pos, vel, acc = self._ctx.trajectory.sample(t)
        u_x, u_phi = self.chassis.step(obs.pose, obs.body_velocity, pos, vel, acc)
        if self._ff is not None:
            return self._step_feedforward(obs, u_x, u_phi)
        lim = self._lim
        for i in range(4):
            f = 0.25 * u_x + SIGMA[i] * u_phi / (2.0 * self._b)
            tau = self._r * f / self._k
            self._force[i] = f
            self._sat[i] = abs(tau) > lim
            self._tau[i] = min(max(tau, -lim), lim)
        return np.array(self._tau)

    def _step_feedforward(self, obs: Observation, u_x: float, u_phi: float) -> np.ndarray:
        """Returns (4,) motor torques: (41) with the terms of ``model_feedforward``.

        A separate path, so that the plain baseline's arithmetic stays exactly the paper's.
        """
        ff = self._ff
        assert ff is not None
        v_x, v_y, omega = obs.body_velocity.tolist()
        moment = 0.0
        if self.allocation is not None:
            al = self.allocation
            al.allocate(u_x, u_phi, v_x, v_y, omega, al.loads(obs.wheel_normal_load_n))
            moment = al.lateral_moment_nm
        self.lateral_moment_nm = moment
        r, k, lim, hb = self._r, self._k, self._lim, self._half_b
        a_x = a_w = 0.0
        if ff.reflected_inertia:
            # the body acceleration the command asks for, as the belt ARC's "command" reference
            th = self.chassis.adaptation.estimate
            a_x, a_w = u_x / th[0] + omega * v_y, u_phi / th[1]
        # collocated motor encoders / k, as the belt ARC's default
        speed = (obs.motor_speed_radps * self._inv_k).tolist() if ff.drive_friction else []
        for i in range(4):
            f = 0.25 * u_x + SIGMA[i] * (u_phi - moment) / (2.0 * self._b)
            drive = 0.0
            if ff.reflected_inertia:
                drive += self._j_eq * (a_x + SIGMA[i] * hb * a_w) / r
            if ff.drive_friction:
                w = speed[i]
                drive += self._c_eq * w + self._a_f * TWO_OVER_PI * math.atan(
                    w / ff.shaft_speed_scale_radps
                )
            tau = (r * f + drive) / k
            self._force[i] = f
            self.drive_torque_nm[i] = drive
            self._sat[i] = abs(tau) > lim
            self._tau[i] = min(max(tau, -lim), lim)
        return np.array(self._tau)

    def internals(self) -> dict[str, float | np.ndarray]:
        """Returns estimates, sliding variables, forces and saturation of the last step."""
        ch = self.chassis
        out: dict[str, float | np.ndarray] = {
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
        if self._ff is not None:  # only then: the plain baseline's logs stay as they were
            out["lateral_moment_hat_nm"] = self.lateral_moment_nm
            out["drive_feedforward_nm"] = np.array(self.drive_torque_nm)
        return out

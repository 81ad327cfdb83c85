"""The proposed coordinated controller: chassis ARC + allocation + belt-drive ARC.

Per control period (docs/model.md §8): the chassis ARC (§5) gives (u_x, u_phi); the allocation (§6)
turns them into four longitudinal forces F_xi* with the lateral-friction moment compensated,
yaw priority and friction/motor bounds, and the reference slips s_x*; the belt ARC (§7)
tracks the wheel motion that produces F_xi* with r F_xi* as feedforward. The wheels' reflected
inertia is compensated at the lowest level (the J_eq thetaddot_d term of the belt ARC).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ssmr_mj.controllers.allocation import AllocationSettings, ControlAllocation
from ssmr_mj.controllers.belt_arc import BeltArc, BeltArcGains
from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains
from ssmr_mj.plants.observation import Observation
from ssmr_mj.task.controller import ControlContext, Controller


@dataclass(frozen=True)
class CoordinatedArcGains:
    """Gains of the proposed controller, one block per layer.

    Attributes:
        chassis: chassis ARC gains (preset "tuned" unless changed).
        allocation: allocation settings.
        belt: belt-drive ARC gains.
    """

    chassis: ChassisArcGains = field(default_factory=ChassisArcGains)
    allocation: AllocationSettings = field(default_factory=AllocationSettings)
    belt: BeltArcGains = field(default_factory=BeltArcGains)


class CoordinatedArc(Controller):
    """Chassis ARC, load-aware allocation with yaw priority, belt-drive ARC per wheel."""

    name: ClassVar[str] = "coordinated_arc"
    description: ClassVar[str] = "proposed: chassis ARC + force allocation + belt-drive ARC"
    gains_type: ClassVar[type[CoordinatedArcGains]] = CoordinatedArcGains
    gains: CoordinatedArcGains

    def __init__(self, gains: CoordinatedArcGains | None = None) -> None:
        self.gains = gains if gains is not None else CoordinatedArcGains()
        self._ctx: ControlContext | None = None

    def reset(self, context: ControlContext) -> None:
        """Prepares for a new run; called before the first ``step``."""
        self._ctx = context
        rb = context.robot
        g = self.gains
        self.chassis = ChassisArc(g.chassis, rb, context.lookahead_m, context.control_period_s)
        self.allocation = ControlAllocation(g.allocation, rb, context.control_period_s)
        self.belt = BeltArc(g.belt, rb, context.control_period_s)
        self._inv_k = 1.0 / rb.drive_ratio
        self._motor_encoder = g.belt.encoder == "motor"

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns (4,) motor torques, N m (fl, fr, rl, rr) for the observation at t s."""
        if self._ctx is None:
            raise RuntimeError("CoordinatedArc.step before reset")
        pos, vel, acc = self._ctx.trajectory.sample(t)
        u_x, u_phi = self.chassis.step(obs.pose, obs.body_velocity, pos, vel, acc)
        v_x, v_y, omega = obs.body_velocity.tolist()
        alloc = self.allocation
        force = alloc.allocate(u_x, u_phi, v_x, v_y, omega, alloc.loads(obs.wheel_normal_load_n))
        if self._motor_encoder:
            angle = (obs.motor_angle_rad * self._inv_k).tolist()
            speed = (obs.motor_speed_radps * self._inv_k).tolist()
        else:
            angle, speed = obs.wheel_angle_rad.tolist(), obs.wheel_speed_radps.tolist()
        tau = self.belt.step(force, alloc.slip_mps, v_x, omega, angle, speed)
        return np.array(tau)

    def internals(self) -> dict[str, float | np.ndarray]:
        """Returns estimates, sliding variables, forces, references and saturation flags."""
        ch, al, bt = self.chassis, self.allocation, self.belt
        return {
            "e_x_m": ch.error_m[0],
            "e_y_m": ch.error_m[1],
            "s_x_mps": ch.sliding_mps[0],
            "s_y_mps": ch.sliding_mps[1],
            "u_x_n": ch.force_n[0],
            "u_phi_nm": ch.force_n[1],
            "theta_hat": np.array(ch.adaptation.estimate),
            "force_ref_n": np.array(al.force_n),
            "lateral_force_hat_n": np.array(al.lateral_force_n),
            "slip_ref_mps": np.array(al.slip_mps),
            "lateral_moment_hat_nm": al.lateral_moment_nm,
            "yaw_residual_nm": al.yaw_residual_nm,
            "force_clipped": float(al.force_clipped),
            "yaw_saturated": float(al.yaw_saturated),
            "wheel_force_saturated": np.array(al.wheel_saturated, dtype=float),
            "wheel_speed_ref_radps": np.array(bt.reference_speed_radps),
            "belt_sliding_radps": np.array(bt.sliding_radps),
            "drive_theta_hat": np.array([a.estimate for a in bt.adaptation]),
            "motor_saturated": np.array(bt.saturated, dtype=float),
        }

"""The proposed coordinated controller: chassis ARC + allocation + belt-drive ARC.

Per control period (docs/model.md §8): the chassis ARC (§5) gives (u_x, u_phi); the allocation (§6)
turns them into four longitudinal forces F_xi* with the lateral-friction moment compensated,
yaw priority and friction/motor bounds, and the reference slips s_x*; the belt ARC (§7)
tracks the wheel motion that produces F_xi* with r F_xi* as feedforward. The wheels' reflected
inertia is compensated at the lowest level (the J_eq thetaddot_d term of the belt ARC).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ssmr_mj.controllers.allocation import AllocationSettings, ControlAllocation
from ssmr_mj.controllers.belt_arc import BeltArc, BeltArcGains
from ssmr_mj.controllers.chassis_arc import ChassisArc, ChassisArcGains
from ssmr_mj.controllers.governor import GovernorSettings, ReferenceGovernor
from ssmr_mj.controllers.model_trust import ModelTrustSettings, TyreModelTrust
from ssmr_mj.controllers.wheel_check import WheelCheck, WheelCheckSettings
from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.observation import Observation
from ssmr_mj.task.controller import ControlContext, Controller


@dataclass(frozen=True)
class FidelitySettings:
    """What the proposed controller adds to the chassis ARC (docs/controllers.md, "Fidelity").

    The chassis block itself stays the shared ``ChassisArcGains`` (the dynamics baseline uses
    the same presets); these settings say how this controller uses it.

    Attributes:
        tuned_feedback_nspm: (k_h, k_n) N s/m used when the chassis preset is "tuned" and
            neither gain is overridden. (400, 1200), twice the shared table: the allocation
            and belt layers deliver the force, so the chassis loop can be stiffer than the
            open-loop dynamics baseline's, and the anti-windup below keeps it robust.
            None: the preset's table. Preset "paper" always gives the paper's gains.
        disturbance_gamma: Gamma on the d_x and d_phi estimates under the preset "tuned"
            when ``chassis.gamma`` is left at its default. 1380 (30x the paper's 46):
            on MuJoCo the force the controller cannot model (contact-point slip the
            sensors do not see, the effective rolling radius) varies slowly and is rejected
            only as fast as d_x / d_phi adapt. None: ``chassis.gamma``.
        max_error_m: anti-windup, part one: the reference point is moved so that
            |o_z - o_d| <= this, m (never active on the nominal paths). None: off.
        freeze_on_saturation: anti-windup, part two: no adaptation step after a step whose
            allocation clipped a force or could not meet the yaw moment (the estimates would
            otherwise integrate an error the wheels cannot correct; low grip lost the path
            without it).
        coupling_feedforward: u_x -= m omega v_y, the term along h the reduced model folds
            into d_x (``ChassisArc.step``); it needs only measured speeds and helped on both
            plants (MuJoCo S e_x 5.8e-4 -> 5.2e-4, reference S 3.6e-4 -> 2.3e-4).
        lateral_feedforward: u_phi -= (J / L) vdot_y along n with vdot_y from the previous
            allocation's sum Fhat_yi. Fhat_yi comes from the controller's tyre model, which
            on MuJoCo's contact is wrong by more than the term (always on: S e_x 5.2e-4 ->
            4.6e-3, torque TV x5); on the reference plant, whose tyres are that model, it
            is what reaches the paper's S errors (docs/results.md). "trusted" (default): on
            as far as ``model_trust`` trusts the tyre model; True: always on, in full;
            False: off.
        model_trust: the check of the tyre model against the measured lateral acceleration
            (``controllers/model_trust.py``). Its weight w in [0, 1] moves four things from
            the sensor-noise-safe setting (w = 0, bit for bit the behaviour without the check)
            to the model-based one (w = 1): the allocation's lateral slips are taken at
            omega + w (omega_r - omega), omega_r the chassis reference yaw rate (the lateral-
            friction moment becomes a feed-forward and the tyres' own yaw damping is no longer
            cancelled through the sampled loop); the lateral feed-forward is applied times w;
            the slip-reference filter and its derivative filter have (1 - w) times their time
            constants; the allocation solves to its ``precise_*`` tolerances.
        trusted_slip_filter: False: the slip-reference filters keep their time constants
            whatever w (for the ablation).
        trusted_lateral_slip: False: the allocation's lateral slips stay at the measured
            omega whatever w (for the ablation).
        trusted_rear_weight: the allocation's rear weights are multiplied by
            1 + g (this - 1), g = clip((w - split_trust) / (1 - split_trust), 0, 1) (the front
            ones stay), while all four wheels work: each side's force moves toward the front
            wheels while the tyre model is trusted. On the reference plant 1.25 leaves the
            rear axle more of its lateral grip through the S turns, so the body does not
            slide out and snap back (torque TV 0.137 -> 0.057, below kinematics' 0.062,
            docs/results.md). With a wheel lost the split is dropped (it redistributes
            between two wheels per side). 1: the settings' weights whatever w.
        split_trust: the trust w from which the split above starts, in [0, 1). The split
            bets on the model's lateral forces, so it waits for a high trust; 0.8 is above
            the most MuJoCo's figure-eight reaches (0.77), so MuJoCo stays bit for bit.
        fault_trust_hold: a wheel found lost while the tyre model was trusted (w above
            ``split_trust`` in the period before the detector's first low reading) keeps that
            w while the wheel is lost, and the governor may slow to its ``trusted_min_scale``.
            The residual jump at the fault is the lost wheel's (its torque, hence its slip,
            is not what the model was given), which the detector has explained; the other
            three tyres are the model they were. Without it the check drops w to 0 at the
            fault and the model-based terms switch off while the body recovers (the split's
            lost-wheel costs, docs/results.md). False: the check's own w throughout.
    """

    tuned_feedback_nspm: tuple[float, float] | None = (400.0, 1200.0)
    disturbance_gamma: float | None = 1380.0
    max_error_m: float | None = 0.02
    freeze_on_saturation: bool = True
    coupling_feedforward: bool = True
    lateral_feedforward: bool | str = "trusted"
    model_trust: ModelTrustSettings = field(default_factory=ModelTrustSettings)
    trusted_slip_filter: bool = True
    trusted_lateral_slip: bool = True
    trusted_rear_weight: float = 1.25
    split_trust: float = 0.8
    fault_trust_hold: bool = True

    def __post_init__(self) -> None:
        """Rejects a lateral_feedforward that is not true, false or "trusted"."""
        if self.lateral_feedforward not in (True, False, "trusted"):
            raise ConfigError(
                "fidelity.lateral_feedforward: true, false or 'trusted', got "
                f"{self.lateral_feedforward!r}"
            )
        if not self.trusted_rear_weight > 0:
            raise ConfigError(
                f"fidelity.trusted_rear_weight: must be > 0, got {self.trusted_rear_weight}"
            )
        if not 0 <= self.split_trust < 1:
            raise ConfigError(f"fidelity.split_trust: must be in [0, 1), got {self.split_trust}")


@dataclass(frozen=True)
class CoordinatedArcGains:
    """Gains of the proposed controller, one block per layer.

    Attributes:
        chassis: chassis ARC gains (preset "tuned" unless changed).
        allocation: allocation settings.
        belt: belt-drive ARC gains.
        fidelity: how this controller uses the chassis block (its tuning, anti-windup,
            lateral feed-forward).
        wheel_check: the lost-wheel detector (torque residual) behind the re-allocation.
        governor: the reference governor that slows the reference while the allocation
            saturates (by default only once a wheel is lost).
    """

    chassis: ChassisArcGains = field(default_factory=ChassisArcGains)
    allocation: AllocationSettings = field(default_factory=AllocationSettings)
    belt: BeltArcGains = field(default_factory=BeltArcGains)
    fidelity: FidelitySettings = field(default_factory=FidelitySettings)
    wheel_check: WheelCheckSettings = field(default_factory=WheelCheckSettings)
    governor: GovernorSettings = field(default_factory=GovernorSettings)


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
        fd, ch = g.fidelity, g.chassis
        tuned = ch.preset == "tuned"
        feedback = gamma = None
        if tuned and fd.tuned_feedback_nspm is not None:
            k_h, k_n = fd.tuned_feedback_nspm
            feedback = (
                k_h if ch.k_h_nspm is None else ch.k_h_nspm,
                k_n if ch.k_n_nspm is None else ch.k_n_nspm,
            )
        if tuned and fd.disturbance_gamma is not None and ch.gamma == ChassisArcGains.gamma:
            gamma = list(ch.gamma)
            gamma[2] = gamma[4] = fd.disturbance_gamma
            gamma = tuple(gamma)
        self.chassis = ChassisArc(
            ch,
            rb,
            context.lookahead_m,
            context.control_period_s,
            feedback_nspm=feedback,
            gamma=gamma,
            max_error_m=fd.max_error_m,
        )
        self._saturated = False
        self.adaptation_frozen = False
        self.allocation = ControlAllocation(g.allocation, rb, context.control_period_s)
        self.belt = BeltArc(g.belt, rb, context.control_period_s)
        self._inv_k = 1.0 / rb.drive_ratio
        self._motor_encoder = g.belt.encoder == "motor"
        self.wheel_check = WheelCheck(g.wheel_check)
        self.model_trust = TyreModelTrust(
            fd.model_trust,
            rb.total_mass_kg,
            rb.wheelbase_m / 2,
            g.allocation.slip_speed_constant_spm,
            context.control_period_s,
        )
        self.governor = ReferenceGovernor(g.governor)
        # the trust w used in the last detect_periods steps, and the w held through a fault
        self._recent_trust: deque[float] = deque(maxlen=g.wheel_check.detect_periods)
        self._fault_trust: float | None = None
        self._degraded = False
        # the settings step reads, resolved once (frozen dataclasses: they cannot change)
        lff = fd.lateral_feedforward
        self._lff_trusted = lff == "trusted"
        self._lff_weight = 1.0 if lff is True else 0.0
        self._trust_enabled = fd.model_trust.enabled
        self._rear_split = fd.trusted_rear_weight != 1.0
        self._slip_filters = (g.belt.slip_filter_s, g.belt.accel_filter_s)

    def step(self, t: float, obs: Observation) -> np.ndarray:
        """Returns (4,) motor torques, N m (fl, fr, rl, rr) for the observation at t s."""
        if self._ctx is None:
            raise RuntimeError("CoordinatedArc.step before reset")
        alloc, fd, check = self.allocation, self.gains.fidelity, self.wheel_check
        detections = check.detections
        lost = check.update(obs.motor_torque_nm.tolist())
        degraded = True in lost
        if degraded or self._degraded:  # (all four available is what reset left)
            alloc.available = [not x for x in lost]
        self._degraded = degraded
        trust = self.model_trust.weight
        if not degraded:
            self._fault_trust = None
        elif check.detections > detections and self._fault_trust is None:
            # the w of the period before the detector's first low reading: the fault's own
            # residual has not reached it
            before = self._recent_trust[0] if self._recent_trust else 0.0
            if fd.fault_trust_hold and before > fd.split_trust:
                self._fault_trust = before
        floor = None
        if self._fault_trust is not None:
            trust = max(trust, self._fault_trust)
            floor = self.gains.governor.trusted_min_scale
        self._recent_trust.append(trust)
        pos, vel, acc = self.governor.sample(
            self._ctx.trajectory, t, self._saturated, degraded, floor
        )
        # the previous allocation's saturation: this step's cannot be known before u is made
        self.adaptation_frozen = frozen = fd.freeze_on_saturation and self._saturated
        body_velocity = obs.body_velocity
        v_x, v_y, omega = velocity = body_velocity.tolist()
        weight = trust if self._lff_trusted else self._lff_weight
        lateral = sum(alloc.lateral_force_n) if weight > 0 else None
        chassis = self.chassis
        u_x, u_phi = chassis.step(
            obs.pose,
            velocity,
            pos,
            vel,
            acc,
            adapt=not frozen,
            coupling_feedforward=fd.coupling_feedforward,
            lateral_force_n=lateral,
            lateral_weight=weight,
        )
        loads = alloc.loads(obs.wheel_normal_load_n)
        # trusted: the lateral slips at the reference yaw rate (w = 0: exactly the measured)
        omega_slip = omega
        if fd.trusted_lateral_slip:
            omega_slip = omega + trust * (chassis.reference_yaw_rate_radps - omega)
        alloc.precise = trust > 0
        weights = None  # below split_trust or a wheel lost: the settings' weights, bit for bit
        if trust > fd.split_trust and self._rear_split and not degraded:
            share = min((trust - fd.split_trust) / (1.0 - fd.split_trust), 1.0)
            scale = 1.0 + share * (fd.trusted_rear_weight - 1.0)
            w0 = self.gains.allocation.weights
            weights = (w0[0], w0[1], w0[2] * scale, w0[3] * scale)
        force = alloc.allocate(u_x, u_phi, v_x, v_y, omega_slip, loads, weights)
        if self._trust_enabled:
            predicted = self.model_trust.predicted_lateral_accel(
                alloc.slip_mps, v_y, v_x, omega, alloc.mu, loads
            )
            self.model_trust.update(v_y, predicted)
        self._saturated = alloc.force_clipped or alloc.yaw_saturated
        th = chassis.adaptation.estimate
        # the body acceleration the chassis command asks for (true dynamics, docs/model.md §3)
        body_accel = (u_x / th[0] + omega * v_y, u_phi / th[1])
        if self._motor_encoder:
            inv_k = self._inv_k  # (float64 readings: the product numpy would give)
            angle = [x * inv_k for x in obs.motor_angle_rad.tolist()]
            speed = [x * inv_k for x in obs.motor_speed_radps.tolist()]
        else:
            angle, speed = obs.wheel_angle_rad.tolist(), obs.wheel_speed_radps.tolist()
        slip_filter = accel_filter = None
        if trust > 0 and fd.trusted_slip_filter:
            slip_filter = (1.0 - trust) * self._slip_filters[0]
            accel_filter = (1.0 - trust) * self._slip_filters[1]
        tau = self.belt.step(
            force,
            alloc.slip_mps,
            v_x,
            omega,
            angle,
            speed,
            body_accel,
            lost if degraded else None,
            slip_filter,
            accel_filter,
        )
        check.commanded(tau)
        return np.array(tau)

    def notices(self) -> list[str]:
        """Returns the encoder and wheel fault detections and recoveries since the last call."""
        if self._ctx is None or not (self.belt.encoder_check.pending or self.wheel_check.pending):
            return []  # (asked every period: nothing to take most of the time)
        return self.belt.encoder_check.take_notices() + self.wheel_check.take_notices()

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
            "adaptation_frozen": float(self.adaptation_frozen),
            "error_bounded": float(ch.error_bounded),
            "yaw_saturated": float(al.yaw_saturated),
            "wheel_force_saturated": np.array(al.wheel_saturated, dtype=float),
            "wheel_speed_ref_radps": np.array(bt.reference_speed_radps),
            "belt_sliding_radps": np.array(bt.sliding_radps),
            "drive_theta_hat": np.array([a.estimate for a in bt.adaptation]),
            "motor_saturated": np.array(bt.saturated, dtype=float),
            "wheel_lost": np.array(self.wheel_check.lost, dtype=float),
            "model_trust": self.model_trust.weight,
            "model_trust_ratio": self.model_trust.ratio,
            "reference_scale": self.governor.scale,
            "reference_lag_s": self.governor.lag_s,
        }

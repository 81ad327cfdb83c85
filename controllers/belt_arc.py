"""Lower level: adaptive robust control of the belt drives (the paper's Section 3.3).

docs/model.md §7 has the derivation and the equations (M14), (33)-(39).

The paper's torque error u_ri - u_roi of (32) cannot be measured; this layer instead tracks the
wheel motion that produces the allocated force F_xi*, with r F_xi* as feedforward:

- reference slip s_x* from F_x(s_x; s_yi) = F_xi* (the allocation passes it in),
- reference wheel speed thetadot_di = (v_x + sigma_i (b/2) omega + s_x*) / r, theta_di its
  integral (started at the measured angle), thetaddot_di its derivative through a first-order
  filter (time constant ``accel_filter_s``),
- e = theta_i - theta_di, s_th = edot + c_th e,
  psi = [thetaddot_di - c_th edot, (2/pi) atan(thetadot_i / w0), thetadot_i, 1],
  vartheta = [J_eq, A_f, c_eq, D],
- k tau_mi = r F_xi* + psi^T varthetahat - k_r s_th, varthetahat <- Proj(-Gamma_r psi s_th).

With the rigid-belt wheel model J_eq thetaddot + c_eq thetadot + A_f S + D = k tau - r F_x this
gives J_eq sdot_th = -k_r s_th + psi^T varthetatilde + r (F_x* - F_x).

Encoders: ``encoder="motor"`` (default) closes the loop on the motor encoders divided by k,
collocated with the actuator; with a compliant belt a 100 Hz loop closed on the wheel encoder
excites the belt mode (docs/model.md §7). ``encoder="wheel"`` is there to show that.

Encoder faults: ``EncoderCheck`` (controllers/encoder_check.py) checks each reading; while a
wheel's reading is frozen or jumping the wheel runs on feed-forward only (the measured speed
replaced by thetadot_d, no -k_r s_th, no adaptation step), and when it is good again e and the
reference angle restart from that reading (theta_di = theta_i), so the command has no bump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ssmr_mj.controllers.adaptation import ProjectedAdaptation
from ssmr_mj.controllers.encoder_check import EncoderCheck, EncoderCheckSettings
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import SIGMA, RobotParams

try:  # the wheel loop compiled (setup.py); None: the Python loop below runs (same numbers)
    from ssmr_mj.controllers import _belt_native as native
except ImportError:  # pragma: no cover - only where no C compiler was found
    native = None

TWO_OVER_PI = 2.0 / math.pi

DRIVE_PARAMETER_NAMES = ("J_eq", "A_f", "c_eq", "D")
"""Order of vartheta: kg m^2, N m, N m s/rad, N m (all at the wheel)."""


@dataclass(frozen=True)
class BeltArcGains:
    """Gains of the belt-drive ARC (defaults of docs/model.md §7).

    Attributes:
        c_th_1ps: c_th of s_th = edot + c_th e, 1/s. 1.0 (was 5.0): the wheel-angle error
            matters only through the force it makes; a stiff angle loop turns the allocation's
            slip-reference noise into torque chatter (docs/controllers.md, "Fidelity").
        k_r_nmsprad: k_r, N m s/rad (rigid-belt stability needs k_r T_s / J_eq <= ~0.7).
            0.5 (was 4.6, the paper's K2 reused): with the command-based thetaddot_d the
            feed-forward carries the wheel, and -k_r s_th was half of the torque chatter.
        accel_filter_s: time constant of the thetaddot_d derivative filter, s (the derivative
            of the slip reference when ``accel_reference="command"``).
        slip_filter_s: time constant of a first-order low-pass on the allocation's slip
            reference s_x*, s. 0.05: MuJoCo's sliding-contact bounce makes the measured v_x
            jitter at 30-50 Hz, the inverse tyre model near the friction clip turns that into
            slip-reference jumps, and differentiated they were the torque chatter; 0.1 s
            lags too much. 0: no filter.
        accel_reference: where thetaddot_d comes from. "command" (default): the chassis
            command's body acceleration (u_x / m + omega v_y + sigma_i (b/2) u_phi / J) / r,
            passed to ``step``, plus the filtered derivative of the (filtered) slip reference;
            "measured": the filtered derivative of thetadot_d, which is made of measured
            speeds and so differentiates sensor noise and the plant's own response.
        shaft_speed_scale_radps: w0 of the Coulomb regressor atan(thetadot / w0), rad/s.
        vartheta_initial: initial [J_eq, A_f, c_eq, D]; None: the robot's nominal values.
        vartheta_min: lower bounds (the ranges of docs/model.md §2.2 reflected to the wheel).
        vartheta_max: upper bounds.
        gamma: Gamma_r diagonal (J_eq, A_f fixed; c_eq and D adapt).
        encoder: "motor" (collocated, default) or "wheel": which encoder the loop reads.
        max_angle_error_rad: anti-windup: theta_di is dragged along so that |e| never exceeds
            this, rad (while the motor saturates the reference would otherwise run away).
        encoder_check: the plausibility check of the encoder reading (frozen or jumping)
            and the feed-forward fallback; ``encoder_check.enabled = False`` switches it off.
    """

    c_th_1ps: float = 1.0
    k_r_nmsprad: float = 0.5
    accel_filter_s: float = 0.02
    slip_filter_s: float = 0.05
    accel_reference: str = "command"
    shaft_speed_scale_radps: float = 0.05
    vartheta_initial: tuple[float, float, float, float] | None = None
    vartheta_min: tuple[float, float, float, float] = (0.07, 0.02, 0.06, -1.8)
    vartheta_max: tuple[float, float, float, float] = (0.27, 0.15, 0.12, 1.8)
    gamma: tuple[float, float, float, float] = (0.0, 0.0, 0.05, 2.0)
    encoder: str = "motor"
    max_angle_error_rad: float = 1.0
    encoder_check: EncoderCheckSettings = field(default_factory=EncoderCheckSettings)

    def __post_init__(self) -> None:
        """Rejects an unknown encoder or acceleration reference and a negative filter."""
        if self.encoder not in ("motor", "wheel"):
            raise ConfigError(f"belt gains.encoder: 'motor' or 'wheel', got {self.encoder!r}")
        if self.accel_reference not in ("command", "measured"):
            raise ConfigError(
                f"belt gains.accel_reference: 'command' or 'measured', got {self.accel_reference!r}"
            )
        if not self.slip_filter_s >= 0:
            raise ConfigError(f"belt gains.slip_filter_s: must be >= 0 s, got {self.slip_filter_s}")


class BeltArc:
    """Four belt-drive ARC loops (one per wheel) on plain floats.

    Attributes:
        reference_speed_radps: thetadot_di (4,), rad/s.
        reference_angle_rad: theta_di (4,), rad.
        reference_accel_radps2: filtered thetaddot_di (4,), rad/s^2.
        sliding_radps: s_th (4,), rad/s.
        motor_torque_nm: tau_mi (4,) after the limit, N m.
        saturated: (4,) True where the motor limit cut the command.
        adaptation: one ``ProjectedAdaptation`` per wheel.
        encoder_check: the plausibility check (``bad`` per wheel, notices).
    """

    def __init__(self, gains: BeltArcGains, robot: RobotParams, control_period_s: float) -> None:
        self.gains = gains
        self.robot = robot
        self.control_period_s = float(control_period_s)
        self._r = robot.wheel_radius_m
        self._half_b = robot.track_m / 2
        self._k = robot.drive_ratio
        self._tau_max = robot.motor_torque_limit_nm
        initial = gains.vartheta_initial
        if initial is None:
            initial = (
                robot.reflected_inertia_kgm2,
                robot.shaft_friction_nm,
                robot.drive_damping_nms,
                0.0,
            )
        try:
            self.adaptation = [
                ProjectedAdaptation(initial, gains.gamma, gains.vartheta_min, gains.vartheta_max)
                for _ in range(4)
            ]
        except ValueError as error:
            raise ConfigError(f"belt gains: {error}") from None
        self.encoder_check = EncoderCheck(
            gains.encoder_check, robot.drive_ratio, self.control_period_s
        )
        # per-period constants of ``step``: sigma_i b/2, T_s / 2, the command flag and, for
        # the compiled loop, (j, T_s Gamma_j) of the adapted parameters (the product
        # ProjectedAdaptation.update forms)
        self._sigma_half_b = tuple(SIGMA[i] * self._half_b for i in range(4))
        self._half_ts = 0.5 * self.control_period_s
        self._command_accel = gains.accel_reference == "command"
        self._adapt_steps = tuple(
            (j, self.control_period_s * g)
            for j, g in enumerate(self.adaptation[0].gain)
            if g != 0.0
        )
        self._native_consts = (
            self.control_period_s,
            self._half_ts,
            self._r,
            self._k,
            gains.c_th_1ps,
            gains.k_r_nmsprad,
            gains.shaft_speed_scale_radps,
            self._tau_max,
            gains.max_angle_error_rad,
            *self._sigma_half_b,
        )
        self.reset()

    def reset(self) -> None:
        """Restores the initial estimates; the reference angle restarts at the next step."""
        for ad in self.adaptation:
            ad.reset()
        self.encoder_check.reset()
        self._started = False
        self.reference_speed_radps = [0.0] * 4
        self.reference_angle_rad = [0.0] * 4
        self.reference_accel_radps2 = [0.0] * 4
        self.sliding_radps = [0.0] * 4
        self.motor_torque_nm = [0.0] * 4
        self.saturated = [False] * 4
        self.slip_reference_mps = [0.0] * 4
        self._slip_rate = [0.0] * 4

    def step(
        self,
        force_n: list[float],
        slip_mps: list[float],
        v_x: float,
        omega: float,
        angle_rad: list[float],
        speed_radps: list[float],
        body_accel: tuple[float, float] | None = None,
        hold: list[bool] | None = None,
        slip_filter_s: float | None = None,
        accel_filter_s: float | None = None,
    ) -> list[float]:
        """Returns the motor torques tau_mi (4,), N m, for the allocated forces.

        Args:
            force_n: F_xi* (4,), N.
            slip_mps: reference slip s_x* (4,) giving F_xi*, m/s.
            v_x: body forward speed, m/s.
            omega: yaw rate, rad/s.
            angle_rad: wheel angles theta_i (4,) from the chosen encoder, rad.
            speed_radps: wheel speeds thetadot_i (4,) from the chosen encoder, rad/s.
            body_accel: (vdot_x m/s^2, omegadot rad/s^2) the chassis command asks for, used
                when ``accel_reference="command"``; None: thetaddot_d from measured speeds.
            hold: (4,) True for a wheel whose adaptation must not step (a wheel found to give
                no torque: its error says nothing about its drive parameters); None: none.
            slip_filter_s: this period's slip-reference filter time constant, s; None: the
                gains' ``slip_filter_s``.
            accel_filter_s: this period's time constant of the slip reference's derivative
                filter, s; None: the gains' ``accel_filter_s``.
        """
        gn, ts, r, k = self.gains, self.control_period_s, self._r, self._k
        c_th, k_r, w0 = gn.c_th_1ps, gn.k_r_nmsprad, gn.shaft_speed_scale_radps
        filt = ts / ((gn.accel_filter_s if accel_filter_s is None else accel_filter_s) + ts)
        slip_gain = ts / ((gn.slip_filter_s if slip_filter_s is None else slip_filter_s) + ts)
        command = self._command_accel and body_accel is not None
        if native is not None:
            # The loop below, compiled, operation for operation (the same numbers, bit for
            # bit; tests/plants/test_native_kernels.py checks it); the encoder check is
            # called back for each wheel.
            a_x, a_w = body_accel if command else (0.0, 0.0)  # type: ignore[misc]
            check = self.encoder_check
            native.step(
                force_n,
                slip_mps,
                v_x,
                omega,
                angle_rad,
                speed_radps,
                command,
                a_x,
                a_w,
                hold,
                filt,
                slip_gain,
                self._started,
                (
                    self.slip_reference_mps,
                    self._slip_rate,
                    self.reference_speed_radps,
                    self.reference_angle_rad,
                    self.reference_accel_radps2,
                ),
                (self.saturated, self.motor_torque_nm, self.sliding_radps),
                self.adaptation,
                self._adapt_steps,
                check.native_context if type(check) is EncoderCheck else check.update,
                check.resynced,
                self._native_consts,
            )
            self._started = True
            return self.motor_torque_nm
        if command:
            # the chassis command's acceleration is known from the first step on
            a_x, a_w = body_accel  # type: ignore[misc]
        slip_f, slip_rate = self.slip_reference_mps, self._slip_rate
        ref_w, ref_a, ref_acc = (
            self.reference_speed_radps,
            self.reference_angle_rad,
            self.reference_accel_radps2,
        )
        lim, max_e = self._tau_max, gn.max_angle_error_rad
        neg_lim = -lim
        check = self.encoder_check
        update, resynced = check.update, check.resynced
        saturated, torque, sliding = self.saturated, self.motor_torque_nm, self.sliding_radps
        adaptation, half_ts = self.adaptation, self._half_ts
        started = self._started
        # Each expression below is the textbook one with its constants hoisted (sigma_i b/2,
        # T_s / 2, T_s Gamma_j): the same operations in the same order, so the same numbers.
        for i, sb in enumerate(self._sigma_half_b):
            if started:
                old = slip_f[i]
                slip_f[i] = sf = old + slip_gain * (slip_mps[i] - old)
                slip_rate[i] = rate = slip_rate[i] + filt * ((sf - old) / ts - slip_rate[i])
            else:
                slip_f[i] = sf = slip_mps[i]
                slip_rate[i] = rate = 0.0
            wd = (v_x + sb * omega + sf) / r
            if command:
                ref_acc[i] = (a_x + sb * a_w + rate) / r
            angle = angle_rad[i]
            if started:
                ref_a[i] += half_ts * (wd + ref_w[i])  # trapezoidal integral of thetadot_d
                if not command:
                    ref_acc[i] += filt * ((wd - ref_w[i]) / ts - ref_acc[i])
            else:
                ref_a[i] = angle
                if not command:
                    ref_acc[i] = 0.0
            ref_w[i] = wd
            speed = speed_radps[i]
            if not update(i, angle, wd, speed):
                # Bad reading: feed-forward only, thetadot_d standing in for the measurement;
                # no feedback and no adaptation step, so nothing integrates the bad reading.
                psi = (
                    ref_acc[i],
                    TWO_OVER_PI * math.atan(wd / w0),
                    wd,
                    1.0,
                )
                est = adaptation[i].estimate
                tau = (r * force_n[i] + sum(p * q for p, q in zip(psi, est, strict=True))) / k
                saturated[i] = abs(tau) > lim
                torque[i] = min(max(tau, -lim), lim)
                sliding[i] = 0.0
                continue
            if resynced[i]:
                # Bumpless re-synchronisation: the error restarts from the first good reading.
                ref_a[i] = angle
            e = angle - ref_a[i]
            if abs(e) > max_e:
                e = math.copysign(max_e, e)
                ref_a[i] = angle - e
            ed = speed - wd
            s_th = ed + c_th * e
            psi0 = ref_acc[i] - c_th * ed
            psi1 = TWO_OVER_PI * math.atan(speed / w0)
            ad = adaptation[i]
            est = ad.estimate
            tau = (
                r * force_n[i]
                + psi0 * est[0]
                + psi1 * est[1]
                + speed * est[2]
                + 1.0 * est[3]
                - k_r * s_th
            ) / k
            saturated[i] = abs(tau) > lim
            # min(max(tau, -lim), lim) as the builtins compare (NaN passes through)
            clipped = neg_lim if neg_lim > tau else tau
            torque[i] = lim if lim < clipped else clipped
            sliding[i] = s_th
            if hold is None or not hold[i]:
                ad.update((-psi0 * s_th, -psi1 * s_th, -speed * s_th, -s_th), ts)
        self._started = True
        return self.motor_torque_nm

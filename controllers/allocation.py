"""Middle level: control allocation of the chassis force and yaw moment to four F_x.

Problem (the paper's (26)-(31), F_y not actuated; docs/model.md §6 has the derivation)::

    min sum W_i F_xi^2 / Nhat_i^2   s.t.   sum F_xi = v1 = u_x,
                                           (b/2) sum sigma_i F_xi = v2 = u_phi - M_y

with M_y = (l/2) sum chi_i Fhat_yi the lateral-friction yaw moment. All wheels sit on y = +-b/2,
so the side totals are fixed whatever the weights, F_L = v1/2 - q, F_R = v1/2 + q with
q = v2 / b, and the only freedom is the front/rear split on each side,
F_xi = p_i / (p_front + p_rear) F_side with p_i = Nhat_i^2 / W_i (exact closed form).

Fhat_yi depends on the slip that F_xi itself commands, so q solves the scalar equation

    g(q) = (b/2) sum sigma_i F_xi(q) + (l/2) sum chi_i Fhat_yi(s_x*(F_xi(q)); s_yi) - u_phi = 0

by Newton's method safeguarded with bisection on the bracket [-Q, Q], Q = (C_L + C_R) / 2
(the largest side difference the wheels can give), warm-started from the previous sample.

Saturation: |F_xi| <= Fbar_i = min(clip f_k Nhat_i, k tau_max / r). Yaw first: q is solved
first; then v1 is clipped to what both sides can still carry (C_side = sum of the side's
Fbar), and q is solved again for the clipped v1. Inside a side, a wheel over its bound passes
the excess to its partner. If even v1 = 0 cannot give u_phi, q goes to the bound nearest the
demand (the largest achievable yaw moment of that sign) and the shortfall is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ssmr_mj.controllers.tyre import inverse_slip
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import CHI, GRAVITY_MPS2, SIGMA, RobotParams

try:  # built by `pip install` when a C compiler is there (setup.py); else the Python solve
    from ssmr_mj.controllers import _allocation_native as native
except ImportError:  # pragma: no cover - a machine without a compiler
    native = None


@dataclass(frozen=True)
class AllocationSettings:
    """Settings of the control allocation.

    Attributes:
        friction_clip: Fbar_i = friction_clip f_k Nhat_i, dimensionless (docs/model.md (M12)).
            The first reading was 0.9; on MuJoCo's near-Coulomb contact the S path's turns
            need 0.83-0.95 f_k N per wheel for yaw alone, and at 0.9 the proposed controller
            diverged there (docs/results.md has the sweep), so the default is 0.95.
        tyre_friction: f_k the controller assumes; None: the robot's nominal value.
        slip_speed_constant_spm: k_s of the controller's S_f, s/m (paper: 90).
        weights: W_i (4,), dimensionless.
        compensate_lateral_friction: include M_y (True) or use the plain closed form (False).
        use_measured_loads: take Nhat_i from obs.wheel_normal_load_n (low-pass filtered)
            when all four are finite and >= 0; otherwise (or when False) Nhat_i = m g / 4.
        load_filter_s: time constant of the first-order filter on measured loads, s. A skid
            turn makes every tyre slide, and a sliding MuJoCo contact bounces (mjcf/README.md),
            so even period-mean loads jump by +-20 N; unfiltered, the load-aware split and the
            friction bounds follow that noise and destabilise the loop.
        load_floor: lowest filtered load used, as a fraction of m g / 4 (a lifted wheel keeps
            a small force bound instead of none).
        yaw_tolerance_nm: stop the q solve when |g(q)| is below this, N m.
        max_iterations: most Newton/bisection steps of the q solve.
        slip_tolerance_mps: tolerance of each inverse-slip solve, m/s.
        slip_max_iterations: most Newton steps of each inverse-slip solve.
        precise_yaw_tolerance_nm: the q solve's tolerance while ``ControlAllocation.precise``
            is set, N m. Warm-started from the previous sample, a solve that stops at its
            tolerance leaves q stuck, then jumping: below MuJoCo's measurement noise this does
            not show, but on the noise-free reference plant at 1e-2 it was a fifth of the
            proposed controller's torque variation on the figure-eight (docs/results.md).
        precise_slip_tolerance_mps: the inverse-slip tolerance while ``precise`` is set, m/s
            (the slip reference is differentiated into the wheel feed-forward).
    """

    friction_clip: float = 0.95
    tyre_friction: float | None = None
    slip_speed_constant_spm: float = 90.0
    weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    compensate_lateral_friction: bool = True
    use_measured_loads: bool = True
    load_filter_s: float = 0.2
    load_floor: float = 0.1
    yaw_tolerance_nm: float = 1e-2
    max_iterations: int = 12
    slip_tolerance_mps: float = 1e-5
    slip_max_iterations: int = 12
    precise_yaw_tolerance_nm: float = 1e-4
    precise_slip_tolerance_mps: float = 1e-7

    def __post_init__(self) -> None:
        """Rejects a clip that leaves no inverse or non-positive weights."""
        if not 0 < self.friction_clip < 1:
            raise ConfigError(
                f"allocation.friction_clip: must be in (0, 1), got {self.friction_clip}"
            )
        if len(self.weights) != 4 or min(self.weights) <= 0:
            raise ConfigError("allocation.weights: need 4 values > 0")
        if not self.load_filter_s >= 0:
            raise ConfigError(f"allocation.load_filter_s: must be >= 0 s, got {self.load_filter_s}")
        if not 0 < self.load_floor <= 1:
            raise ConfigError(f"allocation.load_floor: must be in (0, 1], got {self.load_floor}")


def closed_form_allocation(
    u_x: float, v2: float, track_m: float, loads_n: tuple[float, ...], weights: tuple[float, ...]
) -> list[float]:
    """Returns the unconstrained minimiser F_xi (4,) of sum W F^2 / N^2 under both constraints.

    Args:
        u_x: v1, total longitudinal force, N.
        v2: yaw moment from longitudinal forces (b/2) sum sigma_i F_xi, N m.
        track_m: b, m.
        loads_n: Nhat_i (4,), N.
        weights: W_i (4,).
    """
    side_l, side_r = u_x / 2 - v2 / track_m, u_x / 2 + v2 / track_m
    p = [loads_n[i] ** 2 / weights[i] for i in range(4)]
    return [
        side_l * p[0] / (p[0] + p[2]),
        side_r * p[1] / (p[1] + p[3]),
        side_l * p[2] / (p[0] + p[2]),
        side_r * p[3] / (p[1] + p[3]),
    ]


class ControlAllocation:
    """Allocates (u_x, u_phi) to four longitudinal forces with yaw priority (docs/model.md §6).

    After ``allocate`` the attributes describe the last solution:

    Attributes:
        force_n: F_xi* (4,), N.
        slip_mps: reference slip s_x* (4,) that gives F_xi* at the measured s_yi, m/s.
        lateral_force_n: Fhat_yi (4,) at that slip, N.
        bound_n: Fbar_i (4,), N.
        wheel_saturated: (4,) True where |F_xi*| reached Fbar_i.
        force_clipped: True if v1 had to be reduced to keep the yaw moment.
        yaw_saturated: True if the yaw moment itself could not be met.
        yaw_residual_nm: achieved minus demanded yaw moment, N m.
        lateral_moment_nm: M_y, N m.
        iterations: steps of the last q solve.
        precise: True: solve to the ``precise_*`` tolerances (set by the controller while it
            trusts its tyre model, ``controllers/model_trust.py``); False after ``reset``.
        available: (4,) False for a wheel the controller found lost (``WheelCheck``): its
            bound is zero, so its side's force goes to its partner (re-allocation over the
            remaining wheels). Set by the controller; all True after ``reset``.
    """

    def __init__(
        self, settings: AllocationSettings, robot: RobotParams, control_period_s: float = 0.01
    ) -> None:
        self.settings = settings
        self._load_gain = control_period_s / (settings.load_filter_s + control_period_s)
        self.robot = robot
        self.mu = robot.tyre_friction if settings.tyre_friction is None else settings.tyre_friction
        self._half_b = robot.track_m / 2
        self._half_l = robot.wheelbase_m / 2
        self._torque_bound = robot.wheel_torque_limit_nm / robot.wheel_radius_m
        self._static_load = robot.total_mass_kg * GRAVITY_MPS2 / 4
        # loads' settings, read once a period (frozen settings: the same numbers)
        self._measured_loads = settings.use_measured_loads
        self._load_floor_n = settings.load_floor * self._static_load
        self.reset()

    def reset(self) -> None:
        """Forgets the warm starts and the last solution."""
        self.force_n = [0.0] * 4
        self.slip_mps = [0.0] * 4
        self.lateral_force_n = [0.0] * 4
        self.bound_n = [0.0] * 4
        self.wheel_saturated = [False] * 4
        self.force_clipped = False
        self.yaw_saturated = False
        self.yaw_residual_nm = 0.0
        self.lateral_moment_nm = 0.0
        self.iterations = 0
        self.available = [True] * 4
        self.precise = False
        self._load_estimate: list[float] | None = None
        self._q = 0.0
        self._dfy = [0.0] * 4
        self._dfdq = [0.0] * 4

    def loads(self, measured_n: object) -> list[float]:
        """Returns Nhat_i (4,), N: filtered measured loads if usable, else m g / 4.

        Call once per control period: each call advances the load filter.
        """
        static = self._static_load
        if self._measured_loads and measured_n is not None:
            if type(measured_n) is np.ndarray and measured_n.ndim == 1:
                vals = measured_n.tolist()  # the observation's array: floats without a loop
            else:
                vals = [float(v) for v in measured_n]  # type: ignore[union-attr]
            if len(vals) == 4 and native is not None:
                # the lines below, compiled (the same numbers; None: not 4 loads >= 0)
                filtered = native.filter_loads(
                    vals,
                    self._load_estimate,
                    static,
                    self._load_gain,
                    self._load_floor_n,
                )
                if filtered is None:
                    return [static] * 4
                self._load_estimate, out = filtered
                return out
            # finite and >= 0 (NaN fails both comparisons)
            if len(vals) == 4 and all(0.0 <= v < math.inf for v in vals):
                est = self._load_estimate
                if est is None:
                    est = self._load_estimate = [static] * 4
                gain, floor = self._load_gain, self._load_floor_n
                for i in range(4):
                    est[i] += gain * (vals[i] - est[i])
                return [max(v, floor) for v in est]
        return [static] * 4

    # --- the wheel forces for a given (v1, q): side split, clip and same-side transfer ----------
    def _wheel_forces(self, v1: float, q: float, alpha: list[float], bound: list[float]) -> None:
        force, dfdq = self.force_n, self._dfdq
        for front, rear, side, sig in ((0, 2, v1 / 2 - q, -1.0), (1, 3, v1 / 2 + q, 1.0)):
            ff, fr = alpha[front] * side, alpha[rear] * side
            df, dr = sig * alpha[front], sig * alpha[rear]
            bf, br = bound[front], bound[rear]
            if abs(ff) > bf:
                fr += ff - math.copysign(bf, ff)
                ff = math.copysign(bf, ff)
                df, dr = 0.0, sig
            if abs(fr) > br:
                excess = fr - math.copysign(br, fr)
                fr = math.copysign(br, fr)
                dr = 0.0
                if abs(ff) < bf:  # rear full: give the rest back to the front
                    ff = max(-bf, min(bf, ff + excess))
                    df = sig if abs(ff) < bf else 0.0
            force[front], force[rear] = ff, fr
            dfdq[front], dfdq[rear] = df, dr

    def _yaw(self, s_y: list[float], norm: list[float]) -> tuple[float, float]:
        """Returns the yaw moment of the current forces and its derivative in q."""
        st = self.settings
        hb, hl = self._half_b, self._half_l
        force, slip, fy, dfy, dfdq = (
            self.force_n,
            self.slip_mps,
            self.lateral_force_n,
            self._dfy,
            self._dfdq,
        )
        moment = deriv = 0.0
        lat = 0.0
        for i in range(4):
            f = force[i] / norm[i]
            sx, fyn, dfyx = inverse_slip(
                f,
                s_y[i],
                st.slip_speed_constant_spm,
                slip[i],
                st.precise_slip_tolerance_mps if self.precise else st.slip_tolerance_mps,
                st.slip_max_iterations,
            )
            slip[i] = sx
            fy[i] = fyn * norm[i]
            dfy[i] = dfyx
            if st.compensate_lateral_friction:
                lat += CHI[i] * hl * fy[i]
                deriv += dfdq[i] * (SIGMA[i] * hb + CHI[i] * hl * dfyx)
            else:
                deriv += dfdq[i] * SIGMA[i] * hb
            moment += SIGMA[i] * hb * force[i]
        self.lateral_moment_nm = lat
        return moment + lat, deriv

    def _solve_q(
        self,
        v1: float,
        u_phi: float,
        q_max: float,
        alpha: list[float],
        bound: list[float],
        s_y: list[float],
        norm: list[float],
    ) -> float:
        st = self.settings
        tol = st.precise_yaw_tolerance_nm if self.precise else st.yaw_tolerance_nm
        lo, hi = -q_max, q_max
        g_lo = g_hi = None
        # warm start: the previous lateral moment is the best guess of this one
        q = min(max((u_phi - self.lateral_moment_nm) / (2 * self._half_b), lo), hi)
        best_q, best_g = q, math.inf
        for it in range(1, st.max_iterations + 1):
            self.iterations = it
            self._wheel_forces(v1, q, alpha, bound)
            yaw, deriv = self._yaw(s_y, norm)
            g = yaw - u_phi
            if abs(g) < abs(best_g):
                best_q, best_g = q, g
            if abs(g) < tol:
                return q
            if g < 0:
                lo, g_lo = q, g
            else:
                hi, g_hi = q, g
            q_new = q - g / deriv if deriv > 1e-9 else math.nan
            if not lo < q_new < hi:
                if g_lo is None and lo == -q_max and q != lo:
                    q_new = lo  # probe the end: is the demand reachable at all?
                elif g_hi is None and hi == q_max and q != hi:
                    q_new = hi
                else:
                    q_new = 0.5 * (lo + hi)
            if hi - lo < 1e-9:
                break
            q = q_new
        if best_q != q:
            self._wheel_forces(v1, best_q, alpha, bound)
            self._yaw(s_y, norm)
        return best_q

    def allocate(
        self,
        u_x: float,
        u_phi: float,
        v_x: float,
        v_y: float,
        omega: float,
        loads_n: list[float],
        weights: tuple[float, float, float, float] | None = None,
    ) -> list[float]:
        """Returns F_xi* (4,), N, for the demanded force u_x N and yaw moment u_phi N m.

        Args:
            u_x: total longitudinal force demanded, N.
            u_phi: total yaw moment demanded (lateral friction included), N m.
            v_x: body forward speed, m/s (kept for symmetry; slips use v_y and omega).
            v_y: body lateral speed, m/s.
            omega: yaw rate, rad/s.
            loads_n: Nhat_i (4,), N.
            weights: W_i (4,) for this sample (the controller's trusted split); None: the
                settings' ``weights``.
        """
        del v_x  # the lateral slip does not depend on it
        st = self.settings
        if weights is None:
            weights = st.weights
        if native is not None:
            # This method with _solve_q, _wheel_forces, _yaw and inverse_slip compiled,
            # operation for operation: the same numbers, bit for bit, about 3x faster (the
            # Python code runs where it could not be built; tests/plants/test_native_kernels.py
            # checks the two agree).
            (
                self.bound_n,
                self._q,
                self.force_clipped,
                self.yaw_residual_nm,
                self.yaw_saturated,
                self.wheel_saturated,
                self.lateral_moment_nm,
                iterations,
            ) = native.allocate(
                u_x,
                u_phi,
                v_y,
                omega,
                loads_n,
                weights,
                self.available,
                self.force_n,
                self.slip_mps,
                self.lateral_force_n,
                self._dfy,
                self._dfdq,
                self.lateral_moment_nm,
                self.mu,
                st.friction_clip,
                self._torque_bound,
                self._half_b,
                self._half_l,
                st.slip_speed_constant_spm,
                st.precise_slip_tolerance_mps if self.precise else st.slip_tolerance_mps,
                st.slip_max_iterations,
                st.compensate_lateral_friction,
                st.precise_yaw_tolerance_nm if self.precise else st.yaw_tolerance_nm,
                st.yaw_tolerance_nm,  # the yaw_saturated test's, precise or not
                st.max_iterations,
            )
            if iterations:
                self.iterations = iterations
            return self.force_n
        p = [loads_n[i] ** 2 / weights[i] for i in range(4)]
        alpha = [
            p[0] / (p[0] + p[2]),
            p[1] / (p[1] + p[3]),
            p[2] / (p[0] + p[2]),
            p[3] / (p[1] + p[3]),
        ]
        norm = [self.mu * loads_n[i] for i in range(4)]
        avail = self.available
        bound = [
            min(st.friction_clip * norm[i], self._torque_bound) if avail[i] else 0.0
            for i in range(4)
        ]
        self.bound_n = bound
        s_y = [-(v_y + CHI[i] * self._half_l * omega) for i in range(4)]
        cap_l, cap_r = bound[0] + bound[2], bound[1] + bound[3]
        q_max = 0.5 * (cap_l + cap_r)

        v1 = u_x
        q = self._solve_q(v1, u_phi, q_max, alpha, bound, s_y, norm)
        half_lo, half_hi = max(q - cap_l, -q - cap_r), min(q + cap_l, cap_r - q)
        self.force_clipped = not half_lo - 1e-9 <= v1 / 2 <= half_hi + 1e-9
        if self.force_clipped:
            # Yaw priority: the q found with an infeasible v1 comes from saturated sides and
            # means little, so take the q of the yaw moment alone, then give v1 whatever both
            # sides can still carry at that q, and solve q again for that v1.
            q = self._solve_q(0.0, u_phi, q_max, alpha, bound, s_y, norm)
            half_lo, half_hi = max(q - cap_l, -q - cap_r), min(q + cap_l, cap_r - q)
            half = (
                min(max(v1 / 2, half_lo), half_hi)
                if half_lo <= half_hi
                else 0.5 * (half_lo + half_hi)
            )
            v1 = 2 * half
            q = self._solve_q(v1, u_phi, q_max, alpha, bound, s_y, norm)
        self._q = q
        yaw = sum(SIGMA[i] * self._half_b * self.force_n[i] for i in range(4))
        self.yaw_residual_nm = yaw + self.lateral_moment_nm - u_phi
        self.yaw_saturated = abs(self.yaw_residual_nm) > max(10 * st.yaw_tolerance_nm, 1e-6)
        self.wheel_saturated = [
            avail[i] and abs(self.force_n[i]) >= bound[i] * (1 - 1e-9) for i in range(4)
        ]
        return self.force_n

"""Upper level: adaptive robust control (ARC) of the chassis (the paper's Section 3.1).

docs/model.md §5 has the derivation; the equations below are its (7), (12)-(14), (16), (19).

The tracked point o_z = [x + L cos phi, y + L sin phi] obeys, with v_y moved into the
disturbance, the reduced model

    Mbar oddot_z + Cbar odot_z = F_z + d_x h + (d_phi / L) n,   F_z = u_x h + (u_phi / L) n
    Mbar = m h h^T + (J / L^2) n n^T,   Cbar = omega (m h n^T - (J / L^2) n h^T)

(Mbardot - 2 Cbar is skew). With e = o_z - o_d, s = edot + Lambda e, odot_r = odot_d - Lambda e
and oddot_r = oddot_d - Lambda edot it reads Mbar sdot + Cbar s = F_z - Y theta, where

    Y theta = Mbar oddot_r + Cbar odot_r - d_x h - (d_phi / L) n + (M_r tanh(omega / w_s) / L) n

with theta = [m, J, d_x, d_y, d_phi, M_r] (d_y has a zero column; M_r, the lateral-friction
yaw moment, is optional and off by default). Control and adaptation:

    F_z = Y thetahat - K_s s,   K_s = k_h h h^T + k_n n n^T
    thetahat <- clip(thetahat - T_s Gamma Y^T s, theta_min, theta_max)

The wheels' reflected inertia (4 J_eq / r^2 ~ 30 kg) is not in this model: the proposed
controller's belt ARC compensates it (its J_eq thetaddot_d term); the dynamics baseline leaves it
to the feedback and to the d_x / d_phi adaptation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ssmr_mj.controllers.adaptation import ProjectedAdaptation
from ssmr_mj.controllers.presets import preset_values, register_presets
from ssmr_mj.errors import ConfigError
from ssmr_mj.robot.params import RobotParams

try:  # the step compiled (controllers/_belt_native.c), where it could be built
    from ssmr_mj.controllers import _belt_native as native
except ImportError:  # pragma: no cover - no compiler at install time: the Python step runs
    native = None

PAPER_GAIN = 4.6
"""The paper's K2 = 4.6 (Section 4.2): N s/m on h, N s/m / L^2 on n (docs/model.md §5.3)."""

PRESETS: dict[str, dict[str, float]] = {
    # k_h_nspm: k_h, N s/m; along n either k_n_nspm (k_n, N s/m) or k_n_l2_nsm (k_n L^2, N s m:
    # k_n = k_n_l2_nsm / L^2, the paper's gain scaled with the look-ahead)
    "paper": {"k_h_nspm": PAPER_GAIN, "k_n_l2_nsm": PAPER_GAIN},
    "tuned": {"k_h_nspm": 200.0, "k_n_nspm": 600.0},
}
"""Feedback gain presets (docs/model.md §5.3), registered for ``ChassisArcGains.preset``."""

PRESET_KEYS = ({"k_h_nspm", "k_n_nspm"}, {"k_h_nspm", "k_n_l2_nsm"})
"""The parameter sets a chassis preset may give (k_n as such or times L^2)."""

PARAMETER_NAMES = ("m", "J", "d_x", "d_y", "d_phi", "M_r")
"""Order of theta: kg, kg m^2, N, N, N m, N m."""


@dataclass(frozen=True)
class ChassisArcGains:
    """Gains of the chassis ARC (defaults of docs/model.md §5.3).

    Attributes:
        preset: a preset of PRESETS: "paper" (k_h = 4.6, k_n = 4.6 / L^2: weak) or "tuned"
            (200, 600 N s/m).
        k_h_nspm: overrides the preset's gain along the heading h, N s/m.
        k_n_nspm: overrides the preset's gain along the normal n, N s/m.
        lambda_1ps: Lambda (scalar times identity), 1/s.
        theta_initial: thetahat(0) (6,) in PARAMETER_NAMES order; None: the robot's nominal
            m and J, zeros elsewhere ([18, 2.12, 0, 0, 0], docs/model.md §5.3).
        theta_min: lower bounds (6,).
        theta_max: upper bounds (6,).
        gamma: adaptation rates Gamma diagonal (6,); the paper's diag(0, 0, 46, 0, 46).
        yaw_friction_speed_scale_radps: w_s of the M_r column tanh(omega / w_s), rad/s.
    """

    preset: str = "tuned"
    k_h_nspm: float | None = None
    k_n_nspm: float | None = None
    lambda_1ps: float = 5.0
    theta_initial: tuple[float, ...] | None = None
    theta_min: tuple[float, ...] = (10.0, 1.8, -50.0, -50.0, -50.0, 0.0)
    theta_max: tuple[float, ...] = (30.0, 4.2, 50.0, 50.0, 50.0, 60.0)
    gamma: tuple[float, ...] = (0.0, 0.0, 46.0, 0.0, 46.0, 0.0)
    yaw_friction_speed_scale_radps: float = 0.05

    def __post_init__(self) -> None:
        """Rejects an unknown preset and vectors of the wrong length."""
        preset_values(ChassisArcGains, self.preset)
        for name in ("theta_min", "theta_max", "gamma"):
            if len(getattr(self, name)) != len(PARAMETER_NAMES):
                raise ConfigError(f"chassis gains.{name}: need {len(PARAMETER_NAMES)} values")
        if self.theta_initial is not None and len(self.theta_initial) != len(PARAMETER_NAMES):
            raise ConfigError(f"chassis gains.theta_initial: need {len(PARAMETER_NAMES)} values")

    def feedback_gains(self, lookahead_m: float) -> tuple[float, float]:
        """Returns (k_h, k_n), N s/m: the registered preset's, then the overrides.

        This is the one place a chassis preset's table becomes gains.
        """
        table = preset_values(ChassisArcGains, self.preset)
        k_h = table["k_h_nspm"]
        k_n = table["k_n_nspm"] if "k_n_nspm" in table else table["k_n_l2_nsm"] / lookahead_m**2
        return (
            k_h if self.k_h_nspm is None else self.k_h_nspm,
            k_n if self.k_n_nspm is None else self.k_n_nspm,
        )


register_presets(ChassisArcGains, PRESETS, "chassis")


def regressor(
    yaw_rad: float,
    omega_radps: float,
    odot_r: np.ndarray,
    oddot_r: np.ndarray,
    lookahead_m: float,
    yaw_friction_speed_scale_radps: float = 0.05,
) -> np.ndarray:
    """Returns the chassis regressor Y (2 x 6) of docs/model.md (14) (for tests and analysis).

    Args:
        yaw_rad: phi, rad.
        omega_radps: yaw rate, rad/s.
        odot_r: (2,) reference velocity odot_d - Lambda e, m/s.
        oddot_r: (2,) reference acceleration oddot_d - Lambda edot, m/s^2.
        lookahead_m: L, m.
        yaw_friction_speed_scale_radps: w_s of the M_r column, rad/s.
    """
    h = np.array((math.cos(yaw_rad), math.sin(yaw_rad)))
    n = np.array((-h[1], h[0]))
    w, L = omega_radps, lookahead_m
    cols = (
        h * (h @ oddot_r + w * (n @ odot_r)),
        n * (n @ oddot_r - w * (h @ odot_r)) / L**2,
        -h,
        np.zeros(2),
        -n / L,
        n * math.tanh(w / yaw_friction_speed_scale_radps) / L,
    )
    return np.stack(cols, axis=1)


def _floats(values: object) -> list[float]:
    """Returns the values of an array as floats: one ``tolist`` (numpy's own conversion)."""
    if type(values) is np.ndarray:
        return values.tolist()
    return [float(v) for v in values]  # type: ignore[attr-defined]


class ChassisArc:
    """The chassis ARC law on plain floats (one ``step`` costs a few microseconds).

    Attributes:
        error_m: (e_x, e_y) of the last step, m.
        sliding_mps: (s_x, s_y) of the last step, m/s.
        force_n: (u_x N, u_phi N m) of the last step.
        adaptation: the projected adaptation of theta (estimate in PARAMETER_NAMES order).
    """

    def __init__(
        self,
        gains: ChassisArcGains,
        robot: RobotParams,
        lookahead_m: float,
        control_period_s: float,
        *,
        feedback_nspm: tuple[float, float] | None = None,
        gamma: tuple[float, ...] | None = None,
        max_error_m: float | None = None,
    ) -> None:
        """Builds the law from its gains.

        Args:
            gains: the chassis gains block.
            robot: the robot (nominal m and J for thetahat(0)).
            lookahead_m: L, m.
            control_period_s: T_s, s.
            feedback_nspm: (k_h, k_n) N s/m replacing ``gains.feedback_gains`` (a controller
                with its own tuning); None: the gains block's.
            gamma: Gamma diagonal (6,) replacing ``gains.gamma``; None: the block's.
            max_error_m: anti-windup bound on |o_z - o_d|, m: beyond it the reference point
                is moved towards o_z, so a long saturation (low grip, a push) cannot store a
                large error that is released as a lunge afterwards; None: no bound.
        """
        if lookahead_m <= 0:
            raise ConfigError(f"lookahead_m: must be > 0 (det T2 = L), got {lookahead_m}")
        self.gains = gains
        self.lookahead_m = float(lookahead_m)
        self.control_period_s = float(control_period_s)
        self.k_h, self.k_n = (
            gains.feedback_gains(lookahead_m) if feedback_nspm is None else feedback_nspm
        )
        if max_error_m is not None and not max_error_m > 0:
            raise ConfigError(f"chassis max_error_m: must be > 0 m, got {max_error_m}")
        self.max_error_m = max_error_m
        self.error_bounded = False
        initial = gains.theta_initial
        if initial is None:
            initial = (robot.total_mass_kg, robot.yaw_inertia_kgm2, 0.0, 0.0, 0.0, 0.0)
        try:
            self.adaptation = ProjectedAdaptation(
                initial, gains.gamma if gamma is None else gamma, gains.theta_min, gains.theta_max
            )
        except ValueError as error:
            raise ConfigError(f"chassis gains: {error}") from None
        self.error_m = (0.0, 0.0)
        self.sliding_mps = (0.0, 0.0)
        self.force_n = (0.0, 0.0)
        self.reference_yaw_rate_radps = 0.0
        # the compiled step's constants (floats: what Python's mixed arithmetic makes of them)
        self._native_consts = (
            self.lookahead_m,
            float(gains.lambda_1ps),
            float(self.k_h),
            float(self.k_n),
            None if max_error_m is None else float(max_error_m),
            float(gains.yaw_friction_speed_scale_radps),
            self.control_period_s,
        )

    def reset(self) -> None:
        """Restores the initial estimates."""
        self.adaptation.reset()
        self.error_m = (0.0, 0.0)
        self.sliding_mps = (0.0, 0.0)
        self.force_n = (0.0, 0.0)
        self.reference_yaw_rate_radps = 0.0
        self.error_bounded = False

    def step(
        self,
        pose: np.ndarray,
        body_velocity: np.ndarray,
        ref_pos: np.ndarray,
        ref_vel: np.ndarray,
        ref_acc: np.ndarray,
        *,
        adapt: bool = True,
        coupling_feedforward: bool = False,
        lateral_force_n: float | None = None,
        lateral_weight: float = 1.0,
    ) -> tuple[float, float]:
        """Computes the chassis force and yaw moment for one control period.

        Args:
            pose: (3,) x m, y m, phi rad.
            body_velocity: (3,) v_x m/s, v_y m/s, omega rad/s (a list is taken as floats).
            ref_pos: (2,) o_d, m.
            ref_vel: (2,) odot_d, m/s.
            ref_acc: (2,) oddot_d, m/s^2.
            adapt: update thetahat after computing the control.
            coupling_feedforward: the reduced model moves v_y into the disturbance, which
                leaves out m omega v_y along h (m vdot_x = u_x + m omega v_y); True: u_x -=
                m omega v_y (measured v_y, omega; docs/controllers.md "Fidelity").
            lateral_force_n: the total lateral tyre force sum Fhat_yi, N, for the lateral-
                dynamics feed-forward along n: the reduced model reads J omegadot + (J / L)
                vdot_y = u_phi, so u_phi -= (J / L) vdot_y with vdot_y = sum Fhat_yi / m -
                omega v_x; None: none (the paper's law).
            lateral_weight: the share of that feed-forward applied (the tyre-model trust of
                ``controllers/model_trust.py``; 1: all of it).

        Returns:
            (u_x N, u_phi N m): total longitudinal force and total yaw moment to apply.
        """
        nd = np.ndarray  # (one tolist an array, inline: a call less each)
        q = pose.tolist() if type(pose) is nd else _floats(pose)
        v = body_velocity if type(body_velocity) is list else _floats(body_velocity)
        rp = ref_pos.tolist() if type(ref_pos) is nd else _floats(ref_pos)
        rv = ref_vel.tolist() if type(ref_vel) is nd else _floats(ref_vel)
        ra = ref_acc.tolist() if type(ref_acc) is nd else _floats(ref_acc)
        if native is not None:
            # the lines of _step, compiled (the same numbers, bit for bit:
            # tests/plants/test_native_kernels.py); None: the case is _step's
            out = native.chassis_step(
                q,
                v,
                rp,
                rv,
                ra,
                self._native_consts,
                self.adaptation,
                adapt,
                coupling_feedforward,
                lateral_force_n,
                lateral_weight,
            )
            if out is not None:
                self.error_m, self.sliding_mps, force, self.reference_yaw_rate_radps = out
                self.error_bounded = False
                self.force_n = force
                return force
        return self._step(
            q, v, rp, rv, ra, adapt, coupling_feedforward, lateral_force_n, lateral_weight
        )

    def _step(
        self,
        q: list[float],
        v: list[float],
        rp: list[float],
        rv: list[float],
        ra: list[float],
        adapt: bool,
        coupling_feedforward: bool,
        lateral_force_n: float | None,
        lateral_weight: float,
    ) -> tuple[float, float]:
        """The step on its inputs as floats, in Python.

        The error bound's case and the non-finite ones, and all steps where no kernel was
        built; q, v, rp, rv, ra: pose, velocity, reference position, velocity, acceleration.
        """
        L, lam = self.lookahead_m, self.gains.lambda_1ps
        x, y, phi = q
        vx, vy, w = v
        ref_x, ref_y = rp
        ref_vx, ref_vy = rv
        ref_ax, ref_ay = ra
        c, s = math.cos(phi), math.sin(phi)
        # measured o_z and odot_z (v_y included: it is what the sensors see)
        ozx, ozy = x + L * c, y + L * s
        xd, yd = vx * c - vy * s, vx * s + vy * c
        ozdx, ozdy = xd - L * w * s, yd + L * w * c
        ex, ey = ozx - ref_x, ozy - ref_y
        bound = self.max_error_m
        self.error_bounded = bound is not None and ex * ex + ey * ey > bound * bound
        if self.error_bounded:
            scale = bound / math.hypot(ex, ey)  # type: ignore[operator]
            ex, ey = ex * scale, ey * scale
        edx, edy = ozdx - ref_vx, ozdy - ref_vy
        sx, sy = edx + lam * ex, edy + lam * ey
        rvx, rvy = ref_vx - lam * ex, ref_vy - lam * ey
        rax, ray = ref_ax - lam * edx, ref_ay - lam * edy
        hr1, nr1 = c * rvx + s * rvy, -s * rvx + c * rvy
        hr2, nr2 = c * rax + s * ray, -s * rax + c * ray
        hs, ns = c * sx + s * sy, -s * sx + c * sy
        th = self.adaptation.estimate
        y_m = hr2 + w * nr1  # h-component of the m column
        y_j = (nr2 - w * hr1) / (L * L)  # n-component of the J column
        y_mr = math.tanh(w / self.gains.yaw_friction_speed_scale_radps) / L
        # u_x = h^T F_z, u_phi = L n^T F_z with F_z = Y thetahat - K_s s
        u_x = th[0] * y_m - th[2] - self.k_h * hs
        u_phi = L * (th[1] * y_j - th[4] / L + th[5] * y_mr - self.k_n * ns)
        if coupling_feedforward:
            u_x -= th[0] * w * vy
        if lateral_force_n is not None:
            u_phi -= lateral_weight * (th[1] / L) * (lateral_force_n / th[0] - w * vx)
        if adapt:
            # eta = -Y^T s
            eta = (-y_m * hs, -y_j * ns, hs, 0.0, ns / L, -y_mr * ns)
            self.adaptation.update(eta, self.control_period_s)
        self.error_m = (ex, ey)
        self.sliding_mps = (sx, sy)
        self.force_n = (u_x, u_phi)
        # the yaw rate at which o_z would move along n as odot_r asks: n^T odot_z = v_y + L omega
        self.reference_yaw_rate_radps = (nr1 - vy) / L
        return u_x, u_phi

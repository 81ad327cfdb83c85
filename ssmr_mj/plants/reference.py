"""The reference plant: the paper's planar model (6)-(11), as corrected in docs/model.md §4.

State (SI): CoM position x, y (m) and yaw phi (rad) in the world; body-frame v_x, v_y (m/s) and
yaw rate omega (rad/s); four wheel angles theta_i (rad) and speeds thetadot_i (rad/s).

Body (Newton-Euler, docs/model.md (6))::

    m (vdot_x - omega v_y) = sum F_xi + d_x
    m (vdot_y + omega v_x) = sum F_yi + d_y
    J omegadot = (b/2) sum sigma_i F_xi + (l/2) sum chi_i F_yi + d_phi

Tyres, docs/model.md (8)-(9), with the lateral sign fixed::

    s_xi = r thetadot_i - v_x - sigma_i (b/2) omega,   s_yi = -(v_y + x_i omega)
    F_i = f_k N_i S_f(|s_i|) s_i / |s_i|,   S_f(a) = (2/pi) atan(k_s a)

Drive (rigid belt, reflected to the wheel, docs/model.md (10))::

    J_eq thetaddot_i + c_eq thetadot_i + A_f (2/pi) atan(thetadot_i / w0) + D_i
        = k tau_mi - r F_xi

Integration: semi-implicit (symplectic) Euler at ``physics_timestep_s`` (default 0.5 ms), or
classic RK4 (``integrator="rk4"``). Euler is the default because it is 4x cheaper and accurate
enough here: no force depends on the position (flat ground), so the fast modes are the
first-order slip relaxations (rate about 550 1/s at f_k = 0.6: slip stiffness
f_k N (2/pi) k_s ~ 1.5 kN/(m/s) per wheel), for which Euler at 0.5 ms has lambda dt ~ 0.3
(stable, monotone, no overshoot), and every steady state (steady slip, steady turn) is a fixed
point of the Euler map exactly as of the ODE. ``tests/plants/test_reference_plant.py`` checks
Euler at 0.5 ms against RK4 at 0.1 ms.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.plants.base import Capability, InitialState, unsupported
from ssmr_mj.plants.observation import FLAT_SIZE, Observation, from_flat
from ssmr_mj.robot.params import CHI, GRAVITY_MPS2, SIGMA, RobotParams

try:  # built by `pip install` when a C compiler is there (setup.py); else the Python loop
    from ssmr_mj.plants import _reference_native as native
except ImportError:  # pragma: no cover - a machine without a compiler
    native = None

MAX_PHYSICS_TIMESTEP_S = 5.0e-4
"""Largest allowed physics step, s: S_f's linear zone is ~0.01 m/s wide (docs/model.md §4)."""

TWO_OVER_PI = 2.0 / math.pi


class ReferencePlant:
    """Planar skid-steer plant with rigid belt drives (implements ``ssmr_mj.plants.base.Plant``).

    Attributes:
        robot: the true robot parameters.
        control_period_s: T_s, s; motor torques are held (zero-order hold) over it.
        physics_timestep_s: integration step, s (T_s is an integer multiple of it).
        integrator: "euler" (semi-implicit Euler) or "rk4".
        slip_speed_constant_spm: k_s of S_f(a) = (2/pi) atan(k_s a), s/m (paper: 90).
        shaft_speed_scale_radps: w0 of the shaft Coulomb friction atan(thetadot / w0), rad/s.
        disturbance: (d_x N, d_y N, d_phi N m), constant body disturbances.
        wheel_bias_nm: (4,) constant drive disturbances D_i at the wheel, N m.
        load_transfer: True: normal loads shift with the body acceleration through
            ``cg_height_m`` (lagged by one physics step); False: N_i = m g / 4.
        cg_height_m: h_cg, CoM height above the ground, m.
        tyre_friction: f_k per wheel (4,); defaults to ``robot.tyre_friction`` for all.
        tyre_force_n: (4, 2) longitudinal and lateral tyre forces at the last physics step, N.
    """

    fault_capabilities: ClassVar[frozenset[Capability]] = frozenset(
        {Capability.PAYLOAD_MASS, Capability.GROUND_FRICTION, Capability.CHASSIS_WRENCH}
    )
    """Planar, rigid belts, no suspension: the payload is a mass only (no position)."""

    def __init__(
        self,
        robot: RobotParams | None = None,
        *,
        physics_timestep_s: float = MAX_PHYSICS_TIMESTEP_S,
        control_period_s: float = 0.01,
        integrator: str = "euler",
        slip_speed_constant_spm: float = 90.0,
        shaft_speed_scale_radps: float = 0.05,
        disturbance: tuple[float, float, float] = (0.0, 0.0, 0.0),
        wheel_bias_nm: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        load_transfer: bool = False,
        cg_height_m: float = 0.17,
        tyre_friction: tuple[float, float, float, float] | None = None,
    ) -> None:
        self.robot = robot if robot is not None else RobotParams()
        if not 0 < physics_timestep_s <= MAX_PHYSICS_TIMESTEP_S:
            raise ConfigError(
                f"physics_timestep_s: must be in (0, {MAX_PHYSICS_TIMESTEP_S}], "
                f"got {physics_timestep_s}"
            )
        ratio = control_period_s / physics_timestep_s
        n_sub = round(ratio)
        if n_sub < 1 or abs(ratio - n_sub) > 1e-6 * ratio:
            raise ConfigError(
                f"control_period_s: must be an integer multiple of physics_timestep_s "
                f"({physics_timestep_s}), got {control_period_s}"
            )
        if integrator not in ("euler", "rk4"):
            raise ConfigError(f"integrator: must be 'euler' or 'rk4', got {integrator!r}")
        self.physics_timestep_s = float(physics_timestep_s)
        self.control_period_s = float(control_period_s)
        self.integrator = integrator
        self.slip_speed_constant_spm = float(slip_speed_constant_spm)
        self.shaft_speed_scale_radps = float(shaft_speed_scale_radps)
        self.disturbance = tuple(float(d) for d in disturbance)
        self.wheel_bias_nm = tuple(float(d) for d in wheel_bias_nm)
        self.load_transfer = bool(load_transfer)
        self.cg_height_m = float(cg_height_m)
        mu = (self.robot.tyre_friction,) * 4 if tyre_friction is None else tyre_friction
        self.tyre_friction = tuple(float(f) for f in mu)
        self._n_sub = n_sub

        rb = self.robot
        self._m = rb.total_mass_kg
        self._J = rb.yaw_inertia_kgm2
        self._r = rb.wheel_radius_m
        self._half_b = rb.track_m / 2
        self._half_l = rb.wheelbase_m / 2
        self._k = rb.drive_ratio
        self._k_g = rb.gearbox_ratio
        self._J_eq = rb.reflected_inertia_kgm2
        self._c_eq = rb.drive_damping_nms
        self._A_f = rb.shaft_friction_nm
        self._tau_max = rb.motor_torque_limit_nm
        self._xi = tuple(c * self._half_l for c in CHI)
        self._side = tuple(sig * self._half_b for sig in SIGMA)
        self._static_load_n = self._m * GRAVITY_MPS2 / 4
        self._t = 0.0
        self._state = [0.0] * 14
        self._tau = [0.0] * 4
        self._acc = (0.0, 0.0)
        self._loads = [self._static_load_n] * 4
        self.tyre_force_n = np.zeros((4, 2))
        self._wrench_world: tuple[float, float, float] | None = None
        self._held_disturbance = self.disturbance
        self._fault_saved: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    # --- Plant protocol --------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Returns the simulation time, s."""
        return self._t

    def reset(self, initial: InitialState) -> Observation:
        """Resets to ``initial`` (wheel angles 0) and returns the first observation."""
        if initial.wheel_speed_radps is None:
            wheel = [
                (initial.v_x_mps + SIGMA[i] * self._half_b * initial.omega_radps) / self._r
                for i in range(4)
            ]
        else:
            wheel = [float(w) for w in initial.wheel_speed_radps]
            if len(wheel) != 4:
                raise ConfigError("initial.wheel_speed_radps: need 4 values")
        self._state = [
            float(initial.x_m),
            float(initial.y_m),
            float(initial.yaw_rad),
            float(initial.v_x_mps),
            float(initial.v_y_mps),
            float(initial.omega_radps),
            0.0,
            0.0,
            0.0,
            0.0,
            *wheel,
        ]
        self._t = 0.0
        self._tau = [0.0] * 4
        self._acc = (0.0, 0.0)
        self._loads = [self._static_load_n] * 4
        self._check_finite()
        return self._observe()

    def step(self, motor_torque_nm: np.ndarray) -> Observation:
        """Holds (4,) motor torques, N m (clipped to the limit), for one control period."""
        lim = self._tau_max
        if type(motor_torque_nm) is np.ndarray:
            motor_torque_nm = motor_torque_nm.tolist()  # the same floats, without a loop
        neg = -lim
        tau = [min(max(float(x), neg), lim) for x in motor_torque_nm]
        if len(tau) != 4:
            raise ConfigError(f"motor_torque_nm: need 4 values, got {len(tau)}")
        self._tau = tau
        self._held_disturbance = self.applied_disturbance()
        h = self.physics_timestep_s
        if native is not None and self.integrator == "euler":
            return self._native_step(h, tau)
        wheel_torque = [self._k * x for x in tau]
        if self.integrator == "euler":
            self._euler_period(h, wheel_torque)
        else:
            for _ in range(self._n_sub):
                self._rk4(h, wheel_torque)
        self._t += self.control_period_s
        self._check_finite()
        return self._observe()

    def _native_step(self, h: float, tau: list[float]) -> Observation:
        """The rest of ``step`` on the Euler path, compiled (``_reference_native.c``).

        The wheel torques, ``_euler_period``, ``_check_finite`` and ``_observe`` in one call,
        operation for operation: the same numbers, bit for bit, about 10x faster than the
        Python code, which runs where the kernel could not be built
        (``tests/plants/test_native_kernels.py`` checks the two agree on real runs).
        """
        buf = np.empty(FLAT_SIZE)
        a_x, a_y, self._loads, finite = native.euler_period(
            self._state,
            tau,
            self._k,
            self._loads,
            self.tyre_friction,
            self.wheel_bias_nm,
            self._xi,
            self._side,
            self._held_disturbance,
            self._acc,
            self.tyre_force_n,
            buf,
            h,
            self._n_sub,
            self._r,
            self.slip_speed_constant_spm,
            self.shaft_speed_scale_radps,
            self._m,
            self._J,
            self._J_eq,
            self._c_eq,
            self._A_f * TWO_OVER_PI,
            self.load_transfer,
            self.cg_height_m,
            self._half_l,
            self._half_b,
            self._static_load_n,
            GRAVITY_MPS2,
        )
        self._acc = (a_x, a_y)
        self._t += self.control_period_s
        if not finite:
            self._check_finite()  # raises
        return from_flat(self._t, buf)

    # --- faults (ssmr_mj.plants.base.FaultTarget) ------------------------------------------------
    def applied_disturbance(self) -> tuple[float, float, float]:
        """Returns the body disturbance (d_x N, d_y N, d_phi N m) the next period holds.

        ``disturbance`` plus the chassis wrench, rotated into the body frame at the current
        heading (held over the period, like the command).
        """
        if self._wrench_world is None:
            return self.disturbance
        fx, fy, tz = self._wrench_world
        c, s = math.cos(self._state[2]), math.sin(self._state[2])
        base = self.disturbance
        return (base[0] + c * fx + s * fy, base[1] - s * fx + c * fy, base[2] + tz)

    def _save_fault_defaults(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        # What restore_fault_defaults returns to: the settings before the first fault.
        if self._fault_saved is None:
            self._fault_saved = (self.tyre_friction, self.disturbance)
        return self._fault_saved

    def restore_fault_defaults(self) -> None:
        """Undoes every fault change: the payload, the friction and the chassis wrench."""
        self.tyre_friction, self.disturbance = self._save_fault_defaults()
        self._wrench_world = None
        self._set_mass(self.robot.total_mass_kg)

    def set_payload(
        self, mass_kg: float, offset_m: tuple[float, float, float] | None = None
    ) -> None:
        """Sets the payload mass, kg (the planar model has no payload position).

        Raises:
            ConfigError: ``offset_m`` given.
        """
        if offset_m is not None:
            raise unsupported("reference", Capability.PAYLOAD_POSITION)
        self._save_fault_defaults()
        self._set_mass(self.robot.mass_kg + mass_kg)

    def _set_mass(self, mass_kg: float) -> None:
        # m and m g / 4 are all the equations read of the mass (see _rates).
        self._m = mass_kg
        self._static_load_n = mass_kg * GRAVITY_MPS2 / 4
        if not self.load_transfer:
            self._loads = [self._static_load_n] * 4

    def set_ground_friction(self, friction_mu: float) -> None:
        """Sets f_k of all four tyres."""
        self._save_fault_defaults()
        self.tyre_friction = (float(friction_mu),) * 4

    def apply_chassis_wrench(
        self, force_x_n: float, force_y_n: float, torque_z_nm: float = 0.0
    ) -> None:
        """Holds a world-frame force, N, and yaw torque, N m, on top of ``disturbance``.

        Each period rotates the force into the body frame at its starting heading.
        """
        self._save_fault_defaults()
        if force_x_n == 0.0 and force_y_n == 0.0 and torque_z_nm == 0.0:
            self._wrench_world = None
        else:
            self._wrench_world = (force_x_n, force_y_n, torque_z_nm)

    def shift_belt(self, wheel: str, shift_m: float) -> None:
        """Raises ConfigError: the belts are rigid."""
        raise unsupported("reference", Capability.BELT)

    def scale_belt(self, wheel: str, scale: float) -> None:
        """Raises ConfigError: the belts are rigid."""
        raise unsupported("reference", Capability.BELT)

    def scale_damper(self, wheel: str, scale: float) -> None:
        """Raises ConfigError: there is no suspension."""
        raise unsupported("reference", Capability.DAMPER)

    # --- model ----------------------------------------------------------------------------
    def _update_loads(self) -> None:
        if not self.load_transfer:
            return
        a_x, a_y = self._acc
        m, hcg = self._m, self.cg_height_m
        d_long = m * a_x * hcg / (2.0 * 2.0 * self._half_l)
        d_lat = m * a_y * hcg / (2.0 * 2.0 * self._half_b)
        n0 = self._static_load_n
        self._loads = [max(0.0, n0 - CHI[i] * d_long + SIGMA[i] * d_lat) for i in range(4)]

    def _rates(
        self, vx: float, vy: float, w: float, thd: list[float], wheel_torque: list[float]
    ) -> tuple[float, float, float, list[float], float, float]:
        """Returns vxdot, vydot, omegadot, thetaddot (4), a_x, a_y for one state."""
        r, hb, ks = self._r, self._half_b, self.slip_speed_constant_spm
        loads, mu, xi = self._loads, self.tyre_friction, self._xi
        sum_fx = sum_fy = moment = 0.0
        thdd = [0.0] * 4
        tf = self.tyre_force_n
        w0 = self.shaft_speed_scale_radps
        for i in range(4):
            sig = SIGMA[i]
            sx = r * thd[i] - vx - sig * hb * w
            sy = -(vy + xi[i] * w)
            a = math.sqrt(sx * sx + sy * sy)
            # f_k N S_f(a) / a, with its limit f_k N (2/pi) k_s at a = 0
            g = mu[i] * loads[i] * TWO_OVER_PI * (math.atan(ks * a) / a if a > 1e-12 else ks)
            fx, fy = g * sx, g * sy
            tf[i, 0], tf[i, 1] = fx, fy
            sum_fx += fx
            sum_fy += fy
            moment += sig * hb * fx + xi[i] * fy
            drag = self._c_eq * thd[i] + self._A_f * TWO_OVER_PI * math.atan(thd[i] / w0)
            thdd[i] = (wheel_torque[i] - r * fx - drag - self.wheel_bias_nm[i]) / self._J_eq
        dx, dy, dphi = self._held_disturbance
        a_x = (sum_fx + dx) / self._m
        a_y = (sum_fy + dy) / self._m
        return a_x + w * vy, a_y - w * vx, (moment + dphi) / self._J, thdd, a_x, a_y

    def _euler_period(self, h: float, wheel_torque: list[float]) -> None:
        """One control period of semi-implicit Euler steps: ``_rates`` and the update, fused.

        Each step is ``_rates`` followed by the semi-implicit update, with the same
        floating-point operations in the same order (the same numbers, bit for bit), the
        constants of the period hoisted and the state in local variables instead of list
        slots: about 3x faster than a call of ``_rates`` per step. ``_native_step`` runs this
        very loop compiled; this one runs where that could not be built.
        """
        st = self._state
        x, y, phi, vx, vy, w = st[0:6]
        th = st[6:10]
        thd = st[10:14]
        r, hb, ks, w0 = (
            self._r,
            self._half_b,
            self.slip_speed_constant_spm,
            self.shaft_speed_scale_radps,
        )
        m, inertia, j_eq, c_eq = self._m, self._J, self._J_eq, self._c_eq
        a_f = self._A_f * TWO_OVER_PI  # (A_f (2/pi)) atan(...): _rates' left-to-right product
        xi, bias, mu = self._xi, self.wheel_bias_nm, self.tyre_friction
        dx, dy, dphi = self._held_disturbance
        side = [sig * hb for sig in SIGMA]
        load_transfer = self.load_transfer
        a_x, a_y = self._acc
        fx_last = [0.0] * 4
        fy_last = [0.0] * 4
        thdd = [0.0] * 4
        sqrt, atan, cos, sin = math.sqrt, math.atan, math.cos, math.sin
        for _ in range(self._n_sub):
            if load_transfer:
                self._acc = (a_x, a_y)
                self._update_loads()
            loads = self._loads
            sum_fx = sum_fy = moment = 0.0
            for i in range(4):
                sx = r * thd[i] - vx - side[i] * w
                sy = -(vy + xi[i] * w)
                a = sqrt(sx * sx + sy * sy)
                g = mu[i] * loads[i] * TWO_OVER_PI * (atan(ks * a) / a if a > 1e-12 else ks)
                fx, fy = g * sx, g * sy
                fx_last[i], fy_last[i] = fx, fy
                sum_fx += fx
                sum_fy += fy
                moment += side[i] * fx + xi[i] * fy
                drag = c_eq * thd[i] + a_f * atan(thd[i] / w0)
                thdd[i] = (wheel_torque[i] - r * fx - drag - bias[i]) / j_eq
            a_x = (sum_fx + dx) / m
            a_y = (sum_fy + dy) / m
            vx, vy, w = (
                vx + h * (a_x + w * vy),
                vy + h * (a_y - w * vx),
                w + h * ((moment + dphi) / inertia),
            )
            c, s = cos(phi), sin(phi)
            x += h * (vx * c - vy * s)
            y += h * (vx * s + vy * c)
            phi = phi + h * w
            for i in range(4):
                thd[i] += h * thdd[i]
                th[i] += h * thd[i]
        st[0:6] = (x, y, phi, vx, vy, w)
        st[6:10] = th
        st[10:14] = thd
        self._acc = (a_x, a_y)
        tf = self.tyre_force_n
        tf[:, 0] = fx_last
        tf[:, 1] = fy_last

    def _deriv(self, st: list[float], wheel_torque: list[float]) -> list[float]:
        vxd, vyd, wd, thdd, a_x, a_y = self._rates(st[3], st[4], st[5], st[10:14], wheel_torque)
        self._acc = (a_x, a_y)
        c, s = math.cos(st[2]), math.sin(st[2])
        return [
            st[3] * c - st[4] * s,
            st[3] * s + st[4] * c,
            st[5],
            vxd,
            vyd,
            wd,
            *st[10:14],
            *thdd,
        ]

    def _rk4(self, h: float, wheel_torque: list[float]) -> None:
        y = self._state
        self._update_loads()  # loads held over the step (lagged load transfer)
        k1 = self._deriv(y, wheel_torque)
        k2 = self._deriv([a + 0.5 * h * b for a, b in zip(y, k1, strict=True)], wheel_torque)
        k3 = self._deriv([a + 0.5 * h * b for a, b in zip(y, k2, strict=True)], wheel_torque)
        k4 = self._deriv([a + h * b for a, b in zip(y, k3, strict=True)], wheel_torque)
        self._state = [
            a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True)
        ]

    def _check_finite(self) -> None:
        # A sum is finite only if every term is (inf and NaN propagate): one sum a period,
        # the term-by-term test only when it is not (a finite sum beyond 1e308 overflows).
        if math.isfinite(sum(self._state)):
            return
        if not all(math.isfinite(v) for v in self._state):
            raise PhysicsError(self._t, "non-finite state in the reference plant")

    def _observe(self) -> Observation:
        st = self._state
        k = self._k
        a_x, a_y = self._acc
        half = 0.5 * st[2]
        flat = st[0:14]  # pose, body velocity, wheel angles and speeds: FLAT_LAYOUT's order
        flat += [k * v for v in st[6:14]]  # the motor encoders
        flat += (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, st[5], a_x, a_y, GRAVITY_MPS2)
        flat += (math.cos(half), 0.0, 0.0, math.sin(half))
        flat += self._loads
        flat += self._tau
        return from_flat(self._t, np.array(flat))

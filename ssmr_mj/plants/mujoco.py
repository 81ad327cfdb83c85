"""The MuJoCo plant: builds model + terrain, resets, steps one control period, observes.

Physics timestep and control period are separate settings; the control period must be an
integer number of physics steps. Motor torques are held (zero-order hold) over a period.
"""

from __future__ import annotations

import ctypes
import logging
import math
from pathlib import Path
from typing import ClassVar

import mujoco
import numpy as np

from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.plants.base import Capability, InitialState
from ssmr_mj.plants.observation import FLAT_SIZE, Observation, from_flat
from ssmr_mj.robot import names
from ssmr_mj.robot.model import corner_geometry
from ssmr_mj.robot.params import SIGMA, WHEELS, RobotParams
from ssmr_mj.robot.scene import PhysicsOptions, build_spec, compile_spec
from ssmr_mj.terrain import TerrainParams, ground_height, make_terrain

try:  # built by `pip install` when a C compiler is there (setup.py); else the Python loop
    from ssmr_mj.plants import _mujoco_native
except ImportError:  # pragma: no cover - a machine without a compiler
    _mujoco_native = None

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
"""The state that makes a rerun bit-identical (time, qpos, qvel, act, ctrl, applied forces)."""

FELL_OFF_Z_M = -2.0
"""A chassis this low (world z, m) has left the terrain: no arena goes this deep."""

_FATAL_WARNINGS = {
    int(mujoco.mjtWarning.mjWARN_BADQACC): "bad acceleration (unstable simulation)",
    int(mujoco.mjtWarning.mjWARN_BADQPOS): "bad position",
    int(mujoco.mjtWarning.mjWARN_BADQVEL): "bad velocity",
    int(mujoco.mjtWarning.mjWARN_BADCTRL): "bad control",
    int(mujoco.mjtWarning.mjWARN_CONTACTFULL): "contact buffer full",
    int(mujoco.mjtWarning.mjWARN_CNSTRFULL): "constraint buffer full",
    int(mujoco.mjtWarning.mjWARN_INERTIA): "bad inertia",
}


_OBS_SENSORS = 30  # wheel_angle_rad .. imu_quat of FLAT_LAYOUT: read from sensordata

_log = logging.getLogger("ssmr_mj.mujoco")


def _route_mujoco_warning(text: str) -> None:
    # Without a handler MuJoCo appends to MUJOCO_LOG.TXT in the working directory.
    _log.warning("%s", text)


mujoco.set_mju_user_warning(_route_mujoco_warning)


def _bind_kernel(kernel: object | None) -> object | None:
    """Returns the compiled control period bound to the loaded libmujoco, or None.

    ``_mujoco_native.c`` calls ``mj_step`` through its address: ctypes opens the library file
    inside the mujoco package, which the dynamic loader resolves to the copy ``import mujoco``
    loaded. The warning handler set above is read back through it to prove that; where it is
    not (or no compiler built the kernel), the Python loop of ``Simulation.step`` runs.
    """
    if kernel is None:  # pragma: no cover - a machine without a compiler
        return None
    files = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so.*"))
    if len(files) != 1:  # pragma: no cover - another platform's wheel
        return None
    lib = ctypes.CDLL(str(files[0]))
    if ctypes.c_void_p.in_dll(lib, "mju_user_warning").value is None:  # pragma: no cover
        return None  # not the library the bindings use
    address = ctypes.cast
    kernel.bind(
        address(lib.mj_step, ctypes.c_void_p).value,
        address(lib._mjPRIVATE_setTlsLogHandler, ctypes.c_void_p).value,
        address(lib._mjPRIVATE_getGlobalLogHandler, ctypes.c_void_p).value,
        mujoco.FatalError,
    )
    return kernel


native = _bind_kernel(_mujoco_native)


def _resolve_terrain(terrain: object | None) -> object:
    if terrain is None:
        return make_terrain("flat")
    if isinstance(terrain, str):
        return make_terrain(terrain)
    if not isinstance(terrain, TerrainParams):
        raise ConfigError(
            f"terrain: expected a name or TerrainParams, got {type(terrain).__name__}"
        )
    return terrain


class Simulation:
    """The robot on its terrain in MuJoCo, driven through the ``Plant`` interface.

    Attributes:
        robot: the robot's true parameters.
        terrain: the terrain's parameters.
        physics: the solver settings.
        control_period_s: T_s, s.
        model: the compiled ``MjModel``.
        data: its ``MjData``.
        spec: the ``MjSpec`` it was compiled from (for export and logs).
    """

    def __init__(
        self,
        *,
        robot: RobotParams | None = None,
        terrain: object | None = None,
        physics: PhysicsOptions | None = None,
        physics_timestep_s: float | None = None,
        control_period_s: float = 0.01,
    ) -> None:
        """Builds and compiles the scene.

        Args:
            robot: the robot's parameters (defaults: Table 1 plus the assumptions of
                docs/model.md §2).
            terrain: a terrain name (``ssmr_mj.terrain.make_terrain``) or ``TerrainParams``.
            physics: solver settings; ``physics_timestep_s`` overrides its timestep.
            physics_timestep_s: physics timestep, s.
            control_period_s: control period, s; an integer multiple of the timestep.
        """
        self.robot = robot or RobotParams()
        self.terrain = _resolve_terrain(terrain)
        physics = physics or PhysicsOptions()
        if physics_timestep_s is not None:
            physics = PhysicsOptions(physics_timestep_s, physics.integrator, physics.cone)
        self.physics = physics
        ratio = control_period_s / physics.timestep_s
        if control_period_s <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(
                f"control_period_s: must be a positive integer multiple of the physics "
                f"timestep {physics.timestep_s} s, got {control_period_s}"
            )
        self.control_period_s = control_period_s
        self._n_sub = round(ratio)
        self.spec, self.mass_properties = build_spec(self.robot, self.terrain, physics)
        self.model = compile_spec(self.spec)
        self.data = mujoco.MjData(self.model)
        self._index()
        self.reset(InitialState())

    # --- set-up ----------------------------------------------------------------------------
    def _index(self) -> None:
        m = self.model

        def qadr(joint: str) -> int:
            return int(m.jnt_qposadr[m.joint(joint).id])

        def dadr(joint: str) -> int:
            return int(m.jnt_dofadr[m.joint(joint).id])

        def sadr(sensor: str) -> slice:
            s = m.sensor(sensor)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        self._root_q = qadr(names.ROOT_JOINT)
        self._root_v = dadr(names.ROOT_JOINT)
        self._hinge_q = np.array([qadr(names.hinge(w)) for w in WHEELS])
        self._gear_q = np.array([qadr(names.gearbox(w)) for w in WHEELS])
        self._gear_v = np.array([dadr(names.gearbox(w)) for w in WHEELS])
        self._wheel_q = np.array([qadr(names.wheel(w)) for w in WHEELS])
        self._wheel_v = np.array([dadr(names.wheel(w)) for w in WHEELS])

        def sensor_index(suffix: str) -> np.ndarray:
            return np.array([sadr(f"{w}_{suffix}").start for w in WHEELS])

        self._s_wheel_pos = sensor_index("wheel_pos")
        self._s_wheel_vel = sensor_index("wheel_vel")
        self._s_motor_pos = sensor_index("motor_pos")
        self._s_motor_vel = sensor_index("motor_vel")
        self._s_damper = sensor_index("damper_length")
        loads = sensor_index("load")
        if not np.array_equal(loads, loads[0] + np.arange(4)):
            raise AssertionError("the four load sensors must be adjacent in sensordata")
        self._load_slice = slice(int(loads[0]), int(loads[0]) + 4)
        self._s_gyro = sadr(names.IMU_GYRO)
        self._s_accel = sadr(names.IMU_ACCEL)
        self._s_quat = sadr(names.IMU_QUAT)
        # observe() takes every sensor reading it reports with one fancy index into its
        # buffer, in this order (observation.FLAT_LAYOUT, wheel_angle_rad to imu_quat).
        self._s_observed = np.concatenate(
            [
                self._s_wheel_pos,
                self._s_wheel_vel,
                self._s_motor_pos,
                self._s_motor_vel,
                self._s_damper,
                np.arange(self._s_gyro.start, self._s_gyro.stop),
                np.arange(self._s_accel.start, self._s_accel.stop),
                np.arange(self._s_quat.start, self._s_quat.stop),
            ]
        )
        if len(self._s_observed) != _OBS_SENSORS:
            raise AssertionError("observe: the sensor layout changed (see FLAT_LAYOUT)")
        r = self.robot
        self._deflection_gain = r.arm_length_m / r.damper_lever_m
        self._corners = [corner_geometry(r, i) for i in range(4)]
        self._torque_limit = r.motor_torque_limit_nm
        self._warning_counts = np.zeros(len(self.data.warning.number), dtype=int)
        self._warning_total = 0
        self._mean_load = np.zeros(4)
        self._yaw_state = np.zeros(2)  # yaw_rad's last wrapped yaw and its turns, rad
        self._layout = self._kernel_layout()

    def _kernel_layout(self) -> np.ndarray:
        """Returns ``_mujoco_native.period``'s layout (its L_* order, int64).

        The addresses of this MjModel, this MjData and of the arrays it reads in that MjData's
        memory, which the Simulation keeps for its life (it cannot be copied: MjSpec does not
        pickle, so no copy can carry these addresses to another MjData).
        """
        m = self.model
        d = self.data
        if len(d.ctrl) != 4 or len(d.qvel) < self._root_v + 6:
            raise AssertionError("the plant has four motors and a free root joint")
        warnings = d.warning.number
        return np.array(
            [
                m._address,
                d._address,
                self._n_sub,
                d.sensordata.ctypes.data,
                self._load_slice.start,
                d.qpos.ctypes.data,
                len(d.qpos),
                d.qvel.ctypes.data,
                len(d.qvel),
                d.xmat[1].ctypes.data,
                d.ctrl.ctypes.data,
                len(d.ctrl),
                warnings.ctypes.data,
                warnings.strides[0],
                len(warnings),
                self._root_q,
                self._root_v,
                *self._s_observed,
            ],
            dtype=np.int64,
        )

    @property
    def n_substeps(self) -> int:
        """Physics steps per control period."""
        return self._n_sub

    @property
    def time_s(self) -> float:
        """Returns the simulation time, s."""
        return float(self.data.time)

    # --- reset -----------------------------------------------------------------------------
    def reset(self, initial: InitialState) -> Observation:
        """Places the robot on the ground at ``initial`` and returns the first observation.

        On uneven ground the chassis is tilted to the plane through the four contact points
        and each arm takes up what that plane leaves, so the robot starts standing.
        """
        m, d, r = self.model, self.data, self.robot
        mujoco.mj_resetData(m, d)
        yaw = float(initial.yaw_rad)
        c, s = math.cos(yaw), math.sin(yaw)
        contacts = []
        for g in self._corners:
            wx = initial.x_m + c * g.wheel[0] - s * g.wheel[1]
            wy = initial.y_m + s * g.wheel[0] + c * g.wheel[1]
            contacts.append((wx, wy, ground_height(self.terrain, wx, wy)))
        pts = np.array(contacts)
        design = np.column_stack([np.ones(4), pts[:, 0], pts[:, 1]])
        (c0, cx, cy), *_ = np.linalg.lstsq(design, pts[:, 2], rcond=None)
        normal = np.array([-cx, -cy, 1.0])
        normal /= np.linalg.norm(normal)
        heading = np.array([c, s, 0.0])
        x_axis = heading - normal * (heading @ normal)
        x_axis /= np.linalg.norm(x_axis)
        y_axis = np.cross(normal, x_axis)
        rot = np.column_stack([x_axis, y_axis, normal])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        ground = c0 + cx * initial.x_m + cy * initial.y_m
        q = self._root_q
        d.qpos[q : q + 3] = [initial.x_m, initial.y_m, ground + r.wheel_radius_m / normal[2]]
        d.qpos[q + 3 : q + 7] = quat
        residual = pts[:, 2] - design @ np.array([c0, cx, cy])
        for i, g in enumerate(self._corners):
            lift = float(
                np.clip(
                    residual[i],
                    -0.9 * r.suspension_rebound_travel_m,
                    0.9 * r.suspension_bump_travel_m,
                )
            )
            d.qpos[self._hinge_q[i]] = -g.arm_direction * math.asin(lift / r.arm_length_m)

        if initial.wheel_speed_radps is None:
            half_b = r.track_m / 2
            wheel_speed = [
                (initial.v_x_mps + SIGMA[i] * half_b * initial.omega_radps) / r.wheel_radius_m
                for i in range(4)
            ]
        else:
            wheel_speed = list(initial.wheel_speed_radps)
            if len(wheel_speed) != 4 or not all(map(math.isfinite, wheel_speed)):
                raise ConfigError("start.wheel_speed_radps: needs 4 finite values, rad/s")
        v = self._root_v
        d.qvel[v : v + 3] = [
            c * initial.v_x_mps - s * initial.v_y_mps,
            s * initial.v_x_mps + c * initial.v_y_mps,
            0.0,
        ]
        d.qvel[v + 3 : v + 6] = rot.T @ np.array([0.0, 0.0, initial.omega_radps])
        d.qvel[self._wheel_v] = wheel_speed
        d.qvel[self._gear_v] = np.asarray(wheel_speed) * r.belt_ratio
        mujoco.mj_forward(m, d)
        self._sync_warnings()
        self._mean_load[:] = d.sensordata[self._load_slice]
        self._yaw_state[:] = (yaw, 0.0)
        self._check()
        return self.observe()

    # --- stepping ---------------------------------------------------------------------------
    def step(self, motor_torque_nm: np.ndarray) -> Observation:
        """Holds (4,) motor torques, N m, for one control period and returns the observation.

        Raises:
            PhysicsError: if the state became non-finite or MuJoCo warned of instability.
        """
        d = self.data
        # The command as floats, its test and its clip in Python: a numpy call costs more than
        # the four numbers (np.clip of finite values is this min / max, bit for bit).
        command = (
            motor_torque_nm.tolist()
            if type(motor_torque_nm) is np.ndarray and motor_torque_nm.ndim == 1
            else None
        )
        if native is not None and command is not None:
            # This method's Python from here to observe's end, in C (_mujoco_native.c): the
            # same mj_step calls and the same numbers. 1: a command it leaves to the code
            # below; 2: _check has something to look at.
            buf = np.empty(FLAT_SIZE)
            status = native.period(
                self._layout,
                command,
                self._torque_limit,
                buf,
                self._mean_load,
                self._yaw_state,
                self._warning_total,
                self.robot.damper_length_m,
                self._deflection_gain,
            )
            if status == 0:
                return from_flat(float(d.time), buf)
            if status == 2:
                self._check()
                return self.observe()
        if command is None or not all(map(math.isfinite, command)):
            if not np.isfinite(motor_torque_nm).all():
                raise PhysicsError(
                    self.time_s, f"non-finite motor torque command {motor_torque_nm}"
                )
            np.clip(motor_torque_nm, -self._torque_limit, self._torque_limit, out=d.ctrl)
        else:
            lim = self._torque_limit
            d.ctrl[:] = [min(max(x, -lim), lim) for x in command]
        # Sliding soft contacts bounce at ~100 Hz (mjcf/README.md): a load sampled once per
        # period would alias it, so the loads are averaged over every physics step instead
        # (summed in floats from 0.0 in step order, then divided: numpy's np.add and /).
        model, step = self.model, mujoco.mj_step
        loads = d.sensordata[self._load_slice]  # a view: refreshed by every mj_step
        t0 = t1 = t2 = t3 = 0.0
        for _ in range(self._n_sub):
            step(model, d)
            l0, l1, l2, l3 = loads.tolist()
            t0 += l0
            t1 += l1
            t2 += l2
            t3 += l3
        n = self._n_sub
        self._mean_load[:] = [t0 / n, t1 / n, t2 / n, t3 / n]
        self._check()
        return self.observe()

    def _sync_warnings(self) -> None:
        self._warning_counts[:] = self.data.warning.number
        self._warning_total = int(self._warning_counts.sum())

    def _check(self) -> None:
        d = self.data
        # MuJoCo's warning counters only grow between resets: a new warning of any kind
        # raises their sum, so one sum per period tells whether to look at which.
        counts = d.warning.number
        if sum(counts.tolist()) != self._warning_total:
            new = np.flatnonzero(counts != self._warning_counts)
            self._sync_warnings()
            for index in new:
                cause = _FATAL_WARNINGS.get(int(index))
                if cause is not None:
                    raise PhysicsError(self.time_s, f"MuJoCo warning: {cause}")
        qpos, qvel = d.qpos, d.qvel
        # NaN and inf propagate through a sum in any order (an overflow to inf only costs the
        # exact test), so the floats' sum decides as numpy's would.
        if not math.isfinite(sum(qpos.tolist()) + sum(qvel.tolist())) and not (
            np.isfinite(qpos).all() and np.isfinite(qvel).all()
        ):
            raise PhysicsError(self.time_s, "non-finite state")
        if qpos[self._root_q + 2] < FELL_OFF_Z_M:
            raise PhysicsError(self.time_s, "the robot fell off the edge of the arena")

    # --- observation ------------------------------------------------------------------------
    def yaw_rad(self) -> float:
        """Returns the chassis heading, rad, unwrapped across turns."""
        w, x, y, z = self.data.qpos[self._root_q + 3 : self._root_q + 7].tolist()
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        last, turns = self._yaw_state.tolist()
        step = yaw - last
        if step > math.pi:
            turns -= 2 * math.pi
        elif step < -math.pi:
            turns += 2 * math.pi
        self._yaw_state[:] = (yaw, turns)
        return yaw + turns

    def observe(self) -> Observation:
        """Returns the current observation (true state and sensor readings).

        One buffer holds every number of it (one allocation, one fancy-index take of the
        sensors); the Observation's arrays are views of it (``observation.from_flat``).
        """
        d = self.data
        q, v = self._root_q, self._root_v
        yaw = self.yaw_rad()
        c, s = math.cos(yaw), math.sin(yaw)
        # floats, not numpy scalars: the same products and sums, a fraction of the cost
        x_w, y_w = d.qpos[q : q + 2].tolist()
        vx_w, vy_w, _, w0, w1, w2 = d.qvel[v : v + 6].tolist()
        xmat = d.xmat[1].tolist()
        omega = xmat[6] * w0 + xmat[7] * w1 + xmat[8] * w2
        buf = np.empty(FLAT_SIZE)
        buf[0:6] = (x_w, y_w, yaw, c * vx_w + s * vy_w, -s * vx_w + c * vy_w, omega)
        np.take(d.sensordata, self._s_observed, out=buf[6 : 6 + _OBS_SENSORS])
        length, gain = self.robot.damper_length_m, self._deflection_gain
        buf[22:26] = [(length - x) * gain for x in buf[22:26].tolist()]  # the deflection
        buf[36:40] = self._mean_load
        buf[40:44] = d.ctrl
        return from_flat(float(d.time), buf)

    # --- state for exact replay --------------------------------------------------------------
    def get_state(self) -> np.ndarray:
        """Returns the full integration state (nstate,) for bit-identical re-simulation."""
        state = np.empty(mujoco.mj_stateSize(self.model, STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, STATE_SPEC)
        return state

    def set_state(self, state: np.ndarray) -> None:
        """Restores a state from ``get_state`` and recomputes derived quantities."""
        mujoco.mj_setState(self.model, self.data, np.asarray(state, dtype=float), STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)
        self._sync_warnings()
        self._mean_load[:] = self.data.sensordata[self._load_slice]

    # --- faults (ssmr_mj.plants.base.FaultTarget) ------------------------------------------------
    # The fault operations of ssmr_mj.faults. Each changes a model field MuJoCo reads on every
    # step (body_mass/inertia/pos through mj_setConst, geom_friction at collision, tendon
    # stiffness/damping/lengthspring in mj_passive, xfrc_applied in mj_forward), so the change
    # acts from the next physics step on and a rerun is bit-identical. restore_fault_defaults
    # undoes all of them (EventPlant calls it at reset).
    fault_capabilities: ClassVar[frozenset[Capability]] = frozenset(Capability)
    """Every fault operation: MuJoCo models the payload, ground, belts and dampers."""

    def _fault_defaults(self) -> dict[str, np.ndarray]:
        saved = getattr(self, "_fault_saved", None)
        if saved is None:
            m = self.model
            saved = {
                "body_mass": m.body_mass.copy(),
                "body_inertia": m.body_inertia.copy(),
                "body_pos": m.body_pos.copy(),
                "geom_friction": m.geom_friction.copy(),
                "tendon_stiffness": m.tendon_stiffness.copy(),
                "tendon_damping": m.tendon_damping.copy(),
                "tendon_lengthspring": m.tendon_lengthspring.copy(),
            }
            self._fault_saved = saved
        return saved

    def restore_fault_defaults(self) -> None:
        """Undoes every fault change to the model and clears the applied wrench."""
        saved = self._fault_defaults()
        m = self.model
        mass_changed = not (
            np.array_equal(m.body_mass, saved["body_mass"])
            and np.array_equal(m.body_inertia, saved["body_inertia"])
            and np.array_equal(m.body_pos, saved["body_pos"])
        )
        for name, value in saved.items():
            getattr(m, name)[:] = value
        if mass_changed:
            mujoco.mj_setConst(m, mujoco.MjData(m))
        self.data.xfrc_applied[:] = 0.0

    def set_payload(
        self, mass_kg: float, offset_m: tuple[float, float, float] | None = None
    ) -> None:
        """Sets the payload's mass, kg, and optionally its position in the chassis frame, m.

        The payload's inertia follows the model builder's rule (a small sphere-like body).
        """
        self._fault_defaults()
        m = self.model
        body = m.body(names.PAYLOAD).id
        m.body_mass[body] = mass_kg
        m.body_inertia[body] = 1e-6 if mass_kg == 0 else mass_kg * 1e-3
        if offset_m is not None:
            m.body_pos[body] = offset_m
        # mj_setConst recomputes the subtree masses and the constraint weights from the new
        # mass; it uses its MjData as scratch, so it gets a fresh one (self.data is untouched).
        mujoco.mj_setConst(m, mujoco.MjData(m))

    def set_ground_friction(self, friction_mu: float) -> None:
        """Sets the sliding friction of the ground and the bumps (patches keep their own)."""
        self._fault_defaults()
        m = self.model
        for index in range(m.ngeom):
            name = m.geom(index).name
            if name == "ground" or name.startswith("bump_"):
                m.geom_friction[index, 0] = friction_mu

    def apply_chassis_wrench(
        self, force_x_n: float, force_y_n: float, torque_z_nm: float = 0.0
    ) -> None:
        """Applies a world-frame force, N, and yaw torque, N m, at the chassis CoM until changed."""
        body = self.model.body(names.CHASSIS).id
        self.data.xfrc_applied[body] = (force_x_n, force_y_n, 0.0, 0.0, 0.0, torque_z_nm)

    def shift_belt(self, wheel: str, shift_m: float) -> None:
        """Shifts the belt's rest length by ``shift_m``, m, in the direction that relaxes it.

        A skipped tooth releases the stretch the belt held: the wheel then lags (or leads) the
        gearbox by shift / R.
        """
        self._fault_defaults()
        m, d = self.model, self.data
        tendon = m.tendon(names.belt(wheel)).id
        rest = m.tendon_lengthspring[tendon]
        stretch = float(d.ten_length[tendon] - rest[0])
        m.tendon_lengthspring[tendon] = rest + (shift_m if stretch >= 0 else -shift_m)

    def scale_belt(self, wheel: str, scale: float) -> None:
        """Sets the belt's stiffness and damping to ``scale`` times their nominal values."""
        saved = self._fault_defaults()
        tendon = self.model.tendon(names.belt(wheel)).id
        self.model.tendon_stiffness[tendon] = scale * saved["tendon_stiffness"][tendon]
        self.model.tendon_damping[tendon] = scale * saved["tendon_damping"][tendon]

    def scale_damper(self, wheel: str, scale: float) -> None:
        """Sets the suspension damper's damping to ``scale`` times its nominal value."""
        saved = self._fault_defaults()
        tendon = self.model.tendon(names.damper(wheel)).id
        self.model.tendon_damping[tendon] = scale * saved["tendon_damping"][tendon]

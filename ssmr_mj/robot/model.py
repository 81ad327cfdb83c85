"""Builds the robot into a MuJoCo ``MjSpec`` from ``RobotParams``.

Why MjSpec and not PyMJCF: the model is generated from one parameter dataclass (so scenarios
can override masses, belts and dampers), compiled in ~1 ms per worker, and MjSpec is MuJoCo's
own editing API with heightfield data in memory; PyMJCF would add an XML round trip and a
second object model for the same job. ``ssmr mjcf`` exports the result to ``mjcf/``.

Frame conventions: the chassis frame has x forward, y left, z up, its origin at the geometric
centre of the four wheel axles at static ride height (axles at z = 0). Positive wheel and
gearbox angles roll the robot forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.robot import names
from ssmr_mj.robot.params import CHI, GRAVITY_MPS2, SIGMA, WHEELS, RobotParams

ARM_INBOARD_OFFSET_M = 0.02
"""Gap between the tyre's inner face and the arm plate, m (visual and inertial placement)."""
CHASSIS_BOX_HALF_M = (0.28, 0.13, 0.05)
"""Half sizes of the chassis box, m (between the wheels; wheels reach |x| = 0.45)."""
CHASSIS_COM_HEIGHT_M = 0.04
"""Chassis CoM above the axle plane, m (batteries low in the box)."""
PULLEY_MASS_KG = 0.05
"""Mass of the driving pulley body, kg (taken out of the arm's mass)."""
CHASSIS_CLEARANCE_FACTOR = 1.05
"""Ixx + Iyy of the chassis is this factor times Izz (mass near the plane of the box)."""


@dataclass(frozen=True)
class CornerGeometry:
    """Where one corner's parts sit in the chassis frame at static ride, m.

    Attributes:
        wheel: wheel centre (x, y, z).
        hinge: arm hinge point (x, y, z); the hinge axis is the chassis y axis.
        damper_top: damper mount on the chassis.
        damper_bottom: damper mount on the arm.
        arm_direction: +1 if the wheel is ahead of its hinge (leading arm), -1 if behind.
    """

    wheel: tuple[float, float, float]
    hinge: tuple[float, float, float]
    damper_top: tuple[float, float, float]
    damper_bottom: tuple[float, float, float]
    arm_direction: float


def corner_geometry(robot: RobotParams, index: int) -> CornerGeometry:
    """Returns the static-ride geometry of corner ``index`` (0..3, fl fr rl rr)."""
    x_w, y_w = robot.wheel_contact_xy(index)
    leading = (not robot.arms_trailing) and CHI[index] < 0
    direction = 1.0 if leading else -1.0
    y_arm = y_w + SIGMA[index] * (robot.wheel_width_m / 2 + ARM_INBOARD_OFFSET_M)
    z_h = robot.hinge_height_m - robot.wheel_radius_m
    x_h = x_w - direction * robot.arm_length_m
    frac = robot.damper_lever_m / robot.arm_length_m
    bottom = (x_h + direction * robot.damper_lever_m, y_arm, z_h * (1 - frac))
    top = (bottom[0], y_arm, bottom[2] + robot.damper_length_m)
    return CornerGeometry((x_w, y_w, 0.0), (x_h, y_arm, z_h), top, bottom, direction)


@dataclass(frozen=True)
class MassProperties:
    """Mass split of the model (what is assumed to meet Table 1's m and J).

    Attributes:
        chassis_com: chassis CoM in the chassis frame, m.
        chassis_inertia: chassis principal inertia (Ixx, Iyy, Izz), kg m^2.
        arm_com: (4, 3) arm CoM in each arm's frame, m.
        arm_inertia: arm principal inertia, kg m^2.
        wheel_inertia: wheel body principal inertia (about x, y=spin, z), kg m^2.
        wheel_armature: extra spin inertia on the wheel joint, kg m^2.
        damper_preload_n: damper spring force at static ride, N.
        damper_stiffness_npm: damper spring stiffness, N/m.
        damper_damping_nspm: damper damping, N s/m.
        damper_free_length_m: damper spring free length, m.
        wheel_rate_npm: vertical stiffness at the wheel, N/m.
    """

    chassis_com: tuple[float, float, float]
    chassis_inertia: tuple[float, float, float]
    arm_com: np.ndarray
    arm_inertia: tuple[float, float, float]
    wheel_inertia: tuple[float, float, float]
    wheel_armature: float
    damper_preload_n: float
    damper_stiffness_npm: float
    damper_damping_nspm: float
    damper_free_length_m: float
    wheel_rate_npm: float


def mass_properties(robot: RobotParams) -> MassProperties:
    """Derives the chassis inertia and the damper settings that meet the parameters.

    The chassis takes whatever yaw inertia the arms and wheels leave of Table 1's J, and sits
    where it puts the whole robot's CoM over the origin. The damper's preload holds each
    corner at static ride under m g / 4; its stiffness gives the requested sag; its damping
    the requested ratio on the corner bounce mode.

    Raises:
        ConfigError: if the mass split cannot meet J (the chassis would need negative inertia).
    """
    r, w = robot.wheel_radius_m, robot.wheel_width_m
    m_w, m_a = robot.wheel_mass_kg, robot.arm_mass_kg
    wheel_inertia = (
        m_w * (3 * r**2 + w**2) / 12,
        m_w * r**2 / 2,
        m_w * (3 * r**2 + w**2) / 12,
    )
    a = robot.arm_length_m
    # A plate-like arm: roll inertia from its 5 cm depth, pitch and yaw from its length.
    arm_inertia = (m_a * 0.004, m_a * (a**2 / 12 + 0.003), m_a * a**2 / 12)
    corners = [corner_geometry(robot, i) for i in range(4)]
    arm_com = np.array(
        [[g.arm_direction * a / 2, 0.0, (g.wheel[2] - g.hinge[2]) / 2] for g in corners]
    )
    # Sum of first and second moments of the arms and wheels about the origin.
    first = np.zeros(2)
    yaw = 0.0
    for g, com in zip(corners, arm_com, strict=True):
        arm_xy = np.array(g.hinge[:2]) + com[:2]
        wheel_xy = np.array(g.wheel[:2])
        first += m_a * arm_xy + m_w * wheel_xy
        yaw += m_a * arm_xy @ arm_xy + arm_inertia[2] + m_w * wheel_xy @ wheel_xy
        yaw += wheel_inertia[2]
    m_c = robot.chassis_mass_kg
    chassis_xy = -first / m_c
    izz = robot.yaw_inertia_kgm2 - yaw - m_c * chassis_xy @ chassis_xy
    if izz <= 0:
        raise ConfigError(
            "robot.arm_mass_kg/wheel_mass_kg: arms and wheels alone exceed "
            f"robot.yaw_inertia_kgm2 ({robot.yaw_inertia_kgm2} kg m^2)"
        )
    hx, hy, _ = CHASSIS_BOX_HALF_M
    share = CHASSIS_CLEARANCE_FACTOR * izz / (hx**2 + hy**2)
    chassis_inertia = (share * hy**2, share * hx**2, izz)

    # Damper statics about the hinge (static ride, level ground, equal loads).
    n_static = robot.mass_kg * GRAVITY_MPS2 / 4
    lever = robot.damper_lever_m
    moment = n_static * a - m_w * GRAVITY_MPS2 * a - m_a * GRAVITY_MPS2 * a / 2
    preload = moment / lever
    if preload <= 0:
        raise ConfigError("robot.arm_mass_kg/wheel_mass_kg: the damper would need to pull")
    ratio = a / lever  # wheel travel per damper travel
    stiffness = preload * ratio / robot.suspension_sag_m
    wheel_rate = stiffness / ratio**2
    sprung_mass = preload / ratio / GRAVITY_MPS2
    wheel_damping = 2 * robot.suspension_damping_ratio * math.sqrt(wheel_rate * sprung_mass)
    return MassProperties(
        chassis_com=(float(chassis_xy[0]), float(chassis_xy[1]), CHASSIS_COM_HEIGHT_M),
        chassis_inertia=chassis_inertia,
        arm_com=arm_com,
        arm_inertia=arm_inertia,
        wheel_inertia=wheel_inertia,
        wheel_armature=robot.wheel_side_inertia_kgm2 - wheel_inertia[1],
        damper_preload_n=preload,
        damper_stiffness_npm=stiffness,
        damper_damping_nspm=wheel_damping * ratio**2,
        damper_free_length_m=robot.damper_length_m + preload / stiffness,
        wheel_rate_npm=wheel_rate,
    )


def _add_defaults(spec: mujoco.MjSpec) -> dict[str, mujoco.MjsDefault]:
    visual = spec.add_default("visual", spec.default)
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = 2
    visual.geom.mass = 0
    visual.geom.density = 0
    collision = spec.add_default("collision", spec.default)
    # Robot geoms touch the ground only: the ground has conaffinity 1, robot geoms 0.
    collision.geom.contype = 1
    collision.geom.conaffinity = 0
    collision.geom.group = 3
    collision.geom.density = 0
    collision.geom.mass = 0
    return {"visual": visual, "collision": collision}


def add_robot(spec: mujoco.MjSpec, robot: RobotParams) -> MassProperties:
    """Adds the robot (chassis, arms, belts, wheels, dampers, motors, sensors) to ``spec``.

    Returns:
        The derived mass properties, for documentation and checks.
    """
    props = mass_properties(robot)
    d = _add_defaults(spec)
    r, width = robot.wheel_radius_m, robot.wheel_width_m

    chassis = spec.worldbody.add_body(name=names.CHASSIS, pos=[0, 0, r])
    chassis.add_freejoint(name=names.ROOT_JOINT)
    chassis.mass = robot.chassis_mass_kg
    chassis.ipos = list(props.chassis_com)
    chassis.inertia = list(props.chassis_inertia)
    chassis.explicitinertial = True
    chassis.add_geom(
        default=d["collision"],
        name="chassis_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(CHASSIS_BOX_HALF_M),
        pos=[0, 0, CHASSIS_BOX_HALF_M[2]],
        rgba=[0.3, 0.35, 0.4, 1],
    )
    chassis.add_site(name=names.IMU_SITE, pos=list(props.chassis_com), size=[0.01] * 3)
    payload = chassis.add_body(name=names.PAYLOAD, pos=list(robot.payload_offset_m))
    payload.mass = robot.payload_mass_kg
    payload.ipos = [0, 0, 0]
    payload.inertia = (
        [1e-6] * 3 if robot.payload_mass_kg == 0 else [robot.payload_mass_kg * 1e-3] * 3
    )
    payload.explicitinertial = True
    chassis.add_camera(
        name=names.TRACK_CAMERA,
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
        pos=[-2.5, -2.5, 2.0],
        xyaxes=[1, -1, 0, 0.4, 0.4, 1],
    )

    cyl_quat = [math.sqrt(0.5), math.sqrt(0.5), 0, 0]  # cylinder axis z -> y
    for i, w in enumerate(WHEELS):
        g = corner_geometry(robot, i)
        arm = chassis.add_body(name=names.arm(w), pos=list(g.hinge))
        arm.mass = robot.arm_mass_kg - PULLEY_MASS_KG
        # Place the arm body's CoM so that arm + pulley together sit at props.arm_com.
        arm_share = robot.arm_mass_kg / (robot.arm_mass_kg - PULLEY_MASS_KG)
        arm.ipos = (props.arm_com[i] * arm_share).tolist()
        arm.inertia = list(props.arm_inertia)
        arm.explicitinertial = True
        arm.add_joint(name=names.hinge(w), type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        wheel_in_arm = np.subtract(g.wheel, g.hinge)
        arm.add_geom(
            default=d["visual"],
            name=f"{w}_arm_plate",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, wheel_in_arm[0], 0, wheel_in_arm[2]],
            size=[0.02, 0, 0],
            rgba=[0.8, 0.5, 0.1, 1],
        )
        arm.add_site(
            name=f"{w}_damper_bottom",
            pos=np.subtract(g.damper_bottom, g.hinge).tolist(),
            size=[0.008] * 3,
        )
        chassis.add_site(name=f"{w}_damper_top", pos=list(g.damper_top), size=[0.008] * 3)

        # The driving pulley is coaxial with the hinge, so the belt length does not change
        # with suspension travel and the motor's reaction torque stays in the arm.
        pulley = arm.add_body(name=names.pulley(w), pos=[0, 0, 0])
        # Its mass is part of the arm's; its spin inertia is the joint armature.
        pulley.mass = PULLEY_MASS_KG
        pulley.ipos = [0, 0, 0]
        pulley.inertia = [1e-6, 1e-6, 1e-6]
        pulley.explicitinertial = True
        pulley.add_joint(
            name=names.gearbox(w),
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 1, 0],
            armature=robot.pulley_side_inertia_kgm2,
        )
        pulley.add_geom(
            default=d["visual"],
            name=f"{w}_pulley_disc",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[robot.driving_pulley_radius_m, 0.012, 0],
            quat=cyl_quat,
            rgba=[0.2, 0.2, 0.2, 1],
        )

        wheel = arm.add_body(name=names.wheel(w), pos=wheel_in_arm.tolist())
        wheel.mass = robot.wheel_mass_kg
        wheel.ipos = [0, 0, 0]
        wheel.inertia = list(props.wheel_inertia)
        wheel.explicitinertial = True
        wheel.add_joint(
            name=names.wheel(w),
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 1, 0],
            armature=props.wheel_armature,
            damping=robot.drive_damping_nms,
            frictionloss=robot.shaft_friction_nm,
        )
        wheel.add_geom(
            default=d["collision"],
            name=names.tyre(w),
            rgba=[0.1, 0.1, 0.1, 1],
            **_tyre_shape(robot),
        )
        if robot.tyre_shape != "cylinder":
            wheel.add_geom(
                default=d["visual"],
                name=f"{w}_tread",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[r, width / 2, 0],
                quat=cyl_quat,
                rgba=[0.1, 0.1, 0.1, 1],
            )
        wheel.add_geom(
            default=d["visual"],
            name=f"{w}_spoke",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.8 * r, width / 2 + 0.002, 0.015],
            rgba=[0.9, 0.9, 0.9, 1],
        )
        # The touch site encloses the whole tyre, so every ground contact counts.
        wheel.add_site(
            name=names.load_site(w),
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[r + 0.03, 0, 0],
            rgba=[0, 0, 0, 0],
        )

        belt = spec.add_tendon(
            name=names.belt(w),
            stiffness=robot.belt_stiffness_npm,
            damping=robot.belt_damping_nspm,
            springlength=[0, 0],
        )
        belt.wrap_joint(names.gearbox(w), robot.driving_pulley_radius_m)
        belt.wrap_joint(names.wheel(w), -robot.driven_pulley_radius_m)

        lever_ratio = robot.damper_lever_m / robot.arm_length_m
        damper = spec.add_tendon(
            name=names.damper(w),
            stiffness=props.damper_stiffness_npm,
            damping=props.damper_damping_nspm,
            springlength=[props.damper_free_length_m, props.damper_free_length_m],
            limited=True,
            range=[
                robot.damper_length_m - robot.suspension_bump_travel_m * lever_ratio,
                robot.damper_length_m + robot.suspension_rebound_travel_m * lever_ratio,
            ],
            width=0.012,
            rgba=[0.2, 0.6, 0.9, 1],
        )
        damper.wrap_site(f"{w}_damper_top")
        damper.wrap_site(f"{w}_damper_bottom")

        spec.add_actuator(
            name=names.motor(w),
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            target=names.gearbox(w),
            gear=[robot.gearbox_ratio, 0, 0, 0, 0, 0],
            ctrllimited=True,
            ctrlrange=[-robot.motor_torque_limit_nm, robot.motor_torque_limit_nm],
        )

    _add_sensors(spec)
    return props


def _tyre_shape(robot: RobotParams) -> dict[str, object]:
    r, half_w = robot.wheel_radius_m, robot.wheel_width_m / 2
    if robot.tyre_shape == "sphere":
        return {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "size": [r, 0, 0]}
    if robot.tyre_shape == "ellipsoid":
        return {"type": mujoco.mjtGeom.mjGEOM_ELLIPSOID, "size": [r, half_w, r]}
    quat = [math.sqrt(0.5), math.sqrt(0.5), 0, 0]  # cylinder axis z -> y
    return {"type": mujoco.mjtGeom.mjGEOM_CYLINDER, "size": [r, half_w, 0], "quat": quat}


def _add_sensors(spec: mujoco.MjSpec) -> None:
    sensor = mujoco.mjtSensor
    obj = mujoco.mjtObj
    spec.add_sensor(
        name=names.IMU_GYRO, type=sensor.mjSENS_GYRO, objtype=obj.mjOBJ_SITE, objname=names.IMU_SITE
    )
    spec.add_sensor(
        name=names.IMU_ACCEL,
        type=sensor.mjSENS_ACCELEROMETER,
        objtype=obj.mjOBJ_SITE,
        objname=names.IMU_SITE,
    )
    spec.add_sensor(
        name=names.IMU_QUAT,
        type=sensor.mjSENS_FRAMEQUAT,
        objtype=obj.mjOBJ_SITE,
        objname=names.IMU_SITE,
    )
    for w in WHEELS:
        for suffix, kind, objtype, target in (
            ("wheel_pos", sensor.mjSENS_JOINTPOS, obj.mjOBJ_JOINT, names.wheel(w)),
            ("wheel_vel", sensor.mjSENS_JOINTVEL, obj.mjOBJ_JOINT, names.wheel(w)),
            ("motor_pos", sensor.mjSENS_ACTUATORPOS, obj.mjOBJ_ACTUATOR, names.motor(w)),
            ("motor_vel", sensor.mjSENS_ACTUATORVEL, obj.mjOBJ_ACTUATOR, names.motor(w)),
            ("damper_length", sensor.mjSENS_TENDONPOS, obj.mjOBJ_TENDON, names.damper(w)),
            ("hinge_pos", sensor.mjSENS_JOINTPOS, obj.mjOBJ_JOINT, names.hinge(w)),
        ):
            spec.add_sensor(name=f"{w}_{suffix}", type=kind, objtype=objtype, objname=target)
    # The four loads sit side by side in sensordata: the plant sums them every physics step.
    for w in WHEELS:
        spec.add_sensor(
            name=f"{w}_load",
            type=sensor.mjSENS_TOUCH,
            objtype=obj.mjOBJ_SITE,
            objname=names.load_site(w),
        )

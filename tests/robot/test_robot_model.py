"""The compiled model matches its parameters and Table 1 (tier d, docs/model.md §10)."""

import math

import mujoco
import numpy as np
import pytest

from ssmr_mj.errors import ConfigError
from ssmr_mj.robot import names
from ssmr_mj.robot.model import corner_geometry
from ssmr_mj.robot.params import WHEELS, RobotParams, reflected_inertia_range_kgm2
from ssmr_mj.robot.scene import build_spec, compile_spec


@pytest.fixture(scope="module")
def compiled():
    robot = RobotParams()
    spec, props = build_spec(robot)
    model = compile_spec(spec)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return robot, props, model, data


def robot_yaw_inertia(model, data):
    chassis = model.body(names.CHASSIS).id
    com = data.subtree_com[chassis]
    total = 0.0
    for b in range(1, model.nbody):
        rot = data.ximat[b].reshape(3, 3)
        inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
        offset = data.xipos[b][:2] - com[:2]
        total += inertia[2, 2] + model.body_mass[b] * offset @ offset
    return total


def test_totals_match_table_1(compiled):
    robot, _, model, data = compiled
    mass = model.body_subtreemass[model.body(names.CHASSIS).id]
    assert mass == pytest.approx(18.0, rel=0.01)
    assert robot_yaw_inertia(model, data) == pytest.approx(2.12, rel=0.03)
    com = data.subtree_com[model.body(names.CHASSIS).id]
    assert abs(com[0]) < 1e-3 and abs(com[1]) < 1e-3


@pytest.mark.parametrize("index", range(4))
def test_wheel_positions_and_radius_exact(compiled, index):
    robot, _, model, data = compiled
    w = WHEELS[index]
    centre = data.xpos[model.body(names.wheel(w)).id]
    x, y = robot.wheel_contact_xy(index)
    assert centre[0] == pytest.approx(x, abs=1e-12)
    assert centre[1] == pytest.approx(y, abs=1e-12)
    assert centre[2] == pytest.approx(robot.wheel_radius_m, abs=1e-12)
    assert model.geom(names.tyre(w)).size[0] == pytest.approx(0.15, abs=1e-15)


def test_wheel_sign_convention(compiled):
    """Left wheels sit at +y (sigma = -1), front wheels at +x (chi = +1)."""
    robot = compiled[0]
    assert robot.wheel_contact_xy(0) == (0.3, 0.2)
    assert robot.wheel_contact_xy(3) == (-0.3, -0.2)


def test_drive_parameters(compiled):
    robot, props, model, _ = compiled
    assert robot.drive_ratio == 40.0
    for w in WHEELS:
        motor = model.actuator(names.motor(w))
        assert motor.gear[0] == 20.0
        limit = robot.motor_torque_limit_nm
        np.testing.assert_allclose(motor.ctrlrange, [-limit, limit])
        gear_dof = model.joint(names.gearbox(w)).dofadr[0]
        j1 = 20.0**2 * robot.motor_inertia_kgm2 + robot.gearbox_inertia_kgm2  # k_g^2 J_m + J_g
        assert model.dof_armature[gear_dof] == pytest.approx(j1)
        wheel_dof = model.joint(names.wheel(w)).dofadr[0]
        spin = model.dof_armature[wheel_dof] + model.body_inertia[model.body(names.wheel(w)).id][1]
        assert spin == pytest.approx(robot.wheel_side_inertia_kgm2, rel=1e-9)
        assert model.dof_damping[wheel_dof] == pytest.approx(robot.drive_damping_nms)
        assert model.dof_frictionloss[wheel_dof] == pytest.approx(robot.shaft_friction_nm)
        belt = model.tendon(names.belt(w)).id
        assert model.tendon_stiffness[belt] == pytest.approx(2 * robot.belt_span_stiffness_npm)
        adr = model.tendon_adr[belt]
        np.testing.assert_allclose(model.wrap_prm[adr : adr + 2], [0.03, -0.06])


def test_reflected_inertia_in_spec_range(compiled):
    robot = compiled[0]
    low, high = reflected_inertia_range_kgm2()
    assert (low, high) == pytest.approx((0.07, 0.27), abs=0.005)  # docs/model.md §2.2
    assert low <= robot.reflected_inertia_kgm2 <= high


def test_every_element_is_named(compiled):
    model = compiled[2]
    kinds = {
        "body": (model.nbody, mujoco.mjtObj.mjOBJ_BODY),
        "joint": (model.njnt, mujoco.mjtObj.mjOBJ_JOINT),
        "geom": (model.ngeom, mujoco.mjtObj.mjOBJ_GEOM),
        "site": (model.nsite, mujoco.mjtObj.mjOBJ_SITE),
        "tendon": (model.ntendon, mujoco.mjtObj.mjOBJ_TENDON),
        "actuator": (model.nu, mujoco.mjtObj.mjOBJ_ACTUATOR),
        "sensor": (model.nsensor, mujoco.mjtObj.mjOBJ_SENSOR),
    }
    for kind, (count, obj) in kinds.items():
        for i in range(1 if kind == "body" else 0, count):
            assert mujoco.mj_id2name(model, obj, i), f"unnamed {kind} {i}"


def test_damper_geometry_and_preload(compiled):
    robot, props, model, data = compiled
    for i, w in enumerate(WHEELS):
        tendon = model.tendon(names.damper(w)).id
        assert data.ten_length[tendon] == pytest.approx(robot.damper_length_m, abs=1e-9)
        free = model.tendon_lengthspring[tendon][0]
        force = model.tendon_stiffness[tendon] * (free - robot.damper_length_m)
        assert force == pytest.approx(props.damper_preload_n, rel=1e-9)
        geometry = corner_geometry(robot, i)
        assert geometry.arm_direction == -1.0  # every arm trails its hinge by default


def test_mirrored_arms_option():
    robot = RobotParams(arms_trailing=False)
    assert corner_geometry(robot, 0).arm_direction == -1.0
    assert corner_geometry(robot, 2).arm_direction == 1.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mass_kg", -1.0),
        ("wheel_radius_m", math.nan),
        ("tyre_shape", "square"),
        ("damper_lever_m", 0.5),
        ("wheel_mass_kg", 4.0),
    ],
)
def test_bad_parameters_fail_with_the_field_name(field, value):
    with pytest.raises(ConfigError, match=field.split("_")[0]):
        robot = RobotParams(**{field: value})
        build_spec(robot)


def test_unknown_override_lists_fields():
    with pytest.raises(ConfigError, match="unknown field"):
        RobotParams().replace(wheel_size=1.0)

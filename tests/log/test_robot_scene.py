"""The robot in the 3D scene: /robot entities on the /tf frames, where MuJoCo puts the geoms.

Schema checks use ``jsonschema`` against the published Foxglove schema the logs carry
(``ssmr_mj.log.mcap.schemas.SCENE_UPDATE``; provenance in tests/data/foxglove/README.md).
"""

import copy

import jsonschema
import mujoco
import numpy as np
import pytest

from ssmr_mj.log.mcap import open_log, schemas
from ssmr_mj.log.robot_scene import ROBOT_TOPIC, robot_scene_update
from ssmr_mj.log.run import base_plant
from ssmr_mj.log.scenario import ScenarioLog
from ssmr_mj.robot import names
from ssmr_mj.robot.params import WHEELS, RobotParams
from ssmr_mj.robot.scene import build_spec, compile_spec
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import load_scenario

SCENE_UPDATE = jsonschema.Draft202012Validator(schemas.SCENE_UPDATE)


def errors(message):
    """Returns every way ``message`` violates the published foxglove.SceneUpdate ([]: none)."""
    return [error.message for error in SCENE_UPDATE.iter_errors(message)]


PROBE_PERIODS = (0, 40, 85, 115)
"""Control periods (multiples of the default log rate 5) at which MuJoCo's geoms are read."""
DRAWN = {"chassis_box"} | {
    f"{w}_{part}" for w in WHEELS for part in ("arm_plate", "pulley_disc", "tread", "spoke")
}
"""The geoms the default robot shows (its sphere tyres have the tread as visual stand-in)."""


# -- small rigid-body helpers (independent of the code under test) ---------------------------
def _rot(q):
    """Rotation matrix of a w, x, y, z quaternion."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _pose(p):
    """(R, t) of a foxglove.Pose dict."""
    o, t = p["orientation"], p["position"]
    return _rot((o["w"], o["x"], o["y"], o["z"])), np.array([t["x"], t["y"], t["z"]])


def _world_frames(tf):
    """child frame -> (R, t) in world, from one FrameTransforms message."""
    local = {}
    for item in tf["transforms"]:
        r, t = item["rotation"], item["translation"]
        local[item["child_frame_id"]] = (
            item["parent_frame_id"],
            _rot((r["w"], r["x"], r["y"], r["z"])),
            np.array([t["x"], t["y"], t["z"]]),
        )
    out = {"world": (np.eye(3), np.zeros(3))}

    def resolve(frame):
        if frame not in out:
            parent, rot, trans = local[frame]
            pr, pt = resolve(parent)
            out[frame] = (pr @ rot, pr @ trans + pt)
        return out[frame]

    for frame in local:
        resolve(frame)
    return out


def _drawn_world_poses(update, frames):
    """[(entity id, kind, R, t, size)] of every primitive, composed into world."""
    out = []
    for entity in update["entities"]:
        fr, ft = frames[entity["frame_id"]]
        for kind in ("cubes", "cylinders", "spheres"):
            for prim in entity[kind]:
                r, t = _pose(prim["pose"])
                size = np.array([prim["size"][k] for k in "xyz"])
                out.append((entity["id"], kind, fr @ r, fr @ t + ft, size))
    return out


def _expected(model, geom_xpos, geom_xmat):
    """[(geom name, body name, kind, R, t, size)] of the DRAWN geoms, capsule ends as spheres."""
    out = []
    for name in sorted(DRAWN):
        g = model.geom(name)
        body = model.body(int(g.bodyid[0])).name
        rot, pos, size = geom_xmat[g.id].reshape(3, 3), geom_xpos[g.id], g.size
        if g.type[0] == mujoco.mjtGeom.mjGEOM_BOX:
            out.append((name, body, "cubes", rot, pos, 2 * size))
        else:  # the cylinders and the capsules of the arm plates
            radius, half = size[0], size[1]
            out.append((name, body, "cylinders", rot, pos, np.array([2 * radius] * 2 + [2 * half])))
            if g.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                for s in (-1, 1):
                    end = pos + s * half * rot[:, 2]
                    out.append((name, body, "spheres", rot, end, np.full(3, 2 * radius)))
    return out


def _match(drawn, expected, published, tol=1e-6):
    """Every expected geom has its primitive in the right place; nothing else is drawn."""
    left = list(drawn)
    for name, body, kind, rot, pos, size in expected:
        hits = [
            d
            for d in left
            if d[0] == f"robot/{body}"
            and d[1] == kind
            and np.allclose(d[3], pos, atol=tol)
            and np.allclose(d[4], size, atol=1e-12)
        ]
        assert len(hits) == 1, f"{name}: {len(hits)} primitives at {pos}"
        hit = hits[0]
        if kind != "spheres":
            if body in published:  # on its own frame: the whole orientation
                np.testing.assert_allclose(hit[2], rot, atol=tol, err_msg=name)
            else:  # a pulley disc rides with its arm: its axis (it is round about it)
                np.testing.assert_allclose(hit[2][:, 2], rot[:, 2], atol=tol, err_msg=name)
        left.remove(hit)
    assert left == [], f"primitives with no geom: {[(d[0], d[1]) for d in left]}"


# -- the MuJoCo plant ------------------------------------------------------------------------
class _Probe(ScenarioLog):
    """The scenario log, plus MuJoCo's own geom poses at PROBE_PERIODS (for comparison)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.period = 0
        self.seen = {}

    def on_step(self, *args, **kwargs):
        super().on_step(*args, **kwargs)
        if self.period in PROBE_PERIODS:
            sim = base_plant(self.built.plant)
            t = self.built.plant.time_s  # the period's time, as logged
            data = copy.copy(sim.data)  # after mj_step, xpos is a step old: recompute it
            mujoco.mj_kinematics(sim.model, data)
            hinge = [float(data.qpos[sim.model.joint(names.hinge(w)).qposadr[0]]) for w in WHEELS]
            self.seen[round(t * 1e9)] = (
                data.geom_xpos.copy(),
                data.geom_xmat.copy(),
                hinge,
                sim.model,
            )
        self.period += 1


@pytest.fixture(scope="module")
def rough_run(tmp_path_factory):
    """1.2 s of the S path over ISO class D ground: the chassis pitches, the arms swing."""
    path = tmp_path_factory.mktemp("robot") / "rough.mcap"
    probes = []

    def factory(scenario, built):
        probes.append(_Probe(path, scenario, built))
        return probes[0]

    outcome = run_scenario(load_scenario("s-iso-d", ["duration_s=1.2"]), logger_factory=factory)
    assert outcome.status == "completed", outcome.reason
    return open_log(path), probes[0].seen


def test_the_robot_is_written_once_on_frames_that_tf_publishes(rough_run):
    log, _ = rough_run
    assert log.topic_stats()[ROBOT_TOPIC].message_count == 1
    ((t_ns, update),) = list(log.messages(ROBOT_TOPIC))
    assert t_ns == 0 and update["deletions"] == []
    assert errors(update) == []
    _, tf = next(iter(log.messages("/tf")))
    children = {item["child_frame_id"] for item in tf["transforms"]}
    ids = {e["id"] for e in update["entities"]}
    assert ids == {"robot/chassis"} | {
        f"robot/{w}_{part}" for w in WHEELS for part in ("arm", "pulley", "wheel")
    }
    for entity in update["entities"]:
        assert entity["frame_locked"] is True
        assert entity["lifetime"] == {"sec": 0, "nsec": 0}
        assert entity["frame_id"] in children, entity["id"]
        body = entity["id"].removeprefix("robot/")
        # Each body on its own frame, but the pulleys (no frame) on their arms.
        assert entity["frame_id"] == (body.replace("pulley", "arm") if "pulley" in body else body)


def test_scene_composed_with_tf_is_where_mujoco_puts_the_geoms(rough_run):
    log, seen = rough_run
    assert len(seen) == len(PROBE_PERIODS)
    (_, update), *_ = list(log.messages(ROBOT_TOPIC))
    tf_at = dict(log.messages("/tf"))
    swing = max(abs(a) for *_, hinge, _ in seen.values() for a in hinge)
    assert swing > 2e-3, "the arms hardly moved: the check would not see a wrong arm frame"
    for t_ns, (xpos, xmat, _, model) in seen.items():
        frames = _world_frames(tf_at[t_ns])
        published = set(frames) - {"world"}
        _match(_drawn_world_poses(update, frames), _expected(model, xpos, xmat), published)


# -- the reference plant ---------------------------------------------------------------------
def test_reference_plant_shows_the_mjcf_robot_moved_by_its_planar_frames(tmp_path):
    path = tmp_path / "reference.mcap"

    def factory(scenario, built):
        return ScenarioLog(path, scenario, built)

    scenario = load_scenario("s-flat", ["duration_s=0.6", "plant='reference'"])
    assert run_scenario(scenario, logger_factory=factory).status == "completed"
    log = open_log(path)
    assert log.topic_stats()[ROBOT_TOPIC].message_count == 1
    ((_, update),) = list(log.messages(ROBOT_TOPIC))
    assert errors(update) == []
    frames_of = {e["id"]: e["frame_id"] for e in update["entities"]}
    assert frames_of["robot/fl_arm"] == frames_of["robot/fl_pulley"] == "chassis"
    assert frames_of["robot/fl_wheel"] == "fl_wheel"
    # Pose the same robot's MJCF as the planar plant says (static ride, its pose and wheel
    # angles) and compare every drawn geom.
    model = compile_spec(build_spec(RobotParams())[0])
    data = mujoco.MjData(model)
    root = model.joint(names.ROOT_JOINT).qposadr[0]
    wheels = dict(log.messages("/wheels"))
    # It drives over flat ground drawn 1 m around the path (the planar plant has no terrain).
    ((_, ground),) = list(log.messages("/terrain"))
    corners = ground["entities"][0]["triangles"][0]["points"]
    assert {p["z"] for p in corners} == {0.0}
    (_, path), *_ = list(log.messages("/reference_path"))
    xs = [p["x"] for p in path["entities"][0]["lines"][0]["points"]]
    assert min(p["x"] for p in corners) == pytest.approx(min(xs) - 1.0)
    assert max(p["x"] for p in corners) == pytest.approx(max(xs) + 1.0)
    checked = 0
    for t_ns, tf in list(log.messages("/tf"))[::5]:
        chassis = tf["transforms"][0]
        tr, rot = chassis["translation"], chassis["rotation"]
        data.qpos[:] = model.qpos0
        data.qpos[root : root + 7] = (tr["x"], tr["y"], tr["z"], rot["w"], 0, 0, rot["z"])
        for w, angle in zip(WHEELS, wheels[t_ns]["wheel_angle_rad"], strict=True):
            data.qpos[model.joint(names.wheel(w)).qposadr[0]] = angle
        mujoco.mj_kinematics(model, data)
        frames = _world_frames(tf)
        _match(
            _drawn_world_poses(update, frames),
            _expected(model, data.geom_xpos, data.geom_xmat),
            {"chassis"} | {names.wheel(w) for w in WHEELS},
        )
        checked += 1
    assert checked >= 2
    assert abs(tr["x"]) > 0.1  # the robot has driven off


# -- the builder on other geoms --------------------------------------------------------------
def _small_model(tyre_shape: str | None = None) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    mat = spec.add_material(name="blue")
    mat.rgba = [0.1, 0.2, 0.9, 1]
    mesh = spec.add_mesh(name="tet")
    mesh.uservert = [0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0, 0, 0.1]
    mesh.userface = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
    base = spec.worldbody.add_body(name="base", pos=[1, 2, 3])
    base.add_freejoint()
    g = mujoco.mjtGeom
    base.add_geom(name="cap", type=g.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0.2, 0, 0], size=[0.05, 0, 0])
    base.add_geom(name="egg", type=g.mjGEOM_ELLIPSOID, size=[0.1, 0.2, 0.3], pos=[0, 0, 0.5])
    base.add_geom(name="painted", type=g.mjGEOM_BOX, size=[0.1] * 3, material="blue")
    base.add_geom(name="ghost", type=g.mjGEOM_SPHERE, size=[0.1, 0, 0], rgba=[1, 1, 1, 0])
    child = base.add_body(name="child", pos=[0.3, 0, 0], quat=[0.7071068, 0, 0.7071068, 0])
    child.add_joint(name="swing", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    child.add_geom(name="tet", type=g.mjGEOM_MESH, meshname="tet", pos=[0.05, 0, 0])
    return spec.compile()


def test_capsules_ellipsoids_meshes_materials_and_unpublished_bodies():
    model = _small_model()
    update, skipped = robot_scene_update(model, ["base"], root="base")
    assert errors(update) == []
    assert skipped == ["ghost (transparent)"]
    base, child = update["entities"]
    assert (base["id"], child["id"]) == ("robot/base", "robot/child")
    assert child["frame_id"] == "base"  # no frame of its own: rides on its parent's
    (cyl,) = base["cylinders"]
    assert cyl["size"] == pytest.approx({"x": 0.1, "y": 0.1, "z": 0.2})
    ends = sorted(s["pose"]["position"]["x"] for s in base["spheres"][:2])
    assert ends == pytest.approx([0.0, 0.2])  # the capsule's end caps
    egg = base["spheres"][2]
    assert egg["size"] == pytest.approx({"x": 0.2, "y": 0.4, "z": 0.6})
    assert egg["pose"]["position"]["z"] == pytest.approx(0.5)
    (painted,) = base["cubes"]
    assert painted["color"] == pytest.approx({"r": 0.1, "g": 0.2, "b": 0.9, "a": 1})
    (tri,) = child["triangles"]
    assert len(tri["indices"]) == 12 and max(tri["indices"]) == len(tri["points"]) - 1
    # The mesh, composed into the base frame, is where MuJoCo puts it at qpos0.
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    r, t = _pose(tri["pose"])
    points = np.array([[p[k] for k in "xyz"] for p in tri["points"]])
    tet = model.geom("tet")
    vert = model.mesh_vert[model.mesh_vertadr[0] : model.mesh_vertadr[0] + model.mesh_vertnum[0]]
    world = (points @ r.T + t) + data.xpos[model.body("base").id]
    expected = vert @ data.geom_xmat[tet.id].reshape(3, 3).T + data.geom_xpos[tet.id]
    np.testing.assert_allclose(world, expected, atol=1e-12)


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid", "cylinder"])
def test_each_tyre_shape_draws_one_wheel_of_the_wheel_size(shape):
    robot = RobotParams(tyre_shape=shape)
    model = compile_spec(build_spec(robot)[0])
    frames = [names.CHASSIS] + [names.arm(w) for w in WHEELS] + [names.wheel(w) for w in WHEELS]
    update, skipped = robot_scene_update(model, frames)
    assert skipped == []
    wheel = next(e for e in update["entities"] if e["id"] == "robot/fl_wheel")
    assert wheel["spheres"] == []  # a sphere or ellipsoid tyre has the tread drawn instead
    (tyre,) = wheel["cylinders"]
    d, w = 2 * robot.wheel_radius_m, robot.wheel_width_m
    assert tyre["size"] == pytest.approx({"x": d, "y": d, "z": w})
    assert len(wheel["cubes"]) == 1  # the spoke that shows the wheel turn

"""The robot drawn in Foxglove: one ``foxglove.SceneEntity`` per body, from the compiled MJCF.

:func:`robot_scene_update` reads the geoms of the robot's bodies (the chassis and everything
below it) from an ``MjModel`` (type, size, local pose, colour) and turns each into Foxglove
primitives: a box into a cube, a sphere or an ellipsoid into a sphere, a cylinder into a
cylinder, a capsule into a cylinder with a sphere at each end, a mesh into a triangle list.
Each body's entity is attached to a frame that ``/tf`` publishes, with ``frame_locked`` true
and lifetime zero, so one message at the start of the log draws the robot moving for the whole
run. A body whose own frame ``/tf`` does not publish rides with its nearest ancestor that it
does publish, at the pose it has in the model's reference configuration (``qpos0``: the
static ride): on the MuJoCo plant that is the driving pulley (its disc turns about its own
axis, which no one can see); on the reference plant, which has no suspension, the arms and
pulleys on the chassis.

What is drawn is what MuJoCo's viewer shows by default (the geom groups ``mjvOption``
shows: 0-2, the visual geoms), plus each collision geom (a hidden group) that no visual geom
of its body stands in for. A visual geom stands in for a collision geom when it is centred on
the same point of the body with the same radius (``size[0]``): the tread cylinder stands in for
a sphere or ellipsoid tyre, which would otherwise show as a ball wider than the wheel; the
chassis box and a cylinder tyre have no stand-in and are drawn. Geoms with zero alpha and the
types that are not robot parts (plane, heightfield, SDF) are not drawn; :func:`robot_scene_update`
names them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import mujoco
import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.log.mcap import scene
from ssmr_mj.robot import names

ROBOT_TOPIC = "/robot"
"""The topic of the robot's ``foxglove.SceneUpdate`` (written once, at the start)."""

ENTITY_PREFIX = "robot/"
"""Entity ids are this plus the body name (``robot/chassis``, ``robot/fl_wheel``...)."""

_GEOM = mujoco.mjtGeom
_SHOWN_GROUPS = frozenset(int(g) for g in np.flatnonzero(mujoco.MjvOption().geomgroup))
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)  # MuJoCo's geom default


def _geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The colour MuJoCo draws: the geom's rgba, or its material's if the rgba is the default."""
    rgba = model.geom_rgba[geom]
    material = int(model.geom_matid[geom])
    if material >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        return model.mat_rgba[material]
    return rgba


def _stood_in_for(model: mujoco.MjModel, geom: int, siblings: list[int]) -> bool:
    """Whether ``geom`` is a hidden (collision) geom that a shown geom of its body replaces."""
    if int(model.geom_group[geom]) in _SHOWN_GROUPS:
        return False
    return any(
        int(model.geom_group[other]) in _SHOWN_GROUPS
        and np.allclose(model.geom_pos[other], model.geom_pos[geom], rtol=0, atol=1e-9)
        and math.isclose(model.geom_size[other][0], model.geom_size[geom][0], abs_tol=1e-9)
        for other in siblings
        if other != geom
    )


def _subtree(model: mujoco.MjModel, root: int) -> list[int]:
    """Returns ``root`` and its descendants, in body order."""
    inside = {root}
    for body in range(root + 1, model.nbody):
        if int(model.body_parentid[body]) in inside:
            inside.add(body)
    return sorted(inside)


def _primitives(
    model: mujoco.MjModel, geom: int, position: np.ndarray, quat: np.ndarray
) -> dict[str, list[dict[str, Any]]] | None:
    """Returns the Foxglove primitives of one geom at ``position``/``quat`` (None: not drawn)."""
    kind = int(model.geom_type[geom])
    size = model.geom_size[geom]
    rgba = _geom_rgba(model, geom)
    at = scene.pose(position, quat)
    if kind == _GEOM.mjGEOM_BOX:
        return {"cubes": [scene.cube(at, 2 * size, rgba)]}
    if kind == _GEOM.mjGEOM_SPHERE:
        return {"spheres": [scene.sphere(at, [2 * size[0]] * 3, rgba)]}
    if kind == _GEOM.mjGEOM_ELLIPSOID:
        return {"spheres": [scene.sphere(at, 2 * size, rgba)]}
    if kind in (_GEOM.mjGEOM_CYLINDER, _GEOM.mjGEOM_CAPSULE):
        radius, half = float(size[0]), float(size[1])
        out = {"cylinders": [scene.cylinder(at, (2 * radius, 2 * radius, 2 * half), rgba)]}
        if kind == _GEOM.mjGEOM_CAPSULE:
            axis = np.zeros(3)
            mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, half]), quat)
            out["spheres"] = [
                scene.sphere(scene.pose(position + s * axis, quat), [2 * radius] * 3, rgba)
                for s in (-1.0, 1.0)
            ]
        return out
    if kind == _GEOM.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        faces = model.mesh_face[f0 : f0 + nf]  # indices into this mesh's own vertices
        return {"triangles": [scene.triangle_list(at, model.mesh_vert[v0 : v0 + nv], faces, rgba)]}
    return None


def _relative(
    frame_pos: np.ndarray, frame_quat: np.ndarray, pos: np.ndarray, quat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (pos, quat) of a world pose seen from the frame at (frame_pos, frame_quat)."""
    inverse = np.zeros(4)
    mujoco.mju_negQuat(inverse, frame_quat)
    local_pos = np.zeros(3)
    mujoco.mju_rotVecQuat(local_pos, pos - frame_pos, inverse)
    local_quat = np.zeros(4)
    mujoco.mju_mulQuat(local_quat, inverse, quat)
    return local_pos, local_quat


def robot_scene_update(
    model: mujoco.MjModel,
    frames: Iterable[str],
    *,
    t_ns: int = 0,
    root: str = names.CHASSIS,
) -> tuple[dict[str, Any], list[str]]:
    """Builds the SceneUpdate that draws the robot's geoms on the ``/tf`` frames ``frames``.

    Args:
        model: the compiled model (the plant's own, or one built from its ``RobotParams``).
        frames: the child frame ids ``/tf`` publishes; each is a body name, and ``root`` must
            be one of them.
        t_ns: timestamp of the entities, ns of simulation time.
        root: the robot's root body; its subtree is drawn.

    Returns:
        (the SceneUpdate as a dict: one entity ``robot/<body>`` per body with drawn geoms,
        in ``frame_id`` the body's own frame or its nearest published ancestor's; the names
        of the geoms not drawn, with their reason).

    Raises:
        ConfigError: ``root`` is not a body of the model or not among ``frames``.
    """
    published = set(frames)
    try:
        root_id = model.body(root).id
    except KeyError:
        raise ConfigError(f"robot scene: the model has no body {root!r}") from None
    if root not in published:
        raise ConfigError(f"robot scene: /tf publishes no frame for the root body {root!r}")
    data = mujoco.MjData(model)  # at qpos0: the reference configuration
    mujoco.mj_kinematics(model, data)
    bodies = _subtree(model, root_id)
    by_body: dict[int, list[int]] = {b: [] for b in bodies}
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        if body in by_body:
            by_body[body].append(geom)
    entities, skipped = [], []
    for body in bodies:
        frame = body
        while model.body(frame).name not in published:
            frame = int(model.body_parentid[frame])
        lists: dict[str, list[dict[str, Any]]] = {}
        for geom in by_body[body]:
            name = model.geom(geom).name or f"geom {geom}"
            if _geom_rgba(model, geom)[3] <= 0:
                skipped.append(f"{name} (transparent)")
                continue
            if _stood_in_for(model, geom, by_body[body]):
                continue  # its visual stand-in is drawn instead
            if frame == body:  # exact: the geom's own offset in its body
                pos, quat = model.geom_pos[geom].copy(), model.geom_quat[geom].copy()
            else:
                world_quat = np.zeros(4)
                mujoco.mju_mat2Quat(world_quat, data.geom_xmat[geom])
                pos, quat = _relative(
                    data.xpos[frame], data.xquat[frame], data.geom_xpos[geom], world_quat
                )
            prims = _primitives(model, geom, pos, quat)
            if prims is None:
                skipped.append(f"{name} ({_GEOM(int(model.geom_type[geom])).name})")
                continue
            for key, items in prims.items():
                lists.setdefault(key, []).extend(items)
        if lists:
            entities.append(
                scene.entity(
                    t_ns,
                    ENTITY_PREFIX + model.body(body).name,
                    model.body(frame).name,
                    frame_locked=True,
                    **lists,
                )
            )
    return {"deletions": [], "entities": entities}, skipped

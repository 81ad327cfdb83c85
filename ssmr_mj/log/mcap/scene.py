"""``foxglove.SceneUpdate`` messages: the terrain, the reference path, and primitives.

The terrain is one triangle mesh, the path a line strip; the primitives (cubes, spheres,
cylinders, triangle lists) are what ``ssmr_mj.log.robot_scene`` builds the robot from.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import orjson

from ssmr_mj.log.mcap import jsonsafe
from ssmr_mj.log.mcap.encoding import timestamp

TERRAIN_MAX_POINTS = 16_384
"""Default vertex budget of the terrain mesh (128 x 128): about 1 MB of JSON, 0.2 MB zstd."""

_IDENTITY_POSE = {
    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
}
_TERRAIN_COLOR = {"r": 0.6, "g": 0.6, "b": 0.5, "a": 1.0}
# Placeholders terrain_update_json puts where its pre-encoded lists go (no id holds them).
_SLOT_POINTS = "\x00points\x00"
_SLOT_COLORS = "\x00colors\x00"
_SLOT_INDICES = "\x00indices\x00"
_LOW = np.array([0.30, 0.36, 0.30])  # colour of the lowest terrain, r g b
_HIGH = np.array([0.85, 0.80, 0.65])  # colour of the highest terrain


PRIMITIVE_FIELDS = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts")
"""The primitive lists of a ``foxglove.SceneEntity`` (``models`` is always empty here)."""


def entity(
    t_ns: int,
    entity_id: str,
    frame_id: str,
    *,
    frame_locked: bool = False,
    **primitives: list,
) -> dict[str, Any]:
    """Returns a ``foxglove.SceneEntity`` that stays until replaced (lifetime zero).

    Args:
        t_ns: timestamp, ns of simulation time.
        entity_id: its id (a later entity with the same id replaces it).
        frame_id: the frame its primitives' poses are in.
        frame_locked: follow ``frame_id`` as it moves (True), or keep the place it had in the
            fixed frame at ``t_ns`` (False).
        **primitives: lists named as in :data:`PRIMITIVE_FIELDS` (``cubes=[...]``...).

    Raises:
        ValueError: a keyword is not one of :data:`PRIMITIVE_FIELDS`.
    """
    unknown = set(primitives) - set(PRIMITIVE_FIELDS)
    if unknown:
        raise ValueError(f"scene entity {entity_id!r}: unknown primitive lists {sorted(unknown)}")
    out: dict[str, Any] = {
        "timestamp": timestamp(t_ns),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},  # zero: stays until replaced
        "frame_locked": bool(frame_locked),
        "metadata": [],
    }
    for name in PRIMITIVE_FIELDS:
        out[name] = primitives.get(name, [])
    out["models"] = []
    return out


def pose(position_m: Any, quat_wxyz: Any) -> dict[str, Any]:
    """Returns a ``foxglove.Pose`` from a position (3,), m, and a w, x, y, z quaternion (4,)."""
    x, y, z = (float(v) for v in position_m)
    w, qx, qy, qz = (float(v) for v in quat_wxyz)
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": qx, "y": qy, "z": qz, "w": w},
    }


def color(rgba: Any) -> dict[str, float]:
    """Returns a ``foxglove.Color`` from r, g, b, a in 0..1."""
    r, g, b, a = (float(v) for v in rgba)
    return {"r": r, "g": g, "b": b, "a": a}


def _size(size_m: Any) -> dict[str, float]:
    x, y, z = (float(v) for v in size_m)
    return {"x": x, "y": y, "z": z}


def cube(pose_: dict[str, Any], size_m: Any, rgba: Any) -> dict[str, Any]:
    """Returns a ``foxglove.CubePrimitive``: a box of full edge lengths ``size_m`` (3,), m."""
    return {"pose": pose_, "size": _size(size_m), "color": color(rgba)}


def sphere(pose_: dict[str, Any], size_m: Any, rgba: Any) -> dict[str, Any]:
    """Returns a ``foxglove.SpherePrimitive``: an ellipsoid of diameters ``size_m`` (3,), m."""
    return {"pose": pose_, "size": _size(size_m), "color": color(rgba)}


def cylinder(pose_: dict[str, Any], size_m: Any, rgba: Any) -> dict[str, Any]:
    """Returns a ``foxglove.CylinderPrimitive`` along its z axis, bounding box ``size_m``, m."""
    return {
        "pose": pose_,
        "size": _size(size_m),
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": color(rgba),
    }


def triangle_list(
    pose_: dict[str, Any], points_m: np.ndarray, indices: np.ndarray, rgba: Any
) -> dict[str, Any]:
    """Returns a ``foxglove.TriangleListPrimitive`` of one colour.

    Args:
        pose_: origin of the points.
        points_m: (n x 3) vertices, m.
        indices: (k x 3) vertex indices of the triangles (counter-clockwise seen from outside).
        rgba: the colour.
    """
    return {
        "pose": pose_,
        "points": [
            {"x": x, "y": y, "z": z} for x, y, z in np.asarray(points_m, dtype=float).tolist()
        ],
        "color": color(rgba),
        "colors": [],
        "indices": np.asarray(indices, dtype=np.int64).ravel().tolist(),
    }


def decimation_indices(n: int, stride: int) -> np.ndarray:
    """Returns every ``stride``-th index of ``range(n)``, always keeping the last one.

    Keeping the last sample keeps the decimated mesh's extent equal to the heightfield's.
    The same indices as ``np.unique(np.r_[np.arange(0, n, stride), n - 1])``, without the
    ``numpy.ma`` import ``np.unique`` costs on its first call (10-20 ms of a logged run).
    """
    indices = np.arange(0, n, stride)
    if indices[-1] != n - 1:
        indices = np.append(indices, n - 1)
    return indices


def terrain_stride(nx: int, ny: int, max_points: int) -> int:
    """Returns the smallest stride that brings an ``nx x ny`` grid within ``max_points``."""
    stride = max(1, math.ceil(math.sqrt(nx * ny / max_points)))
    while len(decimation_indices(nx, stride)) * len(decimation_indices(ny, stride)) > max_points:
        stride += 1
    return stride


def terrain_update(
    t_ns: int,
    xs: np.ndarray,
    ys: np.ndarray,
    z: np.ndarray,
    *,
    max_points: int = TERRAIN_MAX_POINTS,
    frame_id: str = "world",
    entity_id: str = "terrain",
) -> tuple[dict[str, Any], int]:
    """Builds a SceneUpdate holding a heightfield as one indexed triangle list.

    The grid is subsampled (every k-th row and column, the last ones kept) until it has at most
    ``max_points`` vertices; vertices are coloured by height.

    Args:
        t_ns: timestamp, ns of simulation time.
        xs: (nx,) increasing x coordinates of the grid columns, m.
        ys: (ny,) increasing y coordinates of the grid rows, m.
        z: (ny x nx) heights, m: ``z[i, j]`` is at ``(xs[j], ys[i])`` (MuJoCo's hfield row order,
            numpy's ``meshgrid`` default).
        max_points: vertex budget.
        frame_id: frame of the coordinates.
        entity_id: entity id (a later update with the same id replaces it).

    Returns:
        (the SceneUpdate message as a dict, the decimation stride used).

    Raises:
        ValueError: the shapes do not match or the grid is smaller than 2 x 2.
    """
    mesh = _terrain_mesh(xs, ys, z, max_points)
    points = [
        {"x": x, "y": y, "z": h}
        for x, y, h in zip(mesh.x.tolist(), mesh.y.tolist(), mesh.z.tolist(), strict=True)
    ]
    colors = [{"r": r, "g": g, "b": b, "a": 1.0} for r, g, b in mesh.rgb.tolist()]
    update = _terrain_scene(t_ns, frame_id, entity_id, points, colors, mesh.indices.tolist())
    return update, mesh.stride


def _terrain_scene(
    t_ns: int, frame_id: str, entity_id: str, points: Any, colors: Any, indices: Any
) -> dict[str, Any]:
    """The SceneUpdate of one indexed triangle list (both terrain encoders' message)."""
    triangles = {
        "pose": _IDENTITY_POSE,
        "points": points,
        "color": dict(_TERRAIN_COLOR),
        "colors": colors,
        "indices": indices,
    }
    return {
        "deletions": [],
        "entities": [entity(t_ns, entity_id, frame_id, triangles=[triangles])],
    }


def terrain_update_json(
    t_ns: int,
    xs: np.ndarray,
    ys: np.ndarray,
    z: np.ndarray,
    *,
    max_points: int = TERRAIN_MAX_POINTS,
    frame_id: str = "world",
    entity_id: str = "terrain",
) -> tuple[bytes, int, int]:
    """:func:`terrain_update` encoded: the bytes ``jsonsafe.dumps`` writes for it, faster.

    The vertices and colours are written through one orjson call over their numbers and one
    bytes template (``{"x":%b,"y":%b,"z":%b}`` per vertex) instead of 33,000 dicts: 3-4 ms
    against 25-30 ms for the ISO C mesh. orjson writes a float64 array's numbers as it writes
    the same Python floats (the shortest round-trip text, ``null`` for a non-finite one).

    Returns:
        (the JSON message, how many non-finite heights were written as ``null``, the stride).

    Raises:
        ValueError: as :func:`terrain_update`.
    """
    mesh = _terrain_mesh(xs, ys, z, max_points)
    n = mesh.x.size
    xyz = orjson.dumps(
        np.column_stack((mesh.x, mesh.y, mesh.z)).ravel(), option=orjson.OPT_SERIALIZE_NUMPY
    )
    rgb = orjson.dumps(mesh.rgb.ravel(), option=orjson.OPT_SERIALIZE_NUMPY)
    points = b",".join([b'{"x":%b,"y":%b,"z":%b}'] * n) % tuple(xyz[1:-1].split(b","))
    colors = b",".join([b'{"r":%b,"g":%b,"b":%b,"a":1.0}'] * n) % tuple(rgb[1:-1].split(b","))
    update = _terrain_scene(t_ns, frame_id, entity_id, _SLOT_POINTS, _SLOT_COLORS, _SLOT_INDICES)
    skeleton = jsonsafe.dumps(update)[0]
    slots = (_SLOT_POINTS, _SLOT_COLORS, _SLOT_INDICES)
    if any(skeleton.count(orjson.dumps(slot)) != 1 for slot in slots):  # an id holding one
        update, stride = terrain_update(
            t_ns, xs, ys, z, max_points=max_points, frame_id=frame_id, entity_id=entity_id
        )
        data, bad = jsonsafe.dumps(update)
        return data, bad, stride
    parts: list[bytes | str] = []
    for slot in slots:
        before, _, skeleton = skeleton.partition(orjson.dumps(slot))
        parts += (before, slot)
    texts = {
        _SLOT_POINTS: (b"[", points, b"]"),
        _SLOT_COLORS: (b"[", colors, b"]"),
        _SLOT_INDICES: (orjson.dumps(mesh.indices, option=orjson.OPT_SERIALIZE_NUMPY),),
    }
    pieces = [piece for part in parts for piece in (texts[part] if type(part) is str else (part,))]
    return b"".join([*pieces, skeleton]), xyz.count(b"null"), mesh.stride


class _TerrainMesh(NamedTuple):
    x: np.ndarray  # (n,) vertex x, m
    y: np.ndarray  # (n,) vertex y, m
    z: np.ndarray  # (n,) vertex height, m
    rgb: np.ndarray  # (n, 3) vertex colours, rounded to 4 decimals
    indices: np.ndarray  # (6 (rows - 1) (cols - 1),) int64 triangle corners
    stride: int


def _terrain_mesh(xs: Any, ys: Any, z: Any, max_points: int) -> _TerrainMesh:
    """The decimated grid of :func:`terrain_update`: vertices, colours, triangles."""
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    z = np.asarray(z, dtype=float)
    if xs.ndim != 1 or ys.ndim != 1 or z.shape != (ys.size, xs.size):
        raise ValueError(
            f"terrain: z must be (len(ys), len(xs)) = ({ys.size}, {xs.size}), got {z.shape}"
        )
    if xs.size < 2 or ys.size < 2:
        raise ValueError(f"terrain: need at least a 2 x 2 grid, got {ys.size} x {xs.size}")
    stride = terrain_stride(xs.size, ys.size, max_points)
    ix = decimation_indices(xs.size, stride)
    iy = decimation_indices(ys.size, stride)
    gx, gy = np.meshgrid(xs[ix], ys[iy])
    gz = z[np.ix_(iy, ix)]
    nx = ix.size
    finite = gz[np.isfinite(gz)]
    low, high = (finite.min(), finite.max()) if finite.size else (0.0, 0.0)
    level = np.clip((gz.ravel() - low) / (high - low), 0.0, 1.0) if high > low else gz.ravel() * 0
    level = np.nan_to_num(level)
    rgb = _LOW + level[:, None] * (_HIGH - _LOW)
    # Two counter-clockwise triangles per cell: (i, i+1, i+nx) and (i+1, i+nx+1, i+nx).
    corner = (np.arange(iy.size - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    quads = np.stack(
        [corner, corner + 1, corner + nx, corner + 1, corner + nx + 1, corner + nx], axis=1
    )
    return _TerrainMesh(gx.ravel(), gy.ravel(), gz.ravel(), rgb.round(4), quads.ravel(), stride)


def path_update(
    t_ns: int,
    points: np.ndarray,
    *,
    z_m: float = 0.02,
    thickness_m: float = 0.03,
    color: tuple[float, float, float, float] = (0.1, 0.5, 1.0, 1.0),
    frame_id: str = "world",
    entity_id: str = "reference_path",
) -> dict[str, Any]:
    """Builds a SceneUpdate holding a path as a line strip.

    Args:
        t_ns: timestamp, ns of simulation time.
        points: (n x 2) x, y or (n x 3) x, y, z points, m.
        z_m: height given to (n x 2) points, m (slightly above flat ground so it stays visible).
        thickness_m: line width, m.
        color: r, g, b, a in 0..1.
        frame_id: frame of the points.
        entity_id: entity id (a later update with the same id replaces it).

    Returns:
        The SceneUpdate message as a dict.

    Raises:
        ValueError: ``points`` is not (n x 2) or (n x 3).
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"path: points must be (n x 2) or (n x 3), got {points.shape}")
    if points.shape[1] == 2:
        points = np.column_stack([points, np.full(len(points), z_m)])
    line = {
        "type": 0,  # LINE_STRIP
        "pose": _IDENTITY_POSE,
        "thickness": float(thickness_m),
        "scale_invariant": False,
        "points": [{"x": x, "y": y, "z": z} for x, y, z in points.tolist()],
        "color": dict(zip("rgba", map(float, color), strict=True)),
        "colors": [],
        "indices": [],
    }
    return {"deletions": [], "entities": [entity(t_ns, entity_id, frame_id, lines=[line])]}

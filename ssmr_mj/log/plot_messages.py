"""The plotting channels of a control period, every number of them formatted in one call.

A plotting period (every ``plot_every``-th, docs/logging.md) writes ``/command``, ``/tf``,
``/wheels``, ``/body``, ``/pose``, ``/reference_pose``, ``/controller`` and ``/tracking``.
:class:`PlotMessages` lays their numbers out in one float64 buffer (but the controller's
internals, whose fields are the controller's), formats them with one orjson call (instead of one a
message) and fills each message's template with its slice of the texts: the same bytes as each
message encoded alone (``FlatEncoder.template`` is derived from the
fields of the message's own encoder). docs/performance.md, "Fifth round: the recorder".
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.log.mcap import jsonsafe, yaw_quat_wxyz
from ssmr_mj.log.mcap.encoding import (
    FlatEncoder,
    NumberTemplate,
    json_string,
    number_texts,
    pose_template,
)
from ssmr_mj.log.mcap.schemas import BODY_FIELDS, COMMAND_FIELDS, WHEEL_FIELDS
from ssmr_mj.plants.observation import Observation
from ssmr_mj.robot import names
from ssmr_mj.robot.params import WHEELS, RobotParams

TRACKING_NAMES: tuple[tuple[str, str], ...] = (
    ("e_x_m", "tracked point o_z minus reference o_d, world x, m"),
    ("e_y_m", "the same, world y, m"),
    ("along_track_m", "error along the reference velocity, m (positive: ahead)"),
    ("cross_track_m", "error normal to it, m (positive: left)"),
    ("heading_rad", "yaw minus the reference direction, rad, wrapped to (-pi, pi]"),
    ("distance_m", "|o_z - o_d|, m"),
    ("speed_mps", "forward speed v_x minus the reference speed, m/s"),
    ("yaw_rate_radps", "yaw rate minus the reference yaw rate, rad/s"),
)
"""``/tracking`` fields (the names docs/metrics.md uses)."""

_TWO_PI = 2.0 * math.pi
_FLOAT64 = np.dtype(np.float64)
_NULL = b"null"


# --------------------------------------------------------------------------------------------
# encoders of the per-period messages
# --------------------------------------------------------------------------------------------
class TransformsEncoder:
    """``foxglove.FrameTransforms`` for a fixed list of (parent, child) frames, one template.

    Args:
        frames: (parent, child) frame ids in message order.
    """

    _STAMP = "\x00"  # where the timestamp goes: a JSON string literal never holds a raw NUL

    def __init__(self, frames: list[tuple[str, str]]) -> None:
        self.frames = list(frames)

        def literal(text: str) -> str:
            return json_string(text).replace("{", "{{").replace("}", "}}")

        one = (
            '{{"timestamp":' + self._STAMP + ',"parent_frame_id":PARENT,"child_frame_id":CHILD,'
            '"translation":{{"x":{},"y":{},"z":{}}},"rotation":{{"x":{},"y":{},"z":{},"w":{}}}}}'
        )
        parts = [one.replace("PARENT", literal(p)).replace("CHILD", literal(c)) for p, c in frames]
        self._template = NumberTemplate('{{"transforms":[' + ",".join(parts) + "]}}")
        self.buffer = np.zeros((len(self.frames), 7))
        """(n, 7) rows: x, y, z (m), qx, qy, qz, qw: fill, then :meth:`message`."""

    def share(self, rows: np.ndarray) -> None:
        """Makes ``rows`` (an (n, 7) view of a larger buffer) the buffer, with its numbers."""
        rows[...] = self.buffer
        self.buffer = rows

    def message(self, t_ns: int, texts: Sequence[bytes]) -> bytes:
        """Returns the message at ``t_ns`` from the number texts of :attr:`buffer`, row by row."""
        stamp = b'{"sec":%d,"nsec":%d}' % divmod(t_ns, 1_000_000_000)
        return self._template.fill_texts(texts).replace(b"\x00", stamp)


class _LazyFlat:
    """A FlatEncoder whose fields come from the first mapping it sees (controller internals).

    Arrays of more than one dimension are written flat (row by row). Falls back to ``None``
    (the caller uses ``jsonsafe``) whenever the names or sizes change.
    """

    def __init__(self) -> None:
        self._keys: tuple[str, ...] | None = None
        self._encoder: FlatEncoder | None = None
        self._flatten: tuple[int, ...] = ()

    def encode(self, values: Mapping[str, Any]) -> tuple[bytes, int] | None:
        keys = tuple(values)
        if keys != self._keys:
            self._keys = keys
            try:
                fields = [(k, 0 if np.ndim(v) == 0 else int(np.size(v))) for k, v in values.items()]
                empty = any(
                    np.ndim(v) > 0 and n == 0
                    for (_, n), v in zip(fields, values.values(), strict=True)
                )
                self._encoder = None if empty else FlatEncoder(fields)
                self._flatten = tuple(i for i, v in enumerate(values.values()) if np.ndim(v) > 1)
            except (TypeError, ValueError):
                self._encoder = None
        if self._encoder is None:
            return None
        items = list(values.values())
        for i in self._flatten:
            items[i] = np.ravel(items[i])
        try:
            return self._encoder.encode(items)
        except (TypeError, ValueError):
            return None


# --------------------------------------------------------------------------------------------
# frames of each plant
# --------------------------------------------------------------------------------------------
def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of (n, 4) w, x, y, z quaternions, row by row."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=1,
    )


class _MujocoFrames:
    """world -> chassis (free joint), chassis -> <w>_arm (hinge), <w>_arm -> <w>_wheel (hinge).

    The child transforms are the bodies' fixed offsets turned about their hinge by the joint
    angle in ``qpos``, so they hold at the logged time exactly (``xpos``/``xquat`` would be one
    physics step old after ``mj_step``).
    """

    def __init__(self, sim: Any) -> None:
        m = sim.model
        self.qpos = sim.data.qpos
        self.root = int(m.jnt_qposadr[m.joint(names.ROOT_JOINT).id])
        frames = [("world", names.CHASSIS)]
        bodies, joints = [], []
        for w in WHEELS:
            frames.append((names.CHASSIS, names.arm(w)))
            bodies.append(names.arm(w))
            joints.append(names.hinge(w))
        for w in WHEELS:
            frames.append((names.arm(w), names.wheel(w)))
            bodies.append(names.wheel(w))
            joints.append(names.wheel(w))
        for body, joint in zip(bodies, joints, strict=True):
            if m.body(body).parentid[0] != m.body(frames[bodies.index(body) + 1][0]).id:
                raise ConfigError(f"log frames: body {body} is not a child of its frame parent")
            if np.any(m.joint(joint).pos != 0):
                raise ConfigError(f"log frames: joint {joint} is not at its body's origin")
        self.encoder = TransformsEncoder(frames)
        self.adr = np.array([int(m.jnt_qposadr[m.joint(j).id]) for j in joints])
        self.axis = np.array([m.joint(j).axis for j in joints])
        body_quat = np.array([m.body(b).quat for b in bodies])
        self.body_quat = None if np.all(body_quat == [1.0, 0.0, 0.0, 0.0]) else body_quat
        self.encoder.buffer[1:, 0:3] = [m.body(b).pos for b in bodies]
        r = self.root
        self._root_take = np.array([r, r + 1, r + 2, r + 4, r + 5, r + 6, r + 3])

    def root_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns the chassis position (3,) m and quaternion (4,) w, x, y, z."""
        q = self.root
        return self.qpos[q : q + 3], self.qpos[q + 3 : q + 7]

    def fill(self, obs: Observation) -> None:
        """Writes the frames at the current state into the encoder's buffer."""
        buf = self.encoder.buffer
        np.take(self.qpos, self._root_take, out=buf[0])  # x, y, z, then qx, qy, qz, qw
        half = np.take(self.qpos, self.adr)
        half *= 0.5
        s = np.sin(half)
        if self.body_quat is None:
            np.multiply(self.axis, s[:, None], out=buf[1:, 3:6])
            buf[1:, 6] = np.cos(half)
        else:
            joint = np.column_stack((np.cos(half), self.axis * s[:, None]))
            local = _quat_mul(self.body_quat, joint)
            buf[1:, 3:6] = local[:, 1:4]
            buf[1:, 6] = local[:, 0]


class _PlanarFrames:
    """world -> chassis (at wheel-axle height), chassis -> <w>_wheel, for planar plants."""

    def __init__(self, robot: RobotParams) -> None:
        frames = [("world", names.CHASSIS)] + [(names.CHASSIS, names.wheel(w)) for w in WHEELS]
        self.encoder = TransformsEncoder(frames)
        self.z_m = robot.wheel_radius_m
        for i in range(4):
            x, y = robot.wheel_contact_xy(i)
            self.encoder.buffer[1 + i, 0:3] = (x, y, 0.0)
        self._pos = np.zeros(3)
        self._quat = np.zeros(4)

    def root_pose(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Returns the chassis position (3,) m and quaternion (4,) w, x, y, z."""
        self._pos[:] = (obs.pose[0], obs.pose[1], self.z_m)
        self._quat[:] = yaw_quat_wxyz(float(obs.pose[2]))
        return self._pos, self._quat

    def fill(self, obs: Observation) -> None:
        """Writes the frames of ``obs`` into the encoder's buffer."""
        buf = self.encoder.buffer
        pos, quat = self.root_pose(obs)
        buf[0, 0:3] = pos
        buf[0, 3:6] = quat[1:4]
        buf[0, 6] = quat[0]
        half = 0.5 * np.asarray(obs.wheel_angle_rad)
        buf[1:, 4] = np.sin(half)  # about the body y axis
        buf[1:, 6] = np.cos(half)


Frames = _MujocoFrames | _PlanarFrames


def plant_frames(kind: str, plant: Any) -> Frames:
    """Returns the ``/tf`` frames of a plant: its MuJoCo bodies, or the planar robot's."""
    return _MujocoFrames(plant) if kind == "mujoco" else _PlanarFrames(plant.robot)


_TOPICS = (
    "/command", "/tf", "/wheels", "/body", "/pose", "/reference_pose", "/controller", "/tracking",
)  # fmt: skip
"""The plotting topics in the order :meth:`PlotMessages.messages` returns them."""

_OBSERVED = operator.attrgetter(*(name for name, _, _ in WHEEL_FIELDS + BODY_FIELDS))
"""The observation's arrays of ``/wheels`` then ``/body``, in their fields' order (one call)."""


class PlotMessages:
    """Encodes a plotting period's messages from one buffer of its numbers.

    The buffer holds, in order: the ``/tf`` rows (the frames fill them in place), the command,
    the ``/wheels`` and ``/body`` arrays, the reference pose (x, y, z, qx, qy, qz, qw) and the
    ``/tracking`` errors. ``/pose`` is the chassis row of ``/tf``: its very number texts.

    Args:
        frames: the plant's ``/tf`` frames (:func:`plant_frames`); their rows move into the
            buffer.
        channel_id: the log's channel id of a topic.
        lookahead_m: L, m (for the tracking errors).
    """

    def __init__(
        self, frames: Frames, channel_id: Callable[[str], int], lookahead_m: float
    ) -> None:
        self.frames = frames
        self.lookahead_m = float(lookahead_m)
        self._command = FlatEncoder([(n, k) for n, k, _ in COMMAND_FIELDS])
        self._wheels = FlatEncoder([(n, k) for n, k, _ in WHEEL_FIELDS])
        self._body = FlatEncoder([(n, k) for n, k, _ in BODY_FIELDS])
        self._tracking = FlatEncoder([(n, 0) for n, _ in TRACKING_NAMES]).template
        self._pose = pose_template("world")
        self._internals = _LazyFlat()
        tf = frames.encoder
        sizes = (
            tf.buffer.size,
            self._command.template.count,
            self._wheels.template.count,
            self._body.template.count,
            self._pose.count - 2,  # but sec and nsec
            self._tracking.count,
        )
        bounds = np.cumsum((0, *sizes)).tolist()
        self.numbers = np.zeros(bounds[-1])
        """Every number of the period's messages (but ``/controller``), filled each period."""
        tf.share(self.numbers[: bounds[1]].reshape(tf.buffer.shape))
        self._observed = self.numbers[bounds[1] : bounds[4]]  # command, /wheels, /body
        self._computed = slice(bounds[4], bounds[6])  # the reference pose, /tracking
        self._parts = tuple(slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True))
        self._ids = tuple(channel_id(topic) for topic in _TOPICS)

    def messages(
        self,
        t_ns: int,
        obs: Observation,
        command: np.ndarray,
        reference: tuple[np.ndarray, np.ndarray, np.ndarray],
        internals: Mapping[str, Any],
    ) -> tuple[list[tuple[int, str, bytes, int]], int]:
        """Returns the period's plotting messages in the log's order, and their non-finite count.

        Args:
            t_ns: simulation time, ns.
            obs: the period's observation.
            command: the controller's command (4,), N m.
            reference: the period's reference sample (position, velocity, acceleration).
            internals: the controller's internals.

        Returns:
            ((channel id, topic, JSON, non-finite count) each, the sum of the counts).
        """
        p, v, a = reference
        tf = self.frames.encoder
        self.frames.fill(obs)
        try:
            np.concatenate((command, *_OBSERVED(obs)), out=self._observed)
        except ValueError:  # a field of the wrong size: the checked encoders name it
            self._raise_named(obs, command)
            raise
        numbers = self.numbers
        vx, vy = float(v[0]), float(v[1])
        ref_yaw = math.atan2(vy, vx)
        qw, qx, qy, qz = yaw_quat_wxyz(ref_yaw)
        z = numbers[2]  # the reference pose is drawn at the chassis's height
        errors = self._errors(obs, p, v, a, ref_yaw)
        numbers[self._computed] = (float(p[0]), float(p[1]), z, qx, qy, qz, qw, *errors)
        texts, bad = number_texts(numbers)
        tf_texts, command_texts, wheels, body, ref, tracking = (texts[part] for part in self._parts)
        stamp = [b"%d" % (t_ns // 1_000_000_000), b"%d" % (t_ns % 1_000_000_000)]
        data = [
            self._command.template.fill_texts(command_texts),
            tf.message(t_ns, tf_texts),
            self._wheels.template.fill_texts(wheels),
            self._body.template.fill_texts(body),
            self._pose.fill_texts(stamp + tf_texts[:7]),
            self._pose.fill_texts(stamp + ref),
        ]
        if bad:
            counts = [part.count(_NULL) for part in (command_texts, tf_texts, wheels, body)]
            counts += [tf_texts[:7].count(_NULL), ref.count(_NULL)]
        else:
            counts = [0] * 6
        if type(command) is not np.ndarray or command.dtype != _FLOAT64:
            data[0], counts[0] = self._command.encode((command,))  # as orjson writes its type
        encoded = self._internals.encode(internals)
        controller, n_controller = jsonsafe.dumps(internals) if encoded is None else encoded
        data.append(controller)
        counts.append(n_controller)
        data.append(self._tracking.fill_texts(tracking))
        counts.append(tracking.count(_NULL) if bad else 0)
        return list(zip(self._ids, _TOPICS, data, counts, strict=True)), sum(counts)

    def _raise_named(self, obs: Observation, command: Any) -> None:
        """Raises the checked encoders' error, which names the field of the wrong size."""
        self._command.encode((command,))
        for encoder in (self._wheels, self._body):
            encoder.encode(tuple(getattr(obs, name) for name, _ in encoder.fields))

    def _errors(
        self, obs: Observation, p: np.ndarray, v: np.ndarray, a: np.ndarray, ref_yaw: float
    ) -> tuple[float, ...]:
        """Returns the ``TRACKING_NAMES`` values (the definitions of ssmr_mj.task.metrics)."""
        x, y, phi = obs.pose.tolist()
        v_x, _, omega = obs.body_velocity.tolist()
        e_x = x + self.lookahead_m * math.cos(phi) - float(p[0])
        e_y = y + self.lookahead_m * math.sin(phi) - float(p[1])
        vx, vy = float(v[0]), float(v[1])
        speed = math.hypot(vx, vy)
        if speed > 1e-9:
            tx, ty = vx / speed, vy / speed
            omega_ref = (vx * float(a[1]) - vy * float(a[0])) / (speed * speed)
        else:
            tx, ty, omega_ref = 1.0, 0.0, 0.0
        heading = (phi - ref_yaw + math.pi) % _TWO_PI - math.pi
        return (
            e_x,
            e_y,
            e_x * tx + e_y * ty,
            -e_x * ty + e_y * tx,
            heading,
            math.hypot(e_x, e_y),
            v_x - speed,
            omega - omega_ref,
        )

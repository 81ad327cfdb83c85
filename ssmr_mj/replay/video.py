"""A video of a logged run, rendered offscreen from the logged states (``--video``).

The robot is posed at each frame from the logged ``/tf`` (chassis pose, arm and wheel angles)
and ``/wheels`` (motor angles, for the pulleys), with ``mj_kinematics`` on the log's own
model (``model.mjb``; the reference plant, which has none, is drawn with the default MuJoCo
robot on flat ground). The reference path (blue) and the tracked point's trail (orange) are
drawn as capsules added to the scene (``mjv_connector``). Frames go to a GIF (Pillow) or an
MP4 (``imageio_ffmpeg.write_frames``, the ``video`` extra).

Rendering needs ``MUJOCO_GL=egl`` (or another offscreen backend) set before MuJoCo is
imported, which the ``ssmr`` command has done long before ``replay`` runs, so
:func:`render_video` renders in a child process (``python -m ssmr_mj.replay.video``) with
``MUJOCO_GL`` defaulting to ``egl``.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError
from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.replay.data import load_run
from ssmr_mj.replay.fastread import read_topics
from ssmr_mj.replay.verify import load_model
from ssmr_mj.robot import names
from ssmr_mj.robot.params import WHEELS
from ssmr_mj.robot.scene import build_spec, compile_spec
from ssmr_mj.robot.view import RobotView
from ssmr_mj.terrain import TerrainParams, ground_height

VIDEO_SUFFIXES = (".gif", ".mp4")
"""The formats ``--video`` writes."""


def ffmpeg_executable() -> str | None:
    """Returns the ffmpeg that MP4s are written with (imageio-ffmpeg's), or None without it."""
    try:
        import imageio_ffmpeg  # type: ignore[import-not-found]

        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError):
        return None


MAX_FPS = 120.0
"""Highest ``--fps``."""

MAX_SPEED = 100.0
"""Highest ``--speed`` (simulated seconds per video second)."""

MAX_FRAMES = 36_000
"""Most frames one video may have (30 minutes at 20 fps): rendering is ~10 ms a frame."""


def frame_times(t_s: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """Returns the simulation times of the frames: every ``speed / fps`` s over the log."""
    if t_s.size == 0:
        return np.zeros(0)
    span = float(t_s[-1] - t_s[0])
    count = math.floor(span * fps / speed + 1e-9) + 1
    if count > MAX_FRAMES:
        raise ConfigError(
            f"--video: {count} frames at {fps:g} fps and speed {speed:g}; at most {MAX_FRAMES} "
            "(lower --fps or raise --speed)"
        )
    return t_s[0] + np.arange(count) * (speed / fps)


def render_video(
    log_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    *,
    fps: float = 20.0,
    width: int = 640,
    height: int = 480,
    speed: float = 1.0,
) -> int:
    """Renders the run at ``log_path`` into ``out_path`` (.gif or .mp4) in a child process.

    Args:
        log_path: the run log.
        out_path: the video file; the suffix picks the format.
        fps: frames per second of the video.
        width: frame width, pixels.
        height: frame height, pixels.
        speed: simulated seconds per video second.

    Returns:
        The number of frames written.

    Raises:
        ConfigError: a bad suffix or size, no ffmpeg for .mp4, or the renderer failed.
    """
    out = Path(out_path)
    _check_options(out, fps, width, height, speed)
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("PYOPENGL_PLATFORM", env["MUJOCO_GL"] if env["MUJOCO_GL"] == "egl" else "")
    argv = [
        sys.executable,
        "-m",
        "ssmr_mj.replay.video",
        str(log_path),
        str(out),
        f"--fps={fps!r}",
        f"--width={width}",
        f"--height={height}",
        f"--speed={speed!r}",
    ]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
        last = lines[-1] if lines else f"exit code {done.returncode}"
        prefix = "ssmr_mj.errors.ConfigError: "
        if last.startswith(prefix):  # the renderer refused an input: pass its line on as is
            raise ConfigError(last.removeprefix(prefix))
        raise ConfigError(f"--video: rendering failed: {last}")
    return int(done.stdout.split()[-1])


def _check_options(out: Path, fps: float, width: int, height: int, speed: float) -> None:
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise ConfigError(f"--video {out}: the file must end in {' or '.join(VIDEO_SUFFIXES)}")
    if not (
        0 < fps <= MAX_FPS
        and 0 < speed <= MAX_SPEED
        and 16 <= width <= 4096
        and 16 <= height <= 4096
    ):
        raise ConfigError(
            f"--video: fps ({fps}) must be in (0, {MAX_FPS:g}], speed ({speed}) in "
            f"(0, {MAX_SPEED:g}], width and height in 16..4096 pixels (got {width} x {height})"
        )
    if out.suffix.lower() == ".mp4" and ffmpeg_executable() is None:
        raise ConfigError(
            "--video .mp4 needs imageio-ffmpeg: `pip install 'ssmr-mj[video]'`; or write a .gif"
        )


# --------------------------------------------------------------------------------------------
# the child process
# --------------------------------------------------------------------------------------------
class _Poser:
    """Sets ``qpos`` from one logged sample (``/tf`` message and ``/wheels`` motor angles)."""

    def __init__(self, model: Any, run: Any, planar: bool) -> None:

        m = model
        self.model = m
        self.planar = planar
        self.root = int(m.jnt_qposadr[m.joint(names.ROOT_JOINT).id])
        self.hinge = [int(m.jnt_qposadr[m.joint(names.hinge(w)).id]) for w in WHEELS]
        self.wheel = [int(m.jnt_qposadr[m.joint(names.wheel(w)).id]) for w in WHEELS]
        self.gear = [int(m.jnt_qposadr[m.joint(names.gearbox(w)).id]) for w in WHEELS]
        self.axis = np.array([m.joint(names.wheel(w)).axis for w in WHEELS])
        self.gearbox_ratio = run.robot.gearbox_ratio
        self.rest = None
        if planar:
            sim = Simulation(robot=run.robot)
            sim.reset(InitialState())
            self.rest = sim.data.qpos.copy()

    def pose(self, data: Any, tf: dict[str, Any], motor_angle: np.ndarray) -> None:
        q = data.qpos
        frames = tf["transforms"]
        base = frames[0]
        tr, rot = base["translation"], base["rotation"]
        r = self.root
        if self.rest is not None:
            q[:] = self.rest
            q[r : r + 3] = (tr["x"], tr["y"], self.rest[r + 2])
        else:
            q[r : r + 3] = (tr["x"], tr["y"], tr["z"])
        q[r + 3 : r + 7] = (rot["w"], rot["x"], rot["y"], rot["z"])
        by_child = {f["child_frame_id"]: f["rotation"] for f in frames[1:]}

        for i, w in enumerate(WHEELS):
            for adr, frame in ((self.hinge[i], names.arm(w)), (self.wheel[i], names.wheel(w))):
                rq = by_child.get(frame)
                if rq is not None:
                    along = rq["x"] * self.axis[i, 0] + rq["y"] * self.axis[i, 1]
                    along += rq["z"] * self.axis[i, 2]
                    q[adr] = 2.0 * math.atan2(along, rq["w"])
            q[self.gear[i]] = motor_angle[i] / self.gearbox_ratio


def _path_points(run: Any, max_points: int = 600) -> np.ndarray:
    ref = run.reference_pos_m
    step = max(1, math.ceil(len(ref) / max_points))
    pts = ref[::step]
    z = np.zeros(len(pts))
    terrain = run.settings.get("terrain")
    if terrain:
        params = TerrainParams.from_dict(terrain)
        z = np.asarray(ground_height(params, pts[:, 0], pts[:, 1]), dtype=float)
    return np.column_stack((pts, z + 0.02))


def _add_line(scene: Any, points: np.ndarray, rgba: tuple[float, ...], width_px: float) -> None:
    """Adds a polyline of ``mjGEOM_LINE`` segments (cheap to draw: no tessellation)."""
    import mujoco

    line = mujoco.mjtGeom.mjGEOM_LINE
    color = np.array(rgba, dtype=np.float32)
    zero, eye = np.zeros(3), np.eye(3).ravel()
    for a, b in zip(points[:-1], points[1:], strict=True):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, line, zero, zero, eye, color)
        mujoco.mjv_connector(geom, line, width_px, a, b)
        scene.ngeom += 1


def _frames(log_path: str, fps: float, width: int, height: int, speed: float):  # noqa: ANN202
    import mujoco

    run = load_run(log_path)
    topics = read_topics(log_path, ["/tf", "/wheels"]).topics
    if "/tf" not in topics or not topics["/tf"].messages:
        raise ConfigError(f"{log_path}: no /tf messages to pose the robot from")
    planar = run.settings.get("plant") != "mujoco"
    if planar:
        spec, _ = build_spec(run.robot)
        model = compile_spec(spec)
    else:
        model = load_model(run)
    data = mujoco.MjData(model)
    poser = _Poser(model, run, planar)
    tf = topics["/tf"]
    tf_t = tf.t_ns / 1e9
    wheels = topics["/wheels"]
    wheel_t = wheels.t_ns / 1e9
    motor = np.array([m["motor_angle_rad"] for m in wheels.messages], dtype=float)
    path = _path_points(run)
    oz = run.tracked_point_m
    view = RobotView(model, width, height)
    try:
        for t in frame_times(tf_t, fps, speed):
            i = min(int(np.searchsorted(tf_t, t + 1e-9, side="right")) - 1, len(tf_t) - 1)
            j = min(int(np.searchsorted(wheel_t, tf_t[i] + 1e-9, side="right")) - 1, len(motor) - 1)
            poser.pose(data, tf.messages[max(i, 0)], motor[max(j, 0)])
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)  # the tracking camera follows subtree_com
            mujoco.mj_camlight(model, data)
            view.update(data)
            _add_line(view.scene, path, (0.1, 0.4, 1.0, 1.0), 4.0)
            k = min(int(np.searchsorted(run.t_s, tf_t[i], side="right")), len(oz))
            trail = oz[: max(k, 2) : max(1, k // 300)]
            if len(trail) >= 2:
                z = np.full((len(trail), 1), path[0, 2] + 0.005)
                _add_line(view.scene, np.hstack((trail, z)), (1.0, 0.5, 0.0, 1.0), 3.0)
            yield view.render()
    finally:
        view.close()


def _write(frames: Any, out: Path, fps: float, width: int, height: int) -> int:
    count = 0
    if out.suffix.lower() == ".gif":
        from PIL import Image

        images = []
        for pixels in frames:
            images.append(Image.fromarray(pixels).quantize(colors=128))
            count += 1
        if not images:
            raise ConfigError("--video: the log has no frames")
        images[0].save(
            out,
            save_all=True,
            append_images=images[1:],
            duration=round(1000 / fps),
            loop=0,
            optimize=False,
        )
        return count
    return _write_mp4(frames, out, fps, width, height)


def _write_mp4(frames: Any, out: Path, fps: float, width: int, height: int) -> int:
    """Encodes RGB frames to H.264 through ``imageio_ffmpeg.write_frames``."""
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(
        str(out),
        (width, height),
        fps=fps,
        codec="libx264",  # named: imageio's default asks ffmpeg for its encoders first
        quality=None,  # ffmpeg's own default rate control (libx264: crf 23)
        # Pad odd sizes to even (yuv420p needs it) rather than let imageio rescale to 16s.
        macro_block_size=1,
        output_params=["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"],
        ffmpeg_log_level="error",
    )
    count = 0
    try:
        writer.send(None)
        for pixels in frames:
            writer.send(np.ascontiguousarray(pixels))
            count += 1
    except OSError as error:  # ffmpeg quit: imageio reports it as a broken pipe
        reason = str(error).strip().splitlines()[0]
        raise ConfigError(f"--video: ffmpeg failed writing {out}: {reason}") from None
    finally:
        writer.close()  # waits for ffmpeg to finish the file
    if count == 0:
        raise ConfigError("--video: the log has no frames")
    if not out.is_file() or out.stat().st_size == 0:
        raise ConfigError(f"--video: ffmpeg wrote no {out}")
    return count


def main(argv: list[str] | None = None) -> int:
    """The child process: renders and prints the number of frames."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m ssmr_mj.replay.video")
    parser.add_argument("log")
    parser.add_argument("out")
    parser.add_argument("--fps", type=float, default=20.0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--speed", type=float, default=1.0)
    args = parser.parse_args(argv)
    out = Path(args.out)
    _check_options(out, args.fps, args.width, args.height, args.speed)
    out.parent.mkdir(parents=True, exist_ok=True)
    count = _write(
        _frames(args.log, args.fps, args.width, args.height, args.speed),
        out,
        args.fps,
        args.width,
        args.height,
    )
    print(f"frames {count}")
    return 0


if __name__ == "__main__":
    # Nothing above imports MuJoCo (ssmr_mj and ssmr_mj.replay import lazily): this is early
    # enough for the renderer to pick the offscreen backend.
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())

"""The robot drawn offscreen: one camera and scene setup for ``--video`` and the Gymnasium env.

``RobotView`` renders a compiled robot model from a camera that follows the chassis (4 m
away, 40 degrees above the ground, from behind on the left), with shadows off and the
chassis box drawn although it is a collision geom that MuJoCo's default groups hide.

Rendering needs an offscreen OpenGL: ``MUJOCO_GL=egl`` (Mesa's software renderer on a machine
without a GPU) set before MuJoCo is first imported.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ssmr_mj.errors import ConfigError

CAMERA_DISTANCE_M = 4.0
CAMERA_ELEVATION_DEG = -40.0
CAMERA_AZIMUTH_DEG = 135.0


def _has_geom(model: Any, name: str) -> bool:
    try:
        model.geom(name)
    except KeyError:
        return False
    return True


class RobotView:
    """An offscreen renderer of one model, its camera tracking the chassis.

    Args:
        model: the compiled ``mujoco.MjModel`` (the robot's scene).
        width: frame width, px.
        height: frame height, px.
        max_geom: room in the scene for the model's geoms and what callers add.

    Raises:
        ConfigError: no offscreen OpenGL context could be made (one line, with the fix).
    """

    def __init__(self, model: Any, width: int, height: int, max_geom: int = 4000) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model = model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        try:
            self.renderer = mujoco.Renderer(model, height, width, max_geom=max_geom)
        except Exception as error:  # noqa: BLE001 - GL back ends raise many kinds
            raise ConfigError(
                f"rendering: no offscreen OpenGL ({type(error).__name__}: {error}); set "
                "MUJOCO_GL=egl before mujoco is imported"
            ) from None
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = model.body("chassis").id
        camera.distance = CAMERA_DISTANCE_M
        camera.elevation = CAMERA_ELEVATION_DEG
        camera.azimuth = CAMERA_AZIMUTH_DEG
        self.camera = camera
        self._shown = [model.geom("chassis_box").id] if _has_geom(model, "chassis_box") else []

    @property
    def scene(self) -> Any:
        """The ``mujoco.MjvScene`` of the last ``update`` (callers may add geoms to it)."""
        return self.renderer.scene

    def update(self, data: Any) -> None:
        """Builds the scene from ``data`` (its kinematics and subtree CoMs must be current)."""
        mujoco = self._mujoco
        self.renderer.update_scene(data, self.camera)
        # Shadows triple the time of Mesa's software renderer (0.19 vs 0.05 s a frame).
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        scene, model = self.renderer.scene, self.model
        for gid in self._shown:
            if scene.ngeom >= scene.maxgeom:
                return
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                int(model.geom_type[gid]),
                model.geom_size[gid],
                data.geom_xpos[gid],
                data.geom_xmat[gid],
                model.geom_rgba[gid].astype(np.float32),
            )
            scene.ngeom += 1

    def render(self) -> np.ndarray:
        """Returns the frame of the last ``update``: (height, width, 3) uint8 RGB."""
        return self.renderer.render()

    def close(self) -> None:
        """Frees the OpenGL context."""
        self.renderer.close()

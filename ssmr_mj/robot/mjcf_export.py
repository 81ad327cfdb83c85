"""Exports the robot and a flat scene as MJCF files (the snapshots kept in ``mjcf/``)."""

from __future__ import annotations

from pathlib import Path

import mujoco

import ssmr_mj.mjcf
from ssmr_mj.robot.model import add_robot
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.robot.scene import build_spec

ROBOT_FILE = "ssmr.xml"
"""The robot alone: chassis, arms, belts, wheels, dampers, motors, sensors."""
SCENE_FILE = "scene.xml"
"""The robot on flat ground with the default physics options."""


def robot_xml(robot: RobotParams | None = None) -> str:
    """Returns the robot alone as MJCF text."""
    spec = mujoco.MjSpec()
    spec.modelname = "ssmr"
    add_robot(spec, robot or RobotParams())
    spec.compile()
    return spec.to_xml()


def scene_xml(robot: RobotParams | None = None) -> str:
    """Returns the robot on flat ground, with the default physics options, as MJCF text."""
    spec, _ = build_spec(robot or RobotParams())
    spec.compile()
    return spec.to_xml()


def export_mjcf(out_dir: Path, robot: RobotParams | None = None) -> list[Path]:
    """Writes ``ssmr.xml`` and ``scene.xml`` into ``out_dir``; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in ((ROBOT_FILE, robot_xml(robot)), (SCENE_FILE, scene_xml(robot))):
        path = out_dir / name
        path.write_text(text)
        paths.append(path)
    return paths


def packaged_mjcf_dir() -> Path:
    """Returns the folder of the MJCF snapshots shipped with the package (or the checkout)."""
    return Path(ssmr_mj.mjcf.__file__).parent

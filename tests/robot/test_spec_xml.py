"""``spec_to_xml`` gives the text of ``MjSpec.to_xml``, byte for byte (it writes it once)."""

from __future__ import annotations

import mujoco
import pytest

import ssmr_mj.plants.mujoco  # noqa: F401 - sets the warning handler spec_to_xml checks for
from ssmr_mj.robot import scene
from ssmr_mj.robot.params import RobotParams
from ssmr_mj.robot.scene import build_spec, spec_to_xml
from ssmr_mj.terrain import make_terrain


@pytest.mark.parametrize("terrain", ["flat", "iso-c", "split-mu"])
def test_the_same_text_as_to_xml(terrain):
    spec, _ = build_spec(RobotParams(), make_terrain(terrain, seed=3))
    spec.compile()
    assert spec_to_xml(spec) == spec.to_xml()


def test_a_buffer_too_small_falls_back_to_to_xml(monkeypatch):
    spec, _ = build_spec(RobotParams(), make_terrain("flat"))
    spec.compile()
    monkeypatch.setattr(scene, "_buffer_size", lambda spec: 100)
    assert spec_to_xml(spec) == spec.to_xml()


def test_an_uncompiled_spec_gives_to_xml_s_text():
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="b")
    body.add_geom(size=[0.1, 0, 0])
    assert spec_to_xml(spec) == spec.to_xml()

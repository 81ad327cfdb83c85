"""Writes a throwaway installed distribution (a dist-info with entry points) into a folder."""

from pathlib import Path

PLUGIN_SOURCE = """
import numpy as np
from ssmr_mj.controller import Controller


class HoldStill(Controller):
    name = "hold_still"
    description = "test plug-in: constant small torque"

    def __init__(self, torque_nm=0.01):
        self.torque_nm = torque_nm

    def reset(self, context):
        pass

    def step(self, t, obs):
        return np.full(4, self.torque_nm)
"""


def write_plugin(root: Path, dist: str, entries: dict[str, str], module: str = "ssmr_test_plugin"):
    (root / f"{module}.py").write_text(PLUGIN_SOURCE)
    info = root / f"{dist}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = "\n".join(f"{name} = {target}" for name, target in entries.items())
    (info / "entry_points.txt").write_text(f"[ssmr_mj.controllers]\n{lines}\n")

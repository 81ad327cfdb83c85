"""Writes a throwaway installed distribution (a dist-info with entry points) into a folder.

The module it writes, ``ssmr_test_plugin``, holds plug-in controllers: ``HoldStill`` and
``Push`` implement the declared ``Controller`` interface (``Push`` with a registered gain
preset, the way a plug-in adds its own), ``KeywordGains`` has no gains dataclass, and the
others each get one member wrong, for the registry's one-line errors.
"""

from pathlib import Path

PLUGIN_SOURCE = """
from dataclasses import dataclass

import numpy as np

from ssmr_mj.task.controller import Controller
from ssmr_mj.controllers.presets import preset_values, register_presets


@dataclass(frozen=True)
class HoldStillGains:
    torque_nm: float = 0.01


class HoldStill(Controller):
    name = "hold_still"
    description = "test plug-in: constant small torque"
    gains_type = HoldStillGains

    def __init__(self, gains=None):
        self.gains = gains if gains is not None else HoldStillGains()

    def reset(self, context):
        pass

    def step(self, t, obs):
        return np.full(4, self.gains.torque_nm)


@dataclass(frozen=True)
class PushGains:
    preset: str = "gentle"
    torque_nm: float | None = None

    def __post_init__(self):
        preset_values(PushGains, self.preset)

    def torque(self):
        if self.torque_nm is not None:
            return self.torque_nm
        return preset_values(PushGains, self.preset)["torque_nm"]


register_presets(PushGains, {"gentle": {"torque_nm": 0.01}, "firm": {"torque_nm": 0.05}}, "push")


class Push(Controller):
    name = "push"
    description = "test plug-in: constant torque of a named preset"
    gains_type = PushGains

    def __init__(self, gains):
        self.gains = gains

    def reset(self, context):
        pass

    def step(self, t, obs):
        return np.full(4, self.gains.torque())


class KeywordGains(Controller):
    name = "keyword_gains"
    description = "test plug-in: keyword arguments, no gains dataclass"

    def __init__(self, torque_nm=0.01):
        self.torque_nm = torque_nm

    def reset(self, context):
        pass

    def step(self, t, obs):
        return np.full(4, self.torque_nm)


class Nameless(Controller):
    def reset(self, context):
        pass


@dataclass
class LooseGains:
    torque_nm: float = 0.01


class Unfrozen(HoldStill):
    name = "unfrozen"
    gains_type = LooseGains


class ForgetsGains(HoldStill):
    name = "forgets_gains"

    def __init__(self, gains=None):
        pass
"""


def write_plugin(root: Path, dist: str, entries: dict[str, str], module: str = "ssmr_test_plugin"):
    (root / f"{module}.py").write_text(PLUGIN_SOURCE)
    info = root / f"{dist}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = "\n".join(f"{name} = {target}" for name, target in entries.items())
    (info / "entry_points.txt").write_text(f"[ssmr_mj.controllers]\n{lines}\n")

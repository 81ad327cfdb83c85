"""Gain presets are registered data: the chassis tables, their resolution, registration errors."""

import math
from dataclasses import dataclass

import pytest

from ssmr_mj.controllers import chassis_arc
from ssmr_mj.controllers.chassis_arc import PRESET_KEYS, PRESETS, ChassisArcGains
from ssmr_mj.controllers.coordinated_arc import CoordinatedArcGains
from ssmr_mj.controllers.kinematic_pid import KinematicPidGains
from ssmr_mj.controllers.presets import (
    default_preset,
    preset_blocks,
    preset_names,
    preset_values,
    register_presets,
)
from ssmr_mj.errors import ConfigError


def test_chassis_presets_are_plain_tables_with_the_papers_numbers():
    assert preset_names(ChassisArcGains) == ("paper", "tuned")
    assert default_preset(ChassisArcGains) == "tuned" == ChassisArcGains().preset
    assert dict(preset_values(ChassisArcGains, "tuned")) == {"k_h_nspm": 200.0, "k_n_nspm": 600.0}
    assert dict(preset_values(ChassisArcGains, "paper")) == {"k_h_nspm": 4.6, "k_n_l2_nsm": 4.6}
    assert all(set(row) in PRESET_KEYS for row in PRESETS.values())
    with pytest.raises(TypeError):
        preset_values(ChassisArcGains, "tuned")["k_h_nspm"] = 1.0  # read-only


@pytest.mark.parametrize("lookahead_m", [0.1, 0.3, 0.45, 1.0])
def test_feedback_gains_resolve_to_the_numbers_of_before(lookahead_m):
    # the former code: paper (4.6, 4.6 / L^2), tuned (200, 600), overrides win; exact equality
    assert ChassisArcGains(preset="paper").feedback_gains(lookahead_m) == (
        chassis_arc.PAPER_GAIN,
        chassis_arc.PAPER_GAIN / lookahead_m**2,
    )
    assert ChassisArcGains().feedback_gains(lookahead_m) == (200.0, 600.0)
    both = ChassisArcGains(preset="paper", k_h_nspm=1.5, k_n_nspm=2.5)
    assert both.feedback_gains(lookahead_m) == (1.5, 2.5)


def test_unknown_chassis_preset_is_one_line_listing_the_names():
    with pytest.raises(ConfigError, match=r"^chassis preset 'fast'; allowed: paper, tuned$"):
        ChassisArcGains(preset="fast")


def test_preset_blocks_walk_the_nested_gains():
    assert preset_blocks(CoordinatedArcGains) == {"chassis": ("paper", "tuned")}
    assert preset_blocks(ChassisArcGains) == {"": ("paper", "tuned")}
    assert preset_blocks(KinematicPidGains) == {} == preset_blocks(None)


@dataclass(frozen=True)
class _Gains:
    preset: str = "a"
    k: float = 0.0


@dataclass(frozen=True)
class _NoPreset:
    k: float = 0.0


def test_registration_checks_the_table():
    register_presets(_Gains, {"a": {"k": 1.0}, "b": {"k": 2}}, "test")
    register_presets(_Gains, {"a": {"k": 1.0}, "b": {"k": 2}}, "test")  # same table: fine
    assert preset_names(_Gains) == ("a", "b") and preset_values(_Gains, "b")["k"] == 2
    with pytest.raises(ConfigError, match="registered twice"):
        register_presets(_Gains, {"a": {"k": 3.0}}, "test")
    with pytest.raises(ConfigError, match="'preset' field"):
        register_presets(_NoPreset, {"a": {"k": 1.0}}, "test")
    with pytest.raises(ConfigError, match="default preset 'a' is not in the table"):
        register_presets(_Gains, {"z": {"k": 1.0}}, "test")
    with pytest.raises(ConfigError, match=r"a\.k must be a finite number"):
        register_presets(_Gains, {"a": {"k": math.nan}}, "test")
    with pytest.raises(ConfigError, match="no registered gain presets"):
        preset_values(_NoPreset, "a")

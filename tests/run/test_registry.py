import dataclasses

import pytest
from plugin_fixture import write_plugin

from ssmr_mj.controllers.chassis_arc import ChassisArcGains
from ssmr_mj.controllers.coordinated_arc import CoordinatedArc
from ssmr_mj.errors import ConfigError
from ssmr_mj.run import registry
from ssmr_mj.run.registry import (
    BUILTINS,
    DISABLE_PLUGINS_ENV,
    allow_import,
    allowed_imports,
    available_controllers,
    create_controller,
    gain_presets,
    get_controller_class,
)
from ssmr_mj.task.controller import interface_problems


@pytest.mark.parametrize("name", list(BUILTINS))
def test_builtins_are_registered_and_build(name):
    cls = get_controller_class(name)
    assert cls.name == name and cls.description
    assert interface_problems(cls) == []
    assert dataclasses.is_dataclass(cls.gains_type)
    controller = create_controller(name)
    assert isinstance(controller, cls) and isinstance(controller.gains, cls.gains_type)
    assert controller.gains == cls.gains_type()


def test_gain_presets_name_the_blocks_that_take_one():
    assert gain_presets("kinematic_pid") == {}
    for name in ("dynamic_arc", "coordinated_arc"):
        assert gain_presets(name) == {"chassis": ("paper", "tuned")}


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(ConfigError) as info:
        create_controller("pid2")
    message = str(info.value)
    assert "\n" not in message
    for name in BUILTINS:
        assert name in message


def test_gains_from_nested_dicts_and_errors():
    c = create_controller(
        "coordinated_arc", {"chassis": {"preset": "paper"}, "belt": {"k_r_nmsprad": 2.0}}
    )
    assert isinstance(c, CoordinatedArc)
    assert c.gains.chassis == ChassisArcGains(preset="paper")
    assert c.gains.belt.k_r_nmsprad == 2.0
    with pytest.raises(ConfigError, match="unknown field"):
        create_controller("dynamic_arc", {"chasis": {}})
    with pytest.raises(ConfigError, match="preset"):
        create_controller("dynamic_arc", {"chassis": {"preset": "fast"}})
    c = create_controller("coordinated_arc", {"chassis": {"gamma": [0, 0, 1, 0, 1, 0]}})
    assert c.gains.chassis.gamma == (0, 0, 1, 0, 1, 0)


def test_module_class_path_resolves_only_once_allowed(monkeypatch):
    monkeypatch.setattr(registry, "_allowed_imports", {})
    target = "ssmr_mj.controllers.kinematic_pid:KinematicPid"
    with pytest.raises(ConfigError, match="--import-controller"):
        get_controller_class(target)
    assert allow_import(target).name == "kinematic_pid"
    assert get_controller_class(target).name == "kinematic_pid"
    assert allowed_imports() == (target,)
    with pytest.raises(ConfigError, match="cannot import"):
        allow_import("ssmr_mj.controllers.kinematic_pid:Nope")
    with pytest.raises(ConfigError, match="not a subclass"):
        allow_import("ssmr_mj.robot.params:RobotParams")


def test_entry_point_plugin_is_found_and_can_be_disabled(tmp_path, monkeypatch):
    write_plugin(tmp_path, "ssmr-test-plugin", {"hold_still": "ssmr_test_plugin:HoldStill"})
    monkeypatch.syspath_prepend(str(tmp_path))
    entries = available_controllers()
    assert entries["hold_still"].source.startswith("ssmr-test-plugin")
    c = create_controller("hold_still", {"torque_nm": 0.02})
    assert c.gains.torque_nm == 0.02 and type(c).gains_type is type(c.gains)
    monkeypatch.setenv(DISABLE_PLUGINS_ENV, "1")
    assert "hold_still" not in available_controllers()


def test_duplicate_names_raise(tmp_path, monkeypatch):
    write_plugin(tmp_path, "ssmr-dup-a", {"dynamic_arc": "ssmr_test_plugin:HoldStill"})
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match="defined twice"):
        available_controllers()


def _plugins(tmp_path, monkeypatch, names):
    write_plugin(tmp_path, "ssmr-iface", {n: f"ssmr_test_plugin:{c}" for n, c in names.items()})
    monkeypatch.syspath_prepend(str(tmp_path))


def test_plugin_presets_are_registered_data(tmp_path, monkeypatch):
    _plugins(tmp_path, monkeypatch, {"push": "Push", "keyword_gains": "KeywordGains"})
    assert gain_presets("push") == {"": ("gentle", "firm")}
    assert create_controller("push").gains.torque() == 0.01
    assert create_controller("push", {"preset": "firm"}).gains.torque() == 0.05
    with pytest.raises(ConfigError, match=r"push preset 'hard'; allowed: gentle, firm$"):
        create_controller("push", {"preset": "hard"})
    # no gains dataclass: keyword arguments, gains stays None
    c = create_controller("keyword_gains", {"torque_nm": 0.3})
    assert c.torque_nm == 0.3 and c.gains is None and gain_presets("keyword_gains") == {}


@pytest.mark.parametrize(
    ("cls", "fragment"),
    [
        ("Nameless", "missing or wrong step(), name (a non-empty str class attribute)"),
        ("Unfrozen", "gains_type (a frozen dataclass or None; this one is not frozen)"),
        ("ForgetsGains", "gains is None; the instance must set it to a HoldStillGains"),
    ],
)
def test_a_plugin_missing_a_member_gets_one_line_naming_it(tmp_path, monkeypatch, cls, fragment):
    _plugins(tmp_path, monkeypatch, {"broken": cls})
    assert "broken" in available_controllers()  # listing imports nothing
    with pytest.raises(ConfigError) as info:
        create_controller("broken")
    message = str(info.value)
    assert fragment in message and "\n" not in message

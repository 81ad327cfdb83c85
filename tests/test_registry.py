import pytest
from plugin_fixture import write_plugin

from ssmr_mj import registry
from ssmr_mj.controllers.chassis_arc import ChassisArcGains
from ssmr_mj.controllers.coordinated_arc import CoordinatedArc
from ssmr_mj.errors import ConfigError
from ssmr_mj.registry import (
    BUILTINS,
    DISABLE_PLUGINS_ENV,
    allow_import,
    allowed_imports,
    available_controllers,
    create_controller,
    get_controller_class,
)


@pytest.mark.parametrize("name", list(BUILTINS))
def test_builtins_are_registered_and_build(name):
    cls = get_controller_class(name)
    assert cls.name == name and cls.description
    assert isinstance(create_controller(name), cls)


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
        allow_import("ssmr_mj.params:RobotParams")


def test_entry_point_plugin_is_found_and_can_be_disabled(tmp_path, monkeypatch):
    write_plugin(tmp_path, "ssmr-test-plugin", {"hold_still": "ssmr_test_plugin:HoldStill"})
    monkeypatch.syspath_prepend(str(tmp_path))
    entries = available_controllers()
    assert entries["hold_still"].source.startswith("ssmr-test-plugin")
    c = create_controller("hold_still", {"torque_nm": 0.02})
    assert c.torque_nm == 0.02
    monkeypatch.setenv(DISABLE_PLUGINS_ENV, "1")
    assert "hold_still" not in available_controllers()


def test_duplicate_names_raise(tmp_path, monkeypatch):
    write_plugin(tmp_path, "ssmr-dup-a", {"dynamic_arc": "ssmr_test_plugin:HoldStill"})
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match="defined twice"):
        available_controllers()

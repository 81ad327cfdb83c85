"""Faults are objects: one protocol both plants implement, a registry, hooks the schedule calls."""

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from ssmr_mj import faults as legacy
from ssmr_mj.errors import ConfigError
from ssmr_mj.faults import (
    EVENT_TYPES,
    Event,
    EventPlant,
    MotorCommand,
    SensorFaultController,
    WheelTorqueLoss,
    check_supported,
)
from ssmr_mj.faults.base import param
from ssmr_mj.plants.base import (
    PLANT_CLASSES,
    Capability,
    FaultTarget,
    InitialState,
    plant_capabilities,
)
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.scenario.core import parse_scenario


def _rng():
    return np.random.default_rng(0)


def test_both_plants_are_fault_targets_and_declare_what_they_model():
    for plant in (Simulation(), ReferencePlant()):
        assert isinstance(plant, FaultTarget)
    assert plant_capabilities("mujoco") == frozenset(Capability)
    assert plant_capabilities("reference") == {
        Capability.PAYLOAD_MASS,
        Capability.GROUND_FRICTION,
        Capability.CHASSIS_WRENCH,
    }
    with pytest.raises(ConfigError, match="unknown plant 'tank'"):
        plant_capabilities("tank")


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda p: p.shift_belt("fl", 0.005), "the reference plant has no compliant belt"),
        (lambda p: p.scale_belt("fl", 0.1), "the reference plant has no compliant belt"),
        (lambda p: p.scale_damper("fl", 0.1), "the reference plant has no suspension damper"),
        (lambda p: p.set_payload(1.0, (0.1, 0, 0)), "the reference plant has no payload position"),
    ],
)
def test_reference_plant_refuses_what_it_does_not_model(call, message):
    with pytest.raises(ConfigError, match=message):
        call(ReferencePlant())


def test_restore_fault_defaults_undoes_every_operation_on_both_plants():
    sim, ref = Simulation(), ReferencePlant()
    m = sim.model
    saved = [m.body_mass.copy(), m.geom_friction.copy(), m.tendon_damping.copy()]
    for plant in (sim, ref):
        plant.set_payload(7.0)
        plant.set_ground_friction(0.2)
        plant.apply_chassis_wrench(10.0, -5.0, 1.0)
    sim.scale_damper("rr", 0.3)
    sim.scale_belt("fl", 0.1)
    for plant in (sim, ref):
        plant.restore_fault_defaults()
    for now, before in zip((m.body_mass, m.geom_friction, m.tendon_damping), saved, strict=True):
        np.testing.assert_array_equal(now, before)
    assert not sim.data.xfrc_applied.any()
    assert ref.tyre_friction == (0.6,) * 4 and ref.applied_disturbance() == (0.0, 0.0, 0.0)
    obs = ref.reset(InitialState())
    np.testing.assert_allclose(obs.wheel_normal_load_n.sum(), ref.robot.total_mass_kg * 9.81)


def test_the_plants_column_follows_the_declared_capabilities():
    kinds = {kind: cls.plants() for kind, cls in EVENT_TYPES.items()}
    assert kinds["belt_tooth_skip"] == ("mujoco",) and kinds["weak_damper"] == ("mujoco",)
    assert kinds["push"] == tuple(PLANT_CLASSES) and kinds["encoder_noise"] == tuple(PLANT_CLASSES)
    with pytest.raises(ConfigError, match=r"events\[0\]\.kind: belt_slip needs plant mujoco"):
        check_supported([EVENT_TYPES["belt_slip"]()], "reference")


def test_events_module_still_exports_the_old_names():
    assert legacy.EventPlant is EventPlant and legacy.EVENT_TYPES is EVENT_TYPES
    assert legacy.event_from_dict({"kind": "push"}, "e").kind == "push"


def test_a_kind_cannot_be_defined_twice():
    with pytest.raises(TypeError, match="'push' is defined twice"):

        @dataclass(frozen=True)
        class AnotherPush(Event):
            kind: ClassVar[str] = "push"


@pytest.fixture
def torque_bias():
    """A new fault, defined as a user would: one class, nothing else touched."""

    @dataclass(frozen=True)
    class TorqueBias(Event):
        """A motor driver adds a constant offset to its torque."""

        kind: ClassVar[str] = "test_torque_bias"
        wheel_index: int = param(0, "which wheel (0-3)", ge=0, le=3)
        bias_nm: float = param(0.05, "added torque, N m", ge=-0.25, le=0.25)
        duration_s: float | None = param(None, "how long, s", gt=0.0)

        def shape_command(self, t_s, command):
            torque = command.torque_nm.copy()
            torque[self.wheel_index] += self.bias_nm
            return dataclasses.replace(command, torque_nm=torque)

    yield TorqueBias
    del EVENT_TYPES["test_torque_bias"]


def test_a_new_fault_is_one_class_read_from_toml_and_run_on_both_plants(torque_bias):
    text = (
        'plant = "reference"\nduration_s = 1.0\n'
        '[[events]]\nkind = "test_torque_bias"\nt_s = 0.1\nwheel_index = 2\nbias_nm = 0.04\n'
        "duration_s = 0.2\n"
    )
    scenario = parse_scenario(text, source="bias")
    assert isinstance(scenario.events[0], torque_bias)
    for plant in (ReferencePlant(), Simulation()):
        wrapped = EventPlant(plant, scenario.events, rng=_rng())
        wrapped.reset(InitialState())
        applied = [wrapped.step(np.full(4, 0.1)).motor_torque_nm for _ in range(40)]
        np.testing.assert_allclose(applied[5], [0.1, 0.1, 0.1, 0.1])
        np.testing.assert_allclose(applied[15], [0.1, 0.1, 0.14, 0.1])
        np.testing.assert_allclose(applied[35], [0.1, 0.1, 0.1, 0.1])
        assert [m for _, m in wrapped.records] == [
            "event: test_torque_bias wheel_index=2, bias_nm=0.04, duration_s=0.2",
            "event ended: test_torque_bias",
        ]


def test_a_loss_scales_before_a_limit_clips_whatever_their_order():
    command = MotorCommand(np.full(4, 0.2), np.full(4, 0.25))
    saturation = EVENT_TYPES["torque_saturation"](t_s=0.0, limit_nm=0.1)
    loss = WheelTorqueLoss(t_s=1.0, wheel="fl", factor=0.4)
    for order in ((saturation, loss), (loss, saturation)):
        shaped = command
        for event in order:
            shaped = event.shape_command(0.0, shaped)
        np.testing.assert_allclose(shaped.applied(), [0.08, 0.1, 0.1, 0.1])


class BarePlant:
    """A plant that is no FaultTarget: it takes command and sensor faults only."""

    def __init__(self):
        self.inner = ReferencePlant()
        self.robot = self.inner.robot
        self.control_period_s = self.inner.control_period_s

    @property
    def time_s(self):
        return self.inner.time_s

    def reset(self, initial):
        return self.inner.reset(initial)

    def step(self, torque):
        return self.inner.step(torque)


def test_a_plant_without_fault_operations_takes_command_and_sensor_faults():
    events = [
        WheelTorqueLoss(t_s=0.05, wheel="rr", factor=0.5),
        EVENT_TYPES["encoder_dropout"](t_s=0.05, wheel="fl", mode="zero"),
    ]
    plant = EventPlant(BarePlant(), events, rng=_rng())
    plant.reset(InitialState())
    seen = []

    class Probe:
        name, description = "probe", ""

        def step(self, t, obs):
            seen.append(obs)
            return np.full(4, 0.2)

    controller = SensorFaultController(Probe(), plant)
    obs = plant.step(np.full(4, 0.2))
    for _ in range(10):
        obs = plant.step(controller.step(obs.t_s, obs))
    np.testing.assert_allclose(obs.motor_torque_nm, [0.2, 0.2, 0.2, 0.1])
    assert seen[-1].wheel_speed_radps[0] == 0.0 and obs.wheel_speed_radps[0] > 0.0
    with pytest.raises(ConfigError, match="payload_step needs plant mujoco or reference"):
        EventPlant(BarePlant(), [EVENT_TYPES["payload_step"]()], rng=_rng())


_OPERATIONS = {
    Capability.PAYLOAD_MASS: {"set_payload"},
    Capability.PAYLOAD_POSITION: {"set_payload"},
    Capability.GROUND_FRICTION: {"set_ground_friction"},
    Capability.CHASSIS_WRENCH: {"apply_chassis_wrench"},
    Capability.BELT: {"shift_belt", "scale_belt"},
    Capability.DAMPER: {"scale_damper"},
}


class Spy:
    """Records the FaultTarget operations called on it."""

    def __init__(self):
        self.calls = set()

    def __getattr__(self, name):
        def record(*args):
            self.calls.add(name)

        return record


@pytest.mark.parametrize("kind", list(EVENT_TYPES))
def test_every_kind_uses_only_the_operations_it_declares(kind):
    cls = EVENT_TYPES[kind]
    event = cls()
    spy = Spy()
    event.start(spy)
    event.end(spy)
    allowed = set().union(*(_OPERATIONS[c] for c in cls.requires))
    assert spy.calls <= allowed
    if event.chassis_wrench() is not None:
        assert Capability.CHASSIS_WRENCH in cls.requires

"""Timed events and faults: each acts at its time, on the plants that support it, reproducibly."""

import math

import numpy as np
import pytest

from ssmr_mj.errors import ConfigError
from ssmr_mj.faults import (
    BeltSlip,
    BeltToothSkip,
    EncoderDropout,
    EncoderNoise,
    EventPlant,
    FrictionChange,
    PayloadStep,
    Push,
    SensorFaultController,
    TorqueSaturation,
    WeakDamper,
    WheelTorqueLoss,
)
from ssmr_mj.plants.base import InitialState
from ssmr_mj.plants.mujoco import Simulation
from ssmr_mj.plants.reference import ReferencePlant
from ssmr_mj.robot import names
from ssmr_mj.robot.params import GRAVITY_MPS2
from ssmr_mj.run.registry import BUILTINS
from ssmr_mj.run.scenario_run import STATUS_COMPLETED, outcome_record, run_scenario
from ssmr_mj.scenario.core import list_library, load_scenario
from ssmr_mj.task.controller import Controller


def _rng(seed=0):
    return np.random.default_rng(seed)


def _sim_plant(events, **kwargs):
    return EventPlant(Simulation(), events, rng=_rng(), plant_name="mujoco", **kwargs)


def _drive(plant, torque, seconds):
    steps = round(seconds / plant.control_period_s)
    out = []
    for _ in range(steps):
        out.append(plant.step(np.full(4, torque)))
    return out


def test_payload_step_adds_its_weight_to_the_wheel_loads():
    plant = _sim_plant([PayloadStep(t_s=0.3, mass_kg=10.0)])
    plant.reset(InitialState())
    before = _drive(plant, 0.0, 0.3)[-1].wheel_normal_load_n.sum()
    after = _drive(plant, 0.0, 1.2)[-1].wheel_normal_load_n.sum()
    robot = plant.robot
    assert before == pytest.approx(robot.mass_kg * GRAVITY_MPS2, rel=0.03)
    assert after == pytest.approx((robot.mass_kg + 10.0) * GRAVITY_MPS2, rel=0.03)
    assert plant.records[0][0] == pytest.approx(0.3)
    assert plant.records[0][1].startswith("event: payload_step mass_kg=10.0")


def test_friction_change_sets_the_ground_and_reset_restores_it():
    sim = Simulation(terrain="bump")
    plant = EventPlant(
        sim, [FrictionChange(t_s=0.05, friction_mu=0.2)], rng=_rng(), plant_name="mujoco"
    )
    ground = sim.model.geom("ground").id
    bump = sim.model.geom("bump_0").id
    plant.reset(InitialState())
    assert sim.model.geom_friction[ground, 0] == 0.6
    _drive(plant, 0.0, 0.1)
    assert sim.model.geom_friction[ground, 0] == 0.2 and sim.model.geom_friction[bump, 0] == 0.2
    plant.reset(InitialState())
    assert sim.model.geom_friction[ground, 0] == 0.6 and plant.records == []


def test_push_moves_the_robot_only_while_held():
    plant = _sim_plant([Push(t_s=0.2, force_n=(60.0, 0.0), duration_s=0.5)])
    plant.reset(InitialState())
    still = _drive(plant, 0.0, 0.2)[-1]
    pushed = _drive(plant, 0.0, 0.5)[-1]
    assert abs(still.body_velocity[0]) < 0.01
    # 60 N on ~18.9 kg of effective mass (the wheels' spin inertia adds J/r^2 each) for 0.5 s,
    # minus the drive's drag: a few tenths of a m/s.
    assert 0.3 < pushed.body_velocity[0] < 1.7
    assert [m for _, m in plant.records] == [
        "event: push force_n=(60.0, 0.0), torque_nm=0.0, duration_s=0.5",
        "event ended: push",
    ]
    assert not plant.plant.data.xfrc_applied.any()


def test_wheel_torque_loss_and_saturation_shape_the_applied_torque():
    plant = _sim_plant(
        [
            WheelTorqueLoss(t_s=0.1, wheel="fr", factor=0.0),
            TorqueSaturation(t_s=0.2, limit_nm=0.05, duration_s=0.1),
        ]
    )
    plant.reset(InitialState())
    early = _drive(plant, 0.2, 0.1)[-1].motor_torque_nm
    lost = _drive(plant, 0.2, 0.1)[-1].motor_torque_nm
    saturated = _drive(plant, 0.2, 0.1)[-1].motor_torque_nm
    later = _drive(plant, 0.2, 0.1)[-1].motor_torque_nm
    np.testing.assert_array_equal(early, [0.2, 0.2, 0.2, 0.2])
    np.testing.assert_array_equal(lost, [0.2, 0.0, 0.2, 0.2])
    np.testing.assert_array_equal(saturated, [0.05, 0.0, 0.05, 0.05])
    np.testing.assert_array_equal(later, [0.2, 0.0, 0.2, 0.2])


def test_belt_tooth_skip_releases_the_stretch_by_teeth_times_pitch():
    plant = _sim_plant([BeltToothSkip(t_s=0.3, wheel="rl", teeth=2, pitch_m=0.005)])
    sim = plant.plant
    belt = sim.model.tendon(names.belt("rl")).id
    plant.reset(InitialState())
    _drive(plant, 0.2, 0.25)  # driving torque stretches the belt
    rest = sim.model.tendon_lengthspring[belt].copy()
    stretch = sim.data.ten_length[belt] - rest[0]
    np.testing.assert_allclose(rest, [0.0, 0.0])
    assert stretch != 0.0
    _drive(plant, 0.2, 0.35)
    shifted = sim.model.tendon_lengthspring[belt]
    np.testing.assert_allclose(shifted, [math.copysign(0.01, stretch)] * 2)
    # The wheel then sits 0.01 m / R behind the gearbox: the belt angle offset shows it.
    r, r1 = sim.robot.driven_pulley_radius_m, sim.robot.driving_pulley_radius_m
    gear = sim.data.joint(names.gearbox("rl")).qpos[0]
    wheel = sim.data.joint(names.wheel("rl")).qpos[0]
    assert (r1 * gear - r * wheel) == pytest.approx(shifted[0], abs=0.002)


def test_belt_slip_and_weak_damper_change_the_tendons_for_their_time():
    plant = _sim_plant(
        [
            BeltSlip(t_s=0.1, wheel="fl", stiffness_scale=0.1, duration_s=0.2),
            WeakDamper(t_s=0.1, wheel="rr", damping_scale=0.25),
        ]
    )
    m = plant.plant.model
    belt, damper = m.tendon(names.belt("fl")).id, m.tendon(names.damper("rr")).id
    k0, c0, d0 = m.tendon_stiffness[belt], m.tendon_damping[belt], m.tendon_damping[damper]
    plant.reset(InitialState())
    _drive(plant, 0.0, 0.2)
    assert m.tendon_stiffness[belt] == pytest.approx(0.1 * k0)
    assert m.tendon_damping[belt] == pytest.approx(0.1 * c0)
    assert m.tendon_damping[damper] == pytest.approx(0.25 * d0)
    _drive(plant, 0.0, 0.2)
    assert m.tendon_stiffness[belt] == k0 and m.tendon_damping[belt] == c0
    plant.reset(InitialState())
    assert m.tendon_damping[damper] == d0


class Recorder(Controller):
    name = "recorder"

    def __init__(self):
        self.seen = []

    def reset(self, context):
        self.seen = []

    def step(self, t, obs):
        self.seen.append(obs)
        return np.full(4, 0.2)


def _sensor_run(events, plant_name="reference", seed=0, steps=60):
    plant = ReferencePlant() if plant_name == "reference" else Simulation()
    wrapped = EventPlant(plant, events, rng=_rng(seed), plant_name=plant_name)
    recorder = Recorder()
    controller = SensorFaultController(recorder, wrapped)
    obs = wrapped.reset(InitialState())
    truth = []
    for _ in range(steps):
        truth.append(obs)
        obs = wrapped.step(controller.step(obs.t_s, obs))
    return truth, recorder.seen, wrapped


def test_encoder_dropout_freezes_what_the_controller_sees():
    truth, seen, plant = _sensor_run([EncoderDropout(t_s=0.2, wheel="fr", duration_s=0.2)])
    held = seen[19].wheel_speed_radps[1]
    for k in range(20, 40):
        assert seen[k].wheel_speed_radps[1] == held
        assert seen[k].motor_speed_radps[1] == seen[19].motor_speed_radps[1]
        assert seen[k].wheel_speed_radps[0] == truth[k].wheel_speed_radps[0]
    assert truth[39].wheel_speed_radps[1] > held + 0.1  # the wheel kept accelerating
    assert seen[45].wheel_speed_radps[1] == truth[45].wheel_speed_radps[1]
    times = [t for t, _ in plant.records]
    assert times == pytest.approx([0.2, 0.4])


def test_encoder_noise_is_seeded_and_leaves_the_plant_alone():
    event = [EncoderNoise(t_s=0.1, speed_std_radps=0.5, angle_std_rad=0.01)]
    truth_a, seen_a, _ = _sensor_run(event, seed=1)
    _, seen_b, _ = _sensor_run(event, seed=1)
    _, seen_c, _ = _sensor_run(event, seed=2)
    pairs = list(zip(seen_a, truth_a, strict=True))
    noise = np.array([s.wheel_speed_radps - t.wheel_speed_radps for s, t in pairs])
    assert not noise[:10].any()
    assert 0.3 < noise[10:].std() < 0.7
    motor_noise = np.array([s.motor_speed_radps - t.motor_speed_radps for s, t in pairs])
    np.testing.assert_allclose(motor_noise, 40.0 * noise)  # the same reading at both encoders
    speeds = [np.array([o.wheel_speed_radps for o in run]) for run in (seen_a, seen_b, seen_c)]
    np.testing.assert_array_equal(speeds[0], speeds[1])
    assert not np.array_equal(speeds[0], speeds[2])


def test_reference_plant_events():
    base = ReferencePlant()
    plant = EventPlant(
        base,
        [
            PayloadStep(t_s=0.1, mass_kg=9.0),
            FrictionChange(t_s=0.1, friction_mu=0.4),
            Push(t_s=0.3, force_n=(0.0, 50.0), duration_s=0.1),
        ],
        rng=_rng(),
        plant_name="reference",
    )
    plant.reset(InitialState())
    obs = _drive(plant, 0.0, 0.2)[-1]
    np.testing.assert_allclose(obs.wheel_normal_load_n, 27.0 * GRAVITY_MPS2 / 4)
    assert base.tyre_friction == (0.4,) * 4
    assert base.applied_disturbance() == (0.0, 0.0, 0.0)
    pushed = _drive(plant, 0.0, 0.15)[-1]
    assert base.applied_disturbance() == pytest.approx((0.0, 50.0, 0.0))  # heading 0
    assert pushed.body_velocity[1] > 0.01  # 50 N sideways on 27 kg for 0.05 s
    _drive(plant, 0.0, 0.1)
    assert base.applied_disturbance() == (0.0, 0.0, 0.0)
    obs = plant.reset(InitialState())
    np.testing.assert_allclose(obs.wheel_normal_load_n, 18.0 * GRAVITY_MPS2 / 4)
    assert base.tyre_friction == (0.6,) * 4


def test_reference_push_is_a_world_frame_force_turned_with_the_heading():
    base = ReferencePlant()
    plant = EventPlant(
        base, [Push(t_s=0.0, force_n=(0.0, 40.0), duration_s=1.0)], rng=_rng(), plant_name="ref"
    )
    plant.reset(InitialState(yaw_rad=math.pi / 2))  # facing world +y: the push is ahead
    assert base.applied_disturbance() == pytest.approx((40.0, 0.0, 0.0), abs=1e-12)
    obs = _drive(plant, 0.0, 0.2)[-1]
    assert obs.body_velocity[0] > 0.05 and abs(obs.body_velocity[1]) < 1e-3


def test_reference_plant_rejects_what_it_cannot_model():
    for event in (BeltToothSkip(), BeltSlip(), WeakDamper()):
        with pytest.raises(ConfigError, match=f"{event.kind} needs plant mujoco"):
            EventPlant(ReferencePlant(), [event], rng=_rng(), plant_name="reference")
    with pytest.raises(ConfigError, match="reference plant has no payload position"):
        EventPlant(
            ReferencePlant(),
            [PayloadStep(offset_m=(0.0, 0.0, 0.2))],
            rng=_rng(),
            plant_name="reference",
        )


def test_model_changing_events_rerun_bit_identically():
    events = [
        PayloadStep(t_s=0.1, mass_kg=4.0, offset_m=(0.1, 0.0, 0.1)),
        BeltToothSkip(t_s=0.2, wheel="fl"),
        BeltSlip(t_s=0.25, wheel="rr", stiffness_scale=0.2, duration_s=0.1),
        WeakDamper(t_s=0.3, wheel="fr"),
        FrictionChange(t_s=0.35, friction_mu=0.45),
        Push(t_s=0.4, force_n=(5.0, 20.0), torque_nm=3.0),
        EncoderNoise(t_s=0.0, speed_std_radps=0.1),
    ]
    runs = []
    plant = _sim_plant(events)
    for _ in range(2):
        plant.reset(InitialState(v_x_mps=0.5))
        states = []
        for k in range(60):
            plant.step(np.full(4, 0.1 if k % 2 else 0.15))
            states.append(plant.plant.get_state())
        runs.append(np.array(states))
    np.testing.assert_array_equal(runs[0], runs[1])
    fresh = _sim_plant(events)
    fresh.reset(InitialState(v_x_mps=0.5))
    for k in range(60):
        fresh.step(np.full(4, 0.1 if k % 2 else 0.15))
    np.testing.assert_array_equal(fresh.plant.get_state(), runs[0][-1])


FAULT_SCENARIOS = [
    name for name, kind, _ in list_library() if kind == "scenario" and load_scenario(name).events
]


def test_library_has_a_scenario_for_every_built_in_fault_kind():
    kinds = {e.kind for name in FAULT_SCENARIOS for e in load_scenario(name).events}
    assert kinds == {
        "payload_step",
        "friction_change",
        "push",
        "wheel_torque_loss",
        "torque_saturation",
        "belt_tooth_skip",
        "belt_slip",
        "weak_damper",
        "encoder_dropout",
        "encoder_noise",
    }


@pytest.mark.parametrize("controller", sorted(BUILTINS))
@pytest.mark.parametrize("name", FAULT_SCENARIOS)
def test_fault_scenario_runs_every_controller_to_the_end(name, controller):
    event_time = 1.0
    original = load_scenario(name)
    sets = [f"controller.name={controller}", "controller.gains={}", "duration_s=2.5"]
    sets += [f"events[{i}].t_s={event_time}" for i in range(len(original.events))]
    scenario = load_scenario(name, sets)
    outcome = run_scenario(scenario)
    record = outcome_record(scenario, outcome)
    assert record["status"] == STATUS_COMPLETED, record["reason"]
    assert record["final_time_s"] == pytest.approx(2.5)
    metrics = outcome.result.metrics
    # the latency is NaN by definition when nothing was detected (task/metrics.event_metrics)
    detected = metrics["fault_detections"] > 0
    assert math.isfinite(metrics["fault_detection_latency_s"]) == detected
    assert all(math.isfinite(v) for k, v in metrics.items() if k != "fault_detection_latency_s")
    starts = [(t, m) for t, m in record["events"] if m.startswith("event: ")]
    assert len(starts) == len(original.events)
    for (t, message), event in zip(starts, scenario.events, strict=True):
        assert t == pytest.approx(event_time, abs=1e-6)
        assert message.startswith(f"event: {event.kind}")

"""ssmr/Tracking-v0: Gymnasium's own checker, vector stepping, seeding, and the one task below."""

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ssmr_mj.envs import GYMNASIUM_ID
from ssmr_mj.envs.dm_env import TrackingEnvironment
from ssmr_mj.envs.task import TrackingTask
from ssmr_mj.run.scenario_run import STATUS_COMPLETED, run_scenario
from ssmr_mj.scenario.core import scenario_from_dict
from ssmr_mj.task.record import RECORD_NAMES

# Encoder noise on every wheel from the start: the scenario's randomness.
NOISY = ["duration_s=0.2", "events[0].t_s=0.0"]


def _episode(env, seed, action):
    observations = [env.reset(seed=seed)[0]]
    while True:
        obs, _, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        if terminated or truncated:
            return observations


def test_registered_env_passes_gymnasiums_checker():
    env = gymnasium.make(GYMNASIUM_ID, scenario="s-flat", overrides=["duration_s=0.5"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # rgb_array frames need MUJOCO_GL=egl before mujoco's import: test_gymnasium_render
        check_env(env.unwrapped, skip_render_check=True)
    # The only complaint allowed: positions and speeds are unbounded (Box(-inf, inf)).
    others = {str(w.message) for w in caught} - {
        m for m in (str(w.message) for w in caught) if "infinity" in m
    }
    assert not others, others
    assert env.unwrapped.dt == 0.01


def test_make_imports_the_package_by_itself():
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('ssmr_mj.envs:ssmr/Tracking-v0', scenario='s-flat',"
        " overrides=['duration_s=0.05'])\n"
        "obs, info = env.reset(seed=0)\n"
        "print(info['seed'], sorted(obs)[0])\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["0", "body_velocity"]


def test_vector_env_steps_and_seeds_each_copy():
    envs = gymnasium.make_vec(
        GYMNASIUM_ID,
        num_envs=2,
        vectorization_mode="sync",
        scenario="s-encoder-noise",
        overrides=["duration_s=0.05", "events[0].t_s=0.0"],
    )
    obs, info = envs.reset(seed=11)
    assert list(info["seed"]) == [11, 12]
    assert obs["pose"].shape == (2, 3) and obs["wheel_speed_radps"].shape == (2, 4)
    action = np.tile([0.3, 0.3, 0.3, 0.3], (2, 1))
    for step in range(5):
        obs, reward, terminated, truncated, _ = envs.step(action)
        assert reward.shape == (2,) and not terminated.any()
        assert truncated.all() == (step == 4)  # 0.05 s: five control periods
        # The noise corrupts only the encoders: same torques, same true motion ...
        np.testing.assert_array_equal(obs["pose"][0], obs["pose"][1])
        # ... but each copy reads its own noise (0.5 rad/s, so they differ by far more).
        assert np.abs(obs["wheel_speed_radps"][0] - obs["wheel_speed_radps"][1]).max() > 0.05
    obs, _, _, truncated, _ = envs.step(action)  # the copies reset themselves
    assert not truncated.any() and np.allclose(obs["pose"][:, 0], obs["pose"][0, 0])
    envs.close()


@pytest.mark.parametrize("action", ["torque", "residual"])
def test_same_seed_same_episode_different_seed_different_noise(action):
    env = gymnasium.make(GYMNASIUM_ID, scenario="s-encoder-noise", overrides=NOISY, action=action)
    push = np.full(4, 0.2) if action == "torque" else np.zeros(4)
    first, again, other = (_episode(env, seed, push) for seed in (7, 7, 8))
    assert len(first) == len(again) == 21
    for a, b in zip(first, again, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    speeds = [np.abs(a["wheel_speed_radps"] - b["wheel_speed_radps"]).max() for a, b in
              zip(first[1:], other[1:], strict=True)]  # fmt: skip
    assert min(speeds) > 0.01  # 0.5 rad/s noise, other draws
    moved = max(np.abs(a["pose"] - b["pose"]).max() for a, b in zip(first, other, strict=True))
    if action == "torque":
        assert moved == 0.0  # the agent's torques do not depend on the noise
    else:
        assert moved > 0.0  # the controller in the loop reacts to what it reads


def test_residual_zero_action_is_exactly_the_scenario_run():
    scenario = scenario_from_dict(
        {
            "duration_s": 0.5,
            "seed": 5,
            "trajectory": {"kind": "s"},
            "controller": {"name": "coordinated_arc"},
            "events": [
                {"kind": "push", "t_s": 0.1, "force_n": [0.0, 60.0], "duration_s": 0.2},
                {"kind": "encoder_noise", "t_s": 0.05, "speed_std_radps": 0.3},
                {"kind": "encoder_dropout", "t_s": 0.3, "wheel": "rl", "duration_s": 0.1},
            ],
        },
        source="test",
    )
    outcome = run_scenario(scenario)
    assert outcome.status == STATUS_COMPLETED
    task = TrackingTask(scenario, action="residual")
    task.reset(seed=scenario.seed)
    events = []
    while True:
        result = task.step(np.zeros(4))
        events += result.info["events"]
        if result.terminated or result.truncated:
            break
    assert result.truncated and not result.terminated
    series = task.episode_series()
    for name in RECORD_NAMES:
        np.testing.assert_array_equal(series[name], outcome.result.series[name], err_msg=name)
    assert result.info["metrics"] == pytest.approx(outcome.result.metrics, nan_ok=True, rel=0)
    assert events == outcome.events
    assert any(m.startswith("controller: ") for _, m in events)  # its detection is an event too


def test_losing_the_path_ends_the_episode_and_charges_the_rest():
    env = gymnasium.make(GYMNASIUM_ID, scenario="s-flat", max_error_m=0.05)
    env.reset(seed=0)
    steps, total = 0, 0.0
    while True:  # full reverse while the path goes forward at 1 m/s
        _, reward, terminated, truncated, info = env.step(-np.ones(4))
        steps += 1
        total += reward
        if terminated or truncated:
            break
    assert terminated and not truncated and steps < 50
    assert np.hypot(*info["tracking_error_m"]) > 0.05
    left = env.unwrapped.task.steps - steps + 1
    assert reward == pytest.approx(-0.05 * left)
    assert total < -0.05 * (env.unwrapped.task.steps - steps)  # ending early never pays


def test_dm_env_and_gymnasium_share_one_task():
    dm = TrackingEnvironment("s-encoder-noise", overrides=NOISY, seed=3)
    gym = gymnasium.make(GYMNASIUM_ID, scenario="s-encoder-noise", overrides=NOISY)
    first = dm.reset()
    episode_seed = int(np.random.default_rng(3).integers(2**63))
    obs, _ = gym.reset(seed=episode_seed)
    for _ in range(5):
        for key in obs:
            np.testing.assert_array_equal(first.observation[key], obs[key])
        first = dm.step(np.full(4, 0.1))
        obs, reward, *_ = gym.step(np.full(4, 0.1))
        assert first.reward == reward


def test_bad_options_are_one_line_config_errors():
    from ssmr_mj.errors import ConfigError

    with pytest.raises(ConfigError, match="action: must be one of torque, residual"):
        TrackingTask("s-flat", action="steer")
    with pytest.raises(ConfigError, match="duration_s"):
        TrackingTask("s-flat", overrides=["duration_s=-1"])
    task = TrackingTask("s-flat", overrides=["duration_s=0.05"])
    task.reset(seed=0)
    with pytest.raises(ConfigError, match="action: must be 4 numbers"):
        task.step(np.zeros(3))

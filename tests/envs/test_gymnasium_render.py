"""ssmr/Tracking-v0's rgb_array frames: the robot drawn where the simulation has it."""

import json
import os
import subprocess
import sys

import pytest

from ssmr_mj.envs.gymnasium import TrackingEnv
from ssmr_mj.errors import ConfigError

# A child process: MUJOCO_GL must be set before mujoco is first imported, and this test
# process imported it long ago (for whatever GL the other tests use).
CHILD = r"""
import json, warnings
import numpy as np
import gymnasium
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import RecordVideo  # noqa: F401  (what users wrap it in)
import ssmr_mj.envs
from ssmr_mj.envs import GYMNASIUM_ID

env = gymnasium.make(GYMNASIUM_ID, scenario="s-flat", overrides=["duration_s=1.0"],
                     action="residual", render_mode="rgb_array", render_size=(160, 120))
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    check_env(env.unwrapped)
env.reset(seed=0)
first = env.render()
for _ in range(60):
    env.step(np.zeros(4))
later = env.render()
# the same state drawn twice gives the same frame; the camera follows the chassis, so the
# robot stays near the middle while the ground moves under it
again = env.render()
print(json.dumps({
    "shape": list(first.shape), "dtype": str(first.dtype),
    "std": float(first.std()), "changed": float((first != later).any(axis=2).mean()),
    "repeat_equal": bool(np.array_equal(later, again)),
}))
env.close()
"""


@pytest.mark.slow
def test_rgb_array_frames_show_the_robot_moving():
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    frame = json.loads(done.stdout.strip().splitlines()[-1])
    assert frame["shape"] == [120, 160, 3] and frame["dtype"] == "uint8"
    assert frame["std"] > 10  # not a blank frame
    assert frame["repeat_equal"]
    # 0.6 s of driving at ~0.5 m/s moves the ground under the tracking camera
    assert frame["changed"] > 0.05


def test_render_is_none_without_a_render_mode():
    env = TrackingEnv("s-flat", overrides=["duration_s=0.1", "plant=reference"])
    assert env.render() is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"render_mode": "human"}, "render_mode: None or 'rgb_array', got 'human'"),
        (
            {"render_mode": "rgb_array", "overrides": ["plant=reference"]},
            "render_mode: the reference plant has no MuJoCo model to draw",
        ),
        (
            {"render_mode": "rgb_array", "render_size": (0, 10)},
            "render_size: (width, height) in px, 1-4096, got (0, 10)",
        ),
    ],
)
def test_bad_render_options_are_one_line(kwargs, message):
    with pytest.raises(ConfigError) as raised:
        TrackingEnv("s-flat", **kwargs)
    assert str(raised.value) == message

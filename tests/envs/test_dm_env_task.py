"""The dm_env adapter conforms to dm_env's own contract and drives the real plant."""

import unittest

import dm_env
import numpy as np
from dm_env import test_utils

from ssmr_mj.envs.dm_env import TrackingEnvironment


class TrackingEnvironmentConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return TrackingEnvironment("s-flat", overrides=["trajectory.kind=line", "duration_s=0.5"])


def test_episode_ends_after_the_duration_and_rewards_tracking():
    env = TrackingEnvironment("s-flat", overrides=["trajectory.kind=line", "duration_s=0.3"])
    step = env.reset()
    assert step.first()
    np.testing.assert_allclose(step.observation["tracking_error_m"], 0.0, atol=1e-9)
    steps = 0
    while not step.last():
        # 0.02 N m (0.08 of the limit) holds 1 m/s against the drive damping: the error stays small.
        step = env.step(np.full(4, 0.02 / 0.25))
        steps += 1
        assert -0.05 < step.reward <= 0.0
    assert steps == 30
    assert step.discount == 1.0  # a time limit, not a failure


def test_divergence_terminates_with_zero_discount():
    env = TrackingEnvironment("s-flat", overrides=["trajectory.kind=line", "duration_s=1.0"])
    env.reset()
    step = env.step(np.array([np.nan, 0.0, 0.0, 0.0]))
    assert step.step_type == dm_env.StepType.LAST and step.discount == 0.0
    assert step.reward == -1.0 * 100  # max_error_m for every period not run
    assert env.step(np.zeros(4)).first()  # the next step starts a new episode

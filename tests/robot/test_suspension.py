"""The suspension geometry decides whether all wheels stay loaded in a skid turn."""

import numpy as np
import pytest

from ssmr_mj.robot.params import GRAVITY_MPS2, RobotParams
from ssmr_mj.robot.suspension_study import steady_turn

QUARTER_WEIGHT_N = 18.0 * GRAVITY_MPS2 / 4


@pytest.fixture(scope="module")
def trailing():
    return steady_turn(RobotParams(), radius_m=1.8, speed_mps=1.0, mu=0.6)


def test_turn_is_held(trailing):
    assert trailing["yaw_rate"] == pytest.approx(1.0 / 1.8, rel=0.02)


def test_trailing_arms_keep_every_wheel_loaded(trailing):
    np.testing.assert_allclose(trailing["mean"], QUARTER_WEIGHT_N, rtol=0.15)
    assert trailing["airborne"].max() < 0.05
    # The opposite drive forces roll the chassis instead of unloading a diagonal.
    assert trailing["roll_deg"] < -1.0


def test_mirrored_arms_unload_a_diagonal():
    r = steady_turn(RobotParams(arms_trailing=False), radius_m=1.8, speed_mps=1.0, mu=0.6)
    fl, fr, rl, rr = r["mean"]
    assert (fr + rl) - (fl + rr) > 0.5 * 2 * QUARTER_WEIGHT_N  # FR-RL carry the load
    assert abs(r["roll_deg"]) < 1.0

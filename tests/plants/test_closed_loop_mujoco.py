"""Every registered controller drives the MuJoCo robot along both paper paths."""

import numpy as np
import pytest

from ssmr_mj.plants.factory import make_plant
from ssmr_mj.run.registry import BUILTINS, create_controller
from ssmr_mj.run.runner import run_closed_loop
from ssmr_mj.task.trajectories import make_trajectory


def run(controller, trajectory, terrain, duration_s):
    plant = make_plant("mujoco", terrain=terrain)
    return run_closed_loop(
        plant, create_controller(controller), make_trajectory(trajectory), duration_s=duration_s
    )


@pytest.mark.parametrize("controller", list(BUILTINS))
def test_s_path_on_flat_ground(controller):
    res = run(controller, "s", "flat", 20.0)
    m = res.metrics
    # All three track the S path to a few centimetres on MuJoCo (docs/results.md).
    assert m["e_x_rms"] < 0.03 and m["e_y_rms"] < 0.03
    assert m["heading_error_max"] < 0.5
    assert np.isfinite(res.series["pose"]).all()


@pytest.mark.slow
@pytest.mark.parametrize("controller", list(BUILTINS))
def test_whole_figure_eight_on_iso_c_ground(controller):
    res = run(controller, "figure8", "iso-c", 40 * np.pi)
    m = res.metrics
    assert res.series["t_s"][-1] > 125.0
    assert m["e_x_max"] < 0.1 and m["e_y_max"] < 0.1

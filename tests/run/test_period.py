"""The runner's Period: the logger gets the runner's own row and asks for internals lazily."""

import numpy as np

from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.replay import load_run
from ssmr_mj.run.runner import run_closed_loop
from ssmr_mj.run.scenario_run import run_scenario
from ssmr_mj.scenario.core import scenario_from_dict
from ssmr_mj.task.record import split


class CountingInternals:
    """Wraps a built controller and counts its internals() calls."""

    def __init__(self, inner):
        self.inner = inner
        self.calls = 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def step(self, t, obs):
        return self.inner.step(t, obs)

    def internals(self):
        self.calls += 1
        return self.inner.internals()


def test_the_log_asks_internals_only_when_it_plots_and_logs_the_runners_rows(tmp_path):
    scenario = scenario_from_dict(
        {"duration_s": 0.5, "plant": "reference", "controller": {"name": "coordinated_arc"}}
    )
    path = tmp_path / "run.mcap"
    make_log = scenario_logger(path, plot_every=5)
    counted = []

    def factory(sc, built):
        built.controller = CountingInternals(built.controller)
        counted.append(built.controller)
        return make_log(sc, built)

    outcome = run_scenario(scenario, logger_factory=factory)
    assert outcome.status == "completed"
    assert counted[0].calls == 10  # 50 periods, plotted every 5th
    logged = load_run(path).record
    for name, value in outcome.result.series.items():
        if name in logged and not name.startswith("internals."):
            assert np.array_equal(logged[name], value), name  # bit for bit: the same rows


def test_every_period_sees_its_own_row_and_reference(tmp_path):
    from ssmr_mj.plants.reference import ReferencePlant
    from ssmr_mj.run.registry import create_controller
    from ssmr_mj.task.trajectories import make_trajectory

    trajectory = make_trajectory("s")
    seen = []

    def on_step(period):
        seen.append((period.index, period.t_s, period.row.copy(), period.reference))
        if period.index == 3:
            assert period.internals() is period.internals()  # asked once, then kept

    result = run_closed_loop(
        ReferencePlant(),
        create_controller("coordinated_arc"),
        trajectory,
        duration_s=0.1,
        on_step=on_step,
    )
    rows = np.array([row for _, _, row, _ in seen])
    assert [k for k, *_ in seen] == list(range(10))
    series = split(rows)
    assert np.array_equal(series["t_s"], result.series["t_s"])
    for _, t, row, (p, v, a) in seen:
        want = trajectory.sample(t)
        assert np.array_equal(p, want[0]) and np.array_equal(v, want[1])
        assert np.array_equal(a, want[2])
        assert row[0] == t

"""Instructions of one ``controller.step`` of the MuJoCo loop, counted by valgrind (load-free).

Runs ``bench/loop_speed.py``'s scenario (coordinated_arc, figure-eight, ISO C) for 3 s
through ``run_closed_loop`` once, keeping each period's observation, then resets the
scenario's controller (its ``SensorFaultController`` wrapper included) and steps it through
those observations ``--reps`` times with the garbage collector off (its collections' cost
grows with the heap, so with the reps). Under callgrind, the count with 5 reps minus that
with 2, over the 900 steps between them, is a step's instructions (the imports, the run and
the set-up cancel):

    OPENBLAS_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file=/dev/null \\
        .venv/bin/python bench/controller_instructions.py --reps 2      # "Collected : N2"
    (the same with --reps 5: N5)     instructions a step = (N5 - N2) / 900

The commands of every rep are checked against the run's own (the same controller, the
same observations: the same torques, bit for bit). ``bench/checkout.py ROOT
bench/controller_instructions.py`` counts another checkout. About 60 s a count.
"""

from __future__ import annotations

import argparse
import gc
import sys

if __package__ in (None, ""):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])

DURATION_S = 3.0


def main() -> None:
    """Records the observations, then steps the controller ``--reps`` times through them."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reps", type=int, default=1)
    args = parser.parse_args()
    import loop_speed
    import numpy as np

    from ssmr_mj.run import scenario_run
    from ssmr_mj.run.runner import run_closed_loop
    from ssmr_mj.scenario.core import scenario_from_dict
    from ssmr_mj.task.controller import ControlContext

    built = scenario_run.build_run(scenario_from_dict(loop_speed.scenario_data(DURATION_S)))
    seen: list = []
    result = run_closed_loop(
        built.plant,
        built.controller,
        built.trajectory,
        duration_s=built.duration_s,
        lookahead_m=built.lookahead_m,
        start=built.start,
        seed=built.seed,
        controller_robot=built.controller_robot,
        on_step=lambda period: seen.append((period.t_s, period.obs)),
    )
    context = ControlContext(
        robot=built.controller_robot or built.plant.robot,
        control_period_s=built.plant.control_period_s,
        trajectory=built.trajectory,
        lookahead_m=built.lookahead_m,
        rng=np.random.default_rng(built.seed),
    )
    want = result.series["motor_torque_cmd_nm"].tobytes()
    controller = built.controller
    gc.disable()
    for _ in range(args.reps):
        controller.reset(context)
        step = controller.step
        got = [step(t, obs) for t, obs in seen]
        if np.array(got).tobytes() != want:
            raise SystemExit("the controller's commands differ from the run's")


if __name__ == "__main__":
    main()

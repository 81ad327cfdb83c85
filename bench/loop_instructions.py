"""Instructions per control period of the reference loop, counted by valgrind (load-free).

CPU seconds on the shared 2-core machine moved by 2x between minutes at load 3-9; the number
of instructions a period executes does not. This runs the 20 s S path on the reference plant
with coordinated_arc (``run_scenario``, no log) ``--runs`` times; under callgrind, the count of
3 runs minus that of 1 run, divided by the 4000 periods between them, is a period's
instructions (imports and set-up cancel out):

    valgrind --tool=callgrind --callgrind-out-file=/dev/null \\
        .venv/bin/python bench/loop_instructions.py --runs 1      # "Collected : N1"
    (the same with --runs 3: N3)     instructions a period = (N3 - N1) / 4000

``bench/checkout.py ROOT bench/loop_instructions.py`` counts another checkout. About 40 s a
count under valgrind.
"""

from __future__ import annotations

import argparse


def main() -> None:
    """Runs the loop ``--runs`` times."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=1)
    args = parser.parse_args()
    from ssmr_mj.run import scenario_run
    from ssmr_mj.scenario.core import scenario_from_dict

    scenario = scenario_from_dict(
        {
            "plant": "reference",
            "trajectory": {"kind": "s"},
            "duration_s": 20.0,
            "controller": {"name": "coordinated_arc"},
        }
    )
    for _ in range(args.runs):
        outcome = scenario_run.run_scenario(scenario)
        if outcome.status != "completed":
            raise SystemExit(f"reference run {outcome.status}: {outcome.reason}")


if __name__ == "__main__":
    main()

"""Instructions per control period of the reference loop, counted by valgrind (load-free).

CPU seconds on the shared 2-core machine moved by 2x between minutes at load 3-9; the number
of instructions a period executes does not. This runs the 20 s S path on the reference plant
with coordinated_arc (``run_scenario``, no log) ``--runs`` times; under callgrind, the count of
3 runs minus that of 1 run, divided by the 4000 periods between them, is a period's
instructions (imports and set-up cancel out):

    valgrind --tool=callgrind --callgrind-out-file=/dev/null \\
        .venv/bin/python bench/loop_instructions.py --runs 1      # "Collected : N1"
    (the same with --runs 3: N3)     instructions a period = (N3 - N1) / 4000

``--plant mujoco`` runs the MuJoCo plant's loop instead: 1.5 s of ``bench/loop_speed.py``'s
scenario (coordinated_arc, figure-eight, ISO C, no log), 150 periods a run; ``--bare`` steps
the same compiled scene through that run's own torques with ``mj_step(nstep=10)`` per period
(``loop_speed.bare_seconds``, after one closed-loop run that records them), the physics of the
loop without the loop; each run builds its scene either way, so the build cancels in the
difference of the two per-period counts:

    OPENBLAS_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file=/dev/null \
        .venv/bin/python bench/loop_instructions.py --plant mujoco [--bare] --runs 1   # N1
    (the same with --runs 2: N2)     instructions a period = (N2 - N1) / 150

(OpenBLAS's idle threads spin a varying number of instructions: one thread keeps the count
within 0.1%.) ``bench/checkout.py ROOT bench/loop_instructions.py`` counts another checkout.
About 40 s a count under valgrind.
"""

from __future__ import annotations

import argparse
import sys
import tempfile

if __package__ in (None, ""):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])

MUJOCO_DURATION_S = 1.5


def main() -> None:
    """Runs the loop ``--runs`` times."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--plant", choices=("reference", "mujoco"), default="reference")
    parser.add_argument("--bare", action="store_true", help="mujoco: bare mj_step only")
    args = parser.parse_args()
    from ssmr_mj.run import scenario_run
    from ssmr_mj.scenario.core import scenario_from_dict

    if args.plant == "mujoco":
        import loop_speed

        if args.bare:
            with tempfile.TemporaryDirectory() as out:
                loop_speed.record_commands(MUJOCO_DURATION_S, f"{out}/commands.npy")
                for _ in range(args.runs):  # each builds the scene, as run_scenario does
                    loop_speed.bare_seconds(f"{out}/commands.npy")
            return
        scenario = scenario_from_dict(loop_speed.scenario_data(MUJOCO_DURATION_S))
    else:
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

"""Writes controller_metrics.json: the metrics every controller must keep, bit for bit.

Run from the repository root: ``.venv/bin/python tests/data/make_controller_metrics.py``. It
calls ``ssmr run --plant reference --duration 3 --json --no-log`` for each built-in controller
on the S path and the figure-eight, with the chassis presets ``tuned`` and ``paper`` where the
controller has a chassis ARC, and keeps every metric (not ``run_id``, ``wall_s``).
tests/controllers/test_controller_metrics.py reruns the same commands and asserts equality.
Rewrite the file only on purpose, after a change that is meant to change a controller's
numbers.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

CASES = [
    (controller, trajectory, preset)
    for controller, presets in (
        ("kinematic_pid", (None,)),
        ("dynamic_arc", ("tuned", "paper")),
        ("coordinated_arc", ("tuned", "paper")),
    )
    for trajectory in ("s", "figure8")
    for preset in presets
]
"""(controller, trajectory, chassis preset or None) of every recorded run."""

VOLATILE = ("run_id", "wall_s")
"""Output keys that are not the controller's behaviour."""


def command(controller: str, trajectory: str, preset: str | None) -> list[str]:
    """Returns the ``ssmr`` arguments of one case."""
    args = ["run", "--plant", "reference", "--duration", "3", "--json", "--no-log"]
    args += ["--controller", controller, "--trajectory", trajectory]
    return args + ([] if preset is None else ["--preset", preset])


def case_key(controller: str, trajectory: str, preset: str | None) -> str:
    """Returns the JSON key of one case, e.g. ``dynamic_arc/s/paper``."""
    return f"{controller}/{trajectory}/{preset or '-'}"


def main() -> None:
    """Runs every case through the ``ssmr`` next to this Python and writes the JSON."""
    ssmr = Path(sys.executable).with_name("ssmr")
    out: dict[str, object] = {
        "_how": "tests/data/make_controller_metrics.py: ssmr run --plant reference "
        "--duration 3 --json --no-log per case, before the declared-interface change"
    }
    for case in CASES:
        text = subprocess.run([str(ssmr), *command(*case)], check=True, capture_output=True).stdout
        record = json.loads(text)
        out[case_key(*case)] = {k: v for k, v in record.items() if k not in VOLATILE}
    path = Path(__file__).with_name("controller_metrics.json")
    path.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {path} ({len(CASES)} runs)")


if __name__ == "__main__":
    main()

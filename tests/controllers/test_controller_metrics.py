"""Every built-in controller keeps its numbers: ``ssmr run`` metrics equal the recorded ones.

tests/data/controller_metrics.json was written by tests/data/make_controller_metrics.py
(``ssmr run --plant reference --duration 3 --json --no-log`` per controller, trajectory and
chassis preset) before the controller interface and the gain presets were redesigned; this
test reruns the same command lines in-process and asserts exact float equality.
"""

import importlib.util
import json
from pathlib import Path

import pytest

from ssmr_mj import cli

DATA = Path(__file__).parents[1] / "data"
_spec = importlib.util.spec_from_file_location(
    "make_controller_metrics", DATA / "make_controller_metrics.py"
)
maker = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(maker)
CASES, VOLATILE, case_key, command = maker.CASES, maker.VOLATILE, maker.case_key, maker.command

EXPECTED = json.loads((DATA / "controller_metrics.json").read_text())


@pytest.fixture(autouse=True)
def _run_commands_only(monkeypatch, tmp_path):
    monkeypatch.setattr(cli, "COMMANDS", {"run": cli.COMMANDS["run"]})
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize("case", CASES, ids=[case_key(*c) for c in CASES])
def test_metrics_are_bit_identical_to_the_recorded_ones(case, capsys):
    assert cli.main(command(*case)) == 0
    record = json.loads(capsys.readouterr().out)
    got = {k: v for k, v in record.items() if k not in VOLATILE}
    assert got == EXPECTED[case_key(*case)]

"""A controller name read from a scenario, batch or log file never imports a module.

Each case puts a module on the import path that leaves a marker file when it is imported, names
it in a data file, and checks that loading or running the file fails with one line and that
the module never ran. Only ``ssmr --import-controller`` (the person at the command line) imports
a ``module:Class`` path.
"""

import subprocess
import sys
import textwrap

import pytest

from ssmr_mj import cli
from ssmr_mj.batch import load_batch
from ssmr_mj.batch.expand import expand_batch
from ssmr_mj.errors import ConfigError
from ssmr_mj.run import registry
from ssmr_mj.scenario.core import load_scenario

PROBE = textwrap.dedent(
    """
    import pathlib
    pathlib.Path({marker!r}).write_text("imported")
    from ssmr_mj.controllers.kinematic_pid import KinematicPid as Probe
    """
)


@pytest.fixture
def probe(tmp_path, monkeypatch):
    """A module ``ssmr_probe_mod`` on sys.path that writes ``marker`` when imported."""
    marker = tmp_path / "marker"
    (tmp_path / "ssmr_probe_mod.py").write_text(PROBE.format(marker=str(marker)))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_allowed_imports", {})
    sys.modules.pop("ssmr_probe_mod", None)
    yield marker
    sys.modules.pop("ssmr_probe_mod", None)


def _scenario(tmp_path, controller):
    path = tmp_path / "evil.toml"
    path.write_text(f'[trajectory]\nkind = "s"\n\n[controller]\nname = "{controller}"\n')
    return path


@pytest.mark.parametrize("name", ["ssmr_probe_mod:Probe", "this:x", "os:system", "antigravity:x"])
def test_scenario_file_cannot_import(tmp_path, probe, name, capsys):
    path = _scenario(tmp_path, name)
    modules_before = set(sys.modules)
    with pytest.raises(ConfigError, match="--import-controller"):
        load_scenario(str(path))
    assert not probe.exists()
    new = {m for m in set(sys.modules) - modules_before if not m.startswith("ssmr_mj")}
    assert new == set()  # nothing outside the project was imported
    assert capsys.readouterr().out == ""  # `this` would print the Zen of Python


def test_batch_file_cannot_import(tmp_path, probe):
    scenario = _scenario(tmp_path, "kinematic_pid")
    batch = tmp_path / "batch.toml"
    batch.write_text(
        f'[batch]\nname = "evil"\nscenarios = ["{scenario}"]\n'
        'controllers = ["ssmr_probe_mod:Probe"]\n'
    )
    with pytest.raises(ConfigError, match="--import-controller"):
        expand_batch(load_batch(batch))
    assert not probe.exists()


def test_set_override_cannot_import(tmp_path, probe):
    path = _scenario(tmp_path, "kinematic_pid")
    with pytest.raises(ConfigError):
        load_scenario(str(path), ["controller.name=ssmr_probe_mod:Probe"])
    assert not probe.exists()


def test_cli_refuses_in_one_line_before_running(tmp_path, probe, capsys):
    path = _scenario(tmp_path, "ssmr_probe_mod:Probe")
    rc = cli.main(["run", "--scenario", str(path), "--out", str(tmp_path / "logs")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "--import-controller ssmr_probe_mod:Probe" in err
    assert not probe.exists() and not (tmp_path / "logs").exists()


def test_a_fresh_process_with_the_module_on_pythonpath_does_not_run_it(tmp_path, probe):
    path = _scenario(tmp_path, "ssmr_probe_mod:Probe")
    result = subprocess.run(
        [sys.executable, "-m", "ssmr_mj.cli", "run", "--scenario", str(path), "--no-log"],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"},
        timeout=60,
    )
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert not probe.exists()


def test_import_controller_flag_is_the_explicit_way(tmp_path, probe, capsys):
    path = _scenario(tmp_path, "ssmr_probe_mod:Probe")
    argv = ["--import-controller", "ssmr_probe_mod:Probe", "run", "--scenario", str(path)]
    rc = cli.main([*argv, "--plant", "reference", "--set", "duration_s=0.2", "--no-log"])
    assert rc == 0, capsys.readouterr().err
    assert probe.exists()  # the person at the command line asked for it

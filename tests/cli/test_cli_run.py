import json

import pytest
from plugin_fixture import write_plugin

from ssmr_mj import cli

MINE = {k: v for k, v in cli.COMMANDS.items() if k in ("controllers", "run", "paper")}


@pytest.fixture(autouse=True)
def only_these_commands(monkeypatch, tmp_path):
    # independent of the other sub-commands' modules
    monkeypatch.setattr(cli, "COMMANDS", MINE)
    monkeypatch.chdir(tmp_path)  # `ssmr run` writes its log under ./logs


def test_run_json_has_the_paper_columns(capsys):
    rc = cli.main(
        [
            "run",
            "--controller",
            "coordinated_arc",
            "--trajectory",
            "s",
            "--plant",
            "reference",
            "--duration",
            "2",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("e_x_rms", "e_x_max", "e_y_rms", "e_y_max", "e_r_rms", "e_r_max"):
        assert isinstance(out[key], float)
    assert out["plant"] == "reference" and out["controller"] == "coordinated_arc"
    assert out["scenario"] == "s" and out["status"] == "completed" and len(out["run_id"]) == 16


def test_run_table_with_preset_and_trajectory_parameter(capsys):
    rc = cli.main(
        [
            "run",
            "--controller",
            "dynamic_arc",
            "--trajectory",
            "circle",
            "--traj-param",
            "radius_m=3",
            "--plant",
            "reference",
            "--duration",
            "1",
            "--preset",
            "paper",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "controller=dynamic_arc" in out and "e_x_rms" in out and "m/s" in out
    # the preset is part of the run: the same run with the default preset has another id
    first = out.split("run_id=")[1].split(",")[0]
    argv = ["run", "--controller", "dynamic_arc", "--trajectory", "circle", "--traj-param"]
    argv += ["radius_m=3", "--plant", "reference", "--duration", "1", "--no-log"]
    assert cli.main(argv) == 0
    assert capsys.readouterr().out.split("run_id=")[1].split(",")[0] != first


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--controller", "nope", "--trajectory", "s"], "available: kinematic_pid"),
        (
            ["--controller", "kinematic_pid", "--trajectory", "octagon"],
            "--trajectory: must be one of s, figure8",
        ),
        (["--controller", "dynamic_arc", "--trajectory", "s", "--gains", "{bad"], "not valid JSON"),
        (["--controller", "kinematic_pid", "--trajectory", "s", "--preset", "paper"], "no chassis"),
        (["--controller", "kinematic_pid", "--trajectory", "s", "--terrain", "iso-c"], "flat"),
        (
            ["--controller", "kinematic_pid", "--trajectory", "s", "--plant", "moon"],
            "--plant: must be one of mujoco, reference",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, fragment, capsys):
    argv = ["run", *argv]
    if "--plant" not in argv:
        argv += ["--plant", "reference"]
    rc = cli.main([*argv, "--duration", "0.1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert fragment in err and err.count("\n") == 1 and "Traceback" not in err


def test_plugin_shows_up_in_controllers_and_runs(tmp_path, monkeypatch, capsys):
    write_plugin(tmp_path, "ssmr-cli-plugin", {"hold_still": "ssmr_test_plugin:HoldStill"})
    monkeypatch.syspath_prepend(str(tmp_path))
    assert cli.main(["controllers"]) == 0
    out = capsys.readouterr().out
    assert "hold_still" in out and "test plug-in: constant small torque" in out
    assert "coordinated_arc" in out
    rc = cli.main(
        [
            "run",
            "--controller",
            "hold_still",
            "--trajectory",
            "line",
            "--plant",
            "reference",
            "--duration",
            "0.5",
            "--json",
            "--gains",
            '{"torque_nm": 0.0}',
        ]
    )
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["controller"] == "hold_still"


def test_a_run_process_shortens_openblas_thread_spin_and_keeps_its_threads(monkeypatch):
    """``ssmr run`` sets OPENBLAS_THREAD_TIMEOUT (not the thread count) for its own process."""
    import os

    saved = dict(os.environ)  # main() sets MUJOCO_GL too: put everything back
    try:
        os.environ.pop("OPENBLAS_THREAD_TIMEOUT", None)
        os.environ.pop("OPENBLAS_NUM_THREADS", None)
        monkeypatch.setattr("sys.argv", ["ssmr", "run", "--help"])
        with pytest.raises(SystemExit):
            cli.main()
        assert os.environ["OPENBLAS_THREAD_TIMEOUT"] == "4"
        assert "OPENBLAS_NUM_THREADS" not in os.environ
    finally:
        os.environ.clear()
        os.environ.update(saved)

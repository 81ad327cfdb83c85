"""Every bad input is one line on stderr, exit code 2, found before anything runs or is written.

Each case is a value the reliability review found crashing with a traceback (some after the
whole run). The checks: exit 2, one line naming the flag or key, no traceback, no log folder
made, and (``_quick``) no simulation started.
"""

import os
import shutil
import subprocess
import sys

import pytest

from ssmr_mj import cli

RUN = ["run", "--controller", "coordinated_arc", "--trajectory", "s", "--plant", "reference"]


def _one_line_exit_2(argv, capsys, fragment):
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert fragment in err, err
    return err


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--seed", "-1"], "--seed: must be >= 0"),
        (["--traj-param", "amplitude_m=nan"], "--traj-param amplitude_m: must be a finite"),
        (["--traj-param", 'amplitude_m="big"'], "--traj-param amplitude_m: must be a finite"),
        (["--gains", '{"chassis": 5}'], "--gains chassis: must be a table"),
        (["--gains", '{"belt": {"k_r_nmsprad": "x"}}'], "--gains belt.k_r_nmsprad"),
        (["--gains", '{"belt": {"k_r_nmsprad": [1, 2]}}'], "--gains belt.k_r_nmsprad"),
        (["--duration", "inf"], "--duration: must be a finite number"),
        (["--duration", "1e12"], "--duration: must be in (0, 3600]"),
        (["--duration", "-1"], "--duration: must be in (0, 3600]"),
        (["--lookahead", "nan"], "--lookahead"),
        (["--control-period", "0"], "--control-period"),
        (["--friction", "-0.5"], "--friction"),
        (["--log-rate", "0"], "--log-rate: must be >= 1"),
    ],
)
def test_plain_run_flags(extra, fragment, capsys, tmp_path):
    out = tmp_path / "logs"
    _one_line_exit_2([*RUN, "--out", str(out), *extra], capsys, fragment)
    assert not out.exists()


def test_out_is_a_file_or_under_a_file(capsys, tmp_path):
    target = tmp_path / "afile"
    target.write_text("keep me")
    _one_line_exit_2([*RUN, "--duration", "0.1", "--out", str(target)], capsys, "not a folder")
    sub = target / "sub"
    _one_line_exit_2([*RUN, "--duration", "0.1", "--out", str(sub)], capsys, "is a file")
    assert target.read_text() == "keep me"


def test_out_in_a_read_only_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    argv = [sys.executable, "-m", "ssmr_mj.cli", *RUN, "--duration", "0.1", "--out"]
    if os.geteuid() == 0:
        if shutil.which("unshare") is None:
            pytest.skip("root ignores permissions and unshare is missing")
        # Root writes through permission bits: a read-only mount in a private namespace is
        # what stops it.
        command = [
            "unshare",
            "--mount",
            "sh",
            "-c",
            f'mount -t tmpfs -o ro tmpfs "{folder}" && exec "$@"',
            "sh",
            *argv,
            str(folder / "logs"),
        ]
    else:
        folder.chmod(0o555)
        command = [*argv, str(folder / "logs")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "not writable" in result.stderr, result.stderr


@pytest.mark.parametrize(
    "sets, fragment",
    [
        (["name=" + "a" * 300], "name: at most 64 characters"),
        (["name=../../etc/x"], "name: must match"),
        (["description=" + "d" * 1000], "description: at most 500"),
        ([".".join(["a"] * 1000) + "=1"], "key path of 1000 parts; at most 16"),
        (["duration_s=inf"], "duration_s"),
        (["controller.gains.chassis=5"], "controller.gains.chassis: must be a table"),
        (
            ["trajectory.kind=spline", f"trajectory.waypoints_m={[[i, i] for i in range(1001)]}"],
            "at most 1000 points",
        ),
    ],
)
def test_scenario_overrides(sets, fragment, capsys, tmp_path):
    out = tmp_path / "logs"
    argv = ["run", "--scenario", "s-flat", "--out", str(out)]
    for item in sets:
        argv += ["--set", item]
    _one_line_exit_2(argv, capsys, fragment)
    assert not out.exists()


def test_deeply_nested_scenario_file(capsys, tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 500 + "]" * 500 + "\n")
    _one_line_exit_2(["run", "--scenario", str(path), "--no-log"], capsys, "nested")


def test_huge_scenario_file(capsys, tmp_path):
    path = tmp_path / "huge.toml"
    with open(path, "w") as handle:
        handle.write('description = "')
        handle.write("x" * (5 * 1024 * 1024))
        handle.write('"\n')
    _one_line_exit_2(["run", "--scenario", str(path), "--no-log"], capsys, "at most")


def test_fifo_scenario_does_not_hang(capsys, tmp_path):
    path = tmp_path / "fifo.toml"
    os.mkfifo(path)
    _one_line_exit_2(["run", "--scenario", str(path), "--no-log"], capsys, "not a regular file")


def test_a_diverged_run_exits_1_on_both_paths(capsys, tmp_path):
    plain = [
        "run",
        "--controller",
        "kinematic_pid",
        "--trajectory",
        "s",
        "--physics-timestep",
        "0.01",
        "--duration",
        "1",
        "--no-log",
    ]
    assert cli.main(plain) == 1
    err = capsys.readouterr().err
    assert "diverged" in err and err.count("\n") == 1
    scenario = ["run", "--scenario", "s-flat", "--set", "physics_timestep_s=0.01"]
    assert cli.main([*scenario, "--set", "duration_s=1", "--no-log"]) == 1
    assert "diverged" in capsys.readouterr().err

"""The wheel carries mjcf/, controllers/ and scenarios/, and works outside the checkout."""

import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

from ssmr_mj.mjcf_export import ROBOT_FILE, SCENE_FILE, packaged_mjcf_dir, robot_xml, scene_xml

REPO = Path(__file__).resolve().parents[1]


def test_committed_mjcf_snapshots_are_current():
    """mjcf/*.xml are what the builder makes now: regenerate with `make mjcf`."""
    folder = packaged_mjcf_dir()
    assert (folder / ROBOT_FILE).read_text() == robot_xml(), "run `make mjcf`"
    assert (folder / SCENE_FILE).read_text() == scene_xml(), "run `make mjcf`"


def test_scene_snapshot_loads_in_plain_mujoco():
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(packaged_mjcf_dir() / SCENE_FILE))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=100)
    assert model.nu == 4 and data.time > 0.09


@pytest.mark.slow
def test_wheel_installs_in_a_fresh_venv_and_steps(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(dist), str(REPO)],
        check=True,
    )
    (wheel,) = dist.glob("ssmr_mj-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "--quiet",
            "--no-deps",
            str(wheel),
        ],
        check=True,
    )
    # Dependencies come from this venv (no download): a path line, whose own .pth files
    # (the editable install of the checkout) Python does not process.
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    script = textwrap.dedent(
        f"""
        import numpy as np, ssmr_mj, ssmr_mj.controllers, ssmr_mj.scenarios
        from ssmr_mj.mjcf_export import packaged_mjcf_dir
        from ssmr_mj.sim import Simulation
        from ssmr_mj.plant import InitialState
        assert ssmr_mj.__file__.startswith({str(venv)!r}), ssmr_mj.__file__
        assert (packaged_mjcf_dir() / "scene.xml").is_file()
        sim = Simulation(terrain="flat")
        sim.reset(InitialState(v_x_mps=1.0))
        for _ in range(50):
            obs = sim.step(np.full(4, 0.05))
        assert obs.pose[0] > 0.4, obs.pose
        print("ok", obs.pose[0])
        """
    )
    out = subprocess.run(
        [str(python), "-c", script], cwd=tmp_path, check=True, capture_output=True, text=True
    )
    assert out.stdout.startswith("ok")

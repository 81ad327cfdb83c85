"""The wheel carries mjcf/, controllers/ and scenarios/, and works outside the checkout."""

import ast
import importlib.metadata
import re
import subprocess
import sys
import sysconfig
import textwrap
import tomllib
from pathlib import Path

import pytest

from ssmr_mj.robot.mjcf_export import (
    ROBOT_FILE,
    SCENE_FILE,
    packaged_mjcf_dir,
    robot_xml,
    scene_xml,
)

REPO = Path(__file__).resolve().parents[2]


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
        from ssmr_mj.robot.mjcf_export import packaged_mjcf_dir
        from ssmr_mj.plants.mujoco import Simulation
        from ssmr_mj.plants.base import InitialState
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


def _lock_pins() -> dict[str, str]:
    pins = {}
    for line in (REPO / "requirements.lock").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"requirements.lock: {line!r} is not an exact pin"
            pins[_canonical(name)] = version
    return pins


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _declared() -> dict[str, set[str]]:
    """Declared distributions -> the extras they belong to ("" for the core)."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    found: dict[str, set[str]] = {}
    groups = {"": project["dependencies"], **project["optional-dependencies"]}
    for group, requirements in groups.items():
        for requirement in requirements:
            name = _canonical(re.split(r"[\s\[<>=!~;]", requirement, maxsplit=1)[0])
            found.setdefault(name, set()).add(group)
    return found


def test_this_environment_is_the_lock():
    """The suite runs on exactly the locked versions (what `make test` installs)."""
    pins = _lock_pins()
    # Only the venv's own site-packages: Ray puts its vendored psutil and colorama on sys.path
    # once imported, and those are part of the ray wheel, not installs.
    site = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    installed = {
        _canonical(dist.metadata["Name"]): dist.version
        for dist in importlib.metadata.distributions(path=site)
        if _canonical(dist.metadata["Name"]) != "ssmr-mj"
    }
    assert installed == pins, "run `make clean test`, or `make lock` on purpose"


def test_lock_covers_every_declared_dependency_and_extra():
    pins = _lock_pins()
    missing = sorted(set(_declared()) - set(pins))
    assert not missing, f"declared but not locked: {missing}; run `make lock`"


def test_every_third_party_import_is_declared():
    """What the code imports is declared itself, not brought by another dependency."""
    providers = importlib.metadata.packages_distributions()
    declared = _declared()
    undeclared = {}
    for root in ("ssmr_mj", "controllers"):
        for path in (REPO / root).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = []
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                for name in names:
                    top = name.split(".")[0]
                    if top in sys.stdlib_module_names or top == "ssmr_mj":
                        continue
                    dists = {_canonical(d) for d in providers.get(top, [top])}
                    if not dists & set(declared):
                        undeclared[top] = f"{path.relative_to(REPO)}"
    assert not undeclared, f"imported but not declared in pyproject.toml: {undeclared}"

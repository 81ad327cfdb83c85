"""What each declared dependency costs: installed size in this venv and import time.

For every distribution in pyproject.toml (the core and each extra) it prints its own installed
size (the files of its RECORD), the size with everything it pulls in (its requirement closure,
each distribution counted once) and the time of its first import in a fresh interpreter (the
minimum of ``--repeat`` runs, interpreter start-up excluded; a module that imports numpy pays
for numpy). Run: ``.venv/bin/python bench/dependency_costs.py`` (docs/dependencies.md).
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import re
import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

MODULES = {
    "dm-control": "dm_control.mjcf",
    "dm-env": "dm_env",
    "lz4": "lz4.frame",
    "mcap": "mcap.writer",
    "pillow": "PIL.Image",
    "tomli-w": "tomli_w",
    "pytest-xdist": "xdist",
    "imageio-ffmpeg": "imageio_ffmpeg",
    "matplotlib": "matplotlib.pyplot",
    "ray": "ray",
    "foxglove-sdk": "foxglove",
}
"""Distribution -> the module the project imports (default: the name with - as _)."""


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def declared() -> list[tuple[str, str]]:
    """Returns (group, distribution) for the core ("core") and every extra, in file order."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    groups = {"core": project["dependencies"], **project["optional-dependencies"]}
    out = []
    for group, requirements in groups.items():
        for requirement in requirements:
            out.append((group, _canonical(re.split(r"[\s\[<>=!~;]", requirement, maxsplit=1)[0])))
    return out


def own_size(dist: md.Distribution) -> int:
    """Returns the bytes of the files a distribution installed (its RECORD)."""
    total = 0
    for file in dist.files or ():
        path = Path(dist.locate_file(file))
        if path.is_file():
            total += path.stat().st_size
    return total


def closure(name: str, seen: set[str] | None = None) -> set[str]:
    """Returns ``name`` and every distribution it requires, recursively (markers evaluated)."""
    from packaging.requirements import Requirement

    seen = set() if seen is None else seen
    if name in seen:
        return seen
    try:
        dist = md.distribution(name)
    except md.PackageNotFoundError:
        return seen
    seen.add(name)
    for text in dist.requires or ():
        requirement = Requirement(text)
        if requirement.marker is not None and not requirement.marker.evaluate({"extra": ""}):
            continue
        closure(_canonical(requirement.name), seen)
    return seen


def _size(nbytes: int) -> str:
    return f"{nbytes / 1e6:.1f} MB" if nbytes >= 1e5 else f"{nbytes / 1e3:.0f} kB"


def import_seconds(module: str, repeat: int) -> float:
    """Returns the best time of ``import module`` in a fresh interpreter, s."""
    code = (
        "import time; t = time.perf_counter(); import " + module + "; "
        "print(time.perf_counter() - t)"
    )
    runs = []
    for _ in range(repeat):
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        runs.append(float(done.stdout.split()[-1]))
    return min(runs)


def main() -> None:
    """Prints the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print("| group | distribution | version | installed | with its dependencies | import |")
    print("|---|---|---|---|---|---|")
    for group, name in declared():
        dist = md.distribution(name)
        deps = closure(name)
        with_deps = sum(own_size(md.distribution(d)) for d in deps)
        module = MODULES.get(name, name.replace("-", "_"))
        if name == "ruff":
            timing = "(a binary, not imported)"
        else:
            timing = f"{import_seconds(module, args.repeat) * 1e3:.0f} ms (`{module}`)"
        print(
            f"| {group} | {name} | {dist.version} | {_size(own_size(dist))} | "
            f"{_size(with_deps)} ({len(deps)}) | {timing} |"
        )


if __name__ == "__main__":
    main()

"""The code a batch's results come from: one fingerprint of ssmr-mj's sources and libraries.

A run id hashes the resolved scenario, not the code that runs it, so the same id can mean
other results after a controller's defaults, the plant or MuJoCo change. The batch's
manifest therefore records ``code_sha256``: the SHA-256 of every source (Python, and the C
kernels) of the installed ``ssmr_mj`` package (with ``ssmr_mj.controllers``) and of the
versions of Python and the libraries that compute the results (``RESULT_LIBRARIES``).
``--resume`` into a folder whose results came from other code is refused
(``ssmr_mj.batch.outdir``), and a worker whose code differs from the driver's (another version
on a Ray node) fails its run instead of filing other code's results under the id
(``ssmr_mj.batch.worker``).

Controllers from plug-ins (entry points, ``--import-controller``) are outside the package and
not in the fingerprint: their gains are in the run id, their code is not.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import importlib.util
import platform
from pathlib import Path
from typing import Any

import ssmr_mj

RESULT_LIBRARIES = ("mujoco", "numpy")
"""Libraries whose version changes results (the physics, the arithmetic), by distribution."""

SOURCE_SUFFIXES = (".py", ".c")
"""The files of a package that are its code (``.c``: the compiled kernels' sources)."""

PACKAGES = ("ssmr_mj", "ssmr_mj.controllers")
"""Packages whose Python sources are hashed (``controllers/`` installs as the second)."""


def _package_dir(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError(f"cannot locate the package {name}")
    return Path(next(iter(spec.submodule_search_locations)))


def sources_sha256(roots: dict[str, Path]) -> str:
    """Returns the SHA-256 of every source under each root (name -> folder), in path order.

    The sources are the ``*.py`` files and the ``*.c`` kernels (setup.py builds them; they
    compute the same numbers as their Python code, but a result comes from them).
    """
    digest = hashlib.sha256()
    for name, root in sorted(roots.items()):
        for path in sorted(root.rglob("*")):
            if path.suffix not in SOURCE_SUFFIXES or "__pycache__" in path.parts:
                continue
            relative = path.relative_to(root).as_posix()
            data = path.read_bytes()
            digest.update(f"{name}/{relative}\0{len(data)}\0".encode())
            digest.update(data)
    return digest.hexdigest()


@functools.cache
def code_identity() -> dict[str, Any]:
    """Returns this process's code: ``sha256`` and the versions it covers.

    Computed once per process (~110 files, a few ms).
    """
    roots = {name: _package_dir(name) for name in PACKAGES}
    versions = {"ssmr_mj": ssmr_mj.__version__, "python": platform.python_version()}
    for library in RESULT_LIBRARIES:
        try:
            versions[library] = importlib.metadata.version(library)
        except importlib.metadata.PackageNotFoundError:
            versions[library] = "not installed"
    digest = hashlib.sha256(sources_sha256(roots).encode())
    for key in sorted(versions):
        digest.update(f"\0{key}={versions[key]}".encode())
    return {"sha256": digest.hexdigest(), **versions}


def code_sha256() -> str:
    """Returns the fingerprint of this process's code (``code_identity()["sha256"]``)."""
    return code_identity()["sha256"]

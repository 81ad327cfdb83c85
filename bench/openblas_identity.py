"""Which OpenBLAS settings change numbers: threaded solves under three environments.

Runs the same computations (a spline reference's knot solve, ``_clamped_cubic_slopes``, for
50 to 1000 waypoints; dense ``np.linalg.solve`` and ``@`` of the same sizes) in three child
processes: OpenBLAS's default, ``OPENBLAS_THREAD_TIMEOUT=4`` (what ``ssmr run`` sets) and
``OPENBLAS_NUM_THREADS=1``, and prints, per size, whether each gives the default's bytes.

    .venv/bin/python bench/openblas_identity.py
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

SIZES = (50, 102, 150, 300, 700, 1000)
SETTINGS = {
    "default": {},
    "OPENBLAS_THREAD_TIMEOUT=4": {"OPENBLAS_THREAD_TIMEOUT": "4"},
    "OPENBLAS_NUM_THREADS=1": {"OPENBLAS_NUM_THREADS": "1"},
}


def digests() -> None:
    """Prints one line per size: the digests of the spline, solve and product results."""
    import numpy as np

    from ssmr_mj.task.trajectories import _clamped_cubic_slopes

    rng = np.random.default_rng(3)
    for n in SIZES:
        pts = np.cumsum(rng.standard_normal((n, 2)), axis=0)
        dt = rng.uniform(0.2, 2.0, n - 1)
        knots = _clamped_cubic_slopes(pts, dt, np.array([0.1, 0.2]), np.array([0.3, -0.1]))
        a, b = rng.standard_normal((n, n)), rng.standard_normal((n, 2))
        parts = (knots, np.linalg.solve(a, b), a @ a)
        print(n, *(hashlib.sha256(p.tobytes()).hexdigest()[:12] for p in parts))


def main() -> None:
    """Runs :func:`digests` under each setting and prints what differs from the default."""
    if sys.argv[1:] == ["--child"]:
        digests()
        return
    out = {}
    for name, extra in SETTINGS.items():
        env = {k: v for k, v in os.environ.items() if not k.startswith("OPENBLAS_")}
        argv = [sys.executable, __file__, "--child"]
        done = subprocess.run(argv, env={**env, **extra}, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(done.stderr)
        out[name] = [line.split() for line in done.stdout.splitlines()]
    print("size  " + "  ".join(f"{name}: spline solve matmul" for name in list(SETTINGS)[1:]))
    for i, n in enumerate(SIZES):
        cells = []
        for name in list(SETTINGS)[1:]:
            same = [a == b for a, b in zip(out[name][i][1:], out["default"][i][1:], strict=True)]
            cells.append(" ".join("same" if s else "DIFF" for s in same))
        print(f"{n:4d}  " + "  |  ".join(cells))


if __name__ == "__main__":
    main()

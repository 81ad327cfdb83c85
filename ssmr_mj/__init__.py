"""ssmr-mj: a MuJoCo testbed for skid-steer robots with timing-belt drives."""

import os as _os
import sys as _sys
import warnings as _warnings

NUMPY_CPU_FEATURES_OFF = "X86_V4 AVX512_ICL AVX512_SPR"
"""numpy's CPU dispatch targets turned off: its AVX-512 loops (docs/reliability.md).

The same numbers on every x86-64 machine: numpy picks its AVX-512 loops at import on a CPU that
has them, and their float64 power, arctan2, exp, sin, ... round differently from its AVX2 and
baseline loops, which agree with each other bit for bit. Terrains (``k**3``), heading metrics
and so run ids and every run on rough ground would differ between machines. Set before numpy
is imported, so it holds in every process that imports this package first: the ``ssmr``
command, its batch workers (they inherit the environment) and the tests. A user's own value of
``NPY_DISABLE_CPU_FEATURES`` is kept.
"""

if "numpy" not in _sys.modules:
    _os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", NUMPY_CPU_FEATURES_OFF)
else:
    try:  # numpy came first: too late to choose its loops; say so if it matters
        from numpy._core._multiarray_umath import __cpu_features__ as _features
    except ImportError:  # pragma: no cover - a numpy without the attribute
        _features = {}
    if _features.get("X86_V4"):
        _warnings.warn(
            "numpy was imported before ssmr_mj and uses its AVX-512 loops: results can differ "
            "in the last bits from other machines'; import ssmr_mj first or set "
            f"NPY_DISABLE_CPU_FEATURES='{NUMPY_CPU_FEATURES_OFF}'",
            RuntimeWarning,
            stacklevel=2,
        )

__version__ = "0.1.0"

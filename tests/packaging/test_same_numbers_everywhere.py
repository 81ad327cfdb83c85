"""numpy's AVX-512 loops are off in every process that imports ssmr_mj first (same numbers on
every x86-64 machine: docs/reliability.md, "The same numbers on every machine")."""

import os
import subprocess
import sys

from ssmr_mj import NUMPY_CPU_FEATURES_OFF

PROBE = (
    "import os, ssmr_mj, numpy\n"
    "from numpy._core._multiarray_umath import __cpu_features__ as f\n"
    "print(os.environ.get('NPY_DISABLE_CPU_FEATURES'), f.get('X86_V4', False), f.get('X86_V2'))\n"
)


def _probe(**env: str) -> str:
    clean = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    done = subprocess.run(
        [sys.executable, "-c", PROBE], env={**clean, **env}, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_importing_ssmr_mj_first_turns_numpys_avx512_loops_off():
    # the baseline loops stay (X86_V2 is what every x86-64 numpy wheel needs)
    assert _probe() == f"{NUMPY_CPU_FEATURES_OFF} False True"


def test_a_users_own_setting_is_kept():
    assert _probe(NPY_DISABLE_CPU_FEATURES="X86_V3").startswith("X86_V3 False")


def test_this_test_process_runs_without_them():
    from numpy._core._multiarray_umath import __cpu_features__

    assert not __cpu_features__.get("X86_V4", False)

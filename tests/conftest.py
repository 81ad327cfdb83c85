"""Test-wide settings."""

from hypothesis import settings

import ssmr_mj  # noqa: F401  (before any test imports numpy: it sets numpy's CPU dispatch)

# Property tests draw the same examples on every run and machine: a CI failure reproduces.
settings.register_profile("ssmr", derandomize=True, database=None)
settings.load_profile("ssmr")

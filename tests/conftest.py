"""Test-wide settings."""

from hypothesis import settings

# Property tests draw the same examples on every run and machine: a CI failure reproduces.
settings.register_profile("ssmr", derandomize=True, database=None)
settings.load_profile("ssmr")

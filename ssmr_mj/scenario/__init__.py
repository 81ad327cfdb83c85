"""Scenarios: the one description of a run.

A scenario names the plant, terrain, trajectory, controller, faults and duration; ``core``
parses it from TOML, a library name or a log and resolves it, ``tomlio`` is the TOML reader and
writer that keeps it plain, checked data.
"""

"""Timed events of a scenario: now ``ssmr_mj.faults``, re-exported here for existing imports."""

from ssmr_mj.faults import *  # noqa: F403
from ssmr_mj.faults import __all__  # noqa: F401

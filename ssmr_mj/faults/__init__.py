"""Faults and disturbances: timed objects with behaviour that act on any plant.

Each kind is one class (``ssmr_mj.faults.base.Event``): its scenario fields, the plant
capabilities it needs, and what it does at its start and end, to the command, to the chassis
and to the sensors. Defining it registers its ``kind``. ``EventPlant`` schedules a scenario's
events on a plant through the ``ssmr_mj.plants.base.FaultTarget`` operations; the table of kinds in
docs/scenarios.md is generated from the classes (``python -m ssmr_mj.faults.docs``).

Modules: ``base`` (the base class, registry, TOML form), one module per family
(``disturbances``, ``actuators``, ``drivetrain``, ``sensors``), ``schedule`` (``EventPlant``,
``SensorFaultController``) and ``docs`` (the table).
"""

# isort: off
# The family modules register their kinds on import: this order is EVENT_TYPES' (and the docs').
from ssmr_mj.faults.base import (
    EVENT_TYPES,
    WHEEL_CHOICES,
    WHEEL_OR_ALL,
    Event,
    MotorCommand,
    SensorContext,
    check_supported,
    event_from_dict,
    event_to_dict,
)
from ssmr_mj.faults.disturbances import FrictionChange, PayloadStep, Push
from ssmr_mj.faults.actuators import TorqueSaturation, WheelTorqueLoss
from ssmr_mj.faults.drivetrain import BeltSlip, BeltToothSkip, WeakDamper
from ssmr_mj.faults.sensors import EncoderDropout, EncoderNoise
from ssmr_mj.faults.schedule import EventCallback, EventPlant, SensorFaultController
# isort: on

__all__ = [
    "EVENT_TYPES",
    "WHEEL_CHOICES",
    "WHEEL_OR_ALL",
    "BeltSlip",
    "BeltToothSkip",
    "EncoderDropout",
    "EncoderNoise",
    "Event",
    "EventCallback",
    "EventPlant",
    "FrictionChange",
    "MotorCommand",
    "PayloadStep",
    "Push",
    "SensorContext",
    "SensorFaultController",
    "TorqueSaturation",
    "WeakDamper",
    "WheelTorqueLoss",
    "check_supported",
    "event_from_dict",
    "event_to_dict",
]

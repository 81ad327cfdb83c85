"""What a plant hands a controller each control period: named fields with units."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Observation:
    """One sample of the robot's state and sensors, as both plants produce it.

    Wheel-indexed arrays are ordered fl, fr, rl, rr (the paper's wheels 1..4).

    Attributes:
        t_s: simulation time, s.
        pose: (3,) world x, m; world y, m; yaw phi, rad (counter-clockwise, unwrapped).
        body_velocity: (3,) v_x, m/s; v_y, m/s (body frame, at the CoM); yaw rate omega, rad/s.
        wheel_angle_rad: (4,) wheel encoder angles, rad (positive rolls forward).
        wheel_speed_radps: (4,) wheel encoder speeds, rad/s.
        motor_angle_rad: (4,) motor encoder angles (k_g times the gearbox output), rad.
        motor_speed_radps: (4,) motor encoder speeds, rad/s.
        suspension_deflection_m: (4,) damper compression from static ride, m (positive: bump).
        imu_gyro_radps: (3,) body-frame angular velocity, rad/s.
        imu_accel_mps2: (3,) body-frame specific force, m/s^2 (reads +g upwards at rest).
        imu_quat: (4,) world-from-body orientation, quaternion w, x, y, z.
        wheel_normal_load_n: (4,) ground normal force on each wheel, N, averaged over the last
            control period (a load cell with an anti-alias filter).
        motor_torque_nm: (4,) motor torques applied over the last period (after the limit), N m.
    """

    t_s: float
    pose: np.ndarray
    body_velocity: np.ndarray
    wheel_angle_rad: np.ndarray
    wheel_speed_radps: np.ndarray
    motor_angle_rad: np.ndarray
    motor_speed_radps: np.ndarray
    suspension_deflection_m: np.ndarray
    imu_gyro_radps: np.ndarray
    imu_accel_mps2: np.ndarray
    imu_quat: np.ndarray
    wheel_normal_load_n: np.ndarray
    motor_torque_nm: np.ndarray

    def as_dict(self) -> dict[str, float | list[float]]:
        """Returns the fields as plain floats and lists (for logs and JSON)."""
        out: dict[str, float | list[float]] = {}
        for name in self.__slots__:
            value = getattr(self, name)
            out[name] = value.tolist() if isinstance(value, np.ndarray) else float(value)
        return out


FLAT_LAYOUT: tuple[tuple[str, int], ...] = (
    ("pose", 3), ("body_velocity", 3), ("wheel_angle_rad", 4), ("wheel_speed_radps", 4),
    ("motor_angle_rad", 4), ("motor_speed_radps", 4), ("suspension_deflection_m", 4),
    ("imu_gyro_radps", 3), ("imu_accel_mps2", 3), ("imu_quat", 4),
    ("wheel_normal_load_n", 4), ("motor_torque_nm", 4),
)  # fmt: skip
"""The arrays of an observation in the order of :func:`from_flat`'s buffer."""

FLAT_SIZE = sum(n for _, n in FLAT_LAYOUT)
"""Numbers in that buffer (44)."""


_NEW = object.__new__
_SET_T_S = Observation.t_s.__set__


def _flat_fields() -> tuple[tuple[Callable[[Observation, np.ndarray], None], slice], ...]:
    """Each array field's slot setter with its slice of the buffer, from ``FLAT_LAYOUT``."""
    fields, start = [], 0
    for name, n in FLAT_LAYOUT:
        fields.append((getattr(Observation, name).__set__, slice(start, start + n)))
        start += n
    return tuple(fields)


_FLAT_FIELDS = _flat_fields()
"""The slots' own setters: the frozen ``__init__`` reaches each through ``object.__setattr__``
(a name lookup a field); setting them directly builds the same object in half the time."""


def from_flat(t_s: float, buf: np.ndarray) -> Observation:
    """Returns the observation whose arrays are views of ``buf``.

    One allocation per observation instead of one per array. ``buf`` holds FLAT_SIZE float64
    in ``FLAT_LAYOUT`` order and must belong to this observation alone (the plants make a new
    one each period). The object is ``Observation(t_s, buf[0:3], ...)``, its fields set
    through their slots (the plants build one a period).
    """
    obs = _NEW(Observation)
    _SET_T_S(obs, t_s)
    for set_field, part in _FLAT_FIELDS:
        set_field(obs, buf[part])
    return obs

"""MJCF element names used from Python: one name for one thing in MJCF, code and logs."""

from __future__ import annotations

CHASSIS = "chassis"
ROOT_JOINT = "root"
PAYLOAD = "payload"
IMU_SITE = "imu"
IMU_GYRO = "imu_gyro"
IMU_ACCEL = "imu_accel"
IMU_QUAT = "imu_quat"
TRACK_CAMERA = "track"


def arm(w: str) -> str:
    """Suspension arm body of wheel prefix ``w`` (also the arm's frame in logs)."""
    return f"{w}_arm"


def hinge(w: str) -> str:
    """Arm hinge joint (lateral axis) of wheel ``w``."""
    return f"{w}_hinge"


def pulley(w: str) -> str:
    """Driving-pulley body (gearbox output) of wheel ``w``."""
    return f"{w}_pulley"


def gearbox(w: str) -> str:
    """Gearbox-output joint of wheel ``w``; the motor actuates it with gear k_g."""
    return f"{w}_gearbox"


def wheel(w: str) -> str:
    """Wheel body and wheel joint of wheel ``w``."""
    return f"{w}_wheel"


def tyre(w: str) -> str:
    """Wheel collision geom of wheel ``w``."""
    return f"{w}_tyre"


def belt(w: str) -> str:
    """Fixed tendon R1 theta_gearbox - R theta_wheel: the compliant belt of wheel ``w``."""
    return f"{w}_belt"


def damper(w: str) -> str:
    """Spatial tendon: the hydraulic damper (spring, damping, travel) of wheel ``w``."""
    return f"{w}_damper"


def motor(w: str) -> str:
    """Motor actuator of wheel ``w`` (control: motor torque, N m)."""
    return f"{w}_motor"


def load_site(w: str) -> str:
    """Site around wheel ``w`` whose touch sensor reads the normal load."""
    return f"{w}_load"

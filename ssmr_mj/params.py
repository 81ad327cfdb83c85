"""Robot parameters: every number of the model, with its unit and its source.

Table 1 of Liang et al. (2023) gives the totals and the drive ratios; everything else is an
assumption of this project, named here with its default (docs/model.md §2). The MuJoCo model
(``ssmr_mj.robot_model``) and the reference plant are both built from one ``RobotParams``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ssmr_mj.errors import ConfigError

GRAVITY_MPS2 = 9.81
"""Gravitational acceleration, m/s^2 (MuJoCo's default)."""

WHEELS = ("fl", "fr", "rl", "rr")
"""Wheel prefixes in the paper's order 1..4: front-left, front-right, rear-left, rear-right."""

SIGMA = (-1.0, 1.0, -1.0, 1.0)
"""sigma_i = (-1)^i: -1 for left wheels, +1 for right wheels (docs/model.md (M2))."""

TYRE_SHAPES = ("sphere", "ellipsoid", "cylinder")
"""Allowed tyre collision shapes."""

CHI = (1.0, 1.0, -1.0, -1.0)
"""chi_i: +1 for front wheels, -1 for rear wheels (docs/model.md (M2))."""


@dataclass(frozen=True)
class RobotParams:
    """Every physical number of the robot. SI units; angles in radians.

    Fields marked "Table 1" come from the paper; all others are assumptions (docs/model.md §2).
    """

    # --- Table 1 -------------------------------------------------------------------------
    mass_kg: float = 18.0
    """Total mass, kg. Table 1 ("chassis weight", read as the whole robot)."""
    yaw_inertia_kgm2: float = 2.12
    """Yaw inertia of the whole robot about its centre of mass, kg m^2. Table 1."""
    wheelbase_m: float = 0.6
    """Front to rear axle distance l, m. Table 1."""
    track_m: float = 0.4
    """Left to right wheel distance b (the paper's w too), m. Table 1."""
    wheel_radius_m: float = 0.15
    """Wheel radius r, m. Table 1."""
    driven_pulley_radius_m: float = 0.06
    """Driven (wheel-side) pulley radius R, m. Table 1."""
    driving_pulley_radius_m: float = 0.03
    """Driving (gearbox-side) pulley radius R1, m. Table 1."""
    gearbox_ratio: float = 20.0
    """Gearbox ratio k_g (motor turns per gearbox-output turn). Table 1."""

    # --- mass split (assumed; chosen so that m and J of Table 1 are met) -------------------
    wheel_mass_kg: float = 2.0
    """Mass of one wheel with its driven pulley, kg. Assumed."""
    wheel_width_m: float = 0.06
    """Tyre width, m. Assumed."""
    arm_mass_kg: float = 1.5
    """Mass of one suspension arm with motor, gearbox, driving pulley and belt, kg. Assumed."""
    payload_mass_kg: float = 0.0
    """Extra mass fixed to the chassis, kg (part of the scenario, not of Table 1's 18 kg)."""
    payload_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.1)
    """Payload position in the chassis frame, m."""

    # --- drivetrain (assumed, within the paper's Section 4.1 bounds, kg cm^2 read as such) -----
    motor_inertia_kgm2: float = 0.4e-4
    """Rotor inertia J_m, kg m^2 (0.4 kg cm^2; bounds 0.1-0.7 kg cm^2). Assumed."""
    gearbox_inertia_kgm2: float = 6.4e-4
    """Gearbox output + driving pulley inertia J_g, kg m^2 (bounds 3.2-9.6 kg cm^2). Assumed."""
    driven_pulley_inertia_kgm2: float = 5.0e-4
    """Driven pulley inertia J_R, kg m^2 (bounds 2.8-7.2 kg cm^2). Assumed."""
    wheel_spin_inertia_kgm2: float = 0.10
    """Wheel spin inertia J_r, kg m^2 (bounds 0.05-0.15). Assumed; what the wheel's mass does
    not give is added as joint armature."""
    drive_damping_nms: float = 0.09
    """Lumped viscous drive damping c_eq reflected to the wheel, N m s/rad. Assumed."""
    shaft_friction_nm: float = 0.085
    """Shaft Coulomb friction A_f at the wheel, N m. Assumed."""
    motor_torque_limit_nm: float = 0.25
    """Motor torque limit tau_max, N m (10 N m at the wheel). Assumed."""

    # --- belt (assumed) --------------------------------------------------------------------
    belt_span_stiffness_npm: float = 1.0e6
    """Stiffness of one pre-tensioned belt span, N/m (EA/L of a short reinforced belt).
    Both spans act in parallel: the belt tendon's stiffness is twice this. Assumed."""
    belt_damping_ratio: float = 0.07
    """Damping ratio of the belt's two-mass mode. Assumed."""

    # --- tyre (assumed) --------------------------------------------------------------------
    tyre_friction: float = 0.6
    """Tyre-ground sliding friction f_k. Assumed (rubber on a hard floor)."""

    tyre_shape: str = "sphere"
    """Collision shape of the tyre: ``sphere`` (contact stays under the axle when the chassis
    rolls), ``ellipsoid`` (rounded profile of the tyre's width) or ``cylinder`` (flat tread:
    the contact jumps to a rim edge at the slightest roll). Chosen by the contact study."""

    # --- suspension geometry and damper (assumed; see mjcf/README.md) ------------------------
    arm_length_m: float = 0.15
    """Horizontal distance from the arm hinge to the wheel axle, m. Assumed."""
    hinge_height_m: float = 0.10
    """Height of the arm hinge above flat ground at static ride, m. Assumed."""
    arms_trailing: bool = True
    """True: every hinge sits ahead of its wheel (all arms trail), so the opposite drive forces
    of a skid turn roll the chassis instead of unloading a diagonal. False: mirrored arms
    (front trailing, rear leading). See mjcf/README.md."""
    damper_lever_m: float = 0.10
    """Horizontal distance from the hinge to the damper's arm mount, m. Assumed."""
    damper_length_m: float = 0.20
    """Damper (tendon) length at static ride, m. Assumed."""
    suspension_sag_m: float = 0.015
    """Static sag: wheel travel from spring-free to static ride, m. Assumed (10-20 mm,
    docs/model.md §2.1)."""
    suspension_damping_ratio: float = 0.8
    """Damping ratio of one corner's bounce mode. Assumed (near-critical)."""
    suspension_bump_travel_m: float = 0.04
    """Wheel travel from static ride to the bump stop, m. Assumed."""
    suspension_rebound_travel_m: float = 0.04
    """Wheel travel from static ride to the rebound stop, m. Assumed."""

    def __post_init__(self) -> None:
        """Reject numbers that no physical robot can have."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, float | int):
                continue
            if not math.isfinite(value):
                raise ConfigError(f"robot.{field.name}: must be finite, got {value}")
            if field.name != "payload_mass_kg" and value <= 0:
                raise ConfigError(f"robot.{field.name}: must be > 0, got {value}")
        if self.payload_mass_kg < 0:
            raise ConfigError(f"robot.payload_mass_kg: must be >= 0, got {self.payload_mass_kg}")
        if self.tyre_shape not in TYRE_SHAPES:
            raise ConfigError(
                f"robot.tyre_shape: {self.tyre_shape!r} not one of {', '.join(TYRE_SHAPES)}"
            )
        if self.damper_lever_m >= self.arm_length_m:
            raise ConfigError("robot.damper_lever_m: must be < robot.arm_length_m")
        if self.hinge_height_m >= 2 * self.wheel_radius_m:
            raise ConfigError("robot.hinge_height_m: must be below the wheel top (2 r)")
        if self.arms_trailing and self.arm_length_m >= self.wheelbase_m:
            raise ConfigError("robot.arm_length_m: trailing arms must be shorter than l")

    # --- derived quantities ----------------------------------------------------------------
    @property
    def belt_ratio(self) -> float:
        """Belt ratio k_t = R / R1 (gearbox-output turns per wheel turn)."""
        return self.driven_pulley_radius_m / self.driving_pulley_radius_m

    @property
    def drive_ratio(self) -> float:
        """Motor-to-wheel ratio k = k_g k_t."""
        return self.gearbox_ratio * self.belt_ratio

    @property
    def pulley_side_inertia_kgm2(self) -> float:
        """J1 = k_g^2 J_m + J_g: inertia on the gearbox-output joint, kg m^2."""
        return self.gearbox_ratio**2 * self.motor_inertia_kgm2 + self.gearbox_inertia_kgm2

    @property
    def wheel_side_inertia_kgm2(self) -> float:
        """J2 = J_R + J_r: inertia on the wheel joint, kg m^2."""
        return self.driven_pulley_inertia_kgm2 + self.wheel_spin_inertia_kgm2

    @property
    def reflected_inertia_kgm2(self) -> float:
        """J_eq = k^2 J_m + k_t^2 J_g + J_R + J_r: drive inertia seen at the wheel, kg m^2."""
        return self.belt_ratio**2 * self.pulley_side_inertia_kgm2 + self.wheel_side_inertia_kgm2

    @property
    def wheel_torque_limit_nm(self) -> float:
        """Largest wheel torque the motor can give, k tau_max, N m."""
        return self.drive_ratio * self.motor_torque_limit_nm

    @property
    def belt_stiffness_npm(self) -> float:
        """Stiffness of the belt tendon (both spans in parallel), N/m."""
        return 2.0 * self.belt_span_stiffness_npm

    @property
    def belt_modal_mass_kg(self) -> float:
        """Mass of the belt's two-mass mode in the belt-stretch coordinate, kg."""
        r1, r2 = self.driving_pulley_radius_m, self.driven_pulley_radius_m
        return 1.0 / (r1**2 / self.pulley_side_inertia_kgm2 + r2**2 / self.wheel_side_inertia_kgm2)

    @property
    def belt_resonance_hz(self) -> float:
        """Lifted-wheel belt resonance f = sqrt(2 k_span (R1^2/J1 + R^2/J2)) / 2 pi, Hz."""
        return math.sqrt(self.belt_stiffness_npm / self.belt_modal_mass_kg) / (2 * math.pi)

    @property
    def belt_damping_nspm(self) -> float:
        """Belt tendon damping for ``belt_damping_ratio``, N s/m."""
        k, m = self.belt_stiffness_npm, self.belt_modal_mass_kg
        return 2.0 * self.belt_damping_ratio * math.sqrt(k * m)

    @property
    def total_mass_kg(self) -> float:
        """Whole robot mass including the payload, kg."""
        return self.mass_kg + self.payload_mass_kg

    @property
    def chassis_mass_kg(self) -> float:
        """Chassis mass: what Table 1's total leaves after arms and wheels, kg."""
        mass = self.mass_kg - 4 * (self.arm_mass_kg + self.wheel_mass_kg)
        if mass <= 0:
            raise ConfigError(
                "robot.arm_mass_kg/wheel_mass_kg: arms and wheels outweigh robot.mass_kg"
            )
        return mass

    def wheel_contact_xy(self, index: int) -> tuple[float, float]:
        """Contact point of wheel ``index`` (0..3) in the body frame: (chi l/2, -sigma b/2), m."""
        return (CHI[index] * self.wheelbase_m / 2, -SIGMA[index] * self.track_m / 2)

    def replace(self, **changes: object) -> RobotParams:
        """Returns a copy with ``changes`` applied (validated again)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            allowed = ", ".join(f.name for f in dataclasses.fields(self))
            raise ConfigError(f"robot: unknown field(s) {sorted(unknown)}; allowed: {allowed}")
        return dataclasses.replace(self, **changes)

"""Robot parameters: every number of the model, with its unit and its source.

Table 1 of Liang et al. (2023) gives the totals and the drive ratios; everything else is an
assumption of this project, named here with its default (docs/model.md §2). The MuJoCo model
(``ssmr_mj.robot.model``) and the reference plant are both built from one ``RobotParams``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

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


SOURCES = ("Table 1", "assumed: ", "derived")
"""What a field's ``source`` metadata starts with: the paper's Table 1, an assumption of this
project (with its reason after the colon) or a value derived from other fields."""


def param(
    default: Any,
    doc: str,
    unit: str,
    source: str,
    *,
    bounds_source: str = "",
    uncertain: bool = False,
    paper_unit: tuple[str, float] | None = None,
    **bounds: float,
) -> Any:
    """Returns a ``RobotParams`` field that carries its own documentation and bounds.

    Args:
        default: the nominal value.
        doc: what the number is, with the paper's symbol ("total mass m").
        unit: its SI unit ("1" for a ratio, "" for a flag or a name).
        source: ``"Table 1 ..."``, ``"assumed: <why>"`` or ``"derived: <from what>"``.
        bounds_source: where the bounds come from; required with bounds.
        uncertain: the controller does not know it exactly; a batch's ``[monte_carlo]`` draws
            it within its bounds.
        paper_unit: (name, size in SI units) of the unit the paper gives it in, for the docs
            (``("kg cm^2", 1e-4)``).
        **bounds: ``ge``/``gt``/``le``/``lt``: the range a scenario's ``robot.<field>`` may
            take (``scenario.tomlio.check_bounds``). A field with bounds is a scenario override.
    """
    if not source.startswith(SOURCES):
        raise ValueError(f"source {source!r} must start with one of {SOURCES}")  # a bug
    if bool(bounds) != bool(bounds_source):
        raise ValueError(f"{doc}: bounds and bounds_source go together")  # a bug
    meta = {"doc": doc, "unit": unit, "source": source, **bounds}
    if bounds:
        meta["bounds_source"] = bounds_source
    if uncertain:
        meta["uncertain"] = True
    if paper_unit is not None:
        meta["paper_unit"] = paper_unit
    return field(default=default, metadata=meta)


_SECTION_4_1 = "the paper's Section 4.1 (docs/model.md §2.2)"
_KG_CM2 = ("kg cm^2", 1e-4)  # the paper gives the drive inertias in kg cm^2
_DRIVETRAIN = "assumed: inside the paper's Section 4.1 bounds (kg cm^2 read as such)"


@dataclass(frozen=True)
class RobotParams:
    """Every physical number of the robot. SI units; angles in radians.

    Each field's metadata holds its ``doc``, ``unit`` and ``source`` (Table 1 or an
    assumption and why) and, for what a scenario may change, its bounds (``param``).
    ``python -m ssmr_mj.docs_tables`` writes the tables of mjcf/README.md and
    docs/scenarios.md from them.
    """

    # --- Table 1 -------------------------------------------------------------------------
    mass_kg: float = param(
        18.0, "total mass m", "kg", 'Table 1 ("chassis weight", read as the whole robot)'
    )
    yaw_inertia_kgm2: float = param(
        2.12, "yaw inertia J about the centre of mass", "kg m^2", "Table 1"
    )
    wheelbase_m: float = param(0.6, "front to rear axle distance l", "m", "Table 1")
    track_m: float = param(
        0.4, "left to right wheel distance b", "m", "Table 1 (the paper's w too)"
    )
    wheel_radius_m: float = param(0.15, "wheel radius r", "m", "Table 1")
    driven_pulley_radius_m: float = param(
        0.06, "driven (wheel-side) pulley radius R", "m", "Table 1"
    )
    driving_pulley_radius_m: float = param(
        0.03, "driving (gearbox-side) pulley radius R1", "m", "Table 1"
    )
    gearbox_ratio: float = param(
        20.0, "gearbox ratio k_g (motor turns per gearbox-output turn)", "1", "Table 1"
    )

    # --- mass split (chosen so that m and J of Table 1 are met) --------------------------
    wheel_mass_kg: float = param(
        2.0,
        "mass of one wheel with its driven pulley",
        "kg",
        "assumed: with the arms, meets Table 1's m and J (docs/model.md §2.1)",
    )
    wheel_width_m: float = param(0.06, "tyre width", "m", "assumed: not in the paper")
    arm_mass_kg: float = param(
        1.5,
        "mass of one suspension arm with motor, gearbox, driving pulley and belt",
        "kg",
        "assumed: with the arms, meets Table 1's m and J (docs/model.md §2.1)",
    )
    payload_mass_kg: float = param(
        0.0,
        "extra mass fixed to the chassis (not part of Table 1's m)",
        "kg",
        "assumed: none unless a scenario sets it",
        bounds_source="assumed: up to the robot's own mass",
        ge=0.0,
        le=18.0,
    )
    payload_offset_m: tuple[float, float, float] = param(
        (0.0, 0.0, 0.1),
        "payload position (x, y, z) in the chassis frame",
        "m",
        "assumed: on top of the chassis box",
        bounds_source="assumed: a sanity range",
        ge=-0.5,
        le=0.5,
    )

    # --- drivetrain -------------------------------------------------------------------------
    motor_inertia_kgm2: float = param(
        0.4e-4,
        "rotor inertia J_m",
        "kg m^2",
        _DRIVETRAIN,
        bounds_source=_SECTION_4_1,
        paper_unit=_KG_CM2,
        uncertain=True,
        ge=0.1e-4,
        le=0.7e-4,
    )
    gearbox_inertia_kgm2: float = param(
        6.4e-4,
        "gearbox output + driving pulley inertia J_g",
        "kg m^2",
        _DRIVETRAIN,
        bounds_source=_SECTION_4_1,
        paper_unit=_KG_CM2,
        uncertain=True,
        ge=3.2e-4,
        le=9.6e-4,
    )
    driven_pulley_inertia_kgm2: float = param(
        5.0e-4,
        "driven pulley inertia J_R",
        "kg m^2",
        _DRIVETRAIN,
        bounds_source=_SECTION_4_1,
        paper_unit=_KG_CM2,
        uncertain=True,
        ge=2.8e-4,
        le=7.2e-4,
    )
    wheel_spin_inertia_kgm2: float = param(
        0.10,
        "wheel spin inertia J_r",
        "kg m^2",
        "assumed: inside the paper's Section 4.1 bounds; what the wheel's mass does not give "
        "is joint armature",
        bounds_source=_SECTION_4_1,
        uncertain=True,
        ge=0.05,
        le=0.15,
    )
    drive_damping_nms: float = param(
        0.09,
        "lumped viscous drive damping c_eq = c_t + c_r, at the wheel",
        "N m s/rad",
        "assumed: middle of the paper's bounds",
        bounds_source=f"{_SECTION_4_1}: c_t in [0.03, 0.07] + c_r in [0.03, 0.05]",
        uncertain=True,
        ge=0.06,
        le=0.12,
    )
    shaft_friction_nm: float = param(
        0.085,
        "shaft Coulomb friction A_f, at the wheel",
        "N m",
        "assumed: middle of the paper's bounds",
        bounds_source=_SECTION_4_1,
        uncertain=True,
        ge=0.02,
        le=0.15,
    )
    motor_torque_limit_nm: float = param(
        0.25,
        "motor torque limit tau_max",
        "N m",
        "assumed: not in the paper",
    )

    # --- belt -------------------------------------------------------------------------------
    belt_span_stiffness_npm: float = param(
        1.0e6,
        "stiffness k_span of one pre-tensioned belt span (the belt tendon is 2 k_span)",
        "N/m",
        "assumed: EA/L of a short reinforced belt",
        bounds_source="assumed: worn belt to nominal (docs/model.md §2.1)",
        uncertain=True,
        ge=1.0e4,
        le=1.0e6,
    )
    belt_damping_ratio: float = param(
        0.07,
        "damping ratio of the belt's two-mass mode",
        "1",
        "assumed: not in the paper",
        bounds_source="assumed: not in the paper (docs/model.md §2.1)",
        uncertain=True,
        ge=0.05,
        le=0.1,
    )

    # --- tyre -------------------------------------------------------------------------------
    tyre_friction: float = param(
        0.6,
        "tyre-ground sliding friction f_k (MuJoCo puts it on the ground geoms)",
        "1",
        "assumed: rubber on a hard floor",
        bounds_source="assumed: a sanity range",
        gt=0.0,
        le=2.0,
    )
    tyre_shape: str = param(
        "sphere",
        f"tyre collision shape: {', '.join(TYRE_SHAPES)}",
        "",
        "assumed: the contact study (the contact stays under the axle when the chassis rolls)",
    )

    # --- suspension geometry and damper (see mjcf/README.md) -------------------------------
    arm_length_m: float = param(
        0.15,
        "horizontal distance a from the arm hinge to the wheel axle",
        "m",
        'assumed: see "Suspension geometry"',
    )
    hinge_height_m: float = param(
        0.10,
        "height h of the arm hinge above flat ground at static ride",
        "m",
        'assumed: see "Suspension geometry"',
    )
    arms_trailing: bool = param(
        True,
        "every hinge sits ahead of its wheel (false: front arms trail, rear arms lead)",
        "",
        "assumed: a skid turn's opposite drive forces then roll the chassis instead of "
        'unloading a diagonal (see "Suspension geometry")',
    )
    damper_lever_m: float = param(
        0.10,
        "horizontal distance from the hinge to the damper's arm mount",
        "m",
        "assumed: not in the paper",
    )
    damper_length_m: float = param(
        0.20, "damper (tendon) length at static ride", "m", "assumed: not in the paper"
    )
    suspension_sag_m: float = param(
        0.015,
        "static sag: wheel travel from spring-free to static ride",
        "m",
        "assumed: inside 10-20 mm (docs/model.md §2.1)",
    )
    suspension_damping_ratio: float = param(
        0.8,
        "damping ratio of one corner's bounce mode",
        "1",
        "assumed: near-critical",
    )
    suspension_bump_travel_m: float = param(
        0.04,
        "wheel travel from static ride to the bump stop",
        "m",
        "assumed: not in the paper",
    )
    suspension_rebound_travel_m: float = param(
        0.04,
        "wheel travel from static ride to the rebound stop",
        "m",
        "assumed: as the bump travel",
    )

    def __post_init__(self) -> None:
        """Reject numbers that no physical robot can have.

        Every number must be finite and > 0, or >= 0 where its bounds reach down to 0 (the
        payload): the scenario bounds themselves are checked when a scenario is read.
        """
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, float | int):
                continue
            if not math.isfinite(value):
                raise ConfigError(f"robot.{item.name}: must be finite, got {value}")
            if item.metadata.get("ge", math.inf) <= 0:
                if value < 0:
                    raise ConfigError(f"robot.{item.name}: must be >= 0, got {value}")
            elif value <= 0:
                raise ConfigError(f"robot.{item.name}: must be > 0, got {value}")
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


BOUND_KEYS = ("ge", "gt", "le", "lt")
"""Metadata keys of a field's bounds (``ssmr_mj.scenario.tomlio.check_bounds`` reads them)."""


def param_fields() -> tuple[dataclasses.Field, ...]:
    """Returns the fields of ``RobotParams`` in their order (each with its metadata)."""
    return dataclasses.fields(RobotParams)


def override_fields() -> tuple[dataclasses.Field, ...]:
    """Returns the fields a scenario's ``[robot]`` may set: those with bounds."""
    return tuple(f for f in param_fields() if any(k in f.metadata for k in BOUND_KEYS))


def uncertain_bounds() -> dict[str, tuple[float, float]]:
    """Returns name -> (low, high) of the uncertain drivetrain parameters (Monte Carlo)."""
    return {
        f.name: (f.metadata["ge"], f.metadata["le"])
        for f in override_fields()
        if f.metadata.get("uncertain")
    }


def reflected_inertia_range_kgm2() -> tuple[float, float]:
    """Returns the range of J_eq over the drivetrain bounds (docs/model.md §2.2), kg m^2.

    J_eq grows with every inertia, so its ends are at all-low and all-high bounds.
    """
    bounds = uncertain_bounds()
    low = RobotParams(**{name: pair[0] for name, pair in bounds.items()})
    high = RobotParams(**{name: pair[1] for name, pair in bounds.items()})
    return low.reflected_inertia_kgm2, high.reflected_inertia_kgm2


def bounds_of(name: str) -> dict[str, float]:
    """Returns the bounds (``ge``/``gt``/``le``/``lt``) of ``RobotParams`` field ``name``.

    For fields that other tables bound the same way (a payload step's mass, a fault's torque
    limit): they read them here instead of writing the numbers again.
    """
    meta = {f.name: f for f in param_fields()}[name].metadata
    return {k: meta[k] for k in BOUND_KEYS if k in meta}

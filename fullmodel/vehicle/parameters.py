"""Vehicle parameters: frozen, keyword-only dataclasses in SI, one per subsystem.

Conventions (DESIGN.md): ISO 8855 vehicle axes (x forward, y left, z up); per-corner values are
4-tuples in the paper's order ``fr, fl, rr, rl``; per-axle values are ``front``/``rear``
instances. Where the paper (Yu, Cheli, Castelli-Dezza, IEEE TVT 2018) uses rpm and kW the field
name carries the unit. Variants are made with :func:`dataclasses.replace`; presets come from TOML
files that record where every value comes from (:mod:`fullmodel.vehicle.presets`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

from fullmodel.errors import VehicleError

if TYPE_CHECKING:  # (the tire package imports CasADi; vehicle parameters must not)
    from fullmodel.tire.simple import SimplePacejkaParameters

__all__ = [
    "CORNERS",
    "MOUNTINGS",
    "MassProperties",
    "Geometry",
    "AxleSuspension",
    "AntiRollBar",
    "KinematicTable",
    "AxleKinematics",
    "Aerodynamics",
    "MotorAndGearbox",
    "AxlePowertrain",
    "Powertrain",
    "EnginePowertrain",
    "POWERTRAIN_KINDS",
    "DRIVEN_AXLES",
    "AxleTires",
    "Brakes",
    "Vehicle",
]

CORNERS = ("fr", "fl", "rr", "rl")
MOUNTINGS = ("on-board", "in-wheel")
DRIVEN_AXLES = ("front", "rear")
# the kinds of powertrain (Vehicle.powertrain_kind): the paper's four motors, or an engine
POWERTRAIN_KINDS = ("electric", "engine")


def _check_positive(obj, *names: str, allow_zero: bool = False) -> None:
    for name in names:
        value = getattr(obj, name)
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
            if not ok:
                need = ">= 0" if allow_zero else "> 0"
                raise VehicleError(
                    f"{type(obj).__name__}.{name} = {value!r}: must be finite and {need}"
                )


@dataclass(frozen=True, kw_only=True)
class MassProperties:
    """Masses and inertias.

    body_mass: sprung mass without the four motors and gearboxes, m_b of eq. (57) [kg].
    body_inertia: J_xxb, J_yyb, J_zzb of the sprung mass about its centre of gravity [kg m^2]
        (eq. 23; diagonal by assumption 1).
    unsprung_mass: m_fr, m_fl, m_rr, m_rl without an in-wheel powertrain (eq. 30) [kg].
    wheel_inertia: spin inertia J_u of each wheel with hub and brake (eq. 28) [kg m^2].
    """

    body_mass: float
    body_inertia: tuple[float, float, float]
    unsprung_mass: tuple[float, float, float, float]
    wheel_inertia: tuple[float, float, float, float]

    def __post_init__(self):
        _check_positive(self, "body_mass", "body_inertia", "unsprung_mass", "wheel_inertia")


@dataclass(frozen=True, kw_only=True)
class Geometry:
    """Mass-centre position and track widths (eq. 15).

    cog_to_front_axle: l_f [m]; cog_to_rear_axle: l_r [m] (the wheelbase is l_f + l_r);
    track_front, track_rear: w_f, w_r [m]; cog_height: height of the sprung-mass centre of
    gravity above ground at static ride height [m]; wheel-centre height follows from the tires.
    """

    cog_to_front_axle: float
    cog_to_rear_axle: float
    track_front: float
    track_rear: float
    cog_height: float

    def __post_init__(self):
        _check_positive(self, *(f.name for f in fields(self)))

    @property
    def wheelbase(self) -> float:
        return self.cog_to_front_axle + self.cog_to_rear_axle


@dataclass(frozen=True, kw_only=True)
class AxleSuspension:
    """Spring and damper of one axle (eqs. 39-43), identical left and right.

    spring_stiffness: k_bs at the spring [N/m]; damping: c_d at the damper [N s/m];
    damping_scale: the paper's proportional coefficient c_f or c_r on the original damping
    (eq. 70) [-]; motion_ratio: lambda_s, spring (and damper) travel per unit wheel travel [-],
    so the wheel rate is lambda_s**2 * k_bs.
    """

    spring_stiffness: float
    damping: float
    damping_scale: float = 1.0
    motion_ratio: float = 1.0

    def __post_init__(self):
        _check_positive(self, "spring_stiffness", "damping", "motion_ratio")
        _check_positive(self, "damping_scale", allow_zero=True)

    @property
    def wheel_rate(self) -> float:
        """Vertical stiffness at the wheel centre [N/m]."""
        return self.motion_ratio**2 * self.spring_stiffness


@dataclass(frozen=True, kw_only=True)
class AntiRollBar:
    """Anti-roll bar of one axle (eq. 44).

    stiffness: force at each wheel per metre of delta jounce D_r - D_l of the original bar
    [N/m]; scale: the paper's proportional coefficient k_atr on it (eq. 69) [-]. The force is
    a 2-D table of mean and delta jounce; this linear bar gives F = scale * stiffness * dD
    (a preset may give a table instead, see the 14-DOF model).
    """

    stiffness: float
    scale: float = 1.0

    def __post_init__(self):
        _check_positive(self, "stiffness", "scale", allow_zero=True)


@dataclass(frozen=True, kw_only=True)
class KinematicTable:
    """A 2-D table ``values[i][j]`` on the grid ``jounce[i]`` [m] x ``steer[j]`` [rad].

    Steer is the steering input (steering-wheel angle). A 1-D table of jounce only (toe) has
    one steer column at 0.
    """

    jounce: tuple[float, ...]
    steer: tuple[float, ...]
    values: tuple[tuple[float, ...], ...]

    def __post_init__(self):
        if len(self.values) != len(self.jounce) or any(
            len(row) != len(self.steer) for row in self.values
        ):
            raise VehicleError(
                f"KinematicTable: values must be {len(self.jounce)} x {len(self.steer)} "
                f"(jounce x steer), got {len(self.values)} rows"
            )
        for name in ("jounce", "steer"):
            grid = getattr(self, name)
            if any(b <= a for a, b in zip(grid, grid[1:], strict=False)):
                raise VehicleError(f"KinematicTable.{name} = {grid}: must be strictly increasing")


@dataclass(frozen=True, kw_only=True)
class AxleKinematics:
    """Suspension kinematics of the left wheel of an axle (eqs. 45-48); the right wheel is
    its mirror image (camber_r(D, d) = camber_l(D, -d), steer_r(D, d) = -steer_l(D, -d)).

    camber: camber angle, negative with the wheel top leaning inboard [rad];
    toe: toe angle, positive toe-in [rad]; road_wheel_steer: delta_d of eq. (47) [rad],
    positive to the left. All as tables of jounce and steering input.
    """

    camber: KinematicTable
    toe: KinematicTable
    road_wheel_steer: KinematicTable


@dataclass(frozen=True, kw_only=True)
class Aerodynamics:
    """Drag and downforce (eq. 33): F = 0.5 * rho * A * C * V**2.

    drag_coefficient C_d, lift coefficients (downforce positive) at the front and rear axle
    C_l,f and C_l,r, reference_area A [m^2], air_density rho [kg/m^3], drag_height h_g: height
    of the line of action of the drag force [m] (>= 0; 0 puts it on the ground, where its
    pitching moment about the contact patches vanishes); drag_direction: ``"body-x"`` (eq. 33:
    along the body's x axis, with V_x) or ``"airflow"`` (along the relative airflow, with a
    side force in sideslip: :mod:`fullmodel.aero`).
    """

    drag_coefficient: float
    lift_coefficient_front: float
    lift_coefficient_rear: float
    reference_area: float
    air_density: float
    drag_height: float
    drag_direction: str = "body-x"

    def __post_init__(self):
        if self.drag_direction not in ("body-x", "airflow"):
            raise VehicleError(
                f"Aerodynamics.drag_direction = {self.drag_direction!r}: expected 'body-x' or "
                "'airflow'"
            )
        _check_positive(self, "drag_coefficient", "reference_area", "air_density")
        _check_positive(
            self, "lift_coefficient_front", "lift_coefficient_rear", "drag_height", allow_zero=True
        )


@dataclass(frozen=True, kw_only=True)
class MotorAndGearbox:
    """Mass-model constants of eq. (58) shared by all motors and gearboxes (Table I), and the
    rotor-inertia law.

    motor_mass_factor rho_m; gear_fill_factor psi; gear_density rho_g; surface_durability K;
    gearbox_mass_correction rho_gc, as printed in Table I; gearbox_mass_coefficient c_g
    [kg/(N m)], the group 500 psi rho_gc rho_g pi / K that reproduces Table II (the printed
    rho_g and K do not; see :mod:`fullmodel.powertrain` for the unit reading);
    rotor_inertia_coefficient c_J [kg m^2 / kg^(5/3)]: the rotor inertia of a motor of mass
    m_d is J_d = c_J m_d^(5/3) (geometric similarity, see
    :func:`fullmodel.powertrain.rotor_inertia`).
    """

    motor_mass_factor: float
    gear_fill_factor: float
    gear_density: float
    surface_durability: float
    gearbox_mass_correction: float
    gearbox_mass_coefficient: float
    rotor_inertia_coefficient: float

    def __post_init__(self):
        _check_positive(self, *(f.name for f in fields(self)))


@dataclass(frozen=True, kw_only=True)
class AxlePowertrain:
    """The motor pair of one axle, one motor and single-speed gearbox per wheel (eqs. 9-11).

    base_speed_rpm n_b [rpm]; cpsr beta, the constant-power speed ratio (N_max = n_b beta);
    gear_ratio i_g [-]. The rotor inertia J_d is not a field: it follows the motor's size
    through the mass model (:func:`fullmodel.powertrain.rotor_inertia`) and is reflected to the
    wheel through i_g**2 (eq. 28).
    """

    base_speed_rpm: float
    cpsr: float
    gear_ratio: float

    def __post_init__(self):
        _check_positive(self, "base_speed_rpm", "cpsr", "gear_ratio")
        if self.cpsr < 1.0:
            raise VehicleError(
                f"AxlePowertrain.cpsr = {self.cpsr!r}: the constant-power speed ratio must be >= 1"
            )


@dataclass(frozen=True, kw_only=True)
class Powertrain:
    """Four-wheel independent electric drive.

    total_power_kw: P_max shared by the four motors [kW]; power_rear_kw: P_r, the rear pair's
    share (eq. 68: P_f = P_max - P_r) [kW]; front/rear: the motor pairs; mounting:
    ``"on-board"`` (motor and gearbox in the sprung mass) or ``"in-wheel"`` (in the unsprung
    mass and its inertia); components: the mass-model constants; charge_power_kw: the most
    power the battery may take back [kW], which bounds the motors' regenerative (negative)
    power in sum.
    """

    total_power_kw: float
    power_rear_kw: float
    front: AxlePowertrain
    rear: AxlePowertrain
    mounting: str
    components: MotorAndGearbox
    charge_power_kw: float

    def __post_init__(self):
        _check_positive(self, "total_power_kw")
        _check_positive(self, "charge_power_kw", allow_zero=True)
        if not 0.0 < self.power_rear_kw < self.total_power_kw:
            raise VehicleError(
                f"Powertrain.power_rear_kw = {self.power_rear_kw!r} kW: must lie strictly between "
                f"0 and total_power_kw = {self.total_power_kw!r} kW"
            )
        if self.mounting not in MOUNTINGS:
            raise VehicleError(
                f"Powertrain.mounting = {self.mounting!r}: expected one of {', '.join(MOUNTINGS)}"
            )

    @property
    def power_front_kw(self) -> float:
        return self.total_power_kw - self.power_rear_kw


@dataclass(frozen=True, kw_only=True)
class EnginePowertrain:
    """A conventional powertrain: one engine on the driven axle through a differential.

    power_kw: the engine's maximum power P_max [kW]; the torque at the driven axle is capped at
    P_max / omega (omega the mean spin of the driven wheels relative to the body) and, at low
    speed, at max_torque [N m] (a smooth minimum of the two, as the motors' envelope);
    driven_axle: ``"rear"`` or ``"front"``; differential_stiffness: k_d [N m s/rad] of a
    viscous differential, which moves torque k_d (omega_left - omega_right) from the faster
    wheel to the slower one (k_d = 0: an open differential). The engine and its gearbox are part
    of the body mass; the gearbox is not modelled (the torque cap is that of the power).
    """

    power_kw: float
    max_torque: float
    driven_axle: str = "rear"
    differential_stiffness: float = 0.0

    def __post_init__(self):
        _check_positive(self, "power_kw", "max_torque")
        _check_positive(self, "differential_stiffness", allow_zero=True)
        if self.driven_axle not in DRIVEN_AXLES:
            raise VehicleError(
                f"EnginePowertrain.driven_axle = {self.driven_axle!r}: expected one of "
                f"{', '.join(DRIVEN_AXLES)}"
            )


@dataclass(frozen=True, kw_only=True)
class Brakes:
    """Hydraulic friction brakes: one pedal, a fixed front/rear balance, equal left and right.

    balance: front share of the friction brake torque [-] (0..1); the front wheels each take
    balance / 2 of the demand, the rear wheels (1 - balance) / 2. max_torque_front,
    max_torque_rear: the most friction torque an axle's two brakes can give together [N m].
    """

    balance: float
    max_torque_front: float
    max_torque_rear: float

    def __post_init__(self):
        _check_positive(self, "max_torque_front", "max_torque_rear")
        if not (math.isfinite(self.balance) and 0.0 < self.balance < 1.0):
            raise VehicleError(
                f"Brakes.balance = {self.balance!r}: the front share must lie strictly between "
                "0 and 1"
            )


@dataclass(frozen=True, kw_only=True)
class AxleTires:
    """The tires of the front and rear axle: a resolved ``.tir`` path (Magic Formula) or
    the parameters of the simple Pacejka tire (:mod:`fullmodel.tire.simple`)."""

    front: str | SimplePacejkaParameters
    rear: str | SimplePacejkaParameters


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """A complete vehicle. ``sources`` maps each dotted field name to where its value comes from."""

    name: str
    mass: MassProperties
    geometry: Geometry
    suspension_front: AxleSuspension
    suspension_rear: AxleSuspension
    antiroll_front: AntiRollBar
    antiroll_rear: AntiRollBar
    kinematics_front: AxleKinematics
    kinematics_rear: AxleKinematics
    aero: Aerodynamics
    powertrain: Powertrain | EnginePowertrain
    brakes: Brakes
    tires: AxleTires
    sources: dict = field(default_factory=dict, compare=False, repr=False)
    gravity: float = 9.81

    @property
    def powertrain_kind(self) -> str:
        """``"electric"`` (the paper's motors) or ``"engine"`` (:data:`POWERTRAIN_KINDS`)."""
        return "engine" if isinstance(self.powertrain, EnginePowertrain) else "electric"

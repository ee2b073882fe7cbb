"""The design-variable catalogue and the one function that applies a design to a vehicle.

The catalogue holds the 14 design parameters of the paper's eq. (70), the uniform-motor
parameters of eq. (67), the unsprung masses and rotational inertia of Tables III-IV, the
powertrain mounting and, beyond the paper, the friction brake balance and the power of an
engine powertrain. Each entry has the paper's symbol, a unit, the default of the
``yu2018-f3-electric`` preset (of fastest-lap's ``limebeer-2014-f1`` car for the engine) and
typical bounds with a linear or log scale, and says which powertrains it means something for
(the motor variables are the electric car's; ``engine_power_kw`` the engine car's). Bounds are
those of a design search, not validity limits:
:func:`apply_design` accepts any physically valid value and the vehicle dataclasses reject the
invalid ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

from fullmodel.errors import UnknownNameError, VehicleError, close_matches_hint
from fullmodel.vehicle.parameters import MOUNTINGS, POWERTRAIN_KINDS, Vehicle

__all__ = [
    "DesignVariable",
    "CATALOGUE",
    "design_variable",
    "apply_design",
    "design_values",
    "PAPER_EQ70",
]


@dataclass(frozen=True, kw_only=True)
class DesignVariable:
    """One design variable.

    name: catalogue key; symbol: the paper's symbol; unit: SI or the unit in the name;
    default: value in the default preset; low, high: typical search bounds; scale: ``"linear"``
    or ``"log"``; choices: the values of a categorical variable (then low/high are unused);
    source: equation or table of the paper; description: one line; powertrains: the kinds of
    powertrain (:data:`~fullmodel.vehicle.parameters.POWERTRAIN_KINDS`) it means something for.
    """

    name: str
    symbol: str
    unit: str
    default: float | str
    low: float | None
    high: float | None
    scale: str
    source: str
    description: str
    choices: tuple[str, ...] = ()
    powertrains: tuple[str, ...] = POWERTRAIN_KINDS
    _get: Callable[[Vehicle], float | str] | None = None
    _set: Callable[[Vehicle, float | str], Vehicle] | None = None

    @property
    def categorical(self) -> bool:
        return bool(self.choices)

    def applies_to(self, vehicle: Vehicle) -> bool:
        """Whether the variable means something for ``vehicle``'s powertrain."""
        return vehicle.powertrain_kind in self.powertrains

    def check_applies(self, vehicle: Vehicle) -> None:
        """Raise VehicleError when the variable means nothing for ``vehicle``'s powertrain."""
        if not self.applies_to(vehicle):
            kind = vehicle.powertrain_kind
            usable = [v.name for v in CATALOGUE.values() if kind in v.powertrains]
            raise VehicleError(
                f"design variable {self.name!r} ({self.description}) means nothing for vehicle "
                f"{vehicle.name!r}: its powertrain is {kind!r}, the variable is for "
                f"{' or '.join(self.powertrains)}; its design variables are {', '.join(usable)}"
            )

    def get(self, vehicle: Vehicle) -> float | str:
        """The variable's current value on ``vehicle``."""
        self.check_applies(vehicle)
        return self._get(vehicle)


def _axle_powertrain(axle: str, attr: str):
    def get(v: Vehicle):
        return getattr(getattr(v.powertrain, axle), attr)

    def set_(v: Vehicle, x):
        pt = v.powertrain
        new_axle = replace(getattr(pt, axle), **{attr: x})
        return replace(v, powertrain=replace(pt, **{axle: new_axle}))

    return get, set_


def _both_powertrains(attr: str):
    get_f, set_f = _axle_powertrain("front", attr)
    _, set_r = _axle_powertrain("rear", attr)

    def get(v: Vehicle):
        front, rear = get_f(v), getattr(v.powertrain.rear, attr)
        if front != rear:
            raise VehicleError(
                f"{attr}: the front ({front}) and rear ({rear}) motor pairs differ, so the "
                f"uniform design variable is undefined; use {attr}_front and {attr}_rear"
            )
        return front

    return get, lambda v, x: set_r(set_f(v, x), x)


def _member(section: str, attr: str):
    def get(v: Vehicle):
        return getattr(getattr(v, section), attr)

    def set_(v: Vehicle, x):
        return replace(v, **{section: replace(getattr(v, section), **{attr: x})})

    return get, set_


def _cog_to_front():
    def get(v: Vehicle):
        return v.geometry.cog_to_front_axle

    def set_(v: Vehicle, x):
        g = v.geometry
        # the wheelbase is fixed: moving the mass centre forward shortens l_f, lengthens l_r
        return replace(
            v, geometry=replace(g, cog_to_front_axle=x, cog_to_rear_axle=g.wheelbase - x)
        )

    return get, set_


def _unsprung(axle: str):
    idx = (0, 1) if axle == "front" else (2, 3)

    def get(v: Vehicle):
        return v.mass.unsprung_mass[idx[0]]

    def set_(v: Vehicle, x):
        m = v.mass
        masses = list(m.unsprung_mass)
        moved = sum(x - masses[i] for i in idx)
        for i in idx:
            masses[i] = x
        # Table III: mass is moved between sprung and unsprung parts, the total is unchanged.
        return replace(
            v, mass=replace(m, unsprung_mass=tuple(masses), body_mass=m.body_mass - moved)
        )

    return get, set_


def _wheel_inertia():
    def get(v: Vehicle):
        j = v.mass.wheel_inertia
        if len(set(j)) != 1:
            raise VehicleError(f"wheel_inertia: the four wheels differ ({j}); no uniform value")
        return j[0]

    def set_(v: Vehicle, x):
        return replace(v, mass=replace(v.mass, wheel_inertia=(x, x, x, x)))

    return get, set_


def _mounting():
    def get(v: Vehicle):
        return v.powertrain.mounting

    def set_(v: Vehicle, x):
        return replace(v, powertrain=replace(v.powertrain, mounting=x))

    return get, set_


def _var(name, symbol, unit, default, low, high, scale, source, description, accessors, **kw):
    get, set_ = accessors
    return DesignVariable(
        name=name,
        symbol=symbol,
        unit=unit,
        default=default,
        low=low,
        high=high,
        scale=scale,
        source=source,
        description=description,
        _get=get,
        _set=set_,
        **kw,
    )


_ENTRIES = [
    # eq. (70), in the paper's order
    _var(
        "cpsr_front",
        "beta_f",
        "-",
        3.92,
        1.5,
        6.0,
        "linear",
        "eq. 70",
        "constant-power speed ratio of the front motors",
        _axle_powertrain("front", "cpsr"),
        powertrains=("electric",),
    ),
    _var(
        "base_speed_rpm_front",
        "n_bf",
        "rpm",
        6195.0,
        3000.0,
        12000.0,
        "linear",
        "eq. 70",
        "base speed of the front motors",
        _axle_powertrain("front", "base_speed_rpm"),
        powertrains=("electric",),
    ),
    _var(
        "gear_ratio_front",
        "i_gf",
        "-",
        7.86,
        4.0,
        12.0,
        "linear",
        "eq. 70",
        "front single-speed gear ratio",
        _axle_powertrain("front", "gear_ratio"),
        powertrains=("electric",),
    ),
    _var(
        "cpsr_rear",
        "beta_r",
        "-",
        3.92,
        1.5,
        6.0,
        "linear",
        "eq. 70",
        "constant-power speed ratio of the rear motors",
        _axle_powertrain("rear", "cpsr"),
        powertrains=("electric",),
    ),
    _var(
        "base_speed_rpm_rear",
        "n_br",
        "rpm",
        6195.0,
        3000.0,
        12000.0,
        "linear",
        "eq. 70",
        "base speed of the rear motors",
        _axle_powertrain("rear", "base_speed_rpm"),
        powertrains=("electric",),
    ),
    _var(
        "gear_ratio_rear",
        "i_gr",
        "-",
        7.86,
        4.0,
        12.0,
        "linear",
        "eq. 70",
        "rear single-speed gear ratio",
        _axle_powertrain("rear", "gear_ratio"),
        powertrains=("electric",),
    ),
    _var(
        "power_rear_kw",
        "P_r",
        "kW",
        82.5,
        40.0,
        140.0,
        "linear",
        "eq. 68",
        "maximum power of the rear motor pair; the front pair gets P_max - P_r",
        _member("powertrain", "power_rear_kw"),
        powertrains=("electric",),
    ),
    _var(
        "cog_to_front_axle",
        "l_f",
        "m",
        1.595,
        1.1,
        1.9,
        "linear",
        "section VI-A",
        "mass centre to front axle at fixed wheelbase",
        _cog_to_front(),
    ),
    _var(
        "spring_stiffness_front",
        "k_bs,f",
        "N/m",
        150000.0,
        30000.0,
        1.2e6,
        "log",
        "eq. 70",
        "front spring stiffness at the spring",
        _member("suspension_front", "spring_stiffness"),
    ),
    _var(
        "spring_stiffness_rear",
        "k_bs,r",
        "N/m",
        200000.0,
        30000.0,
        1.2e6,
        "log",
        "eq. 70",
        "rear spring stiffness at the spring",
        _member("suspension_rear", "spring_stiffness"),
    ),
    _var(
        "damping_scale_front",
        "c_f",
        "-",
        1.0,
        0.05,
        10.0,
        "log",
        "eq. 70",
        "proportional coefficient on the original front damping",
        _member("suspension_front", "damping_scale"),
    ),
    _var(
        "damping_scale_rear",
        "c_r",
        "-",
        1.0,
        0.05,
        10.0,
        "log",
        "eq. 70",
        "proportional coefficient on the original rear damping",
        _member("suspension_rear", "damping_scale"),
    ),
    _var(
        "antiroll_scale_front",
        "k_f,atr",
        "-",
        1.0,
        0.0,
        10.0,
        "linear",
        "eq. 69",
        "proportional coefficient on the original front anti-roll bar (0 = none)",
        _member("antiroll_front", "scale"),
    ),
    _var(
        "antiroll_scale_rear",
        "k_r,atr",
        "-",
        1.0,
        0.0,
        10.0,
        "linear",
        "eq. 69",
        "proportional coefficient on the original rear anti-roll bar (0 = none)",
        _member("antiroll_rear", "scale"),
    ),
    # eq. (67): four uniform motors and gearboxes
    _var(
        "base_speed_rpm",
        "n_b",
        "rpm",
        6195.0,
        3000.0,
        12000.0,
        "linear",
        "eq. 67",
        "base speed of all four motors",
        _both_powertrains("base_speed_rpm"),
        powertrains=("electric",),
    ),
    _var(
        "cpsr",
        "beta",
        "-",
        3.92,
        1.5,
        6.0,
        "linear",
        "eq. 67",
        "constant-power speed ratio of all four motors",
        _both_powertrains("cpsr"),
        powertrains=("electric",),
    ),
    _var(
        "gear_ratio",
        "i_g",
        "-",
        7.86,
        4.0,
        12.0,
        "linear",
        "eq. 67",
        "gear ratio of all four gearboxes",
        _both_powertrains("gear_ratio"),
        powertrains=("electric",),
    ),
    # Tables III and IV
    _var(
        "unsprung_mass_front",
        "m_u,f",
        "kg",
        11.0,
        8.0,
        30.0,
        "linear",
        "Table III",
        "unsprung mass of each front wheel; the sprung mass changes by the opposite amount",
        _unsprung("front"),
    ),
    _var(
        "unsprung_mass_rear",
        "m_u,r",
        "kg",
        13.0,
        8.0,
        30.0,
        "linear",
        "Table III",
        "unsprung mass of each rear wheel; the sprung mass changes by the opposite amount",
        _unsprung("rear"),
    ),
    _var(
        "wheel_inertia",
        "J_u",
        "kg m^2",
        0.5,
        0.3,
        1.5,
        "linear",
        "Table IV",
        "spin inertia of each of the four wheels",
        _wheel_inertia(),
    ),
    # not in the paper: the friction brakes' front/rear balance, the first set-up sweep of a
    # race engineer (the paper's wheel torques are ideal brakes)
    _var(
        "brake_balance",
        "b_f",
        "-",
        0.58,
        0.45,
        0.75,
        "linear",
        "chicane (brakes)",
        "front share of the friction brake torque (equal left and right on an axle)",
        _member("brakes", "balance"),
    ),
    # beyond the paper: the maximum power of an engine powertrain (fastest-lap's f1-3dof cars)
    _var(
        "engine_power_kw",
        "P_max",
        "kW",
        735.499,
        300.0,
        1000.0,
        "linear",
        "chicane (engine)",
        "maximum power of the engine (engine powertrains)",
        _member("powertrain", "power_kw"),
        powertrains=("engine",),
    ),
    # section V: mounting of the propulsion system
    _var(
        "mounting",
        "-",
        "-",
        "on-board",
        None,
        None,
        "categorical",
        "section V",
        "powertrain in the sprung mass (on-board) or in the wheels (in-wheel)",
        _mounting(),
        choices=MOUNTINGS,
        powertrains=("electric",),
    ),
]

CATALOGUE: dict[str, DesignVariable] = {v.name: v for v in _ENTRIES}

PAPER_EQ70 = (
    "cpsr_front",
    "base_speed_rpm_front",
    "gear_ratio_front",
    "cpsr_rear",
    "base_speed_rpm_rear",
    "gear_ratio_rear",
    "power_rear_kw",
    "cog_to_front_axle",
    "spring_stiffness_front",
    "spring_stiffness_rear",
    "damping_scale_front",
    "damping_scale_rear",
    "antiroll_scale_front",
    "antiroll_scale_rear",
)

# Uniform variables and the per-axle ones they overlap with.
_OVERLAPS = {
    "base_speed_rpm": ("base_speed_rpm_front", "base_speed_rpm_rear"),
    "cpsr": ("cpsr_front", "cpsr_rear"),
    "gear_ratio": ("gear_ratio_front", "gear_ratio_rear"),
}


def design_variable(name: str) -> DesignVariable:
    """The catalogue entry ``name``; an unknown name lists the close matches."""
    try:
        return CATALOGUE[name]
    except KeyError:
        raise UnknownNameError(
            f"unknown design variable {name!r}; {close_matches_hint(name, CATALOGUE)}"
        ) from None


def design_values(vehicle: Vehicle, names=None) -> dict[str, float | str]:
    """Current values of the named design variables (default: all defined ones) on ``vehicle``."""
    out = {}
    for name in names if names is not None else CATALOGUE:
        var = design_variable(name)
        try:
            out[name] = var.get(vehicle)
        except VehicleError:
            if names is not None:
                raise
    return out


def check_design_value(name: str, value, *, low: float | None = None,
                       high: float | None = None, where: str = "design variable"):
    """``value`` as the design variable ``name`` takes it (a float, or a categorical choice).

    The one validation of design values behind every entry point (``apply_design``, the
    parameter vector of a model, ``chicane solve|simulate --set``, what-if): an unknown name
    lists close matches; a number must be finite and inside ``[low, high]`` (default: the
    catalogue's physical range, outside of which the model's parameters are not trusted); a
    string that is not a number says so with the range. One-line errors name the variable,
    the value and what was expected.
    """
    var = design_variable(name)
    if var.categorical:
        if value not in var.choices:
            raise VehicleError(
                f"{where} {name!r} = {value!r}: expected one of "
                f"{', '.join(repr(c) for c in var.choices)}"
            )
        return value
    lo = var.low if low is None else low
    hi = var.high if high is None else high
    unit = "" if var.unit == "-" else f" {var.unit}"
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise VehicleError(
            f"{where} {name!r} = {value!r}: expected a number in [{lo:g}, {hi:g}]{unit}"
        ) from None
    if not math.isfinite(x):
        raise VehicleError(f"{where} {name!r} = {value!r}: expected a finite number in "
                           f"[{lo:g}, {hi:g}]{unit}")
    if not lo <= x <= hi:
        what = "the catalogue's physical range" if low is None and high is None else "the range"
        raise VehicleError(f"{where} {name!r} = {x:g}{unit} lies outside {what} "
                           f"[{lo:g}, {hi:g}]{unit}")
    return x


def apply_design(vehicle: Vehicle, design: Mapping[str, float | str]) -> Vehicle:
    """A copy of ``vehicle`` with the design values applied (the input is not changed).

    Raises :class:`UnknownNameError` for a name not in :data:`CATALOGUE` (with close matches)
    and :class:`VehicleError` for a non-finite number or one outside the catalogue's
    physical range (:func:`check_design_value`), a categorical value not among its choices,
    a uniform and a per-axle variable given together, or a value the vehicle rejects
    (a negative stiffness, ``power_rear_kw`` >= the total power, ...).
    """
    variables = [design_variable(name) for name in design]
    for uniform, specific in _OVERLAPS.items():
        both = [s for s in specific if s in design]
        if uniform in design and both:
            raise VehicleError(
                f"design gives both {uniform!r} (all four motors) and {both[0]!r}; "
                "use one or the other"
            )
    for var in variables:
        var.check_applies(vehicle)
        value = check_design_value(var.name, design[var.name])
        try:
            vehicle = var._set(vehicle, value)
        except VehicleError as exc:
            raise VehicleError(f"design variable {var.name!r} = {value!r}: {exc}") from None
    return vehicle

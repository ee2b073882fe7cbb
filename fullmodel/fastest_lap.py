"""Read fastest-lap's files: its ``f1-3dof`` vehicles, its discrete closed circuits and its
stored optimal laps, converted into chicane's conventions.

fastest-lap (J. Manzanero, C++, CppAD + IPOPT, MIT licence) publishes optimal laps with the car
and track files that produced them; chicane reads them as they are so that a lap of the same
car on the same track can be compared. The formats are learnt from the files and the peer's
source (``src/core/chassis/chassis_car_3dof.hpp``, ``src/core/vehicles/track_by_polynomial.h``);
the readers here are written anew.

Axes. The peer's frames have z down and y to the right (a right-handed frame seen from below):
heights are negative z, the left boundary of a track lies at centre + n_l (sin psi, -cos psi),
and a positive lateral displacement is to the right. chicane's are ISO 8855 (z up, y left), so a
peer track is mirrored (y -> -y, heading -> -heading, curvature -> -curvature), the left width
is n_l, and n_chicane = -n_peer. The car is symmetric, so nothing of it changes.

Units. Some elements carry a ``units`` attribute, some do not. An element without one is in
the unit the peer's code reads it in (:data:`DEFAULT_UNITS`: the engine's ``maximum-power`` in
kW and the tires' ``lambda-max`` in degrees, the rest SI); an element with one is converted
from it (:data:`UNITS`). Elements are found by name, so their order does not matter.

The 14-DOF car needs what the 3-DOF car does not have: springs, dampers, tire vertical
stiffness, unsprung masses, wheel inertia. :data:`SUSPENSIONS` names two choices:
``"rigid"`` (stiff enough to behave as the peer's quasi-static load transfer) and ``"f1"`` (a
realistic F1 suspension); both share the total mass, mass centre and inertias of the file, and
split the lateral load transfer between the axles by its ``roll_balance_coefficient``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import interpolate

from fullmodel.errors import ChicaneError
from fullmodel.tire.simple import SimplePacejkaParameters
from fullmodel.track import Track
from fullmodel.vehicle.parameters import (
    Aerodynamics,
    AntiRollBar,
    AxleSuspension,
    AxleTires,
    Brakes,
    EnginePowertrain,
    Geometry,
    MassProperties,
    Vehicle,
)

__all__ = [
    "FastestLapError",
    "SUSPENSIONS",
    "SuspensionChoice",
    "read_vehicle",
    "read_track",
    "read_lap",
    "is_fastest_lap_xml",
]


class FastestLapError(ChicaneError, ValueError):
    """A fastest-lap file that chicane cannot read."""


# unit -> factor to SI
UNITS = {
    "m": 1.0,
    "mm": 1e-3,
    "cm": 1e-2,
    "km": 1e3,
    "kg": 1.0,
    "N": 1.0,
    "kN": 1e3,
    "W": 1.0,
    "kW": 1e3,
    "MW": 1e6,
    "rad": 1.0,
    "deg": math.pi / 180.0,
    "N.m": 1.0,
    "Nm": 1.0,
    "kg.m2": 1.0,
    "kgm2": 1.0,
    "N.m.s/rad": 1.0,
    "Nms/rad": 1.0,
    "kg/m3": 1.0,
    "m2": 1.0,
    "N/m": 1.0,
    "N.s/m": 1.0,
    "s": 1.0,
    "m/s": 1.0,
    "km/h": 1.0 / 3.6,
}
# the unit an element is in when it has no ``units`` attribute (the peer's own convention)
DEFAULT_UNITS = {"maximum-power": "kW", "lambda-max-1": "deg", "lambda-max-2": "deg"}


@dataclass(frozen=True)
class SuspensionChoice:
    """What the 14-DOF car adds to a 3-DOF file: wheel rate [N/m] and damping ratio of each
    corner's spring and damper, tire vertical stiffness [N/m], unsprung mass per corner [kg],
    wheel spin inertia used when the file gives 0 [kg m^2]."""

    wheel_rate: float
    damping_ratio: float
    tire_stiffness: float
    unsprung_mass: float
    wheel_inertia: float
    description: str


SUSPENSIONS = {
    # stiff enough to behave rigidly (body modes near 16 Hz, 0.7 of critical damping; the static
    # deflection under the car's weight and full downforce is ~4 mm) and light wheels, so that
    # the load transfer is the peer's quasi-static one
    "rigid": SuspensionChoice(
        wheel_rate=2.0e6,
        damping_ratio=0.7,
        tire_stiffness=2.0e6,
        unsprung_mass=10.0,
        wheel_inertia=0.05,
        description="stiff springs and tires (behaves rigidly), 10 kg per corner",
    ),
    # a realistic F1 car: ~250 kN/m tires (an assumption: F1 tire vertical stiffness is not
    # published; 200-300 kN/m is the usual range), ride frequency ~4.5 Hz ("3.0-5.0+ Hz for
    # high downforce race cars", OptimumG tech tip "Spring & Damper Tuning", C. Giaraffa),
    # 0.65 of critical damping, 15 kg unsprung per corner
    "f1": SuspensionChoice(
        wheel_rate=2.5e5,
        damping_ratio=0.65,
        tire_stiffness=2.5e5,
        unsprung_mass=15.0,
        wheel_inertia=0.05,
        description="realistic F1 suspension: 250 kN/m springs and tires, ~4.5 Hz ride",
    ),
}


def is_fastest_lap_xml(path) -> bool:
    """True for an ``.xml`` path (the formats are told apart by their root element)."""
    return Path(str(path)).suffix.lower() == ".xml"


# ---------------------------------------------------------------------- XML access
class _Doc:
    """A parsed file with lookups that name the file and element in their errors."""

    def __init__(self, path, root_tag: str):
        self.path = Path(path)
        if not self.path.is_file():
            raise FastestLapError(f"{self.path}: no such file")
        try:
            self.root = ET.parse(self.path).getroot()
        except ET.ParseError as exc:
            raise FastestLapError(f"{self.path}: not well-formed XML ({exc})") from None
        if self.root.tag != root_tag:
            raise FastestLapError(
                f"{self.path}: root element <{self.root.tag}>; expected <{root_tag}> "
                "(a fastest-lap file of that kind)"
            )

    def element(self, dotted: str, parent=None, prefix: str = "") -> ET.Element:
        """The one element at ``dotted`` (below ``parent``, whose path is ``prefix``)."""
        node = self.root if parent is None else parent
        for part in dotted.split("/"):
            found = node.findall(part)
            if not found:
                raise FastestLapError(
                    f"{self.path}: required element <{prefix}{dotted}> is missing (under "
                    f"<{node.tag}>)"
                )
            if len(found) > 1:
                raise FastestLapError(
                    f"{self.path}: element <{prefix}{dotted}> appears {len(found)} times"
                )
            node = found[0]
        return node

    def has(self, dotted: str) -> bool:
        node = self.root
        for part in dotted.split("/"):
            node = node.find(part)
            if node is None:
                return False
        return True

    def _factor(self, dotted: str, node: ET.Element, units: str | None) -> float:
        leaf = dotted.rsplit("/", 1)[-1]
        unit = units or node.get("units") or DEFAULT_UNITS.get(leaf)
        if unit is None:
            return 1.0
        if unit not in UNITS:
            raise FastestLapError(
                f"{self.path}: <{dotted}> has units {unit!r}; expected one of {', '.join(UNITS)}"
            )
        return UNITS[unit]

    def number(self, dotted: str, *, low=None, allow_equal=True, units=None) -> float:
        node = self.element(dotted)
        text = (node.text or "").strip()
        try:
            value = float(text)
        except ValueError:
            raise FastestLapError(f"{self.path}: <{dotted}> = {text!r} is not a number") from None
        value *= self._factor(dotted, node, units)
        if not math.isfinite(value):
            raise FastestLapError(f"{self.path}: <{dotted}> = {text!r} is not finite")
        if low is not None and (value < low or (value == low and not allow_equal)):
            need = f">= {low:g}" if allow_equal else f"> {low:g}"
            raise FastestLapError(f"{self.path}: <{dotted}> = {value:g}; expected {need}")
        return value

    def array(self, dotted: str, parent=None, units=None, prefix: str = "") -> np.ndarray:
        node = self.element(dotted, parent, prefix)
        dotted = prefix + dotted
        text = (node.text or "").replace("\n", " ").strip()
        try:
            values = np.array([float(v) for v in text.split(",") if v.strip()])
        except ValueError:
            raise FastestLapError(
                f"{self.path}: <{dotted}> holds a value that is not a number"
            ) from None
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise FastestLapError(f"{self.path}: <{dotted}> entry {i} = {values[i]} is not finite")
        return values * self._factor(dotted, node, units)


# ---------------------------------------------------------------------- vehicle
def _tire(doc: _Doc, which: str, choice: SuspensionChoice) -> SimplePacejkaParameters:
    el = doc.element(which)
    model = el.get("model", "")
    if model != "tire-pacejka-simple":
        raise FastestLapError(
            f"{doc.path}: <{which} model={model!r}> is not supported; expected "
            "'tire-pacejka-simple'"
        )

    def n(name, **kw):
        return doc.number(f"{which}/{name}", **kw)

    try:
        return SimplePacejkaParameters(
            radius=n("radius", low=0, allow_equal=False),
            reference_load_1=n("reference-load-1", low=0, allow_equal=False),
            reference_load_2=n("reference-load-2", low=0, allow_equal=False),
            mu_x_max_1=n("mu-x-max-1"),
            mu_x_max_2=n("mu-x-max-2"),
            mu_y_max_1=n("mu-y-max-1"),
            mu_y_max_2=n("mu-y-max-2"),
            kappa_max_1=n("kappa-max-1"),
            kappa_max_2=n("kappa-max-2"),
            lambda_max_1=n("lambda-max-1"),
            lambda_max_2=n("lambda-max-2"),
            shape_x=n("Qx"),
            shape_y=n("Qy"),
            vertical_stiffness=choice.tire_stiffness,
            source=f"{doc.path.name} <{which}>",
        )
    except ChicaneError as exc:
        raise FastestLapError(f"{doc.path}: {exc}") from None


def _share(doc: _Doc, dotted: str) -> float:
    """A fraction strictly between 0 and 1 (a brake bias, a roll balance)."""
    value = doc.number(dotted)
    if not 0 < value < 1:
        raise FastestLapError(f"{doc.path}: <{dotted}> = {value:g}; expected in (0, 1)")
    return value


def _sprung_part(doc, mass, inertia, com, axles_x, tracks, radius, mu):
    """Sprung mass, its centre (x in the file's axes, height) and inertias about it, placed so
    that with four point unsprung masses ``mu`` at the wheel centres the whole car has the
    file's mass, mass centre and inertias (each sprung inertia floored at 10% of the file's)."""
    xf, xr = axles_x
    m_s = mass - 4 * mu
    if not m_s > 0.5 * mass:
        raise FastestLapError(f"{doc.path}: <chassis/mass> = {mass:g} kg is too light")
    h = -com[2]
    x_s = (mass * com[0] - 2 * mu * (xf + xr)) / m_s
    z_wheel = 0.5 * (radius[0] + radius[1])
    h_s = (mass * h - 4 * mu * z_wheel) / m_s
    corners = [(xf, tracks[0]), (xf, tracks[0]), (xr, tracks[1]), (xr, tracks[1])]
    dz = z_wheel - h
    ixx = sum(mu * ((t / 2) ** 2 + dz**2) for _, t in corners) + m_s * (h_s - h) ** 2
    iyy = sum(mu * ((x - com[0]) ** 2 + dz**2) for x, _ in corners) + m_s * (
        (x_s - com[0]) ** 2 + (h_s - h) ** 2
    )
    izz = (
        sum(mu * ((x - com[0]) ** 2 + (t / 2) ** 2) for x, t in corners) + m_s * (x_s - com[0]) ** 2
    )
    body = tuple(max(i - u, 0.1 * i, 1.0) for i, u in zip(inertia, (ixx, iyy, izz), strict=True))
    return m_s, x_s, h_s, body


def _springs(choice: SuspensionChoice, corner_mass: float, roll_balance: float):
    """One axle's spring and damper (the choice's wheel rate and damping ratio on a quarter of
    the sprung mass) and the two anti-roll bars that make the front's share of the roll
    stiffness (k t^2 / 2 + bar t^2 per axle, equal tracks) the file's roll balance."""
    k = choice.wheel_rate
    c = 2 * choice.damping_ratio * math.sqrt(k * corner_mass)
    total = k / (2 * min(roll_balance, 1 - roll_balance))  # in units of the wheel rate
    bars = (roll_balance * total - k / 2, (1 - roll_balance) * total - k / 2)
    return (
        AxleSuspension(spring_stiffness=k, damping=c),
        tuple(AntiRollBar(stiffness=max(b, 0.0)) for b in bars),
    )


def _plain_kinematics(steering_ratio: float):
    """No camber, toe or Ackermann; the steering input is the road-wheel angle (ratio 1, the
    peer's) or none (0, a rear axle); +-20 deg of steering, +-80 mm of jounce."""
    from fullmodel.vehicle.presets import kinematics_from_gains

    return kinematics_from_gains(
        static_camber=0.0,
        camber_gain=0.0,
        camber_steer_gain=0.0,
        static_toe=0.0,
        toe_gain=0.0,
        steering_ratio=steering_ratio,
        ackermann=0.0,
        jounce_range=0.08,
        steer_range=math.radians(20.0),
    )


# how the drag's pitching moment is taken (read_vehicle)
DRAG_MOMENTS = ("physical", "fastest-lap")


def read_vehicle(path, *, suspension: str = "rigid", drag_moment: str = "physical") -> Vehicle:
    """A chicane :class:`~fullmodel.vehicle.Vehicle` from a fastest-lap ``f1-3dof`` vehicle
    file, with the 14-DOF additions of ``SUSPENSIONS[suspension]``.

    Conversions: the mass centre at ``com`` (the axle positions are relative to it: l_f, l_r
    are their x distances); heights are -z; the downforce ``cl`` is split between the axles
    where the pressure centre lies between them, the drag acts at its height; brake torques
    per axle at full pedal are 2 max_torque x bias (front) and 2 max_torque x (1 - bias)
    (rear), the peer's split; the engine's low-speed torque limit (the peer has none) is the
    power at 10 m/s on the driven wheels, below any speed of a lap; the sprung mass, its
    centre and inertias are placed so that the whole car has the file's mass, centre and
    inertias; springs and bars give the lateral load transfer the file's roll balance; no
    camber, toe or Ackermann, the steering input is the road-wheel angle (+-20 deg).

    ``drag_moment``: ``"physical"`` (default) puts the drag at the pressure centre's height,
    as the file says. ``"fastest-lap"`` reproduces the peer's chassis equations, which take the
    aerodynamic force's moment about the mass centre as cross(x_aero - x_com, F_aero) and then
    move the moment to the road point under the mass centre with the tire and aero forces'
    sum as the inertial force, which leaves out cross(x_com, F_aero): the drag then pitches
    the car as if it acted at the height of the pressure centre above the mass centre (0 m for
    this car) instead of above the ground. The whole-vehicle moment balance says the former;
    the difference is 0.3 D / L of front load (390 N at 265 km/h for limebeer-2014-f1).
    """
    if drag_moment not in DRAG_MOMENTS:
        raise FastestLapError(
            f"drag_moment = {drag_moment!r}; expected one of {', '.join(DRAG_MOMENTS)}"
        )
    if suspension not in SUSPENSIONS:
        raise FastestLapError(
            f"suspension = {suspension!r}; expected one of {', '.join(SUSPENSIONS)}"
        )
    choice = SUSPENSIONS[suspension]
    doc = _Doc(path, "vehicle")
    kind = doc.root.get("type")
    if kind != "f1-3dof":
        raise FastestLapError(
            f"{doc.path}: <vehicle type={kind!r}> is not supported; expected 'f1-3dof'"
        )
    num = doc.number
    mass = num("chassis/mass", low=0, allow_equal=False)
    inertia = [num(f"chassis/inertia/{k}", low=0) for k in ("Ixx", "Iyy", "Izz")]
    com = [num(f"chassis/com/{k}") for k in ("x", "y", "z")]
    xf, zf = num("chassis/front_axle/x"), num("chassis/front_axle/z")
    xr, zr = num("chassis/rear_axle/x"), num("chassis/rear_axle/z")
    xp, zp = num("chassis/pressure_center/x"), num("chassis/pressure_center/z")
    lf, lr = xf - com[0], com[0] - xr
    if not (lf > 0 and lr > 0):
        raise FastestLapError(
            f"{doc.path}: <chassis/front_axle/x> = {xf:g} and <chassis/rear_axle/x> = {xr:g} "
            f"must lie either side of <chassis/com/x> = {com[0]:g}"
        )
    h = -com[2]
    if not h > 0:
        raise FastestLapError(f"{doc.path}: <chassis/com/z> = {com[2]:g}; expected < 0 (z down)")
    tracks = [num(f"{a}-axle/track", low=0, allow_equal=False) for a in ("front", "rear")]
    wheel_j = [num(f"{a}-axle/inertia", low=0) for a in ("front", "rear")]
    bias = _share(doc, "chassis/brake_bias")
    roll_balance = _share(doc, "chassis/roll_balance_coefficient")
    brake_max = [
        num(f"{a}-axle/brakes/max_torque", low=0, allow_equal=False) for a in ("front", "rear")
    ]
    engines = [a for a in ("front", "rear") if doc.has(f"{a}-axle/engine")]
    if len(engines) != 1:
        raise FastestLapError(
            f"{doc.path}: {len(engines)} axles have an <engine>; expected exactly one "
            "(<rear-axle/engine> in the f1-3dof family)"
        )
    driven = engines[0]
    power_kw = num(f"{driven}-axle/engine/maximum-power", low=0, allow_equal=False) / 1000.0
    diff = num(f"{driven}-axle/differential_stiffness", low=0)
    rho = num("chassis/aerodynamics/rho", low=0, allow_equal=False)
    area = num("chassis/aerodynamics/area", low=0, allow_equal=False)
    cd = num("chassis/aerodynamics/cd", low=0, allow_equal=False)
    cl = num("chassis/aerodynamics/cl", low=0)
    tires = {a: _tire(doc, f"{a}-tire", choice) for a in ("front", "rear")}
    radius = [tires["front"].radius, tires["rear"].radius]
    for a, z, r in (("front", zf, radius[0]), ("rear", zr, radius[1])):
        if abs(-z - r) > 0.05:
            raise FastestLapError(
                f"{doc.path}: <chassis/{a}_axle/z> = {z:g} m is not -(tire radius {r:g} m)"
            )
    front_share = (xp - xr) / (xf - xr)
    if not 0 <= front_share <= 1:
        raise FastestLapError(
            f"{doc.path}: <chassis/pressure_center/x> = {xp:g} is not between the axles"
        )
    mu = choice.unsprung_mass
    m_s, x_s, h_s, body_inertia = _sprung_part(
        doc, mass, inertia, com, (xf, xr), tracks, radius, mu
    )
    spring, arb = _springs(choice, m_s / 4, roll_balance)
    front_j, rear_j = (j if j > 0 else choice.wheel_inertia for j in wheel_j)
    wheel_inertia = (front_j, front_j, rear_j, rear_j)
    r_driven = radius[0 if driven == "front" else 1]
    src = str(doc.path)
    return Vehicle(
        name=f"{doc.path.stem} ({suspension})",
        mass=MassProperties(
            body_mass=m_s,
            body_inertia=body_inertia,
            unsprung_mass=(mu,) * 4,
            wheel_inertia=wheel_inertia,
        ),
        geometry=Geometry(
            cog_to_front_axle=xf - x_s,
            cog_to_rear_axle=x_s - xr,
            track_front=tracks[0],
            track_rear=tracks[1],
            cog_height=h_s,
        ),
        suspension_front=spring,
        suspension_rear=spring,
        antiroll_front=arb[0],
        antiroll_rear=arb[1],
        kinematics_front=_plain_kinematics(steering_ratio=1.0),
        kinematics_rear=_plain_kinematics(steering_ratio=0.0),
        aero=Aerodynamics(
            drag_coefficient=cd,
            lift_coefficient_front=cl * front_share,
            lift_coefficient_rear=cl * (1 - front_share),
            reference_area=area,
            air_density=rho,
            drag_height=-zp if drag_moment == "physical" else max(com[2] - zp, 0.0),
            drag_direction="airflow",
        ),
        powertrain=EnginePowertrain(
            power_kw=power_kw,
            max_torque=1000.0 * power_kw * r_driven / 10.0,
            driven_axle=driven,
            differential_stiffness=diff,
        ),
        brakes=Brakes(
            balance=bias,
            max_torque_front=2 * brake_max[0] * bias,
            max_torque_rear=2 * brake_max[1] * (1 - bias),
        ),
        tires=AxleTires(front=tires["front"], rear=tires["rear"]),
        sources={
            "everything in the file": src,
            "suspension": f"chicane {suspension!r}: {choice.description}",
            "wheel inertia": f"{src} (0 there: {choice.wheel_inertia} kg m^2 used)"
            if 0 in wheel_j
            else src,
            "engine low-speed torque": "power at 10 m/s (the peer has no such limit)",
        },
    )


# ---------------------------------------------------------------------- track
def read_track(path) -> Track:
    """A chicane :class:`~fullmodel.track.Track` from a fastest-lap discrete circuit file
    (``<circuit format="discrete" type="closed">``), mirrored into ISO axes (module docstring).

    The peer interpolates its track linearly between the file's points (curvature, widths), so
    the curvature here is the file's ``yaw_dot`` interpolated linearly (no smoothing spline),
    and a mesh of the file's spacing has its nodes on the file's points."""
    doc = _Doc(path, "circuit")
    fmt, kind = doc.root.get("format"), doc.root.get("type")
    if fmt != "discrete":
        raise FastestLapError(f"{doc.path}: <circuit format={fmt!r}>; expected 'discrete'")
    if kind != "closed":
        raise FastestLapError(
            f"{doc.path}: <circuit type={kind!r}> is not supported; expected 'closed'"
        )
    data = doc.element("data")
    s = doc.array("arclength", data, prefix="data/")
    n = len(s)
    if n < 6:
        raise FastestLapError(f"{doc.path}: <data/arclength> has {n} points; a track needs >= 6")
    cols = {}
    for name in ("centerline/x", "centerline/y", "yaw", "yaw_dot", "nl", "nr"):
        # the peer writes widths with units "rad" (a slip of its writer); they are metres
        values = doc.array(name, data, units="m" if name in ("nl", "nr") else None, prefix="data/")
        if len(values) != n:
            raise FastestLapError(
                f"{doc.path}: <data/{name}> has {len(values)} values; expected {n} "
                "(one per arclength point)"
            )
        cols[name] = values
    if np.any(np.diff(s) <= 0) or s[0] != 0.0:
        k = int(np.flatnonzero(np.diff(s) <= 0)[0]) + 1 if np.any(np.diff(s) <= 0) else 0
        raise FastestLapError(
            f"{doc.path}: <data/arclength> must start at 0 and increase; entry {k} = {s[k]:g}"
        )
    for name in ("nl", "nr"):
        if (cols[name] <= 0).any():
            k = int(np.flatnonzero(cols[name] <= 0)[0])
            raise FastestLapError(
                f"{doc.path}: <data/{name}> entry {k} = {cols[name][k]:g} m; expected > 0"
            )
    length = (
        doc.number("header/track_length", low=0, allow_equal=False)
        if doc.has("header/track_length")
        else float(s[-1] + (s[-1] - s[-2]))
    )
    if not length > s[-1]:
        raise FastestLapError(
            f"{doc.path}: <header/track_length> = {length:g} m is not beyond the last point "
            f"({s[-1]:g} m)"
        )
    x, y = cols["centerline/x"], -cols["centerline/y"]  # mirrored: ISO y to the left
    heading = -np.unwrap(cols["yaw"])
    curvature = -cols["yaw_dot"]
    # an interpolating periodic spline through the points (positions and headings between
    # them, for drawing and global coordinates)
    u = np.append(s, length)
    try:
        tck, _ = interpolate.splprep(
            [np.append(x, x[0]), np.append(y, y[0])], u=u, s=0.0, per=1, k=3, quiet=2
        )
    except (ValueError, TypeError) as exc:
        raise FastestLapError(
            f"{doc.path}: the centre line cannot be interpolated ({exc})"
        ) from None

    def u_of_s(q):
        return np.asarray(q, dtype=float)

    return Track(
        name=doc.path.stem,
        closed=True,
        s=s,
        x=x,
        y=y,
        heading=heading,
        curvature=curvature,
        width_left=cols["nl"],
        width_right=cols["nr"],
        length=float(length),
        source=str(doc.path),
        _spline=(tck, u_of_s),
        _curvature_nodes=(u, np.append(curvature, curvature[0])),
    )


# ---------------------------------------------------------------------- stored laps
def read_lap(path) -> pd.DataFrame:
    """A stored optimal lap (``<optimal_laptime>``) as a DataFrame in chicane's conventions:
    ``s`` [m], ``t`` [s], ``vx``, ``vy`` [m/s] (vy to the left), ``speed`` [m/s],
    ``yaw_rate`` [rad/s] (about z up), ``n`` [m] (to the left), ``chi`` [rad], ``fz_fr, fz_fl,
    fz_rr, fz_rl`` [N] (positive), ``steer`` (road-wheel angle, ISO: positive left),
    ``throttle`` (the peer's signed pedal in [-1, 1]), ``fz_fr_g`` ... ``fz_rl_g`` (normal
    loads in units of the car's weight, positive: multiply by m g for newtons), and the lap
    time in ``attrs["lap_time_s"]``.
    """
    doc = _Doc(path, "optimal_laptime")
    lap_time = doc.number("laptime", low=0, allow_equal=False)
    s = doc.array("road.arclength")
    n = len(s)

    def col(name):
        values = doc.array(name)
        if len(values) != n:
            raise FastestLapError(
                f"{doc.path}: <{name}> has {len(values)} values; expected {n} (one per point)"
            )
        return values

    vx, vy = col("chassis.velocity.x"), -col("chassis.velocity.y")
    out = dict(
        s=s,
        t=col("time"),
        vx=vx,
        vy=vy,
        speed=np.hypot(vx, vy),
        yaw_rate=-col("chassis.omega.z"),
        n=-col("road.lateral-displacement"),
        chi=-col("road.track-heading-angle"),
    )
    for c, peer in (("fr", "fr"), ("fl", "fl"), ("rr", "rr"), ("rl", "rl")):
        # the peer's left wheels are ISO's left wheels (the car is mirrored with the track)
        out[f"fz_{c}_g"] = -col(f"chassis.force_z_{peer}_g")
    controls = doc.element("control_variables")
    prefix = "control_variables/"
    out["steer"] = -doc.array("front-axle.steering-angle/values", controls, prefix=prefix)
    out["throttle"] = doc.array("chassis.throttle/values", controls, prefix=prefix)
    df = pd.DataFrame(out)
    df.attrs["lap_time_s"] = lap_time
    df.attrs["source"] = str(doc.path)
    return df

"""One corner of the car: suspension kinematics, tire normal load and slips (eqs. 41-48, 49).

Every function takes CasADi expressions (or numbers) and returns expressions; nothing here
knows about the chassis coordinates or the NLP.

* jounce D = z_w - z_w0 (eq. 41) and its rate, from the wheel-centre height relative to the
  body (eq. 16) at the current state;
* kinematic tables (eqs. 45-48) as cubic B-spline interpolants of the left wheel's tables; the
  right wheel is the mirror image (camber_r(D, d) = camber_l(D, -d), steer_r(D, d) =
  -steer_l(D, -d), toe mirrored);
* inclination (ISO-W camber) = the table's camber (negative = top inboard), sign-flipped on the
  left wheels, plus the body roll (the wheel rolls with the body);
* normal load k_t (R0 - (z - z_road)) - c_t (dz/dt - dz_road/dt) from the ``.tir`` file's
  VERTICAL_STIFFNESS and VERTICAL_DAMPING, floored smoothly at 0 over ``fz_smoothing`` N;
* slip ratio and slip angle from the wheel-centre velocity in the wheel plane and the
  effective rolling radius of the ``.tir`` file (BREFF, DREFF, FREFF; the loaded radius when
  they are absent); the speed in their denominators is sqrt(v^2 + v_min^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from fullmodel.errors import VehicleError

__all__ = [
    "TireVertical",
    "AxleTables",
    "smooth_positive",
    "table_function",
    "wheel_angles",
    "normal_load",
    "rolling_radius",
    "slips",
]


def smooth_positive(x, eps):
    """0.5 (x + sqrt(x^2 + eps^2)): a smooth max(x, 0) within eps."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


@dataclass(frozen=True)
class TireVertical:
    """Vertical and rolling-radius data of one tire (SI)."""

    stiffness: float
    damping: float
    unloaded_radius: float
    nominal_load: float
    breff: float | None
    dreff: float | None
    freff: float | None

    @classmethod
    def of(cls, tire) -> TireVertical:
        """The vertical data of a tire model (``TireModel.vertical_properties``)."""
        v = tire.vertical_properties()
        kt = v["stiffness"]
        if kt is None or kt <= 0:
            raise VehicleError(f"{v['source']}: VERTICAL_STIFFNESS is needed by the 14-DOF model")
        return cls(
            stiffness=kt,
            damping=v["damping"],
            unloaded_radius=v["unloaded_radius"],
            nominal_load=v["nominal_load"],
            breff=v["breff"],
            dreff=v["dreff"],
            freff=v["freff"],
        )


def table_function(name: str, table) -> ca.Function:
    """Cubic B-spline interpolant of a KinematicTable (2-D, or 1-D with one steer column)."""
    jounce = np.asarray(table.jounce, dtype=float)
    values = np.asarray(table.values, dtype=float)
    if len(table.steer) == 1:
        return ca.interpolant(name, "bspline", [jounce], values[:, 0])
    steer = np.asarray(table.steer, dtype=float)
    return ca.interpolant(name, "bspline", [jounce, steer], values.ravel(order="F"))


@dataclass(frozen=True)
class AxleTables:
    """The kinematic tables of one axle (left wheel) as interpolants (eqs. 45-48)."""

    camber: ca.Function
    toe: ca.Function
    steer: ca.Function
    steer_range: tuple[float, float]

    @classmethod
    def of(cls, kinematics) -> AxleTables:
        k = kinematics
        return cls(
            camber=table_function("camber", k.camber),
            toe=table_function("toe", k.toe),
            steer=table_function("road_wheel_steer", k.road_wheel_steer),
            steer_range=(k.road_wheel_steer.steer[0], k.road_wheel_steer.steer[-1]),
        )


def wheel_angles(tables: AxleTables, jounce, steer_input, roll, *, left: bool):
    """Road-wheel angle delta (eq. 48: steer + toe, positive to the left) and ISO-W inclination
    of one wheel at jounce ``jounce`` and steering input ``steer_input`` [rad]."""
    d_in = steer_input if left else -steer_input
    camber = tables.camber(ca.vertcat(jounce, d_in))
    toe = tables.toe(jounce)
    delta_d = (1.0 if left else -1.0) * tables.steer(ca.vertcat(jounce, d_in))
    delta = delta_d + (-toe if left else toe)
    inclination = (-camber if left else camber) + roll
    return delta, inclination


def normal_load(tire: TireVertical, height, height_rate, road, road_rate, eps):
    """Tire normal load [N] from the wheel-centre height above the road and its rate."""
    deflection = tire.unloaded_radius - (height - road)
    return smooth_positive(
        tire.stiffness * deflection - tire.damping * (height_rate - road_rate), eps
    )


def rolling_radius(tire: TireVertical, fz, loaded_radius):
    """Effective rolling radius [m] (TNO: R0 - Fz0/k_t (D atan(B Fz/Fz0) + F Fz/Fz0)); the
    loaded radius when the file has no BREFF/DREFF/FREFF."""
    if None in (tire.breff, tire.dreff, tire.freff):
        return loaded_radius
    fzn = fz / tire.nominal_load
    return tire.unloaded_radius - tire.nominal_load / tire.stiffness * (
        tire.dreff * ca.atan(tire.breff * fzn) + tire.freff * fzn
    )


def slips(v_wheel_x, v_wheel_y, delta, omega, radius, speed_floor):
    """Slip ratio kappa, slip angle alpha [rad] and the wheel-plane speed of one wheel, from the
    wheel-centre velocity (yaw frame) and the spin rate ``omega`` [rad/s]."""
    c, s = ca.cos(delta), ca.sin(delta)
    vxw = v_wheel_x * c + v_wheel_y * s
    vyw = -v_wheel_x * s + v_wheel_y * c
    v_den = ca.sqrt(vxw * vxw + speed_floor**2)
    kappa = (omega * radius - vxw) / v_den
    alpha = ca.atan(vyw / v_den)
    return kappa, alpha, vxw

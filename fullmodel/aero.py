"""Aerodynamic drag and downforce (paper eq. 33).

F_drag = 1/2 C_d rho A V_x |V_x| (smoothed at zero speed over ``speed_smoothing``), acting
backward at ``drag_height`` above the ground on the body's centre plane; F_down,i = 1/2 C_l,i
rho A V_x^2, acting downward on the body at the front and rear axle.

With ``Aerodynamics.drag_direction = "airflow"`` the drag acts along the relative airflow
instead, F = -1/2 C_d rho A |V| (V_x, V_y) with |V| the horizontal speed (fastest-lap's
chassis model): a sideslipping car then also feels a side force 1/2 C_d rho A |V| V_y against
its lateral velocity (towards the inside of a corner taken with the usual sideslip: ~120 N, 0.7%
of the centripetal force, at a 150 km/h apex of an F1 car). The paper's eq. 33 has no side
force (``"body-x"``, the default).
"""

from __future__ import annotations

import casadi as ca

__all__ = ["aero_forces", "DRAG_DIRECTIONS"]

DRAG_DIRECTIONS = ("body-x", "airflow")


def aero_forces(aero, vx, speed_smoothing, vy=None):
    """(drag, downforce_front, downforce_rear) [N] at forward speed ``vx`` [m/s]; with
    ``vy`` given (and ``aero.drag_direction == "airflow"``) also the side force [N, along
    -vy], as a fourth entry (0 otherwise)."""
    qdyn = 0.5 * aero.air_density * aero.reference_area
    down = (
        qdyn * aero.lift_coefficient_front * vx * vx,
        qdyn * aero.lift_coefficient_rear * vx * vx,
    )
    if getattr(aero, "drag_direction", "body-x") == "airflow" and vy is not None:
        speed = ca.sqrt(vx * vx + vy * vy + speed_smoothing**2)
        return (qdyn * aero.drag_coefficient * vx * speed, *down,
                qdyn * aero.drag_coefficient * vy * speed)
    drag = qdyn * aero.drag_coefficient * vx * ca.sqrt(vx * vx + speed_smoothing**2)
    return (drag, *down, 0.0)

"""Aerodynamic drag and downforce (paper eq. 33).

F_drag = 1/2 C_d rho A V_x |V_x| (smoothed at zero speed over ``speed_smoothing``), acting
backward at ``drag_height`` above the ground on the body's centre plane; F_down,i = 1/2 C_l,i
rho A V_x^2, acting downward on the body at the front and rear axle.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["aero_forces"]


def aero_forces(aero, vx, speed_smoothing):
    """(drag, downforce_front, downforce_rear) [N] at forward speed ``vx`` [m/s]."""
    qdyn = 0.5 * aero.air_density * aero.reference_area
    drag = qdyn * aero.drag_coefficient * vx * ca.sqrt(vx * vx + speed_smoothing**2)
    return (
        drag,
        qdyn * aero.lift_coefficient_front * vx * vx,
        qdyn * aero.lift_coefficient_rear * vx * vx,
    )

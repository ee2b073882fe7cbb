"""Where the tire forces and the wheel torques act: their generalised forces (eqs. 34-36).

The 14-DOF chassis (:mod:`fullmodel.chassis`) moves each wheel carrier with the body in x-y
and in rotation, lets it slide along the body's z axis (its own coordinate z_i), and lets the
wheel spin about its axle (theta_i, the absolute spin; the motor rotor is reflected onto it
through i_g^2, eqs. 27-28). Generalised forces follow from virtual work, Q = sum (dr/dq)^T F
for forces and sum (dOmega/dq)^T M for moments (eq. 36).

Physical form (the default, ``reaction_torque="physical"``)
-----------------------------------------------------------
The road acts on the wheel at its contact patch C, a distance r = z_i - (road height) below
the wheel centre W, with a force F = (Fx, Fy, Fz) and a moment M = (Mx, My, Mz) in the wheel's
ISO-W axes (heading e_f = (cos delta, sin delta, 0), axle e_a = (-sin delta, cos delta, 0),
vertical e_z). The material point of the wheel at C moves as W plus the wheel's rotation:

    dr_C = dr_W + dOmega_w x (-r e_z),     dOmega_w = dOmega_b - (dOmega_b . e_a) e_a + dtheta e_a

(the carrier follows the body rotation dOmega_b = (d roll, d pitch, d yaw); about the axle the
wheel turns by its own spin). The virtual work F . dr_C + M . dOmega_w splits into

* F . dr_W: the whole force at the wheel centre, through the wheel carrier to the body (the
  carrier's Jacobian, :func:`fullmodel.chassis.unsprung_point`);
* tau . e_a dtheta, with tau = (-r e_z) x F + M the tire's moment about W: along the axle it
  drives the wheel spin, tau . e_a = -r Fx + My (the bearing carries no moment about the axle);
* tau_perp . dOmega_b, tau_perp = (r Fy + Mx) e_f + Mz e_z: the rest of the moment about W goes
  through the carrier into the body (roll, pitch, yaw).

The drive (motor) and friction-brake torque T acts between the wheel and the body (on-board
motor: stator on the body; in-wheel motor and brake caliper: on the carrier, which turns with
the body), so it does virtual work T (dtheta - dOmega_b . e_a): +T on the spin, -T e_a on the
body. In steady state the spin balance gives T = r Fx - My, and the total pitch moment of a
tire's Fx on the body is Fx (h - r) (force at the wheel centre) + T ~ Fx h, the whole-vehicle
moment balance; the roll moment of Fy is Fy (h - r) + r Fy = Fy h (roll centre at the ground).

The paper's printed form (``reaction_torque="paper-eq35"``)
-----------------------------------------------------------
Eq. (35) applies the tire's horizontal forces to the body at ground level below each corner
(pitch and roll arms = CoG height Z_A,b), adds the reaction -T_d cos(delta) (pitch) and
T_d sin(delta) (roll) of the drive torque on the body, and eq. (34) gives the wheel spin
T_d + My - Fx z_i. With T_d ~ Fx z_i in steady state the body then feels Fx (h + z_i) in
pitch instead of Fx h: the tire's moment about the wheel centre is counted twice, once in the
ground-level force point and once in the torque reaction, and the longitudinal load transfer
comes out about twice the whole-vehicle balance m a_x h / L (measured 1.9x in braking, 2.2x
under full power). That form is kept only to reproduce the paper; it also leaves out Mx, as
eq. (35) does.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from fullmodel import chassis

__all__ = [
    "REACTION_TORQUE",
    "TireLoad",
    "tire_generalized_force",
    "wheel_torque_generalized_force",
]

REACTION_TORQUE = ("physical", "paper-eq35")


@dataclass(frozen=True)
class TireLoad:
    """Forces [N] and moments [N m] of the road on one tire, ISO-W axes of the wheel."""

    fx: object
    fy: object
    fz: object
    mx: object
    my: object
    mz: object


def _horizontal(load: TireLoad, delta):
    """Fx, Fy of the tire frame turned by the road-wheel angle into the yaw frame."""
    c, s = ca.cos(delta), ca.sin(delta)
    return load.fx * c - load.fy * s, load.fx * s + load.fy * c


def tire_generalized_force(
    conf: chassis.Configuration, corner: int, x_w, y_w, delta, radius, load: TireLoad, mode: str
) -> ca.SX:
    """Q (14) of the road's force and moment on the tire of ``corner`` (module docstring).

    ``radius``: height of the wheel centre above the road [m]; ``mode``: one of
    :data:`REACTION_TORQUE`.
    """
    s = conf.symbols
    fxb, fyb = _horizontal(load, delta)
    Q = ca.SX.zeros(chassis.N_Q)
    spin = 10 + corner
    if mode == "physical":
        wheel = chassis.unsprung_point(s, corner, x_w, y_w)
        Q += conf.force(wheel, ca.vertcat(fxb, fyb, load.fz))
        Q[spin] += -radius * load.fx + load.my
        perp = radius * load.fy + load.mx  # about the heading axis e_f
        Q[3] += perp * ca.cos(delta)
        Q[4] += perp * ca.sin(delta)
        Q[5] += load.mz
        return Q
    # eq. (35) as printed: horizontal forces at the ground point below the corner on the body
    ground = chassis.contact_point(s, x_w, y_w)
    Q += conf.force(ground, ca.vertcat(fxb, fyb, 0.0))
    Q[6 + corner] += load.fz
    Q[spin] += load.my - load.fx * radius
    Q[5] += load.mz
    return Q


def wheel_torque_generalized_force(corner: int, delta, torque) -> ca.SX:
    """Q (14) of a torque between wheel ``corner`` and the body or carrier (drive or brake):
    +T on the spin, -T along the axle e_a on the body (the same in both forms: eq. 35's
    -T cos(delta) in pitch and T sin(delta) in roll)."""
    Q = ca.SX.zeros(chassis.N_Q)
    Q[10 + corner] += torque
    Q[3] += torque * ca.sin(delta)
    Q[4] += -torque * ca.cos(delta)
    return Q

"""Springs, dampers and anti-roll bars (paper eqs. 39-44).

Forces act along the body's z axis between the wheel carrier (at the wheel centre) and the
body point above it at CoG height; positive pushes the body up and the wheel down.

* spring and damper through the motion ratio lambda (eqs. 39-43): F = F_pre + lambda^2 k D +
  lambda^2 c D', with D the jounce (eq. 41); the preload F_pre is chosen so that the car sits at
  its design ride height (zero jounce) at rest, for every design;
* bump and rebound stops (not in the paper): beyond a share of the kinematic tables' jounce
  range the corner meets a progressive stop, F = k3 (D - D0)^3 (and -k3 (-D - D0)^3 in
  rebound), C2 at the engagement; without it a car on very soft springs leaves the range of
  its kinematic tables, where their B-splines are extrapolated polynomials, not a suspension;
* anti-roll bar (eq. 44): a force F(mean jounce, delta jounce) from a 2-D table, +F on the
  right wheel and -F on the left, reactions on the body; the preset's linear bar gives
  F = -scale k (D_r - D_l).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["SpringDamper", "spring_damper", "bump_stop", "antiroll_table", "antiroll_force"]


@dataclass(frozen=True)
class SpringDamper:
    """Suspension force of one corner [N], its damper part [N] and the spring's stored
    energy [J] (preload work included, so that the energy balance closes)."""

    force: object
    damper: object
    energy: object


#: the stops engage at this share of the kinematic tables' jounce range (30 mm of +-40 mm)
STOP_ENGAGE = 0.75
#: the stop's force [N] at the tables' edge: holds a corner's aero and braking load on the
#: softest springs of the catalogue (30 kN/m) inside the tables (assumed, of the order of a
#: race car's bump rubbers; no published F3 value)
STOP_FORCE_AT_EDGE = 5000.0


def bump_stop(jounce, travel):
    """Force [N] (at the wheel, pushing the body up in bump) and stored energy [J] of the
    stops of a corner whose kinematic tables span +-``travel`` [m]."""
    d0 = STOP_ENGAGE * travel
    k3 = STOP_FORCE_AT_EDGE / (travel - d0) ** 3
    bump, rebound = ca.fmax(jounce - d0, 0.0), ca.fmax(-jounce - d0, 0.0)
    force = k3 * (bump**3 - rebound**3)
    energy = 0.25 * k3 * (bump**4 + rebound**4)
    return force, energy


def spring_damper(
    preload, motion_ratio, stiffness, damping, jounce, jounce_rate, travel=None
) -> SpringDamper:
    """Eqs. (39)-(43) at the wheel: wheel rate lambda^2 k, damping lambda^2 c; with
    ``travel`` [m] the corner's bump and rebound stops (:func:`bump_stop`) too."""
    lam2 = motion_ratio * motion_ratio
    f_spring = preload + lam2 * stiffness * jounce
    f_damp = lam2 * damping * jounce_rate
    energy = preload * jounce + 0.5 * lam2 * stiffness * jounce * jounce
    if travel is not None:
        f_stop, e_stop = bump_stop(jounce, travel)
        f_spring, energy = f_spring + f_stop, energy + e_stop
    return SpringDamper(force=f_spring + f_damp, damper=f_damp, energy=energy)


def antiroll_table(stiffness: float, jounce_span: float) -> ca.Function:
    """The 2-D table F(mean, delta) of a linear bar of ``stiffness`` [N/m at the wheel], spanning
    +-``jounce_span`` of mean and twice that of delta jounce (eq. 44)."""
    mean = np.linspace(-jounce_span, jounce_span, 9)
    delta = np.linspace(-2 * jounce_span, 2 * jounce_span, 9)
    values = -stiffness * np.tile(delta, (len(mean), 1))  # F(mean, delta) = -k dD
    return ca.interpolant("antiroll", "bspline", [mean, delta], values.ravel(order="F"))


def antiroll_force(table: ca.Function, scale, stiffness: float, jounce_right, jounce_left):
    """Force on the right wheel [N] (the left wheel takes its negative) and the bar's stored
    energy [J] (eq. 44 with the paper's proportional coefficient ``scale``)."""
    mean = 0.5 * (jounce_right + jounce_left)
    delta = jounce_right - jounce_left
    return scale * table(ca.vertcat(mean, delta)), 0.5 * scale * stiffness * delta**2

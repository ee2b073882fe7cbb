"""Springs, dampers and anti-roll bars (paper eqs. 39-44).

Forces act along the body's z axis between the wheel carrier (at the wheel centre) and the
body point above it at CoG height; positive pushes the body up and the wheel down.

* spring and damper through the motion ratio lambda (eqs. 39-43): F = F_pre + lambda^2 k D +
  lambda^2 c D', with D the jounce (eq. 41); the preload F_pre is chosen so that the car sits at
  its design ride height (zero jounce) at rest, for every design;
* anti-roll bar (eq. 44): a force F(mean jounce, delta jounce) from a 2-D table, +F on the
  right wheel and -F on the left, reactions on the body; the preset's linear bar gives
  F = -scale k (D_r - D_l).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["SpringDamper", "spring_damper", "antiroll_table", "antiroll_force"]


@dataclass(frozen=True)
class SpringDamper:
    """Suspension force of one corner [N], its damper part [N] and the spring's stored
    energy [J] (preload work included, so that the energy balance closes)."""

    force: object
    damper: object
    energy: object


def spring_damper(preload, motion_ratio, stiffness, damping, jounce, jounce_rate) -> SpringDamper:
    """Eqs. (39)-(43) at the wheel: wheel rate lambda^2 k, damping lambda^2 c."""
    lam2 = motion_ratio * motion_ratio
    f_spring = preload + lam2 * stiffness * jounce
    f_damp = lam2 * damping * jounce_rate
    energy = preload * jounce + 0.5 * lam2 * stiffness * jounce * jounce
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

"""14-DOF chassis kinematics and Lagrange's equations (paper section III-A, eqs. 13-38).

Generalised coordinates (eq. 13), in this order::

    q = [X, Y, Z, roll, pitch, yaw, z_fr, z_fl, z_rr, z_rl, theta_fr, theta_fl, theta_rr, theta_rl]

X, Y: horizontal position of the sprung-mass centre of gravity (CoG); Z its height above ground;
roll (phi) and pitch (theta, positive nose down) small angles; yaw psi; z_i the height of wheel
centre i (the unsprung mass) above ground; theta_i the spin angle of wheel i.

Kinematics (assumptions 1-4 of the paper): the wheels move with the body in x-y; roll and pitch
are small and independent, so a point at body coordinates (x, y, z) relative to the CoG sits at
yaw-frame offsets (x + pitch z, y - roll z) horizontally and Z + z + roll y - pitch x vertically.
The unsprung mass i sits at (x_w, y_w, z_w) with z_w = z_i - (Z + y_w roll - x_w pitch)
(eq. 16). Its velocity is the exact derivative of that position, which agrees with eq. (22) to
first order in roll and pitch and makes the model holonomic: Lagrange's equations and a
Newton-Euler derivation then give identical accelerations, and the energy balance is exact.

Kinetic energy (eqs. 19-32): sprung mass translation and rotation (diagonal inertia, rates
(roll_rate, pitch_rate, yaw_rate), no gyroscopic coupling: assumption 2), unsprung horizontal
and vertical translation, wheel spin with the motor rotor reflected through the gear ratio,
J_u + i_g^2 J_d (eqs. 27-28). The equations of motion are obtained by differentiating T with
CasADi (eq. 37-38 in the form M(q) q'' = Q - (dp/dq q' - dT/dq), p = dT/dq'), not by hand.

Generalised forces come from virtual work (eq. 36): every force acts at a point whose position
is a function of q, and Q = sum_k (dr_k/dq)^T F_k; :class:`Configuration` evaluates those
Jacobians at the model's state, and :mod:`fullmodel.forces` says where each tire force acts.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = [
    "N_Q",
    "Q_NAMES",
    "ChassisSymbols",
    "Configuration",
    "corner_positions",
    "kinetic_energy",
    "lagrange_terms",
    "body_point",
    "unsprung_point",
    "contact_point",
]

Q_NAMES = (
    "X",
    "Y",
    "Z",
    "roll",
    "pitch",
    "yaw",
    "z_fr",
    "z_fl",
    "z_rr",
    "z_rl",
    "theta_fr",
    "theta_fl",
    "theta_rr",
    "theta_rl",
)
N_Q = len(Q_NAMES)


@dataclass
class ChassisSymbols:
    """Symbols of the coordinates q and velocities dq (14 each)."""

    q: ca.SX
    dq: ca.SX

    @classmethod
    def create(cls) -> ChassisSymbols:
        return cls(ca.SX.sym("q", N_Q), ca.SX.sym("dq", N_Q))

    # named views
    @property
    def X(self):
        return self.q[0]

    @property
    def Y(self):
        return self.q[1]

    @property
    def Z(self):
        return self.q[2]

    @property
    def roll(self):
        return self.q[3]

    @property
    def pitch(self):
        return self.q[4]

    @property
    def yaw(self):
        return self.q[5]

    @property
    def zu(self):
        return self.q[6:10]


class Configuration:
    """The chassis at the model's state: generalised coordinates q(x) and velocities dq(x).

    Point positions are written with the symbols of :class:`ChassisSymbols`; this evaluates
    their Jacobians dr/dq and velocities at the state, so that forces given as expressions of
    the state become generalised forces Q = (dr/dq)^T F (eq. 36).
    """

    def __init__(self, symbols: ChassisSymbols, q_state, dq_state):
        self.symbols = symbols
        self.q = q_state
        self.dq = dq_state

    def at(self, expr):
        """``expr`` of (q, dq) evaluated at the state."""
        s = self.symbols
        return ca.substitute(expr, ca.vertcat(s.q, s.dq), ca.vertcat(self.q, self.dq))

    def jacobian(self, point):
        return self.at(ca.jacobian(point, self.symbols.q))

    def velocity(self, point):
        return ca.mtimes(self.jacobian(point), self.dq)

    def force(self, point, force):
        """Q contribution of ``force`` (global axes) acting at ``point`` (eq. 36)."""
        return ca.mtimes(self.jacobian(point).T, force)


def corner_positions(lf, lr, track_front, track_rear):
    """x_w, y_w of the four corners relative to the CoG (eq. 15), corner order fr, fl, rr, rl."""
    x = ca.vertcat(lf, lf, -lr, -lr)
    y = ca.vertcat(-track_front / 2, track_front / 2, -track_rear / 2, track_rear / 2)
    return x, y


def _to_global(s: ChassisSymbols, dx, dy):
    """Yaw-frame horizontal offsets from the CoG to global X, Y."""
    c, sn = ca.cos(s.yaw), ca.sin(s.yaw)
    return s.X + c * dx - sn * dy, s.Y + sn * dx + c * dy


def body_point(s: ChassisSymbols, x, y, z) -> ca.SX:
    """Global position [X, Y, Z] of the body point at body coordinates (x, y, z) from the CoG."""
    gx, gy = _to_global(s, x + s.pitch * z, y - s.roll * z)
    return ca.vertcat(gx, gy, s.Z + z + s.roll * y - s.pitch * x)


def unsprung_point(s: ChassisSymbols, i: int, x, y) -> ca.SX:
    """Global position of the wheel centre (unsprung mass) i; z_w from eq. (16)."""
    z_w = s.zu[i] - (s.Z + y * s.roll - x * s.pitch)
    gx, gy = _to_global(s, x + s.pitch * z_w, y - s.roll * z_w)
    return ca.vertcat(gx, gy, s.zu[i])


def contact_point(s: ChassisSymbols, x, y) -> ca.SX:
    """Global position of the body point at ground level below corner (x, y).

    Only the paper's printed eq. (35) applies the tire's horizontal forces here (see
    :mod:`fullmodel.forces`); the physical form applies them to the wheel.
    """
    z_c = -(s.Z + y * s.roll - x * s.pitch)
    gx, gy = _to_global(s, x + s.pitch * z_c, y - s.roll * z_c)
    return ca.vertcat(gx, gy, 0.0 * s.Z)


def kinetic_energy(
    s: ChassisSymbols, *, body_mass, body_inertia, unsprung_mass, spin_inertia, x_w, y_w
):
    """T(q, dq) of eqs. (19)-(32) (see the module docstring for the kinematics)."""
    dq = s.dq
    v_cog = ca.jtimes(ca.vertcat(s.X, s.Y, s.Z), s.q, dq)
    T = 0.5 * body_mass * ca.dot(v_cog, v_cog)
    T += 0.5 * (
        body_inertia[0] * dq[3] ** 2 + body_inertia[1] * dq[4] ** 2 + body_inertia[2] * dq[5] ** 2
    )
    for i in range(4):
        v = ca.jtimes(unsprung_point(s, i, x_w[i], y_w[i]), s.q, dq)
        T += 0.5 * unsprung_mass[i] * ca.dot(v, v)
        T += 0.5 * spin_inertia[i] * dq[10 + i] ** 2
    return T


def lagrange_terms(s: ChassisSymbols, T):
    """Mass matrix M(q) and the velocity terms C(q, dq) of M q'' + C = Q (eq. 37-38)."""
    p = ca.gradient(T, s.dq)
    M = ca.jacobian(p, s.dq)
    C = ca.mtimes(ca.jacobian(p, s.q), s.dq) - ca.gradient(T, s.q)
    return M, C

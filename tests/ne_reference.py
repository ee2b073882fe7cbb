"""A Newton-Euler derivation of the chassis accelerations, independent of the Lagrangian one.

Positions of the mass points are written here again from the kinematic assumptions (not taken
from fullmodel.chassis); the inertial acceleration of each point is the second time derivative
of its position (r'' = J q'' + (dJ/dt) q'), the rotations obey J_body * (roll'', pitch'', yaw'')
= torque (assumption 2: no gyroscopic coupling) and the wheel spins J_spin theta'' = torque.
D'Alembert's principle projects m a - F of every point onto the virtual displacements of the 14
coordinates, which eliminates the internal (suspension constraint) forces:

    sum_k (dr_k/dq)^T m_k a_k + I q''_rot = Q

and the linear system is solved for q''. Agreement with M(q) q'' + C = Q to machine precision
checks the whole symbolic Lagrangian path (T, its derivatives, the solve).
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def positions(q, x_w, y_w):
    X, Y, Z, roll, pitch, yaw = (q[i] for i in range(6))
    c, s = ca.cos(yaw), ca.sin(yaw)
    pts = [ca.vertcat(X, Y, Z)]
    for i in range(4):
        z_rel = q[6 + i] - Z - y_w[i] * roll + x_w[i] * pitch  # wheel centre below the body
        hx = x_w[i] + pitch * z_rel  # yaw-frame offsets of the wheel centre from the CoG
        hy = y_w[i] - roll * z_rel
        pts.append(ca.vertcat(X + c * hx - s * hy, Y + s * hx + c * hy, q[6 + i]))
    return pts


def accelerations(q_num, dq_num, Q_num, props) -> np.ndarray:
    q = ca.SX.sym("q", 14)
    dq = ca.SX.sym("dq", 14)
    qdd = ca.SX.sym("qdd", 14)
    masses = [float(np.asarray(props["sprung_mass"]).ravel()[0])]
    masses += [float(m) for m in np.asarray(props["unsprung_mass"]).ravel()]
    x_w = np.asarray(props["x_w"]).ravel()
    y_w = np.asarray(props["y_w"]).ravel()
    lhs = ca.SX.zeros(14)
    for m, r in zip(masses, positions(q, x_w, y_w), strict=True):
        J = ca.jacobian(r, q)
        v = ca.mtimes(J, dq)
        a = ca.mtimes(J, qdd) + ca.mtimes(ca.jacobian(v, q), dq)
        lhs += ca.mtimes(J.T, m * a)
    inertia = np.asarray(props["body_inertia"]).ravel()
    for k in range(3):
        lhs[3 + k] += inertia[k] * qdd[3 + k]
    spin = np.asarray(props["spin_inertia"]).ravel()
    for k in range(4):
        lhs[10 + k] += spin[k] * qdd[10 + k]
    A = ca.jacobian(lhs, qdd)
    b = -ca.substitute(lhs, qdd, ca.DM.zeros(14))
    f = ca.Function("ne", [q, dq], [A, b])
    A_n, b_n = f(q_num, dq_num)
    return np.linalg.solve(np.asarray(A_n), np.asarray(b_n).ravel() + np.asarray(Q_num).ravel())

"""A Newton-Euler derivation of the 14-DOF chassis from free-body diagrams.

Independent of the Lagrangian (fullmodel.chassis) and of where it applies the forces
(fullmodel.forces): the kinematics are written again from the model's stated assumptions, and
every force is put where it physically acts.

Kinematics (assumptions 1-4 of the paper, as the model states them): the body's CoG is at
(X, Y, Z); roll and pitch are small and independent, so a body point with body coordinates
rho = (x, y, z) sits at yaw-frame horizontal offsets (x + pitch z, y - roll z) and height
Z + z + roll y - pitch x. Under these kinematics the moment of a force F at rho about the roll,
pitch and yaw axes is F . d(position)/d(angle):

    M_roll = y Fz - z Fy,   M_pitch = z Fx - x Fz,   M_yaw = (x + pitch z) Fy - (y - roll z) Fx.

The wheel centre W_i (the corner's mass m_u) is the body point (x_w, y_w, z_w) with
z_w = z_i - (Z + y_w roll - x_w pitch) (eq. 16): it slides along d W / d z_i relative to the
body, and its acceleration is the second time derivative of its position.

Free bodies, at yaw = 0 (rotation invariance):

* corner assembly i (carrier + wheel, mass m_u at W, no rotational inertia but the wheel's spin):
  m_u a_W = F_tire + m_u g + S_i + A_i + R_i, with S_i = -f_bs e_z the spring-damper, A_i the
  anti-roll force and R_i the joint force from the body, which does no work along the sliding
  direction: R_i . dW/dz_i = 0.
* wheel i (spin about its axle e_a = (-sin delta, cos delta, 0)): the road acts at the contact
  patch C = W - r e_z (r = z_i on a flat road) with F (ISO-W Fx, Fy, Fz turned by delta) and the
  moments (Mx, My, Mz); its moment about W is tau = (C - W) x F + M. The bearing carries no
  moment about the axle: J_spin theta_i'' = tau . e_a + T_i (T: drive and brake torque).
* carrier i: massless in rotation; it passes the rest of tau (tau_perp = tau - (tau . e_a) e_a)
  to the body, and the reaction -T_i e_a of the torque (stator on the body, or caliper and
  in-wheel stator on the carrier: the same on the body).
* body: m_s a_CoG = m_s g + sum_i (-R_i - S_i - A_i) + aerodynamic forces;
  J_k angle_k'' = sum of the moments about the CoG of -R_i at W_i, -S_i and -A_i at the
  spring mounts B_i = (x_w, y_w, 0), the drag at (0, 0, h_drag - h), the downforces at
  (l_f, 0, 0) and (-l_r, 0, 0), plus tau_perp,i - T_i e_a,i (assumption 2: diagonal inertia,
  no gyroscopic coupling).

26 linear equations in the 14 accelerations and the 12 joint-force components.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def _wheel_centres(q, x_w, y_w):
    X, Y, Z, roll, pitch, yaw = (q[i] for i in range(6))
    c, s = ca.cos(yaw), ca.sin(yaw)
    out = []
    for i in range(4):
        z_rel = q[6 + i] - (Z + y_w[i] * roll - x_w[i] * pitch)  # eq. (16)
        hx = x_w[i] + pitch * z_rel
        hy = y_w[i] - roll * z_rel
        out.append(ca.vertcat(X + c * hx - s * hy, Y + s * hx + c * hy, q[6 + i]))
    return out


def _moment(rho, force, roll, pitch):
    """Roll, pitch, yaw moments of ``force`` at body coordinates ``rho`` (module docstring)."""
    x, y, z = rho
    fx, fy, fz = force
    return np.array([y * fz - z * fy, z * fx - x * fz, (x + pitch * z) * fy - (y - roll * z) * fx])


def accelerations(x, loads, wheel_torque, signals, props, geometry, gravity):
    """q'' (14) of the model's state ``x`` under the tire ``loads`` (6 x 4: Fx, Fy, Fz, Mx, My,
    Mz per corner, ISO-W) and ``wheel_torque`` (4).

    ``signals``: road-wheel angles ``delta``, suspension forces ``f_bs``, anti-roll forces
    ``f_arb`` (on each wheel, + up), ``drag``, ``down_front``, ``down_rear`` (magnitudes from the
    model; where they act is stated here); ``props``: masses and inertias and x_w, y_w;
    ``geometry``: lf, lr, cog_height, drag_height.
    """
    x = np.asarray(x, dtype=float).ravel()
    vx, vy, vz, wr, wp, wy = x[0:6]
    Z, roll, pitch = x[16], x[17], x[18]
    zu = x[20:24]
    q_num = np.concatenate([[0.0, 0.0, Z, roll, pitch, 0.0], zu, np.zeros(4)])
    dq_num = x[0:14]
    m_s = float(np.ravel(props["sprung_mass"])[0])
    m_u = np.ravel(props["unsprung_mass"])
    J_b = np.ravel(props["body_inertia"])
    J_spin = np.ravel(props["spin_inertia"])
    x_w, y_w = np.ravel(props["x_w"]), np.ravel(props["y_w"])
    g = gravity

    # wheel-centre kinematics: a_W = J qdd + (dJ/dt) dq, sliding direction dW/dz_i
    q = ca.SX.sym("q", 14)
    dq = ca.SX.sym("dq", 14)
    rows_J, rows_b, slide = [], [], []
    for i, r in enumerate(_wheel_centres(q, x_w, y_w)):
        J = ca.jacobian(r, q)
        bias = ca.mtimes(ca.jacobian(ca.mtimes(J, dq), q), dq)
        f = ca.Function("k", [q, dq], [J, bias])
        Jn, bn = (np.asarray(v) for v in f(q_num, dq_num))
        rows_J.append(Jn)
        rows_b.append(bn.ravel())
        slide.append(Jn[:, 6 + i])

    n_unknown = 14 + 12
    A = np.zeros((n_unknown, n_unknown))
    b = np.zeros(n_unknown)
    row = 0
    R = lambda i: slice(14 + 3 * i, 17 + 3 * i)  # noqa: E731  joint force on carrier i

    delta = np.ravel(signals["delta"])
    f_bs = np.ravel(signals["f_bs"])
    f_arb = np.ravel(signals["f_arb"])
    body_moment = np.zeros(3)
    body_force = np.array([0.0, 0.0, -m_s * g])
    for i in range(4):
        fx, fy, fz, mx, my, mz = np.asarray(loads)[:, i]
        c, s = np.cos(delta[i]), np.sin(delta[i])
        F = np.array([fx * c - fy * s, fx * s + fy * c, fz])
        M = np.array([mx * c - my * s, mx * s + my * c, mz])
        r_c = zu[i]  # contact patch below the wheel centre on a flat road
        tau = np.cross([0.0, 0.0, -r_c], F) + M
        e_a = np.array([-s, c, 0.0])
        tau_along = float(tau @ e_a)
        tau_perp = tau - tau_along * e_a
        spring = np.array([0.0, 0.0, -f_bs[i]])
        antiroll = np.array([0.0, 0.0, f_arb[i]])
        # carrier Newton: m_u (J qdd + bias) - R = F + weight + spring + antiroll
        A[row : row + 3, :14] = m_u[i] * rows_J[i]
        A[row : row + 3, R(i)] = -np.eye(3)
        b[row : row + 3] = F + np.array([0.0, 0.0, -m_u[i] * g]) + spring + antiroll
        b[row : row + 3] -= m_u[i] * rows_b[i]
        row += 3
        # ideal sliding joint: R . dW/dz_i = 0
        A[row, R(i)] = slide[i]
        row += 1
        # wheel spin about its axle
        A[row, 10 + i] = J_spin[i]
        b[row] = tau_along + wheel_torque[i]
        row += 1
        # body: the joint force's reaction at W_i enters the body equations below (unknown);
        # the spring and bar reactions at the mounts, the carrier's moments, the torque reaction
        z_w = zu[i] - (Z + y_w[i] * roll - x_w[i] * pitch)
        body_force += -spring - antiroll
        body_moment += _moment((x_w[i], y_w[i], 0.0), -spring - antiroll, roll, pitch)
        body_moment += tau_perp - wheel_torque[i] * e_a
        # moment of -R_i at W_i, linear in R_i
        for k in range(3):
            unit = np.zeros(3)
            unit[k] = -1.0
            A[23:26, 14 + 3 * i + k] -= _moment((x_w[i], y_w[i], z_w), unit, roll, pitch)
        A[20:23, R(i)] += np.eye(3)  # body Newton: m_s a + sum R = ...
    # aerodynamics
    lf, lr, h, h_drag = (
        geometry["lf"],
        geometry["lr"],
        geometry["cog_height"],
        geometry["drag_height"],
    )
    for rho, force in (
        ((0.0, 0.0, h_drag - h), np.array([-signals["drag"], 0.0, 0.0])),
        ((lf, 0.0, 0.0), np.array([0.0, 0.0, -signals["down_front"]])),
        ((-lr, 0.0, 0.0), np.array([0.0, 0.0, -signals["down_rear"]])),
    ):
        body_force += force
        body_moment += _moment(rho, force, roll, pitch)
    # body Newton (rows 20-22): the CoG's inertial acceleration is (X'', Y'', Z'') at yaw = 0
    A[20:23, 0:3] += m_s * np.eye(3)
    b[20:23] = body_force
    # body Euler (rows 23-25)
    A[23:26, 3:6] += np.diag(J_b)
    b[23:26] = body_moment
    assert row == 20
    return np.linalg.solve(A, b)[:14]

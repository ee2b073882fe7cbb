"""Direct transcriptions of the lap-time OCP on a mesh of arc lengths.

Owns: the mesh and its points (nodes, and the interval midpoints of Hermite-Simpson), the
decision variables and their :class:`~fullmodel.ocp.layout.Layout`, the defects and the
quadrature of the lap time and the energy state, the NLP's box bounds and constraint bounds,
and the packing of node values into a decision vector. Touches the problem
(:class:`~fullmodel.ocp.problem.LapOcp`) for its scales, bounds and node functions; knows
nothing of derivatives or IPOPT.

* :class:`Trapezoidal`: the paper's eqs. 60-64, values at the nodes only;
* :class:`HermiteSimpson`: the separated form, with states, controls and accelerations at the
  interval midpoints, Simpson's quadrature and the collocation condition at the midpoint.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from fullmodel.ocp import smoothing
from fullmodel.ocp.layout import Layout
from fullmodel.ocp.problem import ACCEL_SCALE, ENERGY_UNIT_J, OCP_STATES, LapOcp


class Transcription:
    """The transcription of ``ocp`` on the mesh ``s`` (arc lengths of the nodes, a closed
    lap's last one its length). Subclasses say where the points are and how an interval is
    integrated."""

    name = ""
    midpoints = False

    def __init__(self, ocp: LapOcp, s: np.ndarray):
        self.ocp = ocp
        self.s = s
        self.closed = ocp.track.closed
        self.N = len(s) - 1
        self.n_nodes = self.N if self.closed else self.N + 1  # closed: node N is node 0
        self.h = np.diff(s)
        self.idx_next = list(range(1, self.N)) + ([0] if self.closed else [self.N])

    # ------------------------------------------------------------------ scheme-specific
    def quadrature(self, a, mid, b, h):
        """The integral over each interval of a quantity with values ``a`` and ``b`` at its
        ends (and ``mid`` at its midpoint), ``h`` the intervals' lengths."""
        raise NotImplementedError

    def defects(self, X_k, X_k1, F_k, F_k1, XM, FM, H):
        """The state defects of every interval (a list of matrices)."""
        raise NotImplementedError

    def interleave(self, A, AM):
        """Columns in the order the car meets them over the intervals (the closing node not
        included) and the lengths of the pieces between them."""
        raise NotImplementedError

    def point_s(self) -> np.ndarray:
        """Arc lengths of all points, nodes first, then midpoints."""
        return self.s[: self.n_nodes]

    # ------------------------------------------------------------------ common
    @property
    def mid_s(self) -> np.ndarray:
        return 0.5 * (self.s[:-1] + self.s[1:])

    def layout(self, n_free: int) -> Layout:
        return Layout(
            nx=len(OCP_STATES), nu=len(self.ocp.control_names), na=len(ACCEL_SCALE),
            N=self.N, n_nodes=self.n_nodes, midpoints=self.midpoints,
            energy=self.ocp.energy_limited, n_free=n_free,
        )

    def decision_symbols(self, free):
        """The NLP's decision variables w = (X, U, A[, XM, UM, AM][, E], P_free), the
        parameters P_par and the design vector P the node functions see (free entries from
        w), with the layout."""
        layout = self.layout(len(free))
        sym = {name: ca.MX.sym(name, rows, cols) for name, rows, cols in layout.blocks()}
        design = self.ocp.design_variables
        n_p = len(design)
        free_idx = [design.index(f) for f in free]
        P_par = ca.MX.sym("P", n_p)
        P_free = ca.MX.sym("Pfree", len(free))
        P = (
            ca.vertcat(
                *[P_free[free_idx.index(i)] if i in free_idx else P_par[i] for i in range(n_p)]
            )
            if n_p
            else ca.MX(0, 1)
        )
        w = ca.vertcat(*[ca.vec(sym[name]) for name, _, _ in layout.blocks()], P_free)
        return sym, w, P_par, P, layout

    def curvatures(self) -> np.ndarray:
        return self.ocp.track.curvature_at(self.s)[: self.n_nodes]

    def local_inputs(self, sym, P, layout):
        """The node functions' inputs at every point: nz x n_points (x, u, a, p stacked)."""
        cols = [ca.vertcat(sym["X"], sym["U"], sym["A"])]
        if layout.midpoints:
            cols.append(ca.vertcat(sym["XM"], sym["UM"], sym["AM"]))
        Z = ca.horzcat(*cols)
        if P.numel():
            Z = ca.vertcat(Z, ca.repmat(P, 1, Z.shape[1]))
        return Z

    def outer(self, sym, Y, layout):
        """Lap time, smoothing and constraints (with bounds) from the decision variables and
        the node outputs ``Y`` (rows dxds, dtds[, deds], g; columns the nodes, then the
        midpoints). Everything here is linear in (w, Y) except the smoothing term."""
        nx, N, n = layout.nx, self.N, self.n_nodes
        ne = 1 if layout.energy else 0  # the energy rate's row
        F, DT, G = Y[:nx, :n], Y[nx, :n], Y[nx + 1 + ne :, :n]
        FM = DTM = GM = None
        if layout.midpoints:
            FM, DTM, GM = Y[:nx, n:], Y[nx, n:], Y[nx + 1 + ne :, n:]
        nxt = self.idx_next
        X = sym["X"]
        H = ca.DM(self.h).T
        defects = self.defects(
            X[:, :N], X[:, nxt], F[:, :N], F[:, nxt], sym.get("XM"), FM, ca.repmat(H, nx, 1)
        )
        lap_time = ca.sum2(self.quadrature(DT[:, :N], DTM, DT[:, nxt], H))
        if ne:  # the energy state: the lap time's quadrature of the energy rate
            E, R = sym["E"], Y[nx + 1, :n]
            RM = Y[nx + 1, n:] if layout.midpoints else None
            defects.append(E[:, 1:] - E[:, :N] - self.quadrature(R[:, :N], RM, R[:, nxt], H))
        smooth = smoothing.control_rate_penalty(self, sym["U"], sym.get("UM"), DT, DTM)
        smooth = smooth + smoothing.arc_length_penalty(self, sym["U"], sym.get("UM"))
        g_parts = [ca.vec(d) for d in defects] + [ca.vec(G)]
        lbg = [np.zeros(int(d.numel())) for d in defects]
        ubg = [np.zeros(int(d.numel())) for d in defects]
        glo, ghi = self.ocp.g_bounds
        lbg.append(np.tile(np.array(glo, dtype=float), n))
        ubg.append(np.tile(np.array(ghi, dtype=float), n))
        if layout.midpoints:
            g_parts.append(ca.vec(GM))
            lbg.append(np.tile(np.array(glo, dtype=float), N))
            ubg.append(np.tile(np.array(ghi, dtype=float), N))
        return lap_time, smooth, ca.vertcat(*g_parts), np.concatenate(lbg), np.concatenate(ubg)

    def bounds(self, layout, free, free_bounds, budget=None):
        """Box bounds (lbx, ubx) of w: the states' and controls' boxes at every point, an open
        lap's start state fixed, the energy state from 0 to the budget, the freed design
        variables within ``free_bounds``."""
        ocp = self.ocp
        xlo, xhi = ocp.state_bounds(self.s[: self.n_nodes])
        u_lo, u_hi = ocp.control_bounds()
        if not self.closed:
            x0 = ocp.start_vector()
            xlo[:, 0] = xhi[:, 0] = (x0 - ocp.ref) / ocp.xs
        parts_lo = [xlo.ravel(order="F"), np.tile(u_lo, self.n_nodes),
                    np.full(layout.na * self.n_nodes, -np.inf)]
        parts_hi = [xhi.ravel(order="F"), np.tile(u_hi, self.n_nodes),
                    np.full(layout.na * self.n_nodes, np.inf)]
        if layout.midpoints:
            mlo, mhi = ocp.state_bounds(self.mid_s)
            parts_lo += [mlo.ravel(order="F"), np.tile(u_lo, self.N),
                         np.full(layout.na * self.N, -np.inf)]
            parts_hi += [mhi.ravel(order="F"), np.tile(u_hi, self.N),
                         np.full(layout.na * self.N, np.inf)]
        if layout.energy:  # none drawn at the start, at most the budget at the end
            elo, ehi = np.full(self.N + 1, -np.inf), np.full(self.N + 1, np.inf)
            elo[0] = ehi[0] = 0.0
            ehi[self.N] = ocp.energy_cap(ocp.energy_budget if budget is None else budget)
            parts_lo.append(elo)
            parts_hi.append(ehi)
        plo = [free_bounds[f][0] for f in free]
        phi = [free_bounds[f][1] for f in free]
        return np.concatenate(parts_lo + [plo]), np.concatenate(parts_hi + [phi])

    def pack(self, layout, X, U, p, XM=None, UM=None, A=None, budget=None):
        """Decision vector (without freed variables) from node (and midpoint) states and
        controls; the accelerations ``A`` at the nodes (midpoints: the mean of their nodes)
        when given, else those of the explicit model at each point; the energy state of the
        guess when energy-limited (:meth:`energy_guess`)."""
        N, nxt, accel = self.N, self.idx_next, self.ocp.accel
        if A is None:
            A = np.asarray(accel.map(X.shape[1])(X, U, p))
            AM = None
        else:
            AM = 0.5 * (A[:, :N] + A[:, nxt])
        parts = [X.ravel(order="F"), U.ravel(order="F"), A.ravel(order="F")]
        if layout.midpoints:
            if XM is None:
                XM, UM = 0.5 * (X[:, :N] + X[:, nxt]), 0.5 * (U[:, :N] + U[:, nxt])
            if AM is None:
                AM = np.asarray(accel.map(N)(XM, UM, p))
            parts += [XM.ravel(order="F"), UM.ravel(order="F"), AM.ravel(order="F")]
        if layout.energy:
            parts.append(self.energy_guess(X, U, p, budget))
        return np.concatenate(parts)

    def energy_guess(self, X, U, p, budget=None) -> np.ndarray:
        """The energy state of a guess: its energy rate integrated along the mesh (trapezoidal
        rule on the nodes), scaled down to the budget when the guess draws more."""
        ocp = self.ocp
        rate = ocp.energy_rate(X, U, p, self.s[: self.n_nodes]) / ENERGY_UNIT_J
        if self.closed:
            rate = np.append(rate, rate[0])
        E = np.concatenate([[0.0], np.cumsum(0.5 * (rate[:-1] + rate[1:]) * self.h)])
        cap = ocp.energy_cap(budget or ocp.energy_budget)
        if E[self.N] > cap:
            E *= cap / E[self.N]
        return E


class Trapezoidal(Transcription):
    """The trapezoidal rule on the nodes (the paper's eqs. 60-64)."""

    name = "trapezoidal"

    def quadrature(self, a, mid, b, h):
        return (a + b) * h / 2

    def defects(self, X_k, X_k1, F_k, F_k1, XM, FM, H):
        return [X_k1 - X_k - self.quadrature(F_k, None, F_k1, H)]

    def interleave(self, A, AM):
        return A[:, : self.N], self.h


class HermiteSimpson(Transcription):
    """Hermite-Simpson in separated form: midpoint states, controls and accelerations,
    the collocation condition at the midpoint and Simpson's rule over the interval."""

    name = "hermite-simpson"
    midpoints = True

    def quadrature(self, a, mid, b, h):
        return (a + 4 * mid + b) * h / 6

    def defects(self, X_k, X_k1, F_k, F_k1, XM, FM, H):
        return [
            XM - 0.5 * (X_k + X_k1) - (F_k - F_k1) * H / 8,
            X_k1 - X_k - self.quadrature(F_k, FM, F_k1, H),
        ]

    def interleave(self, A, AM):
        rows = A.shape[0]
        if isinstance(A, np.ndarray):
            seq = np.empty((rows, 2 * self.N))
            seq[:, 0::2], seq[:, 1::2] = A[:, : self.N], AM
        else:
            seq = ca.reshape(ca.vertcat(A[:, : self.N], AM), rows, 2 * self.N)
        return seq, np.repeat(self.h / 2, 2)

    def point_s(self) -> np.ndarray:
        return np.concatenate([self.s[: self.n_nodes], self.mid_s])

    def curvatures(self) -> np.ndarray:
        return np.concatenate([super().curvatures(), self.ocp.track.curvature_at(self.mid_s)])


SCHEMES = {cls.name: cls for cls in (HermiteSimpson, Trapezoidal)}


def transcription(scheme: str, ocp: LapOcp, s: np.ndarray) -> Transcription:
    """The transcription class named ``scheme`` (a key of :data:`SCHEMES`) on mesh ``s``."""
    return SCHEMES[scheme](ocp, s)

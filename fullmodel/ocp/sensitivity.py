"""The lap's own sensitivities at a solution of the smoothed problem: d(lap time)/dp for the
design parameters and d(lap time)/d(budget) of an energy-limited lap.

Owns: the KKT sensitivity system in IPOPT's interior-point form and its adjoint solve.
Touches a solved NLP's functions (:class:`~fullmodel.ocp.layout.NlpFunctions`) and, on the
CasADi-AD route, the IPOPT solver's own derivative functions.

The multipliers give d(objective)/dp (envelope theorem); the lap alone also moves with the
solution, dw/dp, which follows from differentiating the optimality conditions as IPOPT states
them at its final iterate (the interior-point form, so a degenerate active set does no harm):
an inequality g_i or bound w_i with multiplier lam_i at distance d_i from its bound keeps
lam_i d_i = mu, so d lam_i = sigma_i d(g_i), sigma_i = |lam_i| / d_i (huge when active, ~0 when
not). With H the Hessian of the Lagrangian, J_E, J_I the equality and inequality Jacobians and
Sigma_x, sigma the bound and inequality terms:

    K = [[H + J_I^T sigma J_I + Sigma_x, J_E^T], [J_E, 0]],
    K [dw; dlam_E] = -[d2L/dw dp + J_I^T sigma dg_I/dp; dg_E/dp],

and one adjoint solve K z = [d lap/dw; 0] gives
d lap/dp = d lap/dp|_w - z^T [d2L/dw dp + J_I^T sigma dg_I/dp; dg_E/dp]
(fixed variables, lbx = ubx, are left out). The sparse LU is of the size of one IPOPT
iteration's KKT matrix.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def _scipy(matrix):
    import scipy.sparse as sparse

    rows, cols = matrix.sparsity().get_triplet()
    return sparse.csc_matrix((np.asarray(matrix.nonzeros()), (rows, cols)), shape=matrix.shape)


def _blocks(solver, fns, w, p, lam_g):
    """(H, J, d2L/dw dp, dg/dp, g, d lap/dw, d lap/dp) at the solution."""
    nw = len(w)
    if fns.structured:  # one call gives every block
        H_v, J_v, g_val, lap_v = fns.sensitivity(w, p, lam_g)
        H_v, J_v = _scipy(H_v), _scipy(J_v).tocsr()
        lap_v = np.asarray(lap_v).ravel()
        return (H_v[:nw][:, :nw], J_v[:, :nw], H_v[:nw][:, nw:].toarray(),
                J_v[:, nw:].toarray(), g_val, lap_v[:nw], lap_v[nw:])
    sym = fns.symbols
    if fns.sensitivity is None:
        lam = ca.MX.sym("lam_g", sym["g"].numel())
        grad_l = ca.gradient(sym["f"] + ca.dot(lam, sym["g"]), sym["w"])
        fns.sensitivity = ca.Function(
            "lap_sensitivity",
            [sym["w"], sym["p"], lam],
            [
                ca.jacobian(grad_l, sym["p"]),
                ca.jacobian(sym["g"], sym["p"]),
                ca.gradient(sym["lap"], sym["w"]),
                ca.jacobian(sym["lap"], sym["p"]),
            ],
        )
    H = _scipy(ca.triu2symm(solver.get_function("nlp_hess_l")(w, p, 1.0, lam_g)))
    g_val, jac = solver.get_function("nlp_jac_g")(w, p)
    hwp, gp, lap_w, lap_p = (np.asarray(v) for v in fns.sensitivity(w, p, lam_g))
    return H, _scipy(jac).tocsr(), hwp, gp, g_val, lap_w, lap_p


def lap_gradient(solver, fns, w, lam_g, lam_x, p, lbx, ubx, upper=None):
    """d(lap time)/dp at a solution (module docstring).

    With ``upper`` (the index of a variable in w whose upper bound b is active: the energy
    state at the end of an energy-limited lap) it returns (gradient, d lap / d b): the
    variable is held at its bound (w_upper = b, left out of the system like a fixed one)
    and b is one more parameter, whose cross term is the system's own column of that
    variable. (Differentiating the variable's complementarity instead, d z = sigma (dw - db)
    with sigma ~ 1e8 at an active bound, loses digits to cancellation: 5% on Norisring.)"""
    import scipy.sparse as sparse
    from scipy.sparse.linalg import splu

    nw = len(w)
    H, J, hwp, gp, g_val, lap_w, lap_p = _blocks(solver, fns, w, p, lam_g)
    g_val = np.asarray(g_val).ravel()
    lbg, ubg = fns.lbg, fns.ubg
    equal = lbg == ubg
    # distances to the bounds, floored at 1e-10 (the NLP is scaled to O(1); IPOPT's relaxed
    # bounds can leave a converged iterate on or just past a bound): a floored term is
    # active either way, and the floor keeps the products finite
    gap = np.where(lam_g > 0, ubg - g_val, g_val - lbg)
    sigma = np.where(equal, 0.0, np.abs(lam_g) / np.maximum(gap, 1e-10))
    gap_x = np.where(lam_x > 0, ubx - w, w - lbx)
    sigma_x = np.abs(lam_x) / np.maximum(gap_x, 1e-10)
    keep = np.flatnonzero((lbx < ubx) & (np.arange(nw) != (-1 if upper is None else upper)))
    ineq = np.flatnonzero(~equal)
    J_E, J_I = J[np.flatnonzero(equal)][:, keep], J[ineq][:, keep]
    top = (
        H[keep][:, keep] + J_I.T @ sparse.diags(sigma[ineq]) @ J_I + sparse.diags(sigma_x[keep])
    )
    K = sparse.bmat([[top, J_E.T], [J_E, None]], format="csc")
    rhs = np.concatenate([lap_w.ravel()[keep], np.zeros(J_E.shape[0])])
    z = splu(K).solve(rhs)
    cross_w = hwp[keep] + J_I.T @ (sigma[ineq][:, None] * gp[ineq])
    cross = np.vstack([cross_w, gp[equal]])
    grad = lap_p.ravel() - z @ cross
    if upper is None:
        return grad
    J_up = J[:, [upper]].toarray().ravel()
    col = H[keep][:, [upper]].toarray().ravel() + J_I.T @ (sigma[ineq] * J_up[ineq])
    cross_b = np.concatenate([col, J_up[equal]])
    return grad, float(lap_w.ravel()[upper] - z @ cross_b)

"""The NLP of a transcription with its derivatives: built from per-point node kernels, or by
CasADi's own automatic differentiation of the mapped graph.

Owns: the NLP dict IPOPT solves (x = w, p = the design parameters, f, g) and its
:class:`~fullmodel.ocp.layout.NlpFunctions`. Touches the transcription (symbols, outer
functions, bounds of g) and the problem's node kernels (:mod:`fullmodel.kernels`); knows
nothing of IPOPT's options or of starts.

The structured route, with v = (w, P_par), Y the node outputs at all points (Y = K(Z),
Z = S v gathered by a constant selection S) and the outer functions f(w, Y), g(w, Y) of
:meth:`~fullmodel.ocp.transcription.Transcription.outer` (g linear in both):

    J_Y = blockdiag(dy_j/dz_j) S,      dg/dv = g_w + g_Y J_Y,
    grad f = f_w + J_Y^T f_Y,
    H = sigma T^T d2f/dq2 T + S^T blockdiag(d2(mu_j . y_j)/dz_j^2) S,
    mu = sigma f_Y + g_Y^T lambda,  T = dq/dv, q = (w, Y),

which is exact (the tests compare it with CasADi's automatic derivatives).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from fullmodel.ocp.layout import NlpFunctions


def casadi_ad_nlp(tr, free):
    """The NLP with CasADi's own derivatives of the mapped node function (the earlier
    path, ``derivatives="casadi"``)."""
    ocp = tr.ocp
    sym, w, P_par, P, layout = tr.decision_symbols(free)
    nx, nu, na = layout.nx, layout.nu, layout.na
    Z = tr.local_inputs(sym, P, layout)
    kap = tr.curvatures()
    n_pts = Z.shape[1]
    cuts = [0, nx, nx + nu, nx + nu + na]
    outputs = ocp.node.map(n_pts, "serial")(
        Z[cuts[0] : cuts[1], :],
        Z[cuts[1] : cuts[2], :],
        Z[cuts[2] : cuts[3], :],
        P,
        kap.reshape(1, -1),
    )
    Y = ca.vertcat(*outputs)
    lap_time, smooth, g, lbg, ubg = tr.outer(sym, Y, layout)
    nlp = {"x": w, "p": P_par, "f": lap_time + smooth, "g": g}
    functions = NlpFunctions(
        layout=layout,
        lbg=lbg,
        ubg=ubg,
        lap_of=ca.Function("lap_time", [w, P_par], [lap_time, smooth]),
        symbols=dict(w=w, p=P_par, f=nlp["f"], g=g, lap=lap_time),
    )
    return nlp, functions


def selection(tr, layout, free, nz, nw):
    """The constant selection S: local variable r of point j -> its index in v = (w, P_par)
    (a freed design variable from the end of w, the others from P_par)."""
    design = tr.ocp.design_variables
    nx, nu, na = layout.nx, layout.nu, layout.na
    offs = {name: layout.offset(name) for name, _, _ in layout.blocks()}
    sel_rows, sel_cols = [], []
    for j in range(layout.n_points):
        mid = j >= layout.n_nodes
        k = j - layout.n_nodes if mid else j
        base = j * nz
        r = 0
        for name, size in (
            (("XM", nx), ("UM", nu), ("AM", na)) if mid else (("X", nx), ("U", nu), ("A", na))
        ):
            sel_rows.extend(range(base + r, base + r + size))
            sel_cols.extend(range(offs[name] + k * size, offs[name] + (k + 1) * size))
            r += size
        for i, name in enumerate(design):
            sel_rows.append(base + r + i)
            sel_cols.append(nw - len(free) + free.index(name) if name in free else nw + i)
    n_v = nw + len(design)
    return ca.DM(ca.Sparsity.triplet(layout.n_points * nz, n_v, sel_rows, sel_cols), 1.0)


def structured_nlp(tr, free, kernels, threads: int = 1):
    """The NLP with derivatives assembled from the node ``kernels`` (module docstring)."""
    sym, w, P_par, P, layout = tr.decision_symbols(free)
    nw, n_p = int(w.numel()), len(tr.ocp.design_variables)
    Z = tr.local_inputs(sym, P, layout)
    n_pts = int(Z.shape[1])
    kap = ca.DM(tr.curvatures()).T
    mode = ("thread", threads) if threads > 1 else ("serial",)
    kval = kernels.functions["value"].map(n_pts, *mode)
    kjac = kernels.functions["jac"].map(n_pts, *mode)
    khess = kernels.functions["hess"].map(n_pts, *mode)
    ny = kernels.ny
    Ysym = ca.MX.sym("Y", ny, n_pts)
    lap_s, smooth_s, g_s, lbg, ubg = tr.outer(sym, Ysym, layout)
    f_s = lap_s + smooth_s
    vecY = ca.vec(Ysym)
    # constant parts of the linear constraints
    lin = ca.Function("lin", [w, vecY], [ca.jacobian(g_s, w), ca.jacobian(g_s, vecY)])
    g_w, g_Y = (ca.DM(m) for m in lin(np.zeros(nw), np.zeros(ny * n_pts)))
    g_w = ca.horzcat(g_w, ca.DM(g_w.shape[0], n_p))
    lap_Y = ca.DM(ca.Function("lapY", [vecY], [ca.jacobian(lap_s, vecY)])(0.0)).T
    S = selection(tr, layout, free, kernels.nz, nw)
    jac_block = ca.diagcat(*([ca.DM(kernels.jac_sparsity, 1.0)] * n_pts)).sparsity()
    hess_block = ca.diagcat(*([ca.DM(kernels.hess_sparsity, 1.0)] * n_pts)).sparsity()
    # the functions IPOPT calls
    Y, Jnz = kjac(Z, kap)
    J_Y = ca.mtimes(ca.MX(jac_block, ca.vec(Jnz)), S)
    J = g_w + ca.mtimes(g_Y, J_Y)
    outer = ca.Function(
        "outer",
        [w, vecY],
        [f_s, g_s, lap_s, smooth_s, ca.gradient(f_s, w), ca.gradient(f_s, vecY)],
    )
    f_v, g_v, lap_v, smooth_v, f_w, f_Y = outer(w, ca.vec(Y))
    Yv = kval(Z, kap)
    f_val, g_val, lap_val, smooth_val = outer(w, ca.vec(Yv))[:4]
    grad_v = ca.vertcat(f_w, ca.MX(n_p, 1)) + ca.mtimes(J_Y.T, f_Y)
    sigma = ca.MX.sym("lam_f")
    lam = ca.MX.sym("lam_g", g_s.numel())
    q = ca.vertcat(w, vecY)
    hess_f = ca.Function("hess_f", [w, vecY], [ca.hessian(f_s, q)[0]])(w, ca.vec(Y))
    T = ca.vertcat(ca.horzcat(ca.DM.eye(nw), ca.DM(nw, n_p)), J_Y)
    mu = sigma * f_Y + ca.mtimes(g_Y.T, lam)
    Hnz = khess(Z, kap, ca.reshape(mu, ny, n_pts))
    H_nodes = ca.mtimes(S.T, ca.mtimes(ca.MX(hess_block, ca.vec(Hnz)), S))
    H = sigma * ca.mtimes(T.T, ca.mtimes(hess_f, T)) + H_nodes
    functions = NlpFunctions(
        layout=layout, lbg=lbg, ubg=ubg,
        lap_of=ca.Function("lap_time", [w, P_par], [lap_val, smooth_val]),
        **_ipopt_functions(w, P_par, sigma, lam, f_v, grad_v, g_v, J, H, nw),
        # at a solution: d(objective)/dp = mu^T dY/dp, and what the lap's own gradient
        # needs (fullmodel.ocp.sensitivity)
        objective_p=ca.Function(
            "objective_p", [w, P_par, lam],
            [ca.substitute(ca.mtimes(J_Y[:, nw:].T, mu), sigma, 1.0)],
        ),
        sensitivity=ca.Function(
            "lap_sensitivity", [w, P_par, lam],
            [ca.substitute(H, sigma, 1.0), J, g_v, ca.mtimes(J_Y.T, lap_Y)],
        ),
    )
    return {"x": w, "p": P_par, "f": f_val, "g": g_val}, functions


def _ipopt_functions(w, P_par, sigma, lam, f_v, grad_v, g_v, J, H, nw) -> dict:
    """IPOPT's gradient, Jacobian and Hessian-of-the-Lagrangian callbacks (CasADi's names)."""
    return dict(
        grad_f=ca.Function(
            "nlp_grad_f", [w, P_par], [f_v, grad_v[:nw]], ["x", "p"], ["f", "grad_f_x"]
        ),
        jac_g=ca.Function("nlp_jac_g", [w, P_par], [g_v, J[:, :nw]], ["x", "p"], ["g", "jac_g_x"]),
        hess_lag=ca.Function(
            "nlp_hess_l",
            [w, P_par, sigma, lam],
            [ca.triu(H[:nw, :nw])],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        ),
    )

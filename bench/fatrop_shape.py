"""What Fatrop's Riccati recursion would cost at the stage sizes the lap-time problem needs.

Fatrop (in the CasADi wheel) wants explicit stage dynamics x_{k+1} = F_k(x_k, u_k) with the
next state entering only there (``../shared/OCP_NOTES.md``). chicane's transcriptions are
implicit (the defects use the node function at both ends of an interval, the generalised
accelerations are algebraic variables with the model's residual as a constraint) and the lap
is closed, so a Fatrop-shaped trapezoidal variant carries per stage, as states, the 25 states,
a copy of the next node's derivative (25), the previous controls and dt/ds for the rate
penalty (6 + 1) and a copy of node 0 for the periodic condition (25 + 6): 88; as controls the
6 controls, 14 accelerations and the 25 derivative values of the next node: 45; as path
constraints the node's ~34 (slip, loads, motors, brakes, residuals) and the 25 that tie the
derivative copy to the node function: 59. Hermite-Simpson adds the midpoint's states,
controls and accelerations (45 more controls) and its constraints (59 more).

Fatrop's linear algebra costs the same whatever the stage blocks' sparsity (the recursion works
on dense stage matrices), so a synthetic OCP of those sizes (a mildly nonlinear dynamics, a
quadratic cost, box-like path constraints) measures it: seconds per iteration of Fatrop
against IPOPT+MUMPS on the same problem, one core, with the figure to beat beside it: one
MUMPS factorisation of the real Catalunya problem (HS 20 m, 232 intervals) takes about 0.2 s.

Run: ``.venv/bin/python bench/fatrop_shape.py`` (a few minutes); writes
``bench/results/fatrop_shape.json``.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "fatrop_shape.json"
SHAPES = {  # (states, controls, path constraints) per stage
    "trapezoidal, Fatrop-shaped": (88, 45, 59),
    "hermite-simpson, Fatrop-shaped": (88, 90, 118),
}
N = 232  # Catalunya at 20 m


def ocp(nx: int, nu: int, ng: int, seed: int = 0):
    """A stage-wise NLP (x0, u0, x1, u1, ..., xN) with dynamics rows first in each stage:
    linear dynamics and path constraints, a convex cost with a non-quadratic term (so that
    the Hessian changes from iteration to iteration). Convex on purpose: on a mildly
    nonconvex variant (0.01 sin(x) in the dynamics) Fatrop reached IPOPT's optimum to 1e-9
    and then ran to its iteration limit with the dual infeasibility near 1e-3 (its
    regularisation), which says nothing about its linear algebra."""
    rng = np.random.default_rng(seed)
    A = np.eye(nx) + 0.05 * rng.standard_normal((nx, nx)) / np.sqrt(nx)
    B = 0.1 * rng.standard_normal((nx, nu)) / np.sqrt(nu)
    C = rng.standard_normal((ng, nx)) / np.sqrt(nx)
    D = rng.standard_normal((ng, nu)) / np.sqrt(nu)
    x0 = rng.standard_normal(nx)
    w, g, lbg, ubg, equality, f = [], [], [], [], [], 0
    xs = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    us = [ca.SX.sym(f"u{k}", nu) for k in range(N)]
    for k in range(N):
        w += [xs[k], us[k]]
        g.append(xs[k + 1] - (A @ xs[k] + B @ us[k]))
        lbg += [0.0] * nx
        ubg += [0.0] * nx
        equality += [True] * nx
        g.append(C @ xs[k] + D @ us[k])
        lbg += [-3.0] * ng
        ubg += [3.0] * ng
        equality += [False] * ng
        f += ca.sumsqr(xs[k]) + 0.1 * ca.sumsqr(us[k]) + 0.01 * ca.sum1(ca.exp(us[k]))
    w.append(xs[N])
    f += ca.sumsqr(xs[N])
    nlp = {"x": ca.vertcat(*w), "f": f, "g": ca.vertcat(*g)}
    n_w = nlp["x"].numel()
    lbx, ubx = np.full(n_w, -np.inf), np.full(n_w, np.inf)
    lbx[:nx] = ubx[:nx] = x0  # the start state, as bounds
    return nlp, np.array(lbg), np.array(ubg), equality, lbx, ubx


def solve(name: str, nlp, lbg, ubg, equality, lbx, ubx) -> dict:
    if name == "fatrop":
        opts = {"structure_detection": "auto", "equality": equality, "expand": True,
                "fatrop": {"print_level": 0, "tol": 1e-6, "max_iter": 60},
                "print_time": False}
    else:
        opts = {"ipopt.print_level": 0, "ipopt.tol": 1e-6, "ipopt.linear_solver": "mumps",
                "ipopt.sb": "yes", "print_time": False}
    t0 = time.perf_counter()
    solver = ca.nlpsol("s", name, nlp, opts)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sol = solver(x0=np.clip(0.0, lbx, ubx), lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx)
    seconds = time.perf_counter() - t0
    st = solver.stats()
    it = int(st.get("iter_count", st.get("iterations", -1)) or -1)
    kernels = sum(v for k, v in st.items() if k.startswith("t_wall_nlp"))
    return dict(build_s=round(build, 2), seconds=round(seconds, 3), iterations=it,
                per_iteration_s=round(seconds / max(it, 1), 4),
                kernels_s=round(kernels, 3), f=float(sol["f"]),
                status=str(st.get("return_status", st.get("success"))))


def main() -> int:
    global N
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stages", type=int, default=N, help="stages N (cost per iteration "
                        "of a Riccati recursion grows linearly in N)")
    N = parser.parse_args().stages
    rows = {}
    for shape, (nx, nu, ng) in SHAPES.items():
        problem = ocp(nx, nu, ng)
        rows[shape] = {s: solve(s, *problem) for s in ("fatrop", "ipopt")}
        print(shape, json.dumps(rows[shape]), flush=True)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(rows, indent=2))
    print(f"\n| stage shape (states, controls, path rows), N = {N} | Fatrop s/iteration (it) | "
          "IPOPT+MUMPS s/iteration (it) | same optimum |")
    print("|---|---|---|---|")
    for shape, r in rows.items():
        fa, ip = r["fatrop"], r["ipopt"]
        same = abs(fa["f"] - ip["f"]) <= 1e-5 * max(1.0, abs(ip["f"]))
        print(f"| {shape} {SHAPES[shape]} | {fa['per_iteration_s']:.3f} ({fa['iterations']}) | "
              f"{ip['per_iteration_s']:.3f} ({ip['iterations']}) | {same} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

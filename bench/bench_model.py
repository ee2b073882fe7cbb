"""Benchmark: the 14-DOF model Function, its Jacobian, and a 3 s step-steer simulation.

Rows: one evaluation of f(x, u, p) and of its Jacobian d f / d(x, u) at one state, through
CasADi's zero-copy buffer (what a solver pays) and through a plain Python call (what a script
pays); the step steer of ``fullmodel.simulate`` end to end (integrator set-up included) and its
real-time factor. Medians of repeated runs; the Python-call row is the baseline measured in the
same run.

Run: ``python bench/bench_model.py [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import casadi as ca
import numpy as np

import fullmodel as fm


def per_call_us(fn, n: int, repeat: int) -> float:
    fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(samples)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()

    t0 = time.perf_counter()
    model = fm.VehicleModel(fm.load_vehicle())
    build_s = time.perf_counter() - t0
    x = fm.static_equilibrium(model, speed=30.0).state
    u = np.array([0.1, 50.0, 50.0, 80.0, 80.0])
    p = model.p0

    xs, us = ca.SX.sym("x", len(x)), ca.SX.sym("u", len(u))
    jac = ca.Function("f_jacobian", [xs, us], [ca.jacobian(model.f(xs, us, p), ca.vertcat(xs, us))])

    def buffered(fun, args_, n_out_rows):
        buf, trig = fun.buffer()
        keep = [np.ascontiguousarray(a, dtype=float) for a in args_]
        outs = [np.empty(r) for r in n_out_rows]
        for i, a in enumerate(keep):
            buf.set_arg(i, memoryview(a))
        for i, o in enumerate(outs):
            buf.set_res(i, memoryview(o))
        return trig, (buf, keep, outs)

    f_trig, _keep_f = buffered(model.f, [x, u, p], [len(x)])
    j_trig, _keep_j = buffered(jac, [x, u], [jac.sparsity_out(0).nnz()])
    rows = [
        ("f(x, u, p), Python call", per_call_us(lambda: model.f(x, u, p), 2000, args.repeat)),
        ("f(x, u, p), buffer", per_call_us(f_trig, 5000, args.repeat)),
        ("Jacobian df/d(x,u), Python call", per_call_us(lambda: jac(x, u), 500, args.repeat)),
        ("Jacobian df/d(x,u), buffer", per_call_us(j_trig, 2000, args.repeat)),
    ]
    sims = []
    for _ in range(args.repeat + 1):
        t0 = time.perf_counter()
        fm.simulate(model, "step_steer", duration=3.0)
        sims.append(time.perf_counter() - t0)
    cold_s, sim_s = sims[0], statistics.median(sims[1:])
    base = rows[0][1]
    print(
        f"14-DOF model ({model.f.n_instructions()} instructions; built in {build_s:.2f} s), "
        f"median of {args.repeat}"
    )
    print(f"{'what':36s} {'time':>12s} {'x baseline':>11s}")
    for name, us_ in rows:
        print(f"{name:36s} {us_:9.1f} us {base / us_:11.2f}")
    print(
        f"{'3 s step steer, first call':36s} {cold_s * 1e3:9.1f} ms   "
        f"real-time factor {3.0 / cold_s:.0f}x"
    )
    print(
        f"{'3 s step steer, repeated':36s} {sim_s * 1e3:9.1f} ms   "
        f"real-time factor {3.0 / sim_s:.0f}x"
    )


if __name__ == "__main__":
    main()

"""Benchmark: minimum-lap-time solves (build, cold and warm solves, schemes, the paper's method).

Sections (run any subset; each prints rows as they finish):

``mesh``     default circuit: Hermite-Simpson at 20 and 10 m, trapezoidal at 10 and 5 m
``fine``     default circuit, Hermite-Simpson at 4 m
``catalunya`` the built-in Catalunya: cold solve, then warm from a design 2% away in gear ratio
``paper``    chicane-short: exact derivatives vs the paper's method (finite-difference Jacobian
             + L-BFGS Hessian) on the same problem; the exact row is the baseline
``circuits`` the four built-in real circuits, cold: status, lap, solve time and the steering's
             total variation against the racing line's kinematic steering
``speed``    Catalunya and Norisring at the default mesh, side by side in one run: CasADi's own
             derivatives of the mapped graph (the earlier path), node kernels in CasADi's
             virtual machine, compiled kernels with an empty cache (compile included) and with
             a warm cache, on one and on two threads, and a warm start after a 2% change of one
             design variable
``throughput`` 20 designs of a campaign's pattern on Norisring (10 scrambled-Sobol designs over
             the paper's powertrain box, then 10 local proposals around the best so far):
             rebuild + cold solve per design (the earlier path) against build once + compiled
             kernels + warm start from the nearest solved design; solves per hour per core and
             the solve-time distribution (median, 90th percentile, max)
``flags``    build and run time of the compiled kernels for several gcc flags
``models``   the same circuits with the paper's printed eq. 35 and ideal brakes, with the
             physical force points and ideal brakes, and without the control smoothing: the
             lap change each modelling choice makes (side by side, one run)

Run: ``python bench/bench_laptime.py mesh paper [--spacing 20]``. One core, one solve at a time;
machines are shared, so repeat and compare medians.
"""

from __future__ import annotations

import argparse
import time

import fullmodel as fm
from fullmodel.model import ModelOptions

CIRCUITS = ("norisring", "catalunya", "monza", "nuerburgring")


def row(label, problem, result, extra=""):
    print(
        f"{label:42s} nodes {result.n_nodes:5d}  build {problem.build_time_s:6.1f} s  "
        f"solve {result.solve_time_s:7.1f} s  iter {result.iterations:5d}  "
        f"lap {result.lap_time_s:9.3f} s  {result.status} {extra}",
        flush=True,
    )


def mesh(car, args):
    for scheme, spacing in (
        ("hermite-simpson", 20.0),
        ("hermite-simpson", 10.0),
        ("trapezoidal", 10.0),
        ("trapezoidal", 5.0),
    ):
        problem = fm.LapTimeProblem(
            car, "chicane-circuit", spacing=spacing, scheme=scheme, max_iter=2000
        )
        row(f"chicane-circuit {scheme} {spacing:g} m", problem, problem.solve())


def fine(car, args):
    problem = fm.LapTimeProblem(
        car, "chicane-circuit", spacing=4.0, max_iter=2000, max_wall_time=args.wall
    )
    row("chicane-circuit hermite-simpson 4 m", problem, problem.solve())


def catalunya(car, args):
    problem = fm.LapTimeProblem(
        car, "catalunya", spacing=args.spacing, design_variables=["gear_ratio"], max_iter=2000
    )
    cold = problem.solve()
    row(f"Catalunya cold, {args.spacing:g} m", problem, cold)
    warm = problem.solve({"gear_ratio": 7.86 * 1.02}, warm_start=cold)
    row(f"Catalunya warm (gear ratio +2%), {args.spacing:g} m", problem, warm)
    cold2 = problem.solve({"gear_ratio": 7.86 * 1.02})
    row(f"Catalunya cold (gear ratio +2%), {args.spacing:g} m", problem, cold2)


def paper(car, args):
    exact = fm.LapTimeProblem(car, "chicane-short", spacing=10.0)
    r0 = exact.solve()
    row("chicane-short exact Jacobian + Hessian", exact, r0)
    for hess, jac in (("limited-memory", "exact"), ("limited-memory", "finite-difference")):
        p = fm.LapTimeProblem(
            car,
            "chicane-short",
            spacing=10.0,
            hessian=hess,
            jacobian=jac,
            max_iter=5000,
            max_wall_time=args.wall,
        )
        r = p.solve()
        row(
            f"chicane-short {jac} Jacobian + {hess}",
            p,
            r,
            f"x{r.solve_time_s / r0.solve_time_s:.1f} time",
        )


def circuits(car, args, variants=(("default", {}),)):
    for name in CIRCUITS:
        for label, kw in variants:
            t0 = time.perf_counter()
            problem = fm.LapTimeProblem(
                car, name, spacing=args.spacing, max_iter=2000, max_wall_time=args.wall, **kw
            )
            r = problem.solve()
            tv = problem.steering_smoothness(r)
            row(
                f"{name} {args.spacing:g} m {label}",
                problem,
                r,
                f"steering TV {tv['ratio']:.2f}x kinematic "
                f"(total {time.perf_counter() - t0:.0f} s)",
            )


def models(car, args):
    circuits(
        car,
        args,
        variants=(
            ("paper eq35 + ideal brakes", dict(
                model_options=ModelOptions(reaction_torque="paper-eq35", brakes="ideal"),
                control_rate_weight=0.0)),
            ("physical forces + ideal brakes", dict(
                model_options=ModelOptions(brakes="ideal"), control_rate_weight=0.0)),
            ("physical, no smoothing", dict(control_rate_weight=0.0)),
            ("physical (default)", {}),
        ),
    )


def _timed_problem(car, track, args, **kw):
    t0 = time.perf_counter()
    problem = fm.LapTimeProblem(
        car, track, spacing=args.spacing, design_variables=["gear_ratio"], max_iter=2000,
        max_wall_time=args.wall, **kw,
    )
    return problem, time.perf_counter() - t0


def speed(car, args):
    import os
    import statistics
    import tempfile

    from fullmodel import kernels

    for track in ("catalunya", "norisring"):
        rows = {}
        for label, kw, fresh in (
            ("casadi AD (earlier path)", dict(derivatives="casadi"), False),
            ("kernels, virtual machine", dict(compile="off"), False),
            ("compiled, empty cache", dict(compile="on"), True),
            ("compiled, warm cache", dict(compile="on"), False),
            ("compiled, warm cache, 2 threads", dict(compile="on", threads=2), False),
        ):
            if fresh:
                # an empty cache for this row and the rows after it (remove it by hand)
                os.environ["CHICANE_CACHE_DIR"] = tempfile.mkdtemp(prefix="chicane-bench-cache-")
            times, built = [], []
            for _ in range(args.repeat if not fresh else 1):
                problem, build = _timed_problem(car, track, args, **kw)
                r = problem.solve()
                times.append(r.solve_time_s)
                built.append(build)
            rows[label] = statistics.median(times)
            print(
                f"{track:10s} {label:34s} build {statistics.median(built):6.1f} s  "
                f"solve {statistics.median(times):6.1f} s (median of {len(times)})  "
                f"iter {r.iterations:3d}  lap {r.lap_time_s:.9f} s  {r.status}  "
                f"x{rows['casadi AD (earlier path)'] / rows[label]:.2f} vs earlier path",
                flush=True,
            )
        g0 = r.design["gear_ratio"]
        warm = []
        for k in range(max(3, args.repeat)):
            w = problem.solve({"gear_ratio": g0 * (1.02 if k % 2 == 0 else 0.98)}, warm_start=r)
            warm.append(w.solve_time_s)
        print(
            f"{track:10s} {'warm start (2 threads), gear ratio +-2%':34s} solve "
            f"{statistics.median(warm):6.2f} s (median of {len(warm)})  iter {w.iterations}  "
            f"attempts {[(a['status'], a['iterations']) for a in w.attempts]}",
            flush=True,
        )
        entry = problem.ocp.node_kernels(problem.options.compile).compiled
        print(f"kernel cache entry: {entry} ({kernels.FLAGS})", flush=True)


def _campaign_designs(n_start=10, n_local=10, seed=0):
    """A campaign's pattern over the paper's powertrain box (eq. 67): a scrambled-Sobol start,
    then proposals around the best design so far (filled in as the replay runs)."""
    from scipy.stats import qmc

    box = dict(base_speed_rpm=(3000.0, 12000.0), cpsr=(1.5, 6.0), gear_ratio=(4.0, 12.0))
    u = qmc.Sobol(len(box), scramble=True, seed=seed).random(n_start)
    start = [
        {k: lo + (hi - lo) * float(x) for (k, (lo, hi)), x in zip(box.items(), row, strict=True)}
        for row in u
    ]
    return box, start, n_local


def throughput(car, args):
    import statistics

    import numpy as np

    box, start, n_local = _campaign_designs()
    names = list(box)
    rng = np.random.default_rng(1)

    def local(best):
        return {k: float(np.clip(best[k] + 0.05 * (box[k][1] - box[k][0]) * rng.standard_normal(),
                                 *box[k])) for k in names}

    def unit(d):
        return np.array([(d[k] - box[k][0]) / (box[k][1] - box[k][0]) for k in names])

    # build once + compiled kernels + warm start from the nearest solved design
    t0 = time.perf_counter()
    problem = fm.LapTimeProblem(car, args.track, spacing=args.spacing, design_variables=names,
                                max_iter=2000, max_wall_time=args.wall)
    designs, solved, times = list(start), [], []
    for i in range(len(start) + n_local):
        if i >= len(designs):
            best = min((r for r in solved if r.success), key=lambda r: r.lap_time_s)
            designs.append(local(best.design))
        d = designs[i]
        near = min((r for r in solved if r.success),
                   key=lambda r: np.linalg.norm(unit(r.design) - unit(d)), default=None)
        r = problem.solve(d, warm_start=near)
        solved.append(r)
        times.append(r.solve_time_s)
        runs = [(a["start"], a["distance"], a["status"][:14], a["iterations"])
                for a in r.attempts]
        print(f"  new  design {i:2d} solve {r.solve_time_s:6.1f} s  "
              f"iter {r.iterations:3d} lap {r.lap_time_s:.3f}  {runs}", flush=True)
    new_wall = time.perf_counter() - t0
    # the earlier path: rebuild + cold solve, CasADi's own derivatives, same designs
    n_old = min(args.baseline_designs, len(designs))
    t0 = time.perf_counter()
    old_times = []
    for d in designs[:n_old]:
        p = fm.LapTimeProblem(car, args.track, spacing=args.spacing, design_variables=names,
                              max_iter=2000, max_wall_time=args.wall, derivatives="casadi")
        r = p.solve(d)
        old_times.append(r.solve_time_s)
        print(f"  old  solve {r.solve_time_s:6.1f} s  iter {r.iterations:3d} lap "
              f"{r.lap_time_s:.3f}", flush=True)
    old_wall = time.perf_counter() - t0
    new_rate = 3600.0 * len(designs) / new_wall
    old_rate = 3600.0 * n_old / old_wall
    q = np.percentile(times, [50, 90, 100])
    print(f"{args.track}: build once + cache + warm start: {len(designs)} designs in "
          f"{new_wall:.0f} s = {new_rate:.0f} solves/h/core; solve time median {q[0]:.1f} s, "
          f"p90 {q[1]:.1f} s, max {q[2]:.1f} s (max/median {q[2] / q[0]:.2f})", flush=True)
    print(f"{args.track}: rebuild + cold (earlier path): {n_old} designs in {old_wall:.0f} s = "
          f"{old_rate:.0f} solves/h/core (median solve {statistics.median(old_times):.1f} s); "
          f"ratio {new_rate / old_rate:.2f}x", flush=True)


def flags(car, args):
    import tempfile

    from fullmodel.kernels import NodeKernels, load_or_build

    problem = fm.LapTimeProblem(car, "catalunya", spacing=args.spacing,
                                design_variables=["gear_ratio"], compile="off")
    k = NodeKernels(problem.node)
    for fl in (("-O0",), ("-O1",), ("-O2",), ("-O3", "-march=native")):
        t0 = time.perf_counter()
        fns, _ = load_or_build(k, flags=fl, root=tempfile.mkdtemp(prefix="chicane-flags-"))
        build = time.perf_counter() - t0
        z, kap, mu = k.test_point()
        hm = fns["hess"].map(464)
        import numpy as np

        args_ = [np.tile(np.asarray(a).reshape(-1, 1), (1, 464)) for a in (z, kap, mu)]
        t0 = time.perf_counter()
        for _ in range(10):
            hm(*args_)
        print(f"flags {' '.join(fl):22s} build {build:5.1f} s  Hessian kernel at 464 points "
              f"{(time.perf_counter() - t0) / 10 * 1e3:6.1f} ms", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "sections",
        nargs="*",
        default=["paper"],
        choices=["mesh", "fine", "catalunya", "paper", "circuits", "models", "speed",
                 "throughput", "flags"],
    )
    ap.add_argument("--repeat", type=int, default=3, help="solves per row (median)")
    ap.add_argument("--track", default="norisring", help="throughput: the circuit")
    ap.add_argument("--baseline-designs", type=int, default=6,
                    help="throughput: designs solved on the earlier path")
    ap.add_argument("--spacing", type=float, default=20.0)
    ap.add_argument("--wall", type=float, default=1800.0, help="wall-time limit per solve [s]")
    args = ap.parse_args()
    car = fm.load_vehicle()
    for section in args.sections:
        globals()[section](car, args)


if __name__ == "__main__":
    main()

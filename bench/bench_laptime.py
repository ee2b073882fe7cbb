"""Benchmark: minimum-lap-time solves (build, cold and warm solves, schemes, the paper's method).

Sections (run any subset; each prints rows as they finish):

``mesh``     default circuit: Hermite-Simpson at 20 and 10 m, trapezoidal at 10 and 5 m
``fine``     default circuit, Hermite-Simpson at 4 m
``catalunya`` the built-in Catalunya: cold solve, then warm from a design 2% away in gear ratio
``paper``    chicane-short: exact derivatives vs the paper's method (finite-difference Jacobian
             + L-BFGS Hessian) on the same problem; the exact row is the baseline
``circuits`` the four built-in real circuits, cold: status, lap, solve time and the steering's
             total variation against the racing line's kinematic steering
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "sections",
        nargs="*",
        default=["paper"],
        choices=["mesh", "fine", "catalunya", "paper", "circuits", "models"],
    )
    ap.add_argument("--spacing", type=float, default=20.0)
    ap.add_argument("--wall", type=float, default=1800.0, help="wall-time limit per solve [s]")
    args = ap.parse_args()
    car = fm.load_vehicle()
    for section in args.sections:
        globals()[section](car, args)


if __name__ == "__main__":
    main()

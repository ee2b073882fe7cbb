"""The linear algebra of a solve: IPOPT with MUMPS (its fill-reducing orderings) and with
SPRAL, side by side on Catalunya and Norisring (Hermite-Simpson 20 m, one core).

Per route and circuit, in one process with the routes alternating (so that a noisy machine
slows them alike): the cold solve from the QSS guess and the warm start after a 2% change of
the gear ratio, ``--repeats`` times each (medians), with the iterations, the lap, the gradient's
agreement with the default route, and where the time goes (the node kernels' evaluations, from
CasADi's own timers, against the rest: IPOPT's linear algebra and bookkeeping); then
``--designs`` Sobol designs over the whole catalogue box (bench/robustness.py's), cold, for
iterations and failures.

SPRAL needs ``OMP_CANCELLATION=TRUE`` and ``OMP_PROC_BIND=TRUE`` before the process starts:
this script sets them and re-executes itself when they are missing. Results go to
``bench/results/linear_algebra/<circuit>.json`` (skipped when present).
Run: ``.venv/bin/python bench/linear_algebra.py --circuits catalunya`` (about 25 minutes on one
core per circuit; SPRAL's solves are the long ones).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "linear_algebra"
ENV = {"OMP_CANCELLATION": "TRUE", "OMP_PROC_BIND": "TRUE", "OMP_NUM_THREADS": "1"}
if any(os.environ.get(k) != v for k, v in ENV.items()):
    os.environ.update(ENV)
    os.execv(sys.executable, [sys.executable, *sys.argv])
sys.path.insert(0, str(ROOT))

import fullmodel as fm  # noqa: E402

ROUTES = {
    "mumps (auto ordering)": {},
    "mumps AMD": {"mumps_pivot_order": 0},
    "mumps METIS": {"mumps_pivot_order": 5},
    "spral": {"linear_solver": "spral", "spral_use_gpu": "no"},
}
DESIGN = ("gear_ratio",)


def kernel_seconds(problem, warm: bool) -> float:
    """Seconds in the NLP's function evaluations of the last run of that start kind."""
    for key, (solver, _) in problem.solvers._solvers.items():
        if bool(key[1]) == warm and key[0] == ():
            return sum(v for k, v in solver.stats().items() if k.startswith("t_wall_nlp"))
    return float("nan")


def timed(problem, **kw):
    t0 = time.perf_counter()
    r = problem.solve(**kw)
    return r, time.perf_counter() - t0


def measure(circuit: str, repeats: int, n_designs: int) -> dict:
    car = fm.load_vehicle()
    problems = {name: fm.LapTimeProblem(car, circuit, spacing=20.0, design_variables=DESIGN,
                                        ipopt_options=opts) for name, opts in ROUTES.items()}
    rows = {name: dict(cold_s=[], warm_s=[], cold_kernels_s=[], warm_kernels_s=[])
            for name in ROUTES}
    for problem in problems.values():  # one untimed solve each (first-call costs)
        problem.solve()
    for _ in range(repeats):
        for name, problem in problems.items():
            row = rows[name]
            cold, t = timed(problem)
            row["cold_s"].append(t)
            row["cold_kernels_s"].append(kernel_seconds(problem, False))
            moved = {"gear_ratio": cold.design["gear_ratio"] * 1.02}
            warm, t = timed(problem, design=moved, warm_start=cold)
            row["warm_s"].append(t)
            row["warm_kernels_s"].append(kernel_seconds(problem, True))
            row.update(cold_lap=cold.lap_time_s, cold_iterations=cold.iterations,
                       cold_status=cold.status, warm_lap=warm.lap_time_s,
                       warm_iterations=warm.iterations, warm_status=warm.status,
                       gradient=warm.gradient["gear_ratio"])
            print(circuit, name, round(row["cold_s"][-1], 2), round(row["warm_s"][-1], 2),
                  flush=True)
    if n_designs:
        sys.path.insert(0, str(ROOT / "bench"))
        from robustness import designs, variables

        names = variables(car)
        sobol, _ = designs(names, n_designs)
        for name in ROUTES:
            problem = fm.LapTimeProblem(car, circuit, spacing=20.0, design_variables=names,
                                        ipopt_options=ROUTES[name])
            runs = []
            for d in sobol:
                r, t = timed(problem, design=d, time_limit_s=200.0)
                runs.append(dict(success=r.success, iterations=r.iterations, seconds=t,
                                 lap=r.lap_time_s))
            rows[name]["designs"] = runs
            print(circuit, name, "designs", [(x["success"], x["iterations"]) for x in runs],
                  flush=True)
    return rows


def table(circuit: str, rows: dict) -> str:
    ref = rows["mumps (auto ordering)"]
    out = [f"{circuit}, Hermite-Simpson 20 m, one core (medians)", "",
           "| route | cold s (kernels) | cold it | warm s (kernels) | warm it | lap diff | "
           "gradient diff | Sobol designs solved, median it |", "|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        med = statistics.median
        designs = r.get("designs", [])
        ok = [d for d in designs if d["success"]]
        des = (f"{len(ok)}/{len(designs)}, {med([d['iterations'] for d in ok]):.0f}"
               if ok else "-")
        out.append(
            f"| {name} | {med(r['cold_s']):.2f} ({med(r['cold_kernels_s']):.2f}) | "
            f"{r['cold_iterations']} | {med(r['warm_s']):.2f} ({med(r['warm_kernels_s']):.2f}) | "
            f"{r['warm_iterations']} | {r['cold_lap'] - ref['cold_lap']:+.1e} | "
            f"{r['gradient'] - ref['gradient']:+.1e} | {des} |")
    return "\n".join(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--circuits", nargs="+", default=["catalunya", "norisring"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--designs", type=int, default=3)
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    for circuit in args.circuits:
        target = OUT / f"{circuit}.json"
        if not target.is_file():
            target.write_text(json.dumps(measure(circuit, args.repeats, args.designs), indent=2))
        print(table(circuit, json.loads(target.read_text())), "\n", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

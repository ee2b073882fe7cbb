"""Energy-limited laps of the paper's car: dT/dE against central differences, the cost of the
energy state, and a warm-started sweep of budgets.

Three parts, each run in its own folder under ``bench/results/energy/`` (skipped when done):

* ``slope``: on each circuit the free lap, then the lap at ``FRACTION`` of the free lap's
  energy and at +-2% of that budget, all cold from the QSS guess; dT/dE of the middle solve
  (the lap's sensitivity to the bound, and the bound's multiplier) against the central
  difference of the outer two;
* ``cost``: cold solves of the free and the energy-limited problem, alternated, ``REPEATS``
  times each (medians and their ratio: the same run, the same machine load);
* ``sweep``: ``SWEEP`` budgets from 98% down to 80% of the free lap's energy on one design,
  each warm-started from the one before, against one cold solve.

The peer's energy-limited lap (limebeer-2014-f1 on Catalunya, 24 MJ) is step E1 of
``bench/peer_fastest_lap.py``; the free laps unchanged by the energy code are
``bench/electric_unchanged.py``.

Run: ``.venv/bin/python bench/energy.py [--only slope cost sweep] [--tracks norisring ...]``;
about 25 minutes on one core for the defaults. Prints a table of what is done.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import fullmodel as fm  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "energy"
SPACING = 20.0  # HS 20 m: the campaigns' default mesh
FRACTION = 0.85  # an energy-limited lap a Formula E driver would know: 15% saved
REPEATS = 3
SWEEP = 10


def _summary(result) -> dict:
    return dict(
        lap=result.lap_time_s,
        status=result.status,
        iterations=result.iterations,
        seconds=result.solve_time_s,
        energy=result.energy,
        attempts=list(result.attempts),
    )


def _cached(folder: Path, make):
    done = folder / "summary.json"
    if done.is_file():
        return json.loads(done.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    out = make()
    done.write_text(json.dumps(out, indent=2, default=str))
    return out


def free_lap(track: str) -> dict:
    def make():
        return _summary(fm.LapTimeProblem(fm.load_vehicle(), track, spacing=SPACING).solve())

    return _cached(OUT / track / "free", make)


def slope(track: str) -> dict:
    free = free_lap(track)

    def make():
        budget = FRACTION * free["energy"]["energy_per_lap_mj"]
        problem = fm.LapTimeProblem(
            fm.load_vehicle(), track, spacing=SPACING, energy_per_lap_mj=budget
        )
        runs = {k: _summary(problem.solve(energy_per_lap_mj=budget * (1 + f)))
                for k, f in (("mid", 0.0), ("hi", 0.02), ("lo", -0.02))}
        fd = (runs["hi"]["lap"] - runs["lo"]["lap"]) / (0.04 * budget)
        mid = runs["mid"]["energy"]
        return dict(
            budget_mj=budget,
            runs=runs,
            central_difference=fd,
            slope=mid["dlap_denergy_s_per_mj"],
            multiplier=mid["dobjective_denergy_s_per_mj"],
            error=(mid["dlap_denergy_s_per_mj"] - fd) / abs(fd),
        )

    return _cached(OUT / track / "slope", make)


def cost(track: str) -> dict:
    free = free_lap(track)

    def make():
        car = fm.load_vehicle()
        budget = FRACTION * free["energy"]["energy_per_lap_mj"]
        plain = fm.LapTimeProblem(car, track, spacing=SPACING)
        bounded = fm.LapTimeProblem(car, track, spacing=SPACING, energy_per_lap_mj=budget)
        times = {"free": [], "limited": []}
        iters = {"free": [], "limited": []}
        for _ in range(REPEATS):
            for name, problem in (("free", plain), ("limited", bounded)):
                t0 = time.perf_counter()
                r = problem.solve()
                times[name].append(time.perf_counter() - t0)
                iters[name].append(r.iterations)
        med = {k: statistics.median(v) for k, v in times.items()}
        return dict(
            budget_mj=budget, seconds=times, iterations=iters, median=med,
            ratio=med["limited"] / med["free"],
        )

    return _cached(OUT / track / "cost", make)


def sweep(track: str) -> dict:
    free = free_lap(track)

    def make():
        e_free = free["energy"]["energy_per_lap_mj"]
        budgets = [e_free * (0.98 - 0.02 * k) for k in range(SWEEP)]
        problem = fm.LapTimeProblem(
            fm.load_vehicle(), track, spacing=SPACING, energy_per_lap_mj=budgets[0]
        )
        t0 = time.perf_counter()
        cold = problem.solve(energy_per_lap_mj=budgets[0])
        cold_s = time.perf_counter() - t0
        rows, previous = [], cold
        t1 = time.perf_counter()
        for b in budgets[1:]:
            r = problem.solve(energy_per_lap_mj=b, warm_start=previous)
            rows.append(dict(budget_mj=b, **_summary(r)))
            previous = r if r.success else previous
        warm_s = time.perf_counter() - t1
        total = cold_s + warm_s
        return dict(
            budgets_mj=budgets, cold=_summary(cold), cold_seconds=cold_s, rows=rows,
            sweep_seconds=total, ratio=total / cold_s,
            front=[(cold.energy_per_lap_mj, cold.lap_time_s)]
            + [(r["energy"]["energy_per_lap_mj"], r["lap"]) for r in rows],
        )

    return _cached(OUT / track / "sweep", make)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=["slope", "cost", "sweep"])
    parser.add_argument("--tracks", nargs="*", default=["norisring", "catalunya"])
    parser.add_argument("--sweep-track", default="norisring")
    args = parser.parse_args()
    for track in args.tracks:
        if "slope" in args.only:
            r = slope(track)
            print(f"{track}: budget {r['budget_mj']:.3f} MJ, lap {r['runs']['mid']['lap']:.3f} s; "
                  f"dT/dE {r['slope']:.4f} s/MJ (multiplier {r['multiplier']:.4f}), central "
                  f"difference +-2% {r['central_difference']:.4f}: {100 * r['error']:+.2f}%",
                  flush=True)
        if "cost" in args.only:
            r = cost(track)
            print(f"{track}: cold free {r['median']['free']:.1f} s "
                  f"(iterations {r['iterations']['free']}), energy-limited "
                  f"{r['median']['limited']:.1f} s ({r['iterations']['limited']}): ratio "
                  f"{r['ratio']:.2f}", flush=True)
    if "sweep" in args.only:
        r = sweep(args.sweep_track)
        print(f"{args.sweep_track}: sweep of {SWEEP} budgets {r['sweep_seconds']:.1f} s = "
              f"{r['ratio']:.2f} x one cold solve ({r['cold_seconds']:.1f} s); iterations "
              f"{[x['iterations'] for x in r['rows']]}")
        for e, lap in r["front"]:
            print(f"   {e:8.3f} MJ  {lap:8.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

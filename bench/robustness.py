"""Does every design in the catalogue box solve, and in bounded time?

Sobol designs over every numeric catalogue variable of the paper's car at once (18: the
per-axle motor variables, rear power, mass centre, springs, dampers, anti-roll bars, unsprung
masses, wheel inertia, brake balance), both mountings, on two built-in real circuits
(Hermite-Simpson, 20 m, one thread, one problem per circuit and mounting with all 18 as NLP
parameters, as a campaign worker builds it). Each design is solved

* ``cold``: from the QSS guess (the problem's own start ladder behind it: fullmodel.watch);
* ``warm``: from the nearest design solved cold before it (unit-box distance; primal-dual
  when within the warm-start radius, else the ladder's cold start, then that neighbour's
  trajectory), as a campaign's evaluator does.

Per circuit and kind: success rate, iterations and seconds (median, p90, max), the slowest
solve against the median, the watch's stops, and every failure with its design. A time limit
of ``--time-limit`` seconds bounds each solve (all its attempts).

Each solve is in its own folder under ``bench/results/robustness/<label>/<circuit>/<mounting>/`` (a
JSON summary, the cold solve's result and its primal-dual vector for the warm starts), skipped
when done; ``--designs N`` per circuit and mounting (default 16: 128 solves, about 40 minutes
on one core for Norisring and Catalunya); run one process per circuit (``--circuits``) to use
both cores. ``--table`` prints the table of what is done.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import fullmodel as fm  # noqa: E402
from fullmodel.vehicle import CATALOGUE  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "robustness"
CIRCUITS = ("norisring", "catalunya")
MOUNTINGS = ("on-board", "in-wheel")
UNIFORM = ("base_speed_rpm", "cpsr", "gear_ratio")  # the per-axle forms are used instead
SEED = 20261221


def variables(car) -> list[str]:
    return [
        n
        for n, v in CATALOGUE.items()
        if v.applies_to(car) and isinstance(v.low, float) and n not in UNIFORM
    ]


def designs(names: list[str], n: int) -> tuple[list[dict], np.ndarray]:
    from scipy.stats import qmc

    unit = qmc.Sobol(len(names), scramble=True, seed=SEED).random(n)
    out = []
    for u in unit:
        d = {}
        for name, x in zip(names, u, strict=True):
            v = CATALOGUE[name]
            if getattr(v, "scale", "linear") == "log":
                d[name] = float(v.low * (v.high / v.low) ** x)
            else:
                d[name] = float(v.low + (v.high - v.low) * x)
        out.append(d)
    return out, unit


def _summary(r, seconds: float) -> dict:
    return dict(
        success=bool(r.success),
        status=r.status,
        lap=float(r.lap_time_s),
        iterations=int(r.iterations),
        seconds=round(seconds, 3),
        attempts=[dict(a) for a in r.attempts],
    )


def run(circuit: str, mounting: str, n: int, time_limit: float, out: Path,
        n_warm: int | None = None) -> list[dict]:
    car = fm.apply_design(fm.load_vehicle(), {"mounting": mounting})
    names = variables(car)
    points, unit = designs(names, n)
    problem = None
    rows = []
    solved: list[tuple[np.ndarray, Path]] = []  # (unit design, stem of its cold result)
    row_ok = False
    for i, design in enumerate(points):
        folder = out / circuit / mounting / f"{i:03d}"
        folder.mkdir(parents=True, exist_ok=True)
        for kind in ("cold", "warm") if n_warm is None or i < n_warm else ("cold",):
            done = folder / f"{kind}.json"
            if done.is_file():
                row = json.loads(done.read_text())
            else:
                if problem is None:
                    problem = fm.LapTimeProblem(
                        car, circuit, design_variables=names, spacing=20.0, threads=1,
                        max_wall_time=time_limit,
                    )
                    # the cap of the stall watch needs the problem's typical cold count:
                    # seed it with the cold solves already done (a resumed run)
                    problem._cold_iterations.extend(
                        r["iterations"] for r in rows if r["kind"] == "cold" and r["success"]
                        and len(r["attempts"]) == 1
                    )
                warm = None
                if kind == "warm":
                    before = solved[:-1] if row_ok else solved
                    if not before:
                        continue  # the first design has no neighbour
                    dist = [float(np.linalg.norm(unit[i] - u)) for u, _ in before]
                    j = int(np.argmin(dist))
                    warm = fm.LapTimeResult.load(before[j][1])
                    raw = np.load(before[j][1].with_suffix(".npz"))
                    warm.raw = {k: raw[k] for k in raw.files}
                t0 = time.perf_counter()
                r = problem.solve(design, warm_start=warm, time_limit_s=time_limit)
                row = _summary(r, time.perf_counter() - t0)
                row.update(kind=kind, index=i, design=design, circuit=circuit, mounting=mounting,
                           neighbour_distance=None if warm is None else min(dist))
                if kind == "cold" and r.success:
                    r.save(folder / "cold_result")
                    np.savez(folder / "cold_result.npz", **r.raw)
                done.write_text(json.dumps(row, indent=1))
                print(f"{circuit} {mounting} {i:3d} {kind}: {r.status} {r.iterations} it "
                      f"{row['seconds']:.1f} s", flush=True)
            rows.append(row)
            if kind == "cold":
                row_ok = row["success"]  # the design itself is not its own neighbour
                if row_ok:
                    solved.append((unit[i], folder / "cold_result"))
    return rows


def _stats(values) -> str:
    v = sorted(values)
    if not v:
        return "-"
    p90 = v[min(len(v) - 1, int(np.ceil(0.9 * len(v))) - 1)]
    return f"{statistics.median(v):.3g} / {p90:.3g} / {v[-1]:.3g}"


def table(rows: list[dict]) -> str:
    lines = [
        "| circuit | kind | solves | solved | iterations med / p90 / max | seconds med / p90 / "
        "max | slowest / median | watch stops | starts |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    fails = []
    for circuit in CIRCUITS:
        for kind in ("cold", "warm"):
            rs = [r for r in rows if r["circuit"] == circuit and r["kind"] == kind]
            if not rs:
                continue
            ok = [r for r in rs if r["success"]]
            secs = [r["seconds"] for r in rs]
            stops = sum(1 for r in rs for a in r["attempts"] if a.get("stopped"))
            starts: dict[str, int] = {}
            for r in rs:
                first = r["attempts"][0]["start"] if r["attempts"] else "?"
                starts[first] = starts.get(first, 0) + 1
            lines.append(
                f"| {circuit} | {kind} | {len(rs)} | {len(ok)} ({100 * len(ok) / len(rs):.1f}%) "
                f"| {_stats([r['iterations'] for r in rs])} | {_stats(secs)} "
                f"| {max(secs) / statistics.median(secs):.2f} | {stops} "
                f"| {', '.join(f'{k} {v}' for k, v in sorted(starts.items()))} |"
            )
            fails += [r for r in rs if not r["success"]]
    for r in fails:
        lines.append(
            f"\nFAILED {r['circuit']} {r['mounting']} #{r['index']} {r['kind']}: {r['status']} "
            f"after {r['iterations']} it, {r['seconds']:.0f} s; attempts "
            + "; ".join(f"{a['start']} {a['status']} {a['iterations']} it"
                        + (f" [{a['stopped']}]" if a.get("stopped") else "")
                        for a in r["attempts"])
            + "\n  design " + json.dumps({k: round(v, 5) for k, v in r["design"].items()})
        )
    return "\n".join(lines)


def side_by_side(rows: list[dict], circuit: str, repeats: int = 2) -> str:
    """The slowest cold solve against the median one of ``circuit``, re-solved alternately
    in one process (a shared machine's load then slows both alike): the ratio of their
    median times, next to their iteration ratio."""
    cold = sorted((r for r in rows if r["circuit"] == circuit and r["kind"] == "cold"
                   and r["success"]), key=lambda r: r["seconds"])
    if len(cold) < 3:
        return f"{circuit}: too few solves"
    slow, mid = cold[-1], cold[len(cold) // 2]
    times: dict[str, list[float]] = {"slowest": [], "median": []}
    its = {}
    problems = {}
    for _ in range(repeats):
        for key, r in (("slowest", slow), ("median", mid)):
            car = fm.apply_design(fm.load_vehicle(), {"mounting": r["mounting"]})
            if r["mounting"] not in problems:
                problems[r["mounting"]] = fm.LapTimeProblem(
                    car, circuit, design_variables=variables(car), spacing=20.0, threads=1)
            t0 = time.perf_counter()
            out = problems[r["mounting"]].solve(r["design"])
            times[key].append(time.perf_counter() - t0)
            its[key] = out.iterations
    t_slow, t_mid = statistics.median(times["slowest"]), statistics.median(times["median"])
    return (f"{circuit}: slowest ({slow['mounting']} #{slow['index']}, {its['slowest']} it) "
            f"{t_slow:.1f} s against the median ({mid['mounting']} #{mid['index']}, "
            f"{its['median']} it) {t_mid:.1f} s side by side: {t_slow / t_mid:.2f}x "
            f"({its['slowest'] / its['median']:.2f}x in iterations)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--circuits", nargs="*", default=list(CIRCUITS))
    parser.add_argument("--mountings", nargs="*", default=list(MOUNTINGS))
    parser.add_argument("--designs", type=int, default=16)
    parser.add_argument("--time-limit", type=float, default=400.0)
    parser.add_argument("--warm-designs", type=int, default=None,
                        help="warm-start only the first N designs per mounting (default all)")
    parser.add_argument("--label", default="this", help="results folder of this code version")
    parser.add_argument("--table", action="store_true", help="print what is done; solve none")
    parser.add_argument("--side-by-side", action="store_true",
                        help="re-solve each circuit's slowest and median cold design alternately")
    args = parser.parse_args()
    out = OUT / args.label
    rows = []
    if args.table:
        for path in sorted(out.glob("*/*/*/*.json")):
            if path.stem in ("cold", "warm"):
                rows.append(json.loads(path.read_text()))
    else:
        for circuit in args.circuits:
            for mounting in args.mountings:
                rows += run(circuit, mounting, args.designs, args.time_limit, out,
                            args.warm_designs)
    print(table(rows))
    if args.side_by_side:
        for circuit in args.circuits:
            print(side_by_side(rows, circuit), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

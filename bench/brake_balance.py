"""Brake balance: the lap as a function of the friction brakes' front share, on real circuits.

For each circuit (built-in, the four TUMFTM files): full 14-DOF solves (Hermite-Simpson,
default 20 m mesh) at brake_balance = 0.45, 0.50, ..., 0.75 (the catalogue's range), each
warm-started from its neighbour; the best balance (a parabola through the best point and its
neighbours) and its gain over the preset's 0.58; and at one balance the lap-time gradient from
the parameter multipliers against central differences of two solves (+-0.01).

Run: ``.venv/bin/python bench/brake_balance.py [norisring catalunya monza nuerburgring]``
(about 10 minutes per circuit on one core). Prints a table and writes
``bench/results/brake_balance.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fullmodel import LapTimeProblem, load_vehicle  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "brake_balance.json"
BALANCES = np.round(np.arange(0.45, 0.7501, 0.05), 2)


def sweep(track: str, spacing: float, check_at: float, step: float) -> dict:
    car = load_vehicle()
    problem = LapTimeProblem(car, track, design_variables=["brake_balance"], spacing=spacing)
    rows, previous = [], None
    for b in BALANCES:
        t0 = time.perf_counter()
        r = problem.solve({"brake_balance": float(b)}, warm_start=previous)
        rows.append(
            dict(
                balance=float(b),
                lap=r.lap_time_s,
                gradient=r.gradient.get("brake_balance"),
                status=r.status,
                iterations=r.iterations,
                seconds=time.perf_counter() - t0,
            )
        )
        print(f"  {track} b_f = {b:.2f}: {r.lap_time_s:.4f} s ({r.status}, {r.iterations} it)",
              flush=True)
        if r.success:
            previous = r
    ok = [row for row in rows if row["status"] == "Solve_Succeeded"]
    laps = np.array([row["lap"] for row in ok])
    bal = np.array([row["balance"] for row in ok])
    k = int(np.argmin(laps))
    interior = 0 < k < len(ok) - 1
    best = float(bal[k])
    if interior:  # vertex of the parabola through the best point and its neighbours
        a, b1, _ = np.polyfit(bal[k - 1 : k + 2], laps[k - 1 : k + 2], 2)
        best = float(-b1 / (2 * a))
    centre = problem.solve({"brake_balance": check_at}, warm_start=previous)
    hi = problem.solve({"brake_balance": check_at + step}, warm_start=centre)
    lo = problem.solve({"brake_balance": check_at - step}, warm_start=centre)
    fd = (hi.lap_time_s - lo.lap_time_s) / (2 * step)
    preset = problem.solve({"brake_balance": car.brakes.balance}, warm_start=centre)
    return dict(
        track=track,
        rows=rows,
        interior_best=interior,
        best_balance=best,
        best_lap=float(laps[k]),
        preset_balance=car.brakes.balance,
        preset_lap=preset.lap_time_s,
        gain_over_preset=preset.lap_time_s - float(laps[k]),
        gradient_check=dict(
            at=check_at,
            multipliers=centre.gradient["brake_balance"],
            central_difference=fd,
            relative_error=abs(centre.gradient["brake_balance"] - fd) / max(abs(fd), 1e-12),
            statuses=[centre.status, hi.status, lo.status],
        ),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tracks", nargs="*", default=["norisring", "catalunya", "monza",
                                                      "nuerburgring"])
    parser.add_argument("--spacing", type=float, default=20.0)
    parser.add_argument("--check-at", type=float, default=0.50)
    parser.add_argument("--step", type=float, default=0.01)
    args = parser.parse_args()
    results = json.loads(OUT.read_text()) if OUT.exists() else {}
    for track in args.tracks:
        results[track] = sweep(track, args.spacing, args.check_at, args.step)
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(json.dumps(results, indent=2))
    print("\n| circuit | laps at b_f = " + " / ".join(f"{b:.2f}" for b in BALANCES)
          + " | best b_f | gain over 0.58 | gradient: multipliers / central diff. |")
    print("|---|---|---|---|---|")
    for track in args.tracks:
        r = results[track]
        laps = " / ".join(f"{row['lap']:.3f}" for row in r["rows"])
        g = r["gradient_check"]
        print(f"| {track} | {laps} | {r['best_balance']:.3f}"
              f"{'' if r['interior_best'] else ' (edge)'} | {r['gain_over_preset']:.3f} s | "
              f"{g['multipliers']:.4f} / {g['central_difference']:.4f} s "
              f"({100 * g['relative_error']:.2f}%) |")


if __name__ == "__main__":
    main()

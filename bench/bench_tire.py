"""Benchmark: evaluations per second of the full combined-slip Magic Formula.

All five outputs (Fx, Fy, Mx, My, Mz; the model also returns Fx0, Fy0, Kxk, Kya, mux, muy) of
the MF 6.1 sample file, in batches of 1e5 random points of the box Fz 0.5-1.5 FNOMIN,
|kappa|, |alpha| <= 0.3, camber 0 or 0.05 rad, vx 20 m/s, on one core (one thread).
Rows: CasADi's virtual machine and the JIT-compiled Function, each without and with the 5x5
Jacobian; the "baseline" column is the ratio to the VM row without Jacobian measured in the
same run. Times are medians of several repetitions (machines are shared and noisy).

Run: ``python bench/bench_tire.py [--repeat 9] [--tir PATH]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from fullmodel.tire import MagicFormula  # noqa: E402

DEFAULT_TIR = (
    Path(__file__).resolve().parents[1].parent
    / "shared"
    / "tires"
    / "MagicFormula61_Parameters.tir"
)


def median_rate(call, n: int, repeat: int) -> float:
    call()  # warm-up: builds the mapped Function
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return n / statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tir", default=str(DEFAULT_TIR))
    ap.add_argument("--batch", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args()
    if not Path(args.tir).is_file():
        raise SystemExit(f"bench_tire: {args.tir} not found (needs ../shared/tires)")

    rng = np.random.default_rng(1)
    n = args.batch
    rows = []
    for label, jit in (("CasADi VM", False), ("CasADi JIT (gcc -O2)", True)):
        t0 = time.perf_counter()
        tire = MagicFormula.from_tir(args.tir, jit=jit)
        build = time.perf_counter() - t0
        pts = dict(
            fz=rng.uniform(0.5, 1.5, n) * tire.fnomin,
            slip_ratio=rng.uniform(-0.3, 0.3, n),
            slip_angle=rng.uniform(-0.3, 0.3, n),
            camber=rng.choice([0.0, 0.05], n),
            vx=np.full(n, 20.0),
        )
        rows.append(
            (label, "no", median_rate(lambda t=tire, p=pts: t.evaluate(**p), n, args.repeat), build)
        )
        rows.append(
            (
                label,
                "yes",
                median_rate(lambda t=tire, p=pts: t.evaluate_with_jacobian(**p), n, args.repeat),
                build,
            )
        )
    base = rows[0][2]
    print(
        f"MF {tire.version} combined slip, {Path(args.tir).name}, "
        f"batch {n}, median of {args.repeat}"
    )
    print(
        f"{'evaluator':22s} {'Jacobian':>8s} {'evals/s':>12s} {'x baseline':>11s} {'build s':>8s}"
    )
    for label, jac, rate, build in rows:
        print(f"{label:22s} {jac:>8s} {rate:12.3e} {rate / base:11.2f} {build:8.2f}")


if __name__ == "__main__":
    main()

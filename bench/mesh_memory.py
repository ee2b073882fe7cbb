"""The memory and time of a lap-time problem against its number of mesh intervals.

Measures the constants of :mod:`fullmodel.ocp.sizing`: for each spacing, a fresh process builds
the paper's car on a built-in track (Hermite-Simpson by default), solves it once from the cold
start, and reports its peak resident memory (``VmHWM``: ``ru_maxrss`` survives exec and can
report the parent's) and the solve's wall time. Then a
least-squares line of peak memory and of solve time against the intervals, beside the
constants the guard uses. Each spacing is its own JSON under
``bench/results/mesh_memory/<track>-<scheme>/`` and is skipped when present.

Run: ``.venv/bin/python bench/mesh_memory.py [--track chicane-short] [--spacings 10 5 2.5
1.25]`` (about two minutes on one core).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "bench" / "results" / "mesh_memory"

PROBE = """
import json, sys, time
import fullmodel as fm
track, spacing, scheme = sys.argv[1], float(sys.argv[2]), sys.argv[3]
p = fm.LapTimeProblem(fm.load_vehicle("yu2018-f3-electric"), track, spacing=spacing,
                      scheme=scheme, threads=1, size_check=False)
t0 = time.perf_counter()
r = p.solve({})
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0]
print(json.dumps(dict(intervals=p.n_intervals, solve_s=time.perf_counter() - t0,
                      status=r.status, peak_mb=int(hwm.split()[1]) / 1024)))
"""


def measure(track: str, spacing: float, scheme: str) -> dict:
    path = OUT / f"{track}-{scheme}" / f"{spacing:g}.json"
    if not path.is_file():
        out = subprocess.run([sys.executable, "-c", PROBE, track, str(spacing), scheme],
                             capture_output=True, text=True, check=True, cwd=ROOT).stdout
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(out.strip().splitlines()[-1])
    return json.loads(path.read_text())


def main() -> int:
    from fullmodel.ocp import sizing

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--track", default="chicane-short")
    parser.add_argument("--scheme", default="hermite-simpson")
    parser.add_argument("--spacings", nargs="+", type=float, default=[10.0, 5.0, 2.5, 1.25])
    args = parser.parse_args()
    rows = [measure(args.track, s, args.scheme) for s in args.spacings]
    n = np.array([r["intervals"] for r in rows], float)
    mem = np.array([r["peak_mb"] for r in rows])
    sec = np.array([r["solve_s"] for r in rows])
    print("| spacing [m] | intervals | peak memory [MB] | estimate [MB] | cold solve [s] "
          "| status |")
    print("|---|---|---|---|---|---|")
    for s, r in zip(args.spacings, rows, strict=True):
        est = sizing.estimate(r["intervals"])
        print(f"| {s:g} | {r['intervals']} | {r['peak_mb']:.0f} | {est.memory_mb:.0f} "
              f"| {r['solve_s']:.1f} | {r['status']} |")
    slope, base = np.polyfit(n, mem, 1)
    per = float(np.sum(sec * n) / np.sum(n * n))  # a line through 0: time per interval
    print(f"\npeak memory = {base:.0f} MB + {slope:.3f} MB x intervals (guard: "
          f"{sizing.BASE_MB:.0f} + {sizing.MB_PER_INTERVAL}); cold solve {per:.3f} s per "
          f"interval (guard: {sizing.SOLVE_S_PER_INTERVAL})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

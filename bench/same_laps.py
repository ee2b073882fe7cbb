"""Two versions of the code give the same laps and gradients: the default route on the four
built-in circuits, with design variables, cold and warm; on Norisring also the trapezoidal
scheme, a refinement with a freed variable and an energy-limited lap.

For a restructuring that must not change a number. Each version runs in its own process per
circuit (``--tree``: a checkout, default this one; ``--rev``: a git revision checked out into a
temporary worktree) and writes ``bench/results/same_laps/<label>/<circuit>.json`` (skipped when
present, so a run can be resumed). ``--compare A B`` prints the largest differences and PASS
when every lap and objective agrees to 1e-9 s and every gradient to 1e-9 s per unit.

Run: ``.venv/bin/python bench/same_laps.py --rev c5c61b5``, then
``.venv/bin/python bench/same_laps.py --label this`` and ``--compare c5c61b5 this``
(about 5 minutes per version on one core).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "same_laps"
CIRCUITS = ("norisring", "catalunya", "monza", "nuerburgring")
DESIGN = ("gear_ratio", "cog_to_front_axle", "antiroll_scale_front", "spring_stiffness_rear")

CHILD = r"""
import json, sys
import fullmodel as fm
circuit, design = sys.argv[1], tuple(sys.argv[2].split(","))
car = fm.load_vehicle()

def row(r):
    return dict(lap=r.lap_time_s, objective=r.objective, gradient=r.gradient,
                iterations=r.iterations, status=r.status,
                energy=r.energy.get("energy_per_lap_mj"),
                slope=r.energy.get("dlap_denergy_s_per_mj"))

problem = fm.LapTimeProblem(car, circuit, spacing=20.0, design_variables=design)
cold = problem.solve()
base = dict(cold.design)
moved = dict(base, gear_ratio=base["gear_ratio"] * 1.02)
out = dict(cold=row(cold), warm=row(problem.solve(moved, warm_start=cold)))
if circuit == "norisring":
    trap = fm.LapTimeProblem(car, circuit, spacing=20.0, scheme="trapezoidal",
                             design_variables=design)
    out["trapezoidal"] = row(trap.solve())
    out["refine"] = row(problem.refine(free=("gear_ratio",), warm_start=cold))
    limited = fm.LapTimeProblem(car, circuit, spacing=20.0, design_variables=design,
                                energy_per_lap_mj=0.9 * cold.energy_per_lap_mj)
    out["energy_limited"] = row(limited.solve())
print(json.dumps(out))
"""


def run(code_root: Path, circuit: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code_root), OMP_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, "-c", CHILD, circuit, ",".join(DESIGN)],
        env=env, cwd=code_root, capture_output=True, text=True,
    )
    if out.returncode:
        raise SystemExit(f"{circuit} in {code_root}: {out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(tree: Path, label: str) -> None:
    folder = OUT / label
    folder.mkdir(parents=True, exist_ok=True)
    for circuit in CIRCUITS:
        target = folder / f"{circuit}.json"
        if target.is_file():
            continue
        target.write_text(json.dumps(run(tree, circuit), indent=2))
        print(label, circuit, "done", flush=True)


def compare(a: str, b: str) -> int:
    worst_lap = worst_grad = 0.0
    print(f"| circuit | case | lap {a} | lap {b} | difference | worst gradient difference |"
          " iterations |")
    print("|---|---|---|---|---|---|---|")
    for circuit in CIRCUITS:
        ra = json.loads((OUT / a / f"{circuit}.json").read_text())
        rb = json.loads((OUT / b / f"{circuit}.json").read_text())
        for case, x in ra.items():
            y = rb[case]
            d = max(abs(x["lap"] - y["lap"]), abs(x["objective"] - y["objective"]))
            if x["slope"] is not None and y["slope"] is not None:
                d = max(d, abs(x["slope"] - y["slope"]))
            g = max((abs(x["gradient"][k] - y["gradient"][k]) for k in x["gradient"]), default=0)
            worst_lap, worst_grad = max(worst_lap, d), max(worst_grad, g)
            print(f"| {circuit} | {case} | {x['lap']:.9f} | {y['lap']:.9f} | {d:.1e} | {g:.1e} |"
                  f" {x['iterations']} / {y['iterations']} |")
    ok = worst_lap <= 1e-9 and worst_grad <= 1e-9
    print(f"\nworst lap/objective difference {worst_lap:.1e} s, worst gradient {worst_grad:.1e}")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", help="a git revision, measured in a temporary worktree")
    parser.add_argument("--label", help="where this checkout's figures go (with no --rev)")
    parser.add_argument("--compare", nargs=2, metavar=("A", "B"))
    args = parser.parse_args()
    if args.compare:
        return compare(*args.compare)
    if args.rev:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                             capture_output=True, text=True, check=True).stdout.strip()
        with tempfile.TemporaryDirectory(prefix="chicane-rev-") as tmp:
            tree = Path(tmp) / "tree"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev],
                           check=True, capture_output=True)
            try:
                measure(tree, rev)
            finally:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(tree)], capture_output=True)
        return 0
    measure(ROOT, args.label or "this")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

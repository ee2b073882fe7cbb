"""The paper's electric car is unchanged by a change of the code: laps and solve time, side by
side with an earlier commit, in one run.

For the code of this checkout and of ``--baseline`` (a git revision, checked out into a
temporary worktree): the preset car's lap on the four built-in real circuits (Hermite-Simpson,
20 m, cold solves) and the Catalunya cold solve time, the median of ``--repeats`` solves per
code, alternating between the two (one process per solve; a first solve in each process
builds and compiles and is not timed). The laps must agree to 1e-6 s and the
Catalunya solve must not be more than 10% slower.

Run: ``.venv/bin/python bench/electric_unchanged.py --baseline 3a0fcb4`` (about 15 minutes on
one core). Writes ``bench/results/electric_unchanged/<baseline>.json`` (skipped when present).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "electric_unchanged"
CIRCUITS = ("norisring", "catalunya", "monza", "nuerburgring")

CHILD = r"""
import json, sys, time
import fullmodel as fm
circuit, repeats = sys.argv[1], int(sys.argv[2])
problem = fm.LapTimeProblem(fm.load_vehicle(), circuit, spacing=20.0)
first = problem.solve()
times, r = [], first
for _ in range(repeats):
    t0 = time.perf_counter()
    r = problem.solve()
    times.append(time.perf_counter() - t0)
print(json.dumps(dict(lap=first.lap_time_s, again=r.lap_time_s, status=first.status,
                      iterations=first.iterations, seconds=times)))
"""


def run(code_root: Path, circuit: str, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code_root), OMP_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, "-c", CHILD, circuit, str(repeats)],
        env=env,
        cwd=code_root,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="git revision to compare with")
    parser.add_argument("--repeats", type=int, default=3, help="timed Catalunya solves per code")
    args = parser.parse_args()
    rev = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", args.baseline],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    result_file = OUT / f"{rev}.json"
    if result_file.is_file():
        rows = json.loads(result_file.read_text())
    else:
        with tempfile.TemporaryDirectory(prefix="chicane-baseline-") as tmp:
            base = Path(tmp) / "tree"
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), rev],
                check=True,
                capture_output=True,
            )
            try:
                rows = {}
                for circuit in CIRCUITS:
                    rows[circuit] = {
                        "baseline": run(base, circuit, 0),
                        "this": run(ROOT, circuit, 0),
                    }
                    print(circuit, json.dumps(rows[circuit]), flush=True)
                # timing: baseline, this, baseline, this, ... (one process each)
                for key in ("baseline", "this"):
                    rows["catalunya"][key]["seconds"] = []
                for _ in range(args.repeats):
                    for key, tree in (("baseline", base), ("this", ROOT)):
                        rows["catalunya"][key]["seconds"] += run(tree, "catalunya", 1)["seconds"]
                        print("catalunya", key, rows["catalunya"][key]["seconds"], flush=True)
            finally:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                    capture_output=True,
                )
        OUT.mkdir(parents=True, exist_ok=True)
        result_file.write_text(json.dumps(rows, indent=2))
    ok = True
    print(f"\nthe preset electric car, Hermite-Simpson 20 m, cold solves; baseline {rev}")
    print("| circuit | lap (baseline) | lap (this) | difference | iterations |")
    print("|---|---|---|---|---|")
    for circuit, r in rows.items():
        d = r["this"]["lap"] - r["baseline"]["lap"]
        ok &= abs(d) <= 1e-6
        print(
            f"| {circuit} | {r['baseline']['lap']:.6f} s | {r['this']['lap']:.6f} s | "
            f"{d:+.1e} s | {r['baseline']['iterations']} / {r['this']['iterations']} |"
        )
    cat = rows["catalunya"]
    t_base = statistics.median(cat["baseline"]["seconds"])
    t_this = statistics.median(cat["this"]["seconds"])
    ratio = t_this / t_base
    ok &= ratio <= 1.10
    print(
        f"\nCatalunya cold solve, median of {len(cat['this']['seconds'])}: baseline "
        f"{t_base:.1f} s, this {t_this:.1f} s, ratio {ratio:.3f} (at most 1.10)"
    )
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

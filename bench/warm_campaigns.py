"""Warm starts in live campaigns: how many are abandoned, and what they cost.

Real campaigns through the campaign code path (``campaigns.run_campaign``: one worker, the
default surrogate sampler with 8 start-up designs, gradients on, Hermite-Simpson 20 m, the
paper's car on-board, ``time_limit_s`` 400, no refinement), a 4-variable set-up and powertrain
problem (front and rear anti-roll bars, mass centre, rear power: the variables of the campaign
designs that once failed), ``--solves`` per campaign, ``--seeds`` sampler seeds, on two
built-in circuits. Every IPOPT run of every trial is read back from the stored solves
(``trial_attempts``): per circuit, the warm starts (primal-dual), how many were abandoned (the
run failed or was stopped and another start followed), the share of all solver time spent in
abandoned runs, and the distances of the successful and abandoned ones.

Each campaign is its own folder under ``bench/results/warm_campaigns/<label>/<circuit>-<seed>``
(skipped when its budget is spent, resumed otherwise); ``--label`` names the code version.
Run: ``.venv/bin/python bench/warm_campaigns.py --circuits norisring`` and, on the other core,
``--circuits catalunya`` (about 25 minutes each for 3 seeds x 22 solves); ``--table`` prints.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "bench" / "results" / "warm_campaigns"

SPEC = """name = "warm-{circuit}-{seed}"
workers = 1

[vehicle]
preset = "yu2018-f3-electric"
fixed = {{ mounting = "on-board" }}

[track]
name = "{circuit}"

[design]
antiroll_scale_front = [0.0, 10.0]
antiroll_scale_rear = [0.0, 10.0]
cog_to_front_axle = [1.1, 1.9]
power_rear_kw = [40.0, 140.0]

[budget]
solves = {solves}

[evaluator]
spacing = 20.0
time_limit_s = 400

[sampler]
name = "surrogate"
seed = {seed}
n_startup = 8

[refine]
top = 0
"""


def run(label: str, circuit: str, seed: int, solves: int) -> Path:
    from campaigns.campaign import run_campaign

    folder = OUT / label / f"{circuit}-{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    spec = folder / "spec.toml"
    spec.write_text(SPEC.format(circuit=circuit, seed=seed, solves=solves))
    if not (folder / "done").is_file():
        run_campaign(spec, root=folder / "campaign", workers=1, progress=False, refine=False)
        (folder / "done").write_text("")
    return folder


def runs_of(folder: Path) -> list[list[dict]]:
    """Every trial's IPOPT runs, from the stored solves."""
    out = []
    for js in sorted((folder / "campaign").rglob("*.json")):
        try:
            meta = json.loads(js.read_text())
        except (OSError, ValueError):
            continue
        extra = meta.get("extra", meta)
        if isinstance(extra, dict) and "trial_attempts" in extra:
            out.append(extra["trial_attempts"])
    return out


def summary(trials: list[list[dict]]) -> dict:
    warm = [a for t in trials for a in t if a.get("warm")]
    ok = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
    abandoned = [a for a in warm if a["status"] not in ok]
    total = sum(a["seconds"] for t in trials for a in t)
    lost = sum(a["seconds"] for a in abandoned)
    def med(v):
        return round(statistics.median(v), 3) if v else float("nan")

    return dict(
        trials=len(trials), runs=sum(len(t) for t in trials), warm=len(warm),
        abandoned=len(abandoned),
        abandoned_share=len(abandoned) / len(warm) if warm else 0.0,
        time_share=lost / total if total else 0.0, solver_s=round(total, 1),
        distance_ok=med([a["distance"] for a in warm if a["status"] in ok]),
        distance_abandoned=med([a["distance"] for a in abandoned]),
        warm_iterations=med([a["iterations"] for a in warm if a["status"] in ok]),
        cold_iterations=med([a["iterations"] for t in trials for a in t
                             if not a.get("warm") and a["status"] in ok]),
    )


def table(label: str) -> str:
    lines = [f"warm starts in live campaigns ({label})", "",
             "| circuit | trials | warm starts | abandoned | solver time in abandoned runs |"
             " distance ok / abandoned | warm / cold iterations (median) |",
             "|---|---|---|---|---|---|---|"]
    base = OUT / label
    circuits = sorted({p.name.rsplit("-", 1)[0] for p in base.iterdir() if p.is_dir()})
    for circuit in circuits:
        trials = [t for f in sorted(base.glob(f"{circuit}-*")) for t in runs_of(f)]
        s = summary(trials)
        lines.append(
            f"| {circuit} | {s['trials']} | {s['warm']} | {s['abandoned']} "
            f"({100 * s['abandoned_share']:.0f}%) | {100 * s['time_share']:.1f}% of "
            f"{s['solver_s']:.0f} s | {s['distance_ok']} / {s['distance_abandoned']} | "
            f"{s['warm_iterations']} / {s['cold_iterations']} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--circuits", nargs="+", default=["norisring", "catalunya"])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--solves", type=int, default=22)
    parser.add_argument("--label", default="this")
    parser.add_argument("--table", action="store_true")
    args = parser.parse_args()
    if not args.table:
        for circuit in args.circuits:
            for seed in range(args.seeds):
                run(args.label, circuit, seed, args.solves)
                print(circuit, seed, "done", flush=True)
    print(table(args.label))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

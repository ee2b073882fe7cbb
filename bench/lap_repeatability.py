"""How repeatable is one design's lap time? The noise floor under the lap benchmark's targets.

``bench/sampler_laps.py`` counts solves to the best lap any run found + 0.05 / 0.01 / 0.005 s
(1e-4 of a 48 s lap is 0.0048 s). A solve is a local NLP solve from a start (the nearest
stored solve, primal-dual, or the QSS guess), stopped at IPOPT's tolerance, and the reported
lap excludes the control-rate penalty, so the same design solved from another start need not
give the same lap to the last millisecond. This benchmark measures that spread where it
matters, at the best designs of finished campaigns: for each of the ``--top`` best designs of
each campaign folder given, the campaign's own stored lap, then the design solved again from
the QSS guess (cold) and warm from each of the ``--starts`` stored solves nearest to it in the
unit box (itself excluded), on the campaign's own problem (mesh, scheme, tolerance).

Output: one JSON per (campaign, design) under ``bench/results/lap_repeatability/<label>/``,
skipped when present (resumable); ``--table`` prints per design the laps and their spread
(max - min), and the median spread over designs. About 6 solves of 1-5 s per design.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "bench" / "results" / "lap_repeatability"


def _laps_of(folder) -> list[dict]:
    """The campaign's successful stored solves (metadata), fastest first."""
    metas = [m for m in folder.solve_index() if m.get("success") and not m.get("free")]
    return sorted(metas, key=lambda m: m["lap_time_s"])


def measure(campaign: Path, rank: int, starts: int) -> dict:
    """Re-solve the ``rank``-th best design of ``campaign`` cold and from ``starts`` others."""
    from campaigns.evaluator import LapTimeEvaluator
    from campaigns.folder import CampaignFolder
    from campaigns.spec import load_spec

    folder = CampaignFolder.open(campaign)
    spec = load_spec(campaign / "spec.toml")
    ev = LapTimeEvaluator(spec, folder)
    metas = _laps_of(folder)
    target = metas[rank]
    design = {k: float(v) for k, v in target["design"].items()}
    u = ev._unit(design)
    others = sorted((float(np.linalg.norm(ev._unit(m["design"]) - u)), m["stem"])
                    for m in metas if m["stem"] != target["stem"])[:starts]
    problem = ev.problem_for({})
    runs = []
    for distance, stem in [(None, None)] + others:
        warm = None if stem is None else folder.load_solve(stem)
        t0 = time.perf_counter()
        res = problem.solve(design, warm_start=warm, time_limit_s=spec.time_limit_s)
        runs.append(dict(start="cold" if stem is None else Path(stem).name,
                         success=bool(res.success), status=res.status,
                         lap_time_s=float(res.lap_time_s), objective=float(res.objective),
                         iterations=int(res.iterations), seconds=time.perf_counter() - t0,
                         distance=distance))
    return dict(campaign=str(campaign.relative_to(ROOT)), rank=rank, design=design,
                stored_lap_s=float(target["lap_time_s"]),
                stored_warm_started=bool(target.get("warm_started")), runs=runs)


def table(label: str) -> str:
    rows, spreads = [], []
    for f in sorted((OUT / label).glob("*.json")):
        d = json.loads(f.read_text())
        laps = [d["stored_lap_s"]] + [r["lap_time_s"] for r in d["runs"] if r["success"]]
        spread = max(laps) - min(laps)
        spreads.append(spread)
        cold = next(r["lap_time_s"] for r in d["runs"] if r["start"] == "cold")
        rows.append(f"| {f.stem} | {d['stored_lap_s']:.4f} | {cold:.4f} | "
                    + " ".join(f"{r['lap_time_s']:.4f}" for r in d["runs"][1:])
                    + f" | {1e3 * spread:.2f} |")
    head = ("| design | stored lap | cold | warm from the nearest others | spread (ms) |\n"
            "|---|---|---|---|---|")
    tail = (f"\nmedian spread {1e3 * float(np.median(spreads)):.2f} ms, max "
            f"{1e3 * float(np.max(spreads)):.2f} ms over {len(spreads)} designs"
            if spreads else "\n(nothing measured yet)")
    return "\n".join([head] + rows) + tail


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("campaigns", nargs="*", type=Path,
                        help="finished campaign folders (a sampler_laps run's campaign/)")
    parser.add_argument("--top", type=int, default=2)
    parser.add_argument("--starts", type=int, default=5)
    parser.add_argument("--label", default="this")
    parser.add_argument("--table", action="store_true")
    args = parser.parse_args()
    if not args.table:
        (OUT / args.label).mkdir(parents=True, exist_ok=True)
        for campaign in args.campaigns:
            campaign = campaign.resolve()
            if not (campaign / "spec.toml").is_file():
                raise SystemExit(f"campaign folder {str(campaign)!r} has no spec.toml: expected "
                                 "a finished campaign folder")
            for rank in range(args.top):
                out = OUT / args.label / f"{campaign.parent.name}-{rank}.json"
                if out.exists():
                    continue
                out.write_text(json.dumps(measure(campaign, rank, args.starts), indent=1))
                print(out.name, "done", flush=True)
    print(table(args.label))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Campaign benchmarks on real 14-DOF solves (chicane-short, Hermite-Simpson, 20 m mesh).

``--part samplers``: the powertrain-plus-mass-centre case (n_b, beta, i_g, l_f; on-board), one
campaign per sampler (surrogate, gp, tpe) and seed, one worker each, the same solve budget.
Reported: solves needed to come within 0.05 s of the best lap time any run found (median over
seeds). Goal (issue 6): the surrogate sampler needs at most half of GPSampler's.

``--part throughput``: one worker solving the same Sobol designs (a) with the NLP built once
and each solve warm-started from the nearest stored solution, (b) rebuilding the problem and
starting cold for every solve. Reported: median seconds per solve and solves per hour; goal 3x.

``--part fidelities``: the 8-variable case of the paper's eq. 68 (front and rear motor pairs, rear
power, l_f) on a real circuit (``--track``, default Norisring, 20 m mesh), one campaign per seed
with the full fidelity only and with ``fidelities = ["qss", "full"]`` (``--fidelity-runs``
chooses, ``coarse`` for ``["coarse", "full"]``), one worker each, the same budget. Reported
(``--part report``): full solves to the best lap any run found + 0.01 s, the cost of getting
there (full solves plus the cheap seconds in median full solves of the full-fidelity
campaign, and all solver seconds), and how well the cheap lap predicted the full one.
Goal (issue 13): the multi-fidelity campaign reaches the same best with at most 60% of the
full-fidelity campaign's full solves, counting the cheap ones at their measured cost.

Results go to ``bench/results/campaign``; ``--part report`` prints the tables.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from specs import POWERTRAIN, campaign_spec  # noqa: E402 - the one spec builder

OUT = Path(__file__).resolve().parent / "results" / "campaign"
DESIGN = {**POWERTRAIN, "cog_to_front_axle": [1.1, 1.9]}


def _spec(name: str, budget: int, sampler: str, seed: int) -> str:
    return campaign_spec(name, solves=budget, design=DESIGN, sampler=sampler, seed=seed,
                         n_startup=8, refine_top=0, evaluator={"time_limit_s": 300})


EQ68 = {"cpsr_front": [1.5, 6.0], "base_speed_rpm_front": [3000, 12000],
        "gear_ratio_front": [4.0, 12.0], "cpsr_rear": [1.5, 6.0],
        "base_speed_rpm_rear": [3000, 12000], "gear_ratio_rear": [4.0, 12.0],
        "power_rear_kw": [40.0, 140.0], "cog_to_front_axle": [1.1, 1.9]}


def run_fidelities(args) -> None:
    from campaigns.campaign import run_campaign

    out = OUT / f"fidelities-{args.track}"
    out.mkdir(parents=True, exist_ok=True)
    configs = {"full": ["full"], "qss": ["qss", "full"], "coarse": ["coarse", "full"]}
    for seed in range(args.seed0, args.seed0 + args.seeds):
        for label in args.fidelity_runs:
            fid = configs[label]
            name = f"{label}-{seed}"
            if (out / name / "campaign.json").exists():
                continue
            spec = out / f"{name}.toml"
            spec.write_text(campaign_spec(
                name, solves=args.budget, design=EQ68, sampler="surrogate", seed=seed,
                n_startup=10, refine_top=0, track=args.track, fidelities=fid,
                evaluator={"time_limit_s": 600}))
            t = time.time()
            run_campaign(spec, root=out / name, workers=1, progress=False, refine=False)
            print(f"{name}: {time.time() - t:.0f} s", flush=True)


def report_fidelities() -> None:
    """Per campaign: full solves to the best lap any run found + 0.01 s and their cost. The
    cost counts the cheap seconds spent up to that solve in median full solves of the
    full-fidelity campaigns (``full-*``, pooled: a full solve near the optimum, warm-started,
    is several times cheaper than one at a random design, so a campaign's own median would
    price the cheap solves by its luck), and, as a second measure, all solver seconds (full
    solves and cheap ones) up to it."""
    import optuna

    from campaigns.fidelity import fidelity_summary
    from campaigns.folder import CampaignFolder

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    for out in sorted(OUT.glob("fidelities-*")):
        runs = {}
        for root in sorted(out.glob("*-*/campaign.json")):
            folder = CampaignFolder.open(root.parent)
            study = optuna.load_study(study_name=folder.spec.name, storage=folder.storage())
            done = [t for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
                    if t.state.name in ("COMPLETE", "FAIL")]
            if not done:  # a campaign still starting has no result yet
                continue
            vals = [t.value if t.state.name == "COMPLETE" and all(
                v <= 0 for v in t.constraints.values()) else math.inf for t in done]
            recs = [t.system_attrs.get("chicane:fidelity") or {} for t in done]
            runs[folder.spec.name] = {
                "best": np.minimum.accumulate(vals), "summary": fidelity_summary(study),
                "full_s": np.array([float(t.user_attrs.get("solve_time_s", 0.0)) for t in done]),
                "cheap_s": np.cumsum([float(r.get("seconds", 0.0)) for r in recs]),
                "cheap_n": np.cumsum([int(r.get("evals", 0)) for r in recs])}
        if not runs:
            continue
        best = min(float(r["best"].min()) for r in runs.values())
        pooled = [r["full_s"] for n, r in runs.items() if n.startswith("full-")]
        med = float(np.median(np.concatenate(pooled))) if pooled else math.nan
        print(f"\n{out.name}: best lap any run found {best:.4f} s; median full solve of the "
              f"full-fidelity campaigns {med:.1f} s")
        print("| run | full solves to best + 0.01 s | cheap solves to it | cost [full solves] "
              "| solver seconds to it | best after all | cheap vs full: R2, Kendall tau |")
        print("|---|---|---|---|---|---|---|")
        for name, r in runs.items():
            hit = np.nonzero(r["best"] <= best + 0.01)[0]
            pr = (r["summary"] or {}).get("prediction") or {}
            fit = (f"{pr['r2']:.3f}, {pr['kendall_tau']:.2f}"
                   if pr.get("r2") is not None and pr.get("kendall_tau") is not None else "")
            if len(hit):
                i = int(hit[0])
                cells = [str(i + 1), str(int(r["cheap_n"][i])),
                         f"{i + 1 + r['cheap_s'][i] / med:.1f}",
                         f"{r['full_s'][:i + 1].sum() + r['cheap_s'][i]:.0f}"]
            else:
                cells = [f">{len(r['best'])}", "", "", ""]
            print(f"| {name} | " + " | ".join(cells) + f" | {float(r['best'][-1]):.4f} | {fit} |")


def run_samplers(args) -> None:
    from campaigns.campaign import run_campaign

    OUT.mkdir(parents=True, exist_ok=True)
    for seed in range(args.seeds):
        for sampler in args.samplers:
            name = f"{sampler}-{seed}"
            spec = OUT / f"{name}.toml"
            spec.write_text(_spec(name, args.budget, sampler, seed))
            t = time.time()
            run_campaign(spec, root=OUT / name, workers=1, progress=False, refine=False)
            print(f"{name}: {time.time() - t:.0f} s", flush=True)


def _curves():
    import optuna

    from campaigns.folder import CampaignFolder

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    curves = {}
    for root in sorted(OUT.glob("*-*/campaign.json")):
        if root.parent.name.startswith("throughput"):
            continue
        folder = CampaignFolder.open(root.parent)
        study = optuna.load_study(study_name=folder.spec.name, storage=folder.storage())
        vals = []
        for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
            ok = t.state.name == "COMPLETE" and all(v <= 0 for v in t.constraints.values())
            if t.state.name in ("COMPLETE", "FAIL") and not t.user_attrs.get("reaped"):
                vals.append(t.value if ok else math.inf)
        curves[folder.spec.name] = np.minimum.accumulate(vals) if vals else np.array([])
    return curves


def report(args) -> None:
    curves = _curves()
    if curves:
        best = min(float(c.min()) for c in curves.values() if len(c))
        print(f"best lap time any run found: {best:.4f} s")
        for tol in (0.05, 0.01, 0.005):
            print(f"\ntarget: best + {tol} s")
            print("| sampler | seeds | solves to target (per seed) | median | best after all |")
            print("|---|---|---|---|---|")
            by = {}
            for name, c in curves.items():
                sampler = name.rsplit("-", 1)[0]
                hit = np.nonzero(c <= best + tol)[0]
                by.setdefault(sampler, []).append((int(hit[0]) + 1 if len(hit) else math.inf,
                                                   float(c[-1]), len(c)))
            for sampler, rows in sorted(by.items()):
                n = [r[0] for r in rows]
                fmt = ", ".join(">" + str(r[2]) if math.isinf(r[0]) else str(r[0])
                                for r in rows)
                med = statistics.median(n)
                print(f"| {sampler} | {len(rows)} | {fmt} | "
                      f"{'>budget' if math.isinf(med) else med} | "
                      f"{statistics.median(r[1] for r in rows):.4f} |")
    for tp in sorted(OUT.glob("throughput-*.json")):
        d = json.loads(tp.read_text())
        print(f"throughput, {d['n']} designs ({d['designs']}): build-once + warm start "
              f"{d['warm_median_s']:.1f} s"
              f" per solve ({3600 / d['warm_median_s']:.0f}/h), rebuild + cold start "
              f"{d['cold_median_s']:.1f} s ({3600 / d['cold_median_s']:.0f}/h): "
              f"{d['cold_median_s'] / d['warm_median_s']:.1f}x")


def throughput(args) -> None:
    import torch
    from scipy.stats import qmc

    from campaigns.evaluator import LapTimeEvaluator
    from campaigns.folder import CampaignFolder
    from campaigns.spec import load_spec

    torch.set_num_threads(1)
    OUT.mkdir(parents=True, exist_ok=True)
    spec_path = OUT / f"throughput-{args.replay or 'sobol'}.toml"
    spec_path.write_text(_spec(spec_path.stem, args.n, "random", 0))
    spec = load_spec(spec_path)
    root = OUT / f"throughput-{args.replay or 'sobol'}"
    if root.exists():
        import shutil

        shutil.rmtree(root)
    folder = CampaignFolder.create_or_open(spec, root)
    names = [d.name for d in spec.numeric]
    if args.replay:
        # the designs a real campaign asked for, in its order: what one worker sees
        import optuna

        src = CampaignFolder.open(OUT / args.replay)
        trials = optuna.load_study(study_name=src.spec.name, storage=src.storage()).trials
        designs = [{n: t.params[n] for n in names} for t in trials[: args.n + 1]]
    else:
        lo = np.array([d.low for d in spec.numeric])
        hi = np.array([d.high for d in spec.numeric])
        X = lo + qmc.Sobol(len(names), seed=0).random(args.n + 1) * (hi - lo)
        designs = [dict(zip(names, x, strict=True)) for x in X]
    warm_ev = LapTimeEvaluator(spec, folder)
    cold_ev = LapTimeEvaluator(spec, None, warm_start=False, reuse_problem=False)
    warm_ev.solve(designs[0], stem=folder.solve_stem(0))  # the first solve of a worker is cold
    warm, cold = [], []
    for i, d in enumerate(designs[1:], start=1):  # side by side, alternating
        t = time.perf_counter()
        warm_ev.solve(d, stem=folder.solve_stem(i))
        warm.append(time.perf_counter() - t)
        t = time.perf_counter()
        cold_ev.solve(d)
        cold.append(time.perf_counter() - t)
        print(f"design {i}: warm {warm[-1]:.1f} s, rebuild+cold {cold[-1]:.1f} s", flush=True)
    res = {"n": args.n, "designs": args.replay or "sobol", "warm_s": warm, "cold_s": cold,
           "warm_median_s": statistics.median(warm),
           "cold_median_s": statistics.median(cold), "build_s": cold_ev.build_times}
    (OUT / f"throughput-{args.replay or 'sobol'}.json").write_text(json.dumps(res, indent=2))
    report(args)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=["samplers", "throughput", "fidelities", "report"],
                    default="report")
    ap.add_argument("--track", default="norisring", help="circuit of the fidelities part")
    ap.add_argument("--samplers", nargs="+", default=["surrogate", "gp", "tpe"])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seed0", type=int, default=0, help="first seed (parallel runs)")
    ap.add_argument("--fidelity-runs", nargs="+", default=["full", "qss"],
                    choices=["full", "qss", "coarse"],
                    help="fidelities part: which campaigns per seed")
    ap.add_argument("--budget", type=int, default=25)
    ap.add_argument("--n", type=int, default=8, help="designs for the throughput part")
    ap.add_argument("--replay", help="throughput on the designs of this campaign (e.g. gp-0)")
    a = ap.parse_args()
    if a.part == "report":
        report(a)
        report_fidelities()
    else:
        {"samplers": run_samplers, "throughput": throughput,
         "fidelities": run_fidelities}[a.part](a)

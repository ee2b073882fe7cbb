"""Benchmark of the exploration loop: SurrogateSampler vs Optuna's GPSampler, TPE, random.

Problems: Branin (2-D), Hartmann6 (6-D), Rosenbrock (10-D, [-2.048, 2.048]^10), each with and
without gradients for the surrogate sampler, and the QSS lap time of the default circuit over
an 8-variable powertrain and mass-centre box. Same budget and seeds for every sampler.

Reported per problem and sampler (medians over seeds): evaluations to reach 1% and 0.1% of the
function's range above the optimum (">N" when the median run did not), regret after 25, 50
and 100 evaluations, and the sampler's median time per suggestion.

Runs are cached as JSON under ``--out`` so the benchmark can be split across processes
(``--problems``) and resumed; ``--report`` prints the table from the cache.
Run: ``.venv/bin/python bench/explore_bench.py --seeds 10 --budget 100`` (about an hour on two
cores), then ``--report``. ``--suggest-time`` measures the time per suggestion at 300 trials.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import optuna
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import explore  # noqa: E402

warnings.filterwarnings("ignore")
torch.set_num_threads(1)  # one core per benchmark process; two processes share the machine
optuna.logging.set_verbosity(optuna.logging.ERROR)


# -- problems (definitions: Surjanovic & Bingham, Virtual Library of Simulation Experiments) ----
def branin(x):
    b, c, t = 5.1 / (4 * np.pi**2), 5 / np.pi, 1 / (8 * np.pi)
    q = x[1] - b * x[0] ** 2 + c * x[0] - 6
    f = q**2 + 10 * (1 - t) * np.cos(x[0]) + 10
    g = np.array([2 * q * (-2 * b * x[0] + c) - 10 * (1 - t) * np.sin(x[0]), 2 * q])
    return f, g


_HA = np.array([[10, 3, 17, 3.5, 1.7, 8], [0.05, 10, 17, 0.1, 8, 14],
                [3, 3.5, 1.7, 10, 17, 8], [17, 8, 0.05, 10, 0.1, 14]])
_HP = 1e-4 * np.array([[1312, 1696, 5569, 124, 8283, 5886], [2329, 4135, 8307, 3736, 1004, 9991],
                       [2348, 1451, 3522, 2883, 3047, 6650], [4047, 8828, 8732, 5743, 1091, 381]])
_HALPHA = np.array([1.0, 1.2, 3.0, 3.2])


def hartmann6(x):
    e = np.exp(-(_HA * (x - _HP) ** 2).sum(1))
    f = -(_HALPHA * e).sum()
    g = (_HALPHA * e)[:, None] * 2 * _HA * (x - _HP)
    return f, g.sum(0)


def rosenbrock(x):
    f = np.sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2)
    g = np.zeros_like(x)
    g[:-1] += -400 * x[:-1] * (x[1:] - x[:-1] ** 2) - 2 * (1 - x[:-1])
    g[1:] += 200 * (x[1:] - x[:-1] ** 2)
    return f, g


QSS_BOX = {
    "cpsr_front": (1.5, 6.0), "base_speed_rpm_front": (3000.0, 12000.0),
    "gear_ratio_front": (4.0, 12.0), "cpsr_rear": (1.5, 6.0),
    "base_speed_rpm_rear": (3000.0, 12000.0), "gear_ratio_rear": (4.0, 12.0),
    "power_rear_kw": (40.0, 140.0), "cog_to_front_axle": (1.1, 1.9),
}


def _qss():
    from fullmodel.qss import qss_lap
    from fullmodel.track import load_track
    from fullmodel.vehicle import load_vehicle
    from fullmodel.vehicle.design import apply_design

    vehicle, track = load_vehicle("yu2018-f3-electric"), load_track("chicane-circuit")

    def f(x):
        design = dict(zip(QSS_BOX, map(float, x), strict=True))
        return qss_lap(apply_design(vehicle, design), track).lap_time_s, None

    return f


PROBLEMS = {
    "branin": (branin, {"x0": (-5.0, 10.0), "x1": (0.0, 15.0)}, 0.397887),
    "hartmann6": (hartmann6, {f"x{i}": (0.0, 1.0) for i in range(6)}, -3.32237),
    "rosenbrock10": (rosenbrock, {f"x{i}": (-2.048, 2.048) for i in range(10)}, 0.0),
    "qss8": (None, QSS_BOX, None),  # optimum: best value any run found
}


def function(name):
    fn, box, _ = PROBLEMS[name]
    return _qss() if name == "qss8" else fn


def value_range(name, fn, box, n=2000) -> float:
    rng = np.random.default_rng(0)
    lo, hi = np.array([b[0] for b in box.values()]), np.array([b[1] for b in box.values()])
    vals = [fn(lo + rng.random(len(box)) * (hi - lo))[0] for _ in range(n)]
    return float(np.max(vals) - np.min(vals))


# -- one run ------------------------------------------------------------------------------
def run(name, sampler, grads, seed, budget):
    fn = function(name)
    _, box, _ = PROBLEMS[name]
    names = list(box)

    def objective(p):
        f, g = fn(np.array([p[n] for n in names]))
        if grads:
            return float(f), dict(zip(names, g.tolist(), strict=True))
        return float(f)

    dists = explore.as_distributions(box)
    smp = explore.make_sampler(sampler, dists, seed)
    study = optuna.create_study(sampler=smp)
    values, ask_s = [], []
    for _ in range(budget):
        t = time.perf_counter()
        trial = study.ask(dists)
        ask_s.append(time.perf_counter() - t)
        explore.evaluate_trial(study, trial, objective)
        values.append(study.trials[-1].value)
    props = [t.system_attrs.get("chicane:proposal") for t in study.trials]
    return {"values": values, "ask_s": ask_s, "fallbacks": props.count("gp-fallback")}


CONFIGS = [("surrogate", False), ("surrogate", True), ("gp", False), ("tpe", False),
           ("random", False)]


def key(name, sampler, grads, seed):
    return f"{name}__{sampler}{'+grad' if grads else ''}__{seed}"


def main_runs(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.problems:
        for seed in range(args.seeds):
            for sampler, grads in CONFIGS:
                if grads and name == "qss8":
                    continue
                if args.samplers and sampler not in args.samplers:
                    continue
                path = out / (key(name, sampler, grads, seed) + ".json")
                if path.exists():
                    continue
                t = time.perf_counter()
                res = run(name, sampler, grads, seed, args.budget)
                res["wall_s"] = time.perf_counter() - t
                path.write_text(json.dumps(res))
                print(f"{path.name}: best {min(res['values']):.6g} in {res['wall_s']:.0f} s",
                      flush=True)


def _evals_to(best, target):
    hit = np.nonzero(best <= target)[0]
    return int(hit[0]) + 1 if len(hit) else math.inf


def report(args):
    out = Path(args.out)
    rows = []
    for name in PROBLEMS:
        runs = {}
        for path in sorted(out.glob(f"{name}__*.json")):
            _, cfg, seed = path.stem.split("__")
            runs.setdefault(cfg, []).append(json.loads(path.read_text()))
        if not runs:
            continue
        fn_, box, opt = PROBLEMS[name]
        if opt is None:
            opt = min(min(r["values"]) for rs in runs.values() for r in rs)
        rng_path = out / f"{name}.range"
        if not rng_path.exists():
            rng_path.write_text(str(value_range(name, function(name), box)))
        span = float(rng_path.read_text())
        for cfg, rs in runs.items():
            bests = [np.minimum.accumulate(r["values"]) - opt for r in rs]
            e1 = statistics.median(_evals_to(b, 0.01 * span) for b in bests)
            e01 = statistics.median(_evals_to(b, 0.001 * span) for b in bests)
            reg = {k: statistics.median(float(b[min(k, len(b)) - 1]) for b in bests)
                   for k in (25, 50, 100)}
            ask = statistics.median(statistics.median(r["ask_s"][10:] or r["ask_s"]) for r in rs)
            fb = sum(r.get("fallbacks", 0) for r in rs)
            rows.append((name, cfg, len(rs), e1, e01, reg, ask, fb))
    fmt = lambda e: ">budget" if math.isinf(e) else f"{e:g}"  # noqa: E731
    print("| problem | sampler | seeds | evals to 1% | evals to 0.1% | regret@25 | regret@50 "
          "| regret@100 | s/suggestion | GP fallbacks |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, cfg, n, e1, e01, reg, ask, fb in rows:
        print(f"| {name} | {cfg} | {n} | {fmt(e1)} | {fmt(e01)} | {reg[25]:.3g} | {reg[50]:.3g} "
              f"| {reg[100]:.3g} | {ask:.3f} | {fb} |")


def suggest_time(args):
    """Time per suggestion of the surrogate sampler at 300 trials (Hartmann6, values only)."""
    fn = hartmann6
    box = PROBLEMS["hartmann6"][1]
    names = list(box)
    dists = explore.as_distributions(box)
    for grads in (False, True):
        study = optuna.create_study(sampler=explore.SurrogateSampler(dists, seed=0))
        rng = np.random.default_rng(0)
        for _ in range(290):  # 290 finished trials from random designs, then time 10 asks
            x = rng.random(6)
            f, g = fn(x)
            study.add_trial(optuna.trial.create_trial(
                params=dict(zip(names, x.tolist(), strict=True)), distributions=dists,
                value=float(f), user_attrs={"gradient": dict(zip(names, g.tolist(),
                                                                 strict=True))} if grads else {},
                system_attrs={"constraints:violation": 0.0}))
        times = []
        for _ in range(10):
            t = time.perf_counter()
            trial = study.ask(dists)
            times.append(time.perf_counter() - t)
            f, g = fn(np.array([trial.params[n] for n in names]))
            trial.set_constraint("violation", 0.0)
            if grads:
                trial.set_user_attr("gradient", dict(zip(names, g.tolist(), strict=True)))
            study.tell(trial, float(f))
        print(f"suggestion at ~300 trials, gradients={grads}: median "
              f"{statistics.median(times):.2f} s, max {max(times):.2f} s")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--problems", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    ap.add_argument("--samplers", nargs="+", default=None)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--out", default="bench/results/explore")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--suggest-time", action="store_true")
    a = ap.parse_args()
    if a.report:
        report(a)
    elif a.suggest_time:
        suggest_time(a)
    else:
        main_runs(a)

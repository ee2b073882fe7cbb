"""Benchmark of the exploration loop: SurrogateSampler vs Optuna's GPSampler, TPE, random.

Problems: Branin (2-D), Hartmann6 (6-D), Rosenbrock (10-D, [-2.048, 2.048]^10), a rotated
ill-conditioned quadratic in 8-D and 20-D (condition number 1e3, shifted optimum),
Styblinski-Tang (6-D, multimodal), Ackley (10-D, multimodal), Branin with an infeasible region
(outside a disc: ``explore.Infeasible``; Optuna's samplers get the constraint), each with and
without gradients for the surrogate sampler, and the QSS lap time of the default circuit over
an 8-variable powertrain and mass-centre box. Same budget and seeds for every sampler.

Reported per problem and sampler: the median regret (best feasible value - optimum) after 40
and 100 evaluations with percentile-bootstrap 95% intervals over seeds, evaluations to 1% of
the function's range (">budget" when the median run did not get there), the median time per
suggestion, and the surrogate sampler's verdict against GP, TPE and random: "better"/"worse"
when the bootstrap interval of the difference of medians excludes 0, else "tie".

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
import threadpoolctl
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import explore  # noqa: E402

warnings.filterwarnings("ignore")
torch.set_num_threads(1)  # one core per benchmark process; two processes share the machine
# numpy's BLAS too: its default threads beside another busy process slow the values-only GP's
# Cholesky factorisations several-fold (README, time per suggestion)
threadpoolctl.threadpool_limits(1)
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


# 8-D rotated, ill-conditioned quadratic (condition number 1e3, a fixed random rotation) with
# its optimum shifted off the box centre; the same construction in 20-D
def _rotated_quadratic(d, seed):
    r = np.random.default_rng(seed)
    q, _ = np.linalg.qr(r.standard_normal((d, d)))
    lam = np.logspace(0, 3, d)
    shift = r.uniform(-3.0, 3.0, d)

    def f(x):
        z = q @ (x - shift)
        return float(np.sum(lam * z**2)), 2 * q.T @ (lam * z)

    return f


rotquad8 = _rotated_quadratic(8, 123)
rotquad20 = _rotated_quadratic(20, 7)


def styblinski_tang(x):
    """Shifted to 0 at the optimum x_i = -2.903534 (Surjanovic & Bingham)."""
    f = 0.5 * np.sum(x**4 - 16 * x**2 + 5 * x) + 39.16616570377142 * len(x)
    return float(f), 0.5 * (4 * x**3 - 32 * x + 5)


def ackley(x):
    """Ackley (a = 20, b = 0.2, c = 2 pi) with its optimum moved to x_i = 1."""
    z = x - 1.0
    d = len(z)
    r = np.sqrt(np.sum(z**2) / d)
    c = np.sum(np.cos(2 * np.pi * z)) / d
    f = -20 * np.exp(-0.2 * r) - np.exp(c) + 20 + np.e
    dr = z / (d * max(r, 1e-12))
    g = 4 * np.exp(-0.2 * r) * dr + np.exp(c) * 2 * np.pi * np.sin(2 * np.pi * z) / d
    return float(f), g


def branin_disc(x):
    """Branin with an infeasible region: feasible only inside the disc
    (x0 - 2.5)^2 + (x1 - 7.5)^2 <= 50 (Gardner et al., ICML 2014, "Bayesian optimization with
    inequality constraints"); the disc keeps one of Branin's three minima."""
    c = (x[0] - 2.5) ** 2 + (x[1] - 7.5) ** 2 - 50.0
    if c > 0:
        raise explore.Infeasible("outside the disc", value=1e3, violation=float(c))
    return branin(x)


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
    "rotquad8": (rotquad8, {f"x{i}": (-5.0, 5.0) for i in range(8)}, 0.0),
    "rotquad20": (rotquad20, {f"x{i}": (-5.0, 5.0) for i in range(20)}, 0.0),
    "styblinski6": (styblinski_tang, {f"x{i}": (-5.0, 5.0) for i in range(6)}, 0.0),
    "ackley10": (ackley, {f"x{i}": (-5.0, 5.0) for i in range(10)}, 0.0),
    "branin-disc": (branin_disc, {"x0": (-5.0, 10.0), "x1": (0.0, 15.0)}, None),
}
CONSTRAINED = {"branin-disc"}


def function(name):
    fn, box, _ = PROBLEMS[name]
    return _qss() if name == "qss8" else fn


def value_range(name, fn, box, n=2000) -> float:
    rng = np.random.default_rng(0)
    lo, hi = np.array([b[0] for b in box.values()]), np.array([b[1] for b in box.values()])
    vals = [fn(lo + rng.random(len(box)) * (hi - lo))[0] for _ in range(n)]
    return float(np.nanmax(vals) - np.nanmin(vals))


# -- one run ------------------------------------------------------------------------------
SURROGATE_OPTIONS: dict = {}  # --surrogate-options, for the surrogate sampler only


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
    # Optuna's constrained samplers get the constraint, as a user of them would give it
    options = {"constraints_func": explore.constraints_of} if (
        name in CONSTRAINED and sampler in ("gp", "tpe")) else {}
    if sampler == "surrogate":
        options.update(SURROGATE_OPTIONS)
    smp = explore.make_sampler(sampler, dists, seed, **options)
    study = optuna.create_study(sampler=smp)
    values, ask_s = [], []
    for _ in range(budget):
        t = time.perf_counter()
        trial = study.ask(dists)
        ask_s.append(time.perf_counter() - t)
        explore.evaluate_trial(study, trial, objective)
        last = study.trials[-1]
        # an infeasible design counts as no progress (its penalty is not a result)
        values.append(last.value if explore.is_feasible(last) else math.inf)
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
                if grads and (name == "qss8" or args.values_only):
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


def _bootstrap_median(x, n=2000, seed=0):
    """Median of ``x`` and its percentile-bootstrap 95% interval (seeds resampled)."""
    x = np.asarray(x, float)
    r = np.random.default_rng(seed)
    meds = np.median(x[r.integers(0, len(x), (n, len(x)))], axis=1)
    return float(np.median(x)), float(np.percentile(meds, 2.5)), float(np.percentile(meds, 97.5))


def _verdict(ours, theirs, n=2000, seed=0):
    """'better' / 'worse' when the bootstrap 95% interval of median(ours) - median(theirs)
    excludes 0, else 'tie' (lower is better)."""
    a, b = np.asarray(ours, float), np.asarray(theirs, float)
    if np.isnan(a).any() or np.isnan(b).any():
        return "-"
    r = np.random.default_rng(seed)
    d = (np.median(a[r.integers(0, len(a), (n, len(a)))], axis=1)
         - np.median(b[r.integers(0, len(b), (n, len(b)))], axis=1))
    lo, hi = np.percentile(d, [2.5, 97.5])
    return "better" if hi < 0 else "worse" if lo > 0 else "tie"


def report(args):
    """Per problem and sampler: median regret (best feasible value - optimum) after 40 and
    100 evaluations with bootstrap 95% intervals over seeds, evaluations to 1% of the range,
    time per suggestion, and the surrogate sampler's verdict against each other sampler."""
    out = Path(args.out)
    rows, verdicts = [], []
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
            fn = function(name)

            def safe(x, fn=fn):
                try:
                    return fn(x)
                except explore.Infeasible:
                    return (math.nan, None)

            rng_path.write_text(str(value_range(name, safe, box)))
        span = float(rng_path.read_text())
        at = {}
        for cfg, rs in runs.items():
            bests = [np.minimum.accumulate(r["values"]) - opt for r in rs]
            e1 = statistics.median(_evals_to(b, 0.01 * span) for b in bests)
            # a run shorter than k evaluations has no figure at k (nan), not its last one
            at[cfg] = {k: [float(b[k - 1]) if len(b) >= k else math.nan for b in bests]
                       for k in (40, 100)}
            ask = statistics.median(statistics.median(r["ask_s"][10:] or r["ask_s"]) for r in rs)
            rows.append((name, cfg, len(rs), e1, {k: _bootstrap_median(v) for k, v in
                                                  at[cfg].items()}, ask))
        for ours in [c for c in at if c.startswith("surrogate")]:
            for other in ("gp", "tpe", "random"):
                if other in at:
                    verdicts.append((name, ours, other, *(
                        _verdict(at[ours][k], at[other][k]) for k in (40, 100))))
    fmt = lambda e: ">budget" if math.isinf(e) else f"{e:g}"  # noqa: E731
    ci = lambda m: f"{m[0]:.3g} [{m[1]:.3g}, {m[2]:.3g}]"  # noqa: E731
    print("| problem | sampler | seeds | regret@40 [95% CI] | regret@100 [95% CI] "
          "| evals to 1% | s/suggestion |")
    print("|---|---|---|---|---|---|---|")
    for name, cfg, n, e1, reg, ask in rows:
        print(f"| {name} | {cfg} | {n} | {ci(reg[40])} | {ci(reg[100])} | {fmt(e1)} "
              f"| {ask:.3f} |")
    print("\n| problem | sampler | against | @40 | @100 |\n|---|---|---|---|---|")
    for v in verdicts:
        print("| " + " | ".join(v) + " |")


def suggest_time(args):
    """Time per suggestion of the surrogate sampler at 300 trials on one core (the rotated 8-D
    quadratic, with and without gradients): 290 finished trials from random designs, then
    the median of 10 asks (each told before the next)."""
    import torch

    torch.set_num_threads(1)
    fn = rotquad8
    box = PROBLEMS["rotquad8"][1]
    names = list(box)
    lo = np.array([b[0] for b in box.values()])
    hi = np.array([b[1] for b in box.values()])
    dists = explore.as_distributions(box)
    for grads in (False, True):
        study = optuna.create_study(sampler=explore.SurrogateSampler(dists, seed=0))
        rng = np.random.default_rng(0)
        for _ in range(290):
            x = lo + rng.random(len(names)) * (hi - lo)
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
    ap.add_argument("--values-only", action="store_true",
                    help="skip the surrogate sampler's runs with gradients")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--suggest-time", action="store_true")
    ap.add_argument("--surrogate-options", type=json.loads, default={},
                    help='settings of the surrogate sampler as JSON, e.g. \'{"warp": "log"}\' '
                    '(use a separate --out per setting: the cache is keyed by sampler name)')
    a = ap.parse_args()
    SURROGATE_OPTIONS.update(a.surrogate_options)
    if a.report:
        report(a)
    elif a.suggest_time:
        suggest_time(a)
    else:
        main_runs(a)

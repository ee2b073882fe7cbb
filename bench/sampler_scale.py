"""How the cost of a GP-EI proposal grows with the study, with and without the ``GP_MAX`` cap.

A study of N finished trials on Branin (2-D, values only; the function and box of
``bench/explore_bench.py``, whose import also pins torch to one thread, as a campaign's solver
processes run the sampler) plus 4 running ones; one proposal
by the sampler's GP-EI path (its shadow study, then Optuna's ``GPSampler.sample_relative``),
timed ``--repeats`` times for each N, capped (the default ``explore.optuna_gp.GP_MAX``) and
uncapped. Quote the medians, measured side by side in one run.

Run: ``.venv/bin/python bench/sampler_scale.py --sizes 250 500 1000 1300 --repeats 3``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import optuna

sys.path.insert(0, str(Path(__file__).resolve().parent))
from explore_bench import PROBLEMS  # noqa: E402 - the benchmark problems, defined once

import explore  # noqa: E402
import explore.optuna_gp as es  # noqa: E402

BRANIN, SPACE, _ = PROBLEMS["branin"]


def proposal_s(n: int, seed: int) -> float:
    dists = explore.as_distributions(SPACE)
    smp = explore.SurrogateSampler(dists, seed=seed)
    study = optuna.create_study(sampler=smp)
    rng = np.random.default_rng(seed)
    for i in range(n + 4):
        p = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in SPACE.items()}
        state = optuna.trial.TrialState.RUNNING if i >= n else optuna.trial.TrialState.COMPLETE
        value = float(BRANIN(np.array(list(p.values())))[0]) \
            if state == optuna.trial.TrialState.COMPLETE else None
        study.add_trial(optuna.trial.create_trial(
            params=p, distributions=dists, state=state, value=value))
    trial = study._storage.get_trial(study._storage.create_new_trial(study._study_id))
    box = explore.numeric_box(dists)
    t0 = time.perf_counter()
    shadow, st = smp.gp.shadow_study(study, trial, box, smp.output)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        space_ = smp.gp.raw.infer_relative_search_space(shadow, st)
        smp.gp.raw.sample_relative(shadow, st, space_)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[250, 500, 1000, 1300])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    cap = es.GP_MAX
    print(f"{'trials':>7} {'capped s':>9} {'uncapped s':>11}   (GP_MAX = {cap}; medians of "
          f"{args.repeats})")
    for n in args.sizes:
        row = []
        for limit in (cap, 10**9):
            es.GP_MAX = limit
            row.append(statistics.median(proposal_s(n, s) for s in range(args.repeats)))
        es.GP_MAX = cap
        print(f"{n:>7} {row[0]:>9.2f} {row[1]:>11.2f}")


if __name__ == "__main__":
    main()

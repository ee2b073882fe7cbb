"""The campaign's sampler in a worker process, timed for the ledger.

Owns: the Optuna distributions of a spec, the per-process seeding of the sampler, and the
sampler wrapper that adds up sampling time and tells the budget gate when Optuna has created
the trial (so that the budget lock is not held while the sampler thinks). Touches no storage
itself (the sampler reads the study through Optuna).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import optuna

__all__ = ["distributions_of", "make_campaign_sampler", "TimedSampler"]


def distributions_of(spec) -> dict:
    from optuna.distributions import CategoricalDistribution, FloatDistribution

    out = {}
    for d in spec.design:
        out[d.name] = (CategoricalDistribution(list(d.choices)) if d.categorical else
                       FloatDistribution(d.low, d.high, log=d.scale == "log"))
    for k, vals in spec.grid.items():
        out[k] = CategoricalDistribution(list(vals))
    return out


class TimedSampler(optuna.samplers.BaseSampler):
    """Delegates to a sampler and adds up the time spent in it (for the per-trial ledger).

    ``on_created`` (optional) is called with each new frozen trial as soon as Optuna has
    created it in the storage and before it samples: Optuna calls ``before_trial`` right after
    ``create_new_trial`` (or after it popped a queued trial), and samples lazily after that.
    The campaign worker releases its budget gate there.
    """

    def __init__(self, inner, *, on_created=None):
        self.inner = inner
        self.seconds = 0.0
        self.on_created = on_created

    def _timed(self, fn, *args):
        t0 = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.seconds += time.perf_counter() - t0

    def infer_relative_search_space(self, study, trial):
        return self._timed(self.inner.infer_relative_search_space, study, trial)

    def sample_relative(self, study, trial, search_space):
        return self._timed(self.inner.sample_relative, study, trial, search_space)

    def sample_independent(self, study, trial, name, dist):
        return self._timed(self.inner.sample_independent, study, trial, name, dist)

    def before_trial(self, study, trial):
        if self.on_created is not None:
            self.on_created(trial)
        return self._timed(self.inner.before_trial, study, trial)

    def after_trial(self, study, trial, state, values):
        return self._timed(self.inner.after_trial, study, trial, state, values)

    def reseed_rng(self):
        self.inner.reseed_rng()


def make_campaign_sampler(spec, lock=None):
    """The campaign's sampler for this worker process; every model-based sampler claims its
    designs under ``lock`` (the campaign's budget gate; None in one process): the surrogate
    sampler itself, Optuna's GP, TPE and random samplers through
    :class:`explore.claims.ClaimingSampler`, so that no two workers solve one design.

    Workers of one campaign must not draw the same random numbers (a resumed or second worker
    seeded like the first would propose the first worker's designs again), so the random
    streams are seeded from the spec's seed and this process's id. The surrogate sampler's
    start-up design stays the spec seed's: it is keyed by trial number, one design shared by
    every worker.
    """
    from explore import make_sampler

    worker_seed = int(np.random.SeedSequence([spec.seed, os.getpid(),
                                              int(time.time() * 1e3) % 2**31]).generate_state(1)[0])
    if spec.sampler == "grid":  # the grid points are queued trials; nothing left to sample
        return optuna.samplers.RandomSampler(seed=worker_seed)
    dists = distributions_of(spec)
    if spec.sampler == "surrogate":
        cheap = {}
        if spec.cheap_fidelity is not None:
            from ..fidelity import cheap_lap

            cheap = {"low_fidelity": cheap_lap(spec, spec.cheap_fidelity),
                     "low_fidelity_name": spec.cheap_fidelity}
            if spec.cheap_fidelity == "coarse":
                # A coarse solve costs a fair part of a full one at a random design and a
                # tenth to a fifth near the optimum (Norisring, 8 variables: 5-17 s cold at
                # random designs, 3-7 s warm near the optimum, against a median full solve
                # of 36 s), and it carries the gradient: a start design of
                # ceil(10 d / (d + 1)) solves gives the cheap GP the 10 d data of the QSS
                # start (values only). No local points (d // 2 of them per proposal were
                # tried: two campaigns had not reached the target after 9 and 7 full solves).
                d = len(dists)
                cheap.update(low_fidelity_start=max(4, math.ceil(10 * d / (d + 1))),
                             low_fidelity_local=0)
        sampler = make_sampler("surrogate", dists, spec.seed, n_startup_trials=spec.n_startup,
                               startup="sobol" if spec.startup == "auto" else spec.startup,
                               model_options=spec.surrogate or None,
                               design_lock=lock, **cheap)
        sampler.reseed_rng(worker_seed)
        return sampler
    from explore.claims import ClaimingSampler

    options = {"n_startup_trials": spec.n_startup} if spec.sampler in ("gp", "tpe") else {}
    inner = make_sampler(spec.sampler, dists, worker_seed, **options)
    sobol = spec.n_startup if spec.startup == "sobol" else 0
    return ClaimingSampler(inner, dists, lock=lock, seed=worker_seed + 1, sobol_startup=sobol,
                           sobol_seed=spec.seed)


"""Proposals by Optuna's GP-EI, on the sampler's output scale.

Owns :class:`OptunaGP`: Optuna's ``GPSampler`` run on a throwaway in-memory "shadow" study
that holds the real study's results on the scale :class:`explore.warping.OutputWarp` chose.
The surrogate sampler delegates to it when the values-only model choice picks the GP (Optuna's
acquisition optimiser, log EI with multi-start L-BFGS-B and constraints, is better tuned than a
second copy here: on Hartmann-6 a home-made GP-EI stalled in a local minimum where Optuna's
did not) and when its own model ranks the latest results badly. One GPSampler per output
scale, each keeping its fitted kernel as the start of the next fit: on the log scale the GP is
noise-free (``deterministic_objective``; the fitted noise smooths away the differences between
the best designs that EI must resolve), on the raw scale the fitted noise is better.
"""

from __future__ import annotations

import math
import warnings

import optuna
from optuna.samplers import GPSampler
from optuna.trial import TrialState

from surrogates.table import subset_rows

from .records import GP_ROWS, SEEN, constraints_of, is_feasible, record

#: finished trials the GP is fitted on, at most: its kernel fit costs O(n^3) per likelihood
#: evaluation (in a 2-hour chaos soak the median ask grew from 2 s to 85 s at 1300 trials,
#: 88% of it in that fit). Beyond it, the best GP_BEST feasible trials and a seeded random
#: share of the others.
GP_MAX = 500
GP_BEST = 100


def _gp_sampler(seed, deterministic=False):
    """``n_startup_trials=1``: the surrogate sampler decides when the GP takes over."""
    from optuna.exceptions import ExperimentalWarning

    with warnings.catch_warnings():  # deterministic_objective is marked experimental
        warnings.simplefilter("ignore", ExperimentalWarning)
        return GPSampler(seed=seed, n_startup_trials=1, warn_independent_sampling=False,
                         deterministic_objective=deterministic)


class OptunaGP:
    """Optuna's GP-EI proposals; ``raw`` and ``log`` are the GPSamplers of the two scales."""

    def __init__(self, seed: int | None = None, subset_seed: int = 0):
        self.subset_seed = int(subset_seed)
        self.reseed(seed)

    def reseed(self, seed: int | None) -> None:
        self.raw = _gp_sampler(seed)
        self.log = _gp_sampler(seed, deterministic=True)

    def propose(self, study, trial, box, warp) -> dict | None:
        """Optuna's proposal for ``trial``, or None when it gives no complete design."""
        shadow, shadow_trial = self.shadow_study(study, trial, box, warp)
        gp = self.raw if warp.params is None else self.log
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            space = gp.infer_relative_search_space(shadow, shadow_trial)
            params = gp.sample_relative(shadow, shadow_trial, space)
        if not params or not all(n in params for n in box.names):
            return None
        return params

    def shadow_study(self, study, trial, box, warp):
        """(shadow study, its trial to sample): feasible results on ``warp``'s scale;
        infeasible results and failures as infeasible trials (a positive ``violation``; a FAIL
        counts as violation 1) valued at the largest feasible value, so that the constrained
        GP-EI learns where designs fail without a penalty value entering its objective model;
        pending trials as RUNNING (for its batch acquisition). Constraints are only given when
        some result is infeasible (otherwise GPSampler would fit a constraint model to zeros).
        At most ``GP_MAX`` finished trials (:meth:`_rows`)."""
        rows = []
        for t in study.get_trials(deepcopy=False, states=SEEN):
            if t.number == trial.number or not all(n in t.params for n in box.names):
                continue
            if t.state == TrialState.RUNNING:
                rows.append((t, "running", None, None))
            elif is_feasible(t) and math.isfinite(t.value):
                rows.append((t, "feasible", float(t.value), 0.0))
            elif t.state == TrialState.COMPLETE:
                rows.append((t, "infeasible", None, max(constraints_of(t)[0], 1e-9)))
            else:
                rows.append((t, "infeasible", None, 1.0))
        rows = self._rows(study, rows, trial)
        y = [v for _, k, v, _ in rows if k == "feasible"]
        z_worst = warp.scale(max(y)) if y else 0.0
        constrained = any(k == "infeasible" for _, k, _, _ in rows)
        shadow = optuna.create_study(storage=optuna.storages.InMemoryStorage(),
                                     sampler=optuna.samplers.RandomSampler(seed=0))
        for t, kind, v, c in rows:
            params = {n: t.params[n] for n in box.names}
            dists = {n: t.distributions[n] for n in box.names}
            if kind == "running":
                frozen = optuna.trial.create_trial(state=TrialState.RUNNING, params=params,
                                                   distributions=dists)
            else:
                frozen = optuna.trial.create_trial(
                    params=params, distributions=dists,
                    value=warp.scale(v) if kind == "feasible" else z_worst,
                    constraints={"violation": c} if constrained else None)
            shadow.add_trial(frozen)
        shadow.add_trial(optuna.trial.create_trial(state=TrialState.RUNNING))
        return shadow, shadow.trials[-1]

    def _rows(self, study, rows, trial):
        """``rows`` with at most ``GP_MAX`` finished ones: the best ``GP_BEST`` feasible (EI
        needs the model right near the incumbent) and a random share of the others (seeded by
        ``subset_seed`` and the trial number, so a proposal can be replayed); every running
        trial is kept. The number kept is recorded with the trial (``chicane:gp_rows``)."""
        done = [r for r in rows if r[1] != "running"]
        if len(done) <= GP_MAX:
            return rows
        feasible = sorted((r for r in done if r[1] == "feasible"), key=lambda r: r[2])
        best = {r[0].number for r in feasible[:GP_BEST]}
        others = [i for i, r in enumerate(rows) if r[1] != "running" and r[0].number not in best]
        drawn = subset_rows(len(others), GP_MAX - len(best), seed=(self.subset_seed,
                                                                   trial.number))
        keep = best | {rows[others[i]][0].number for i in drawn}
        record(study, trial, GP_ROWS, [len(keep), len(done)])
        return [r for r in rows if r[1] == "running" or r[0].number in keep]

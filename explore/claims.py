"""Design claims for any sampler: no two trials of a study evaluate one design.

Owns: :class:`ClaimingSampler`, a wrapper around any Optuna sampler (GPSampler, TPE, random)
that samples a trial's whole design at once, checks it against the designs evaluated,
running or claimed by other trials, moves a repeat to the first nearby point that is not one,
and writes the claim (``chicane:design``) before Optuna stores the params; the check and the
claim are made under ``lock`` (a campaign's budget gate), so workers on several machines
never claim one design twice. A deterministic objective learns nothing from a repeat.
Touches the study's storage (system attributes of the trial being sampled) only.
"""

from __future__ import annotations

import numpy as np
import optuna
from optuna.trial import TrialState

from .space import is_numeric, numeric_box

DESIGN = "chicane:design"


class ClaimingSampler(optuna.samplers.BaseSampler):
    """``inner`` with design claims over ``distributions`` (all numeric); ``lock`` (an
    object with ``acquire``/``release``, or None for one process) guards check and claim;
    ``seed`` drives the moves of repeated designs (0.01 to 0.3 of the box, widening)."""

    def __init__(self, inner, distributions, *, lock=None, seed: int | None = None):
        self.inner = inner
        self.distributions = dict(distributions)
        numeric = {n: d for n, d in self.distributions.items() if is_numeric(d)}
        self.box = numeric_box(numeric) if numeric else None  # None: nothing to move
        self.categorical = [n for n in self.distributions if n not in numeric]
        self.lock = lock
        self._rng = np.random.default_rng(seed)

    # the whole design is sampled as one relative sample, so that it can be claimed whole
    def infer_relative_search_space(self, study, trial):
        return dict(self.distributions)

    def sample_relative(self, study, trial, search_space):
        own = self.inner.infer_relative_search_space(study, trial)
        params = dict(self.inner.sample_relative(study, trial, own) if own else {})
        for name, dist in self.distributions.items():
            if name not in params:
                params[name] = self.inner.sample_independent(study, trial, name, dist)
        return self.claim(study, trial, params)

    def sample_independent(self, study, trial, name, dist):
        return self.inner.sample_independent(study, trial, name, dist)

    def before_trial(self, study, trial):
        self.inner.before_trial(study, trial)

    def after_trial(self, study, trial, state, values):
        self.inner.after_trial(study, trial, state, values)

    def reseed_rng(self):
        self.inner.reseed_rng()
        self._rng = np.random.default_rng()

    # -- the claim -------------------------------------------------------------------------
    def claim(self, study, trial, params: dict) -> dict:
        """``params``, claimed for ``trial``; or, when they repeat another trial's design, the
        first of a few random points around them that does not (categorical values kept; a
        design differs from another when its categories do)."""
        if self.box is None:
            return params
        if self.lock is not None:
            self.lock.acquire()
        try:
            cats = self._cats(params)
            seen = self._seen(study, trial, cats)
            u = self._unit(params)
            if _repeats(seen, u):
                for scale in (0.01, 0.03, 0.1, 0.3):
                    moved = None
                    for _ in range(8):
                        p = {**params, **self._params(np.clip(
                            u + scale * self._rng.standard_normal(u.shape), 0.0, 1.0))}
                        if not _repeats(seen, self._unit(p)):
                            moved = p
                            break
                    if moved is not None:
                        study._storage.set_trial_system_attr(trial._trial_id,
                                                             "chicane:repeat_moved", scale)
                        params = moved
                        break
            study._storage.set_trial_system_attr(trial._trial_id, DESIGN, dict(params))
            return params
        finally:
            if self.lock is not None:
                self.lock.release()

    def _unit(self, params: dict) -> np.ndarray:
        return self.box.to_unit(np.array([[params[n] for n in self.box.names]], dtype=float))[0]

    def _params(self, u: np.ndarray) -> dict:
        x = self.box.from_unit(u[None])[0]
        out = {}
        for name, v in zip(self.box.names, x, strict=True):
            dist = self.distributions[name]
            if isinstance(dist, optuna.distributions.IntDistribution):
                v = int(round(v))
            elif getattr(dist, "step", None):
                v = dist.low + round((v - dist.low) / dist.step) * dist.step
            out[name] = float(min(max(v, dist.low), dist.high)) if not isinstance(
                v, int) else v
        return out

    def _cats(self, params: dict) -> tuple:
        return tuple(params.get(n) for n in self.categorical)

    def _seen(self, study, trial, cats: tuple) -> np.ndarray:
        """The numeric designs, on the unit box, of the other evaluated, running and claimed
        trials with the categories ``cats``, in one storage read."""
        rows = []
        for t in study.get_trials(deepcopy=False, states=(
                TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING)):
            if t.number == trial.number:
                continue
            for p in (t.params, t.system_attrs.get(DESIGN) or {}):
                if all(n in p for n in self.box.names) and self._cats(p) == cats:
                    rows.append(self._unit(p))
                    break
        return np.array(rows) if rows else np.empty((0, self.box.dim))


def _repeats(seen: np.ndarray, u, tol: float = 1e-6) -> bool:
    return bool(len(seen)) and bool(np.sqrt(((seen - u) ** 2).sum(1)).min() < tol)

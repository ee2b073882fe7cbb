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

from .space import is_numeric, numeric_box, params_from_unit

DESIGN = "chicane:design"  # the design a proposal claimed, before Optuna writes the params
MOVE_SCALES = (0.01, 0.03, 0.1, 0.3)  # of the unit box, widening, 8 tries each


def repeats(seen: np.ndarray, u, tol: float = 1e-6) -> bool:
    """``u`` (unit box) is within ``tol`` of one of the designs ``seen``."""
    return bool(len(seen)) and bool(np.sqrt(((seen - u) ** 2).sum(1)).min() < tol)


def move_off(u: np.ndarray, rng, make, is_repeat):
    """(params, scale) of the first random point around ``u`` (``make`` turns a unit-box point
    into params) that ``is_repeat`` does not reject, or (None, None)."""
    for scale in MOVE_SCALES:
        for _ in range(8):
            p = make(np.clip(u + scale * rng.standard_normal(u.shape), 0.0, 1.0))
            if not is_repeat(p):
                return p, scale
    return None, None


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
            if repeats(seen, u):
                moved, scale = move_off(
                    u, self._rng, lambda v: {**params, **params_from_unit(
                        v, self.box, self.distributions)},
                    lambda p: repeats(seen, self._unit(p)))
                if moved is not None:
                    study._storage.set_trial_system_attr(trial._trial_id,
                                                         "chicane:repeat_moved", scale)
                    params = moved
            study._storage.set_trial_system_attr(trial._trial_id, DESIGN, dict(params))
            return params
        finally:
            if self.lock is not None:
                self.lock.release()

    def _unit(self, params: dict) -> np.ndarray:
        return self.box.to_unit(np.array([[params[n] for n in self.box.names]], dtype=float))[0]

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


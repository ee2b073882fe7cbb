"""Design claims for any sampler: no two trials of a study evaluate one design.

Owns: :func:`claim`, the check of a proposed design against the designs evaluated, running or
claimed by the other trials, the move of a repeat to the first nearby point that is not one,
and the claim itself (``chicane:design``, written before Optuna stores the params), made under
a lock (a campaign's budget gate) so that workers on several machines never claim one design
twice; and :class:`ClaimingSampler`, which gives those claims to any Optuna sampler (GPSampler,
TPE, random) by sampling a trial's whole design at once. :class:`explore.sampler.SurrogateSampler`
calls :func:`claim` for its model-based proposals. A deterministic objective learns nothing
from a repeat. Touches the study's storage only through :mod:`explore.records`.
"""

from __future__ import annotations

import numpy as np
import optuna

from .records import CLAIM_RACE, DESIGN, REPEAT_MOVED, SEEN, record
from .space import is_numeric, numeric_box, params_from_unit, sobol_points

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


def _unit(box, params: dict) -> np.ndarray:
    return box.to_unit(np.array([[params[n] for n in box.names]], dtype=float))[0]


def seen_designs(study, trial, box, categorical=(), cats: tuple = (), states=SEEN):
    """(every design, the claimed ones): on the unit box, the designs of the trials in
    ``states`` (evaluated, running and claimed) other than ``trial`` whose categories
    (``categorical`` names) are ``cats``, and among them those counted by their claim alone
    (Optuna has not written the params yet), in one storage read made when the check needs
    it: a design that finished while the models were fitted would be in no earlier snapshot
    (seen in a chaos soak: one corner design solved twice)."""
    rows, claimed = [], []
    for t in study.get_trials(deepcopy=False, states=states):
        if t.number == trial.number:
            continue
        for source, p in (("params", t.params), ("claim", t.system_attrs.get(DESIGN) or {})):
            if all(n in p for n in box.names) and tuple(p.get(n) for n in categorical) == cats:
                rows.append(_unit(box, p))
                if source == "claim":
                    claimed.append(rows[-1])
                break
    empty = np.empty((0, box.dim))
    return (np.array(rows) if rows else empty), (np.array(claimed) if claimed else empty)


def claim(study, trial, params: dict, *, box, distributions, rng, lock=None,
          categorical=()) -> dict:
    """``params``, claimed for ``trial``; or, when they repeat another trial's design, the
    first of a few random points around them (0.01 to 0.3 of the box, widening; categorical
    values kept, and a design differs from another when its categories do) that does not.
    Check and claim are made under ``lock`` (``acquire``/``release``; None: one process, one
    trial at a time). Without the claim, two workers that fitted the same models to the same
    results propose the same corner design at once, each before the other's params are
    stored, and the design is solved twice. A repeat that was
    another worker's claim not yet stored is recorded (``chicane:claim_race``)."""
    if lock is not None:
        lock.acquire()
    try:
        cats = tuple(params.get(n) for n in categorical)
        seen, claimed = seen_designs(study, trial, box, categorical, cats)
        u = _unit(box, params)
        if repeats(seen, u):
            if repeats(claimed, u):
                record(study, trial, CLAIM_RACE, True)
            moved, scale = move_off(
                u, rng, lambda v: {**params, **params_from_unit(v, box, distributions)},
                lambda p: repeats(seen, _unit(box, p)))
            if moved is not None:
                record(study, trial, REPEAT_MOVED, scale)
                params = moved
        record(study, trial, DESIGN, dict(params))
        return params
    finally:
        if lock is not None:
            lock.release()


class ClaimingSampler(optuna.samplers.BaseSampler):
    """``inner`` with design claims over ``distributions``; ``lock`` (an object with
    ``acquire``/``release``, or None for one process) guards check and claim; ``seed`` drives
    the moves of repeated designs. ``sobol_startup`` > 0 gives the first that many trials (by
    number) the scrambled Sobol points keyed by ``sobol_seed`` instead of the inner sampler's
    start-up (its random draws): the space-filling start-up of
    :class:`explore.sampler.SurrogateSampler` ``(startup="sobol")`` for Optuna's samplers, so
    that the two can be compared on the same kind of start-up."""

    def __init__(self, inner, distributions, *, lock=None, seed: int | None = None,
                 sobol_startup: int = 0, sobol_seed: int | None = None):
        self.inner = inner
        self.sobol_startup, self.sobol_seed = int(sobol_startup), sobol_seed
        self.distributions = dict(distributions)
        numeric = {n: d for n, d in self.distributions.items() if is_numeric(d)}
        self.box = numeric_box(numeric) if numeric else None  # None: nothing to move
        self.categorical = tuple(n for n in self.distributions if n not in numeric)
        self.lock = lock
        self._rng = np.random.default_rng(seed)

    # the whole design is sampled as one relative sample, so that it can be claimed whole
    def infer_relative_search_space(self, study, trial):
        return dict(self.distributions)

    def sample_relative(self, study, trial, search_space):
        if self.box is not None and trial.number < self.sobol_startup:
            u = sobol_points(self.sobol_startup, self.box.dim, self.sobol_seed)[trial.number]
            params = params_from_unit(u, self.box, self.distributions)
        else:
            own = self.inner.infer_relative_search_space(study, trial)
            params = dict(self.inner.sample_relative(study, trial, own) if own else {})
        for name, dist in self.distributions.items():
            if name not in params:
                params[name] = self.inner.sample_independent(study, trial, name, dist)
        if self.box is None:
            return params
        return claim(study, trial, params, box=self.box, distributions=self.distributions,
                     rng=self._rng, lock=self.lock, categorical=self.categorical)

    def sample_independent(self, study, trial, name, dist):
        return self.inner.sample_independent(study, trial, name, dist)

    def before_trial(self, study, trial):
        self.inner.before_trial(study, trial)

    def after_trial(self, study, trial, state, values):
        self.inner.after_trial(study, trial, state, values)

    def reseed_rng(self):
        self.inner.reseed_rng()
        self._rng = np.random.default_rng()

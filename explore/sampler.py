"""``SurrogateSampler``: an Optuna sampler that proposes designs from the deep ensemble.

Each proposal: a start-up design for the first ``n_startup_trials`` trials (uniform random by
default, keyed by seed and trial number so that campaign workers share it; ``startup="sobol"`` for
scrambled Sobol: measured with Optuna's GP-EI after either start, 10 seeds x 40 evaluations, median
regret on a rotated 8-D quadratic 673 after a random start against 806 after Sobol and 941 after
Latin hypercube, on the 20-D one 3391 against 5213 and 4899; space-filling designs are known to be
poor for estimating covariance parameters, Zhu & Stein, "Spatial sampling design for prediction
with estimated parameters", JABES 2006); then retrain the ensemble (and the feasibility classifier)
when new results exist, score a pool of candidates (fresh Sobol points and Gaussian perturbations
of the best designs at three scales) with log expected improvement plus log probability of
feasibility (or a lower confidence bound), polish the best few by gradient ascent on the
differentiable acquisition, and propose the best. Pending RUNNING trials are accounted for by a
local penalty (González et al., "Batch Bayesian optimization via local penalization", AISTATS 2016,
in a simple isotropic form), so parallel workers do not propose the same design. Every proposal
records how it was made (``chicane:proposal`` = ``random``, ``sobol``, ``surrogate``, ``gp`` or
``gp-fallback``) and the predicted value in trial system attributes; when the ensemble ranks the
latest real results badly (Kendall tau below ``tau_threshold`` over the last ``tau_window``
predicted results) the proposal is delegated to Optuna's ``GPSampler``. With ``model="auto"`` (the
default) the regressor is chosen on held-out error between the deep ensemble and a GP; when the GP
wins, the proposal is also Optuna's GP-EI (``chicane:proposal = "gp"``), run on a shadow in-memory
study that holds the results on the sampler's output scale (see ``SurrogateSampler._warp``): on
value-only problems with few points a GP is the better model, and Optuna's acquisition optimiser is
better tuned than a second copy here (measured on Hartmann6: this module's own GP-EI stalled in the
local minimum at regret 0.12 where Optuna's reached 0.003 after 50 evaluations). The ensemble
replaces the GP only when it is clearly better on the same held-out rows, and a GP-EI proposal
that repeats an evaluated design is replaced by the sampler's own (``chicane:gp_repeat``).
Every model-based proposal is claimed before it is returned (``chicane:design``, checked and
written under ``design_lock``, a campaign's budget gate), so that concurrent workers never
propose one design twice.

With a cheap fidelity of the objective (``low_fidelity``, e.g. the QSS lap of the 14-DOF one) the
proposals are made on the cheap GP as the prior mean of the costly objective
(:mod:`explore.fidelity`; ``chicane:proposal = "multi-fidelity"``), and the cheap start design
replaces the costly start-up.

The sampler learns from all three outcomes: feasible COMPLETE trials train the regressor,
infeasible COMPLETE trials (a positive constraint) and FAIL trials train the classifier. It never
sees a penalty value.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping

import numpy as np
import pandas as pd
import torch
from optuna.distributions import BaseDistribution
from optuna.samplers import BaseSampler, GPSampler, RandomSampler
from optuna.search_space import IntersectionSearchSpace
from optuna.trial import FrozenTrial, TrialState
from scipy.stats import kendalltau, norm, qmc

from surrogates import (
    DeepEnsemble,
    DesignBox,
    FeasibilityClassifier,
    GaussianProcessSurrogate,
    gradient_column,
)
from surrogates.gek import GradientGP
from surrogates.table import subset_rows

from .claims import DESIGN, move_off, repeats
from .fidelity import log_shift
from .space import as_distributions, is_numeric, numeric_box, params_from_unit

__all__ = ["SurrogateSampler", "constraints_of"]

GEK_MAX = 1200  # value + gradient data the gradient-enhanced GP conditions on, at most
#: the gradient-enhanced GP's kernel and fit: Matern-5/2 fitted by multi-start L-BFGS-B.
#: Measured on 16 real campaigns' 5-fold cross-validation (``bench/gek_folds.py``): median R2
#: 0.945 against 0.654 for the squared exponential fitted by 80 Adam steps, which extrapolates
#: wildly where a limit starts to bind (a corner design off by 0.54 s against a spread of 0.14 s).
GEK_SETTINGS = dict(kernel="matern52", optimizer="lbfgs")
#: finished trials Optuna's GP-EI (the ``gp`` and ``gp-fallback`` proposals) is fitted on, at
#: most: its kernel fit costs O(n^3) per likelihood evaluation, and in a 2-hour chaos soak the
#: median ask grew from 2 s to 85 s at 1300 trials, 88% of it in that fit (py-spy). Beyond it,
#: the best GP_BEST feasible trials and a seeded random share of the others.
GP_MAX = 500
GP_BEST = 100
PROPOSAL = "chicane:proposal"
PREDICTED = "chicane:predicted"
TARGET = "value"


def constraints_of(trial: FrozenTrial) -> list[float]:
    """Constraint values of a trial for Optuna's constrained samplers (feasible when <= 0)."""
    c = trial.constraints
    return [float(c["violation"])] if "violation" in c else [0.0]


def is_feasible(trial: FrozenTrial) -> bool:
    return trial.state == TrialState.COMPLETE and all(v <= 0 for v in trial.constraints.values())


def _log_ei_np(mu, sd, best):
    sd = np.maximum(sd, 1e-12)
    z = (best - mu) / sd
    h = z * norm.cdf(z) + norm.pdf(z)
    far = z < -6
    out = np.empty_like(z)
    out[~far] = np.log(np.maximum(h[~far], 1e-300))
    out[far] = norm.logpdf(z[far]) - 2 * np.log(-z[far])
    return out + np.log(sd)


def _log_ei_torch(mu, sd, best):
    sd = sd.clamp_min(1e-12)
    z = (best - mu) / sd
    zs = torch.where(z < -6, torch.full_like(z, -6.0), z)
    near = torch.log((zs * torch.special.ndtr(zs) + torch.exp(-0.5 * zs**2) / math.sqrt(2 * math.pi)
                      ).clamp_min(1e-300))
    zf = torch.where(z < -6, z, torch.full_like(z, -7.0))
    far = -0.5 * zf**2 - 0.5 * math.log(2 * math.pi) - 2 * torch.log(-zf)
    return torch.where(z < -6, far, near) + torch.log(sd)


def _has_gradients(rows: pd.DataFrame, box: DesignBox) -> bool:
    """Every row (the feasible results) carries the objective's gradient in every variable."""
    cols = [gradient_column(TARGET, n) for n in box.names]
    return bool(len(rows)) and all(c in rows.columns for c in cols) and bool(
        rows[cols].notna().all().all())


def _clearly_better(ensemble, gp) -> bool:
    """The ensemble's out-of-bag squared errors are below the GP's leave-one-out ones on the
    same rows by more than two standard errors of the mean paired difference.

    The burden of proof is on the ensemble: on a few value-only points the GP and its Optuna
    GP-EI proposals are the better default, and a lower RMSE on 10-20 held-out rows is often
    noise. Measured on Branin (seed 2, 40 evaluations): the ensemble won the unpaired
    comparison at 20 results (out-of-bag RMSE 0.76 against leave-one-out 0.86) and its
    proposals then found nothing better in the remaining 20, at regret 1.1e-2."""
    idx, r_e = getattr(ensemble, "oob_residuals", (np.zeros(0, int), np.zeros(0)))
    r_g = gp.loo_residuals()
    if len(idx) < 2 or idx.max() >= len(r_g):
        return False
    diff = r_e**2 - r_g[idx] ** 2
    return float(diff.mean()) + 2.0 * float(diff.std(ddof=1)) / math.sqrt(len(diff)) < 0.0


def _gp_log_density(U: np.ndarray, y: np.ndarray) -> float:
    """Log marginal likelihood of ``y`` (not standardised) under a GP fitted to it: ARD
    Matern-5/2 plus white noise on standardised values, with the standardisation's Jacobian
    (-n log std), so that scales of y can be compared."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    sd = float(np.std(y))
    if not sd > 0:
        return -np.inf
    kernel = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
        np.ones(U.shape[1]), (1e-2, 1e2), nu=2.5) + WhiteKernel(1e-6, (1e-9, 1e-1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gp = GaussianProcessRegressor(kernel, normalize_y=False, n_restarts_optimizer=1,
                                      random_state=0).fit(U, (y - y.mean()) / sd)
    return float(gp.log_marginal_likelihood_value_) - len(y) * math.log(sd)


class SurrogateSampler(BaseSampler):
    """Surrogate-screened proposals; see the module docstring.

    Parameters: ``space`` (optional, dict as for :func:`explore.minimize`; without it the
    intersection search space of past trials is used), ``seed``, ``n_startup_trials`` (Sobol
    designs, default 10), ``acquisition`` (``"ei"`` or ``"lcb"``), ``kappa`` (LCB width),
    ``n_candidates`` (Sobol pool), ``n_local`` (perturbations of the best designs),
    ``tau_threshold``/``tau_window`` (fallback rule), ``full_retrain_every`` (between full
    retrains new results only continue the training of the current weights), ``model_options``
    (settings of :class:`surrogates.DeepEnsemble`), ``startup`` (``"random"`` or ``"sobol"``
    start-up design), ``warp`` (output scale of the models: ``"auto"``, ``"log"``, ``"none"``;
    see :meth:`_warp`), ``low_fidelity`` (a cheap fidelity of the objective, ``params ->
    value``: multi-fidelity proposals, see :meth:`_mf_sample` and :mod:`explore.fidelity`),
    ``low_fidelity_start`` (its random start design, default ``max(10 d, 40)`` points),
    ``low_fidelity_local`` (its points around the best designs per proposal, default ``d``),
    ``low_fidelity_name`` (its name in the trial records).
    """

    def __init__(self, space: Mapping | None = None, *, seed: int | None = None,
                 n_startup_trials: int = 10, acquisition: str = "ei", kappa: float = 2.0,
                 n_candidates: int = 2048, n_local: int = 1536, tau_threshold: float = 0.0,
                 tau_window: int = 10, full_retrain_every: int = 10,
                 model: str = "auto", model_options: Mapping | None = None,
                 stall_window: int = 8, startup: str = "random", warp: str = "auto",
                 low_fidelity=None, low_fidelity_start: int | None = None,
                 low_fidelity_local: int | None = None, low_fidelity_name: str = "cheap",
                 design_lock=None):
        if warp not in ("auto", "log", "none"):
            raise ValueError(f"warp must be 'auto', 'log' or 'none', but got {warp!r}")
        self.warp = warp
        if startup not in ("random", "sobol"):
            raise ValueError(f"startup must be 'random' or 'sobol', but got {startup!r}")
        self.startup = startup
        if model not in ("auto", "ensemble", "gp", "gek"):
            raise ValueError(
                f"model must be 'auto', 'ensemble', 'gp' or 'gek', but got {model!r}")
        self.model = model
        self.stall_window = int(stall_window)
        self.exploring = False
        if acquisition not in ("ei", "lcb"):
            raise ValueError(f"acquisition must be 'ei' or 'lcb', but got {acquisition!r}")
        if n_startup_trials < 2:
            raise ValueError(f"n_startup_trials must be >= 2, but got {n_startup_trials}")
        self._space = None if space is None else as_distributions(space)
        self._seed = seed
        # the start-up stream: the seed, or (unseeded) fresh entropy for this sampler
        self._start_entropy = int(seed) if seed is not None else int(
            np.random.SeedSequence().entropy)
        self._rng = np.random.default_rng(seed)
        self.n_startup_trials = int(n_startup_trials)
        self.acquisition = acquisition
        self.kappa = float(kappa)
        self.n_candidates = int(n_candidates)
        self.n_local = int(n_local)
        self.tau_threshold = float(tau_threshold)
        self.tau_window = int(tau_window)
        self.full_retrain_every = int(full_retrain_every)
        self.model_options = {"hidden": 32, "max_iter": 800, **(model_options or {})}
        self._independent = RandomSampler(seed=seed)
        self._fallback = self._gp_sampler(seed)
        self._fallback_log = self._gp_sampler(seed, deterministic=True)
        self._intersection = IntersectionSearchSpace(include_pruned=True)
        self._cache: dict = {}
        self._warp_params = None
        if low_fidelity is not None and not callable(low_fidelity):
            raise ValueError(f"low_fidelity must be callable (params -> value), got "
                             f"{low_fidelity!r}")
        self.low_fidelity = low_fidelity
        self.low_fidelity_start = low_fidelity_start
        self.low_fidelity_local = low_fidelity_local
        self.low_fidelity_name = str(low_fidelity_name)
        #: held (``acquire``/``release``) while a proposal is checked against the designs seen
        #: and claimed (:meth:`_claim`); None: no lock (one process, one trial at a time)
        self.design_lock = design_lock

    def reseed_rng(self, seed: int | None = None) -> None:
        """New random streams for the candidate pool and the helper samplers (the Sobol
        start-up design keeps the constructor's seed: it is indexed by trial number)."""
        self._rng = np.random.default_rng(seed)
        self._independent = RandomSampler(seed=seed)
        self._fallback = self._gp_sampler(seed)
        self._fallback_log = self._gp_sampler(seed, deterministic=True)

    @property
    def seed(self) -> int:
        """The constructor's seed as an int for the models and subsets it seeds (0 when the
        sampler is unseeded: their fits stay deterministic given the trials)."""
        return 0 if self._seed is None else int(self._seed)

    @staticmethod
    def _gp_sampler(seed, deterministic=False):
        """Optuna's GPSampler for the GP-EI proposals: one for each output scale (each keeps
        its fitted kernel as the start of the next fit, which must stay on one scale). On the
        log scale the GP is noise-free (``deterministic_objective``): measured, Styblinski-Tang
        6-D after 40 evaluations, best 3.4 / 46.6 / 20.6 (seeds 0-2) against 41 / 55 / 61
        with the fitted noise, which on the log scale smooths away the differences between
        the best designs that EI must resolve; on the raw scale the fitted noise is better
        (rotated 8-D quadratic, 10 seeds: median regret 718 against 1021).
        ``n_startup_trials=1``: this sampler decides when the GP takes over."""
        from optuna.exceptions import ExperimentalWarning

        with warnings.catch_warnings():  # deterministic_objective is marked experimental
            warnings.simplefilter("ignore", ExperimentalWarning)
            return GPSampler(seed=seed, n_startup_trials=1, warn_independent_sampling=False,
                             deterministic_objective=deterministic)

    # -- search space --------------------------------------------------------------------------
    def infer_relative_search_space(self, study, trial) -> dict[str, BaseDistribution]:
        space = self._space if self._space is not None else self._intersection.calculate(study)
        return {n: d for n, d in space.items() if is_numeric(d)}

    def sample_independent(self, study, trial, param_name, param_distribution):
        return self._independent.sample_independent(study, trial, param_name, param_distribution)

    # -- proposals -----------------------------------------------------------------------------
    def _start_point(self, index: int, dim: int) -> np.ndarray:
        """Start-up design point ``index``: uniform random (``startup="random"``, drawn from a
        stream keyed by the seed and the trial number, so every worker of a campaign agrees on
        it) or the scrambled Sobol sequence (``startup="sobol"``)."""
        if self.startup == "sobol":
            return self._sobol(index, dim)
        return np.random.default_rng([self._start_entropy, index, dim]).random(dim)

    def _sobol(self, index: int, dim: int) -> np.ndarray:
        key = ("sobol", dim)
        pts = self._cache.get(key)
        if pts is None or len(pts) <= index:
            m = max(5, int(math.ceil(math.log2(index + 1))) + 1)
            eng = qmc.Sobol(d=dim, scramble=True, seed=self._seed)
            pts = eng.random_base2(m)
            self._cache[key] = pts
        return pts[index]

    def _record(self, study, trial, how: str, predicted: float | None = None) -> None:
        study._storage.set_trial_system_attr(trial._trial_id, PROPOSAL, how)
        if predicted is not None:
            study._storage.set_trial_system_attr(trial._trial_id, PREDICTED, float(predicted))

    @staticmethod
    def _to_params(u: np.ndarray, box: DesignBox, search_space) -> dict:
        return params_from_unit(u, box, search_space)

    def sample_relative(self, study, trial, search_space) -> dict:
        if not search_space:
            return {}
        box = numeric_box(search_space)
        if self.low_fidelity is not None:
            return self._mf_sample(study, trial, box, search_space)
        if trial.number < self.n_startup_trials:
            self._record(study, trial, self.startup)
            return self._to_params(self._start_point(trial.number, box.dim), box, search_space)
        finished = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL))
        table = self._warp(self._table(finished, box), box)
        n_feasible = int(table["feasible"].sum()) if len(table) else 0
        if n_feasible < 3:  # nothing to learn a regression from yet
            self._record(study, trial, self.startup)
            return self._to_params(self._start_point(trial.number, box.dim), box, search_space)
        model, clf = self._models(box, table)
        if model.kind == "gaussian-process" and self.model == "auto":
            # The GP won on held-out error: let Optuna's tuned GP-EI (log EI, multi-start
            # L-BFGS-B, constraint-aware) make the proposal rather than a second, weaker copy.
            params = self._gp_proposal(study, trial, box, model, "gp", search_space)
            if params:
                return params
        if self._ranks_badly(finished):
            params = self._gp_proposal(study, trial, box, model, "gp-fallback",
                                       search_space)
            if params:
                return params
        pending = [t for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
                   if t.number != trial.number]
        P = self._unit_designs(box, pending)
        u, mu = self._propose(box, table, model, clf, P)
        self._record(study, trial, "surrogate-explore" if self.exploring else "surrogate",
                     self._unwarp(mu))
        study._storage.set_trial_system_attr(trial._trial_id, "chicane:model", model.kind)
        return self._claim(study, trial, box, self._to_params(u, box, search_space),
                           search_space)

    def _claim(self, study, trial, box, params: dict, search_space) -> dict:
        """``params``, claimed for ``trial``; or, when they repeat an evaluated, running or
        claimed design, the first of a few random points around them (0.01 to 0.3 of the box,
        widening) that does not: a deterministic objective learns nothing from a repeat. Seen
        in the chaos soak (a 2-D campaign whose optimum is a box corner) and on a 2-D test
        function with a corner optimum: 20 of 60 evaluations at the corner, values only (26
        with gradients).

        The check and the claim (the design written to the trial's ``chicane:design`` system
        attribute, which :meth:`_seen_designs` reads while Optuna has not yet written the
        trial's params) are made under :attr:`design_lock` when it is set; a campaign sets it to
        its budget gate, a lock in the storage, so workers on any machines never claim one
        design twice. Without the claim, two workers that fitted the same models to the same
        results proposed the same corner design at once, each before the other's params were
        stored: a chaos soak solved it twice (trials 14 and 15, CI of stop 27)."""
        lock = self.design_lock
        if lock is not None:
            lock.acquire()
        try:
            others = self._other_trials(study, trial)
            seen = self._unit_designs(box, others)

            def is_repeat(p):
                x = np.array([[p[n] for n in box.names]], dtype=float)
                return repeats(seen, box.to_unit(x)[0])

            if is_repeat(params):
                u = box.to_unit(np.array([[params[n] for n in box.names]], dtype=float))[0]
                claimed = [t for t in others if not all(n in t.params for n in box.names)]
                if repeats(self._unit_designs(box, claimed), u):
                    # the race the claim closes: another worker's proposal, not yet stored
                    study._storage.set_trial_system_attr(trial._trial_id, "chicane:claim_race",
                                                         True)
                moved, scale = move_off(u, self._rng,
                                        lambda v: self._to_params(v, box, search_space),
                                        is_repeat)
                if moved is not None:
                    study._storage.set_trial_system_attr(trial._trial_id,
                                                         "chicane:repeat_moved", scale)
                    params = moved
            study._storage.set_trial_system_attr(trial._trial_id, DESIGN, dict(params))
            return params
        finally:
            if lock is not None:
                lock.release()

    def _gp_proposal(self, study, trial, box, model, how: str, search_space) -> dict | None:
        """Optuna's GPSampler proposes, on a shadow in-memory study that holds this study's
        results with the sampler's output warping applied (see :meth:`_warp`); the surrogate
        still predicts that design, so that its ranking of the coming results is measured (and
        the sampler returns to its own proposals once it ranks well again)."""
        shadow, shadow_trial = self._shadow_study(study, trial, box)
        gp = self._fallback if self._warp_params is None else self._fallback_log
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fb_space = gp.infer_relative_search_space(shadow, shadow_trial)
            params = gp.sample_relative(shadow, shadow_trial, fb_space)
        if not params or not all(n in params for n in box.names):
            return None
        x = np.array([[params[n] for n in box.names]], dtype=float)
        if repeats(self._seen_designs(study, trial, box), box.to_unit(x)[0]):
            # The GP-EI's optimiser returned a design already evaluated (or running): on a
            # deterministic objective a wasted evaluation. Seen on Branin (seed 7, log scale):
            # the same box-edge design 9 times in 40 evaluations. The sampler's own acquisition
            # on the same model proposes instead; EI is ~0 at a design the GP has seen.
            study._storage.set_trial_system_attr(trial._trial_id, "chicane:gp_repeat", True)
            return None
        self._record(study, trial, how,
                     self._unwarp(float(model.predict_unit(box.to_unit(x))[0][0])))
        study._storage.set_trial_system_attr(trial._trial_id, "chicane:model", model.kind)
        return self._claim(study, trial, box, params, search_space)

    def _seen_designs(self, study, trial, box) -> np.ndarray:
        """The evaluated, running and claimed designs other than ``trial``'s, on the unit box,
        in one storage read made when a repeat check needs it. Not a snapshot from the start of the
        proposal: a design that finished while the models were fitted would be in neither the
        finished nor the running list (seen in a chaos soak: one corner design solved twice)."""
        return self._unit_designs(box, self._other_trials(study, trial))

    @staticmethod
    def _other_trials(study, trial) -> list:
        """The evaluated and running trials other than ``trial``, in one storage read."""
        return [t for t in study.get_trials(deepcopy=False, states=(
            TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING)) if t.number != trial.number]

    @staticmethod
    def _unit_designs(box, trials) -> np.ndarray:
        """The designs of ``trials`` that carry every variable of ``box`` (in their params or,
        for a trial whose params Optuna has not written yet, in its claimed ``chicane:design``),
        on the unit box."""
        rows = []
        for t in trials:
            for p in (t.params, t.system_attrs.get(DESIGN) or {}):
                if all(n in p for n in box.names):
                    rows.append([p[n] for n in box.names])
                    break
        return box.to_unit(np.array(rows, dtype=float)) if rows else np.empty((0, box.dim))



    def _shadow_study(self, study, trial, box):
        """A throwaway in-memory study for Optuna's GP: feasible results on the scale
        :meth:`_warp` chose (z = log(y - min + delta), or y itself); infeasible results and
        failures as infeasible trials (a positive ``violation``; a FAIL counts as violation
        1) valued at the largest feasible z, so that Optuna's constrained GP-EI learns where
        designs fail without a penalty value entering its objective model; pending trials as
        RUNNING (for its batch acquisition). Constraints are only given when some result is
        infeasible (otherwise GPSampler would fit a constraint model to zeros). At most
        ``GP_MAX`` finished trials (:meth:`_gp_rows`)."""
        import optuna

        trials = study.get_trials(deepcopy=False, states=(
            TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING))
        names = box.names
        rows = []
        for t in trials:
            if t.number == trial.number or not all(n in t.params for n in names):
                continue
            if t.state == TrialState.RUNNING:
                rows.append((t, "running", None, None))
            elif is_feasible(t) and math.isfinite(t.value):
                rows.append((t, "feasible", float(t.value), 0.0))
            elif t.state == TrialState.COMPLETE:
                rows.append((t, "infeasible", None, max(constraints_of(t)[0], 1e-9)))
            else:
                rows.append((t, "infeasible", None, 1.0))
        rows = self._gp_rows(study, rows, trial)
        y = np.array([v for _, k, v, _ in rows if k == "feasible"])
        if self._warp_params is None:
            scale = float  # the identity: the values Optuna's GPSampler would see itself
        else:
            lo, delta = self._warp_params

            def scale(v):
                return math.log(max(v - lo + delta, 1e-300))
        z_worst = scale(float(y.max())) if len(y) else 0.0
        constrained = any(k == "infeasible" for _, k, _, _ in rows)
        shadow = optuna.create_study(storage=optuna.storages.InMemoryStorage(),
                                     sampler=optuna.samplers.RandomSampler(seed=0))
        for t, kind, v, c in rows:
            params = {n: t.params[n] for n in names}
            dists = {n: t.distributions[n] for n in names}
            if kind == "running":
                frozen = optuna.trial.create_trial(state=TrialState.RUNNING, params=params,
                                                   distributions=dists)
            else:
                z = scale(v) if kind == "feasible" else z_worst
                frozen = optuna.trial.create_trial(
                    params=params, distributions=dists, value=z,
                    constraints={"violation": c} if constrained else None)
            shadow.add_trial(frozen)
        shadow.add_trial(optuna.trial.create_trial(state=TrialState.RUNNING))
        return shadow, shadow.trials[-1]

    def _gp_rows(self, study, rows, trial):
        """``rows`` of :meth:`_shadow_study`, with at most ``GP_MAX`` finished ones: the best
        ``GP_BEST`` feasible (EI needs the model right near the incumbent) and a random share
        of the others (seeded by the sampler's seed and the trial number, so a proposal can be
        replayed); every running trial is kept. The number kept is recorded with the trial
        (``chicane:gp_rows``, kept and finished)."""
        done = [r for r in rows if r[1] != "running"]
        if len(done) <= GP_MAX:
            return rows
        feasible = sorted((r for r in done if r[1] == "feasible"), key=lambda r: r[2])
        best = {r[0].number for r in feasible[:GP_BEST]}
        others = [i for i, r in enumerate(rows) if r[1] != "running" and r[0].number not in best]
        drawn = subset_rows(len(others), GP_MAX - len(best), seed=(self.seed, trial.number))
        keep = best | {rows[others[i]][0].number for i in drawn}
        study._storage.set_trial_system_attr(trial._trial_id, "chicane:gp_rows",
                                             [len(keep), len(done)])
        return [r for r in rows if r[1] == "running" or r[0].number in keep]

    # -- multi-fidelity ------------------------------------------------------------------------
    def _cheap_for(self, box: DesignBox):
        from .fidelity import CheapFidelity

        cheap = self._cache.get("cheap")
        if cheap is None or cheap.box != box:
            n_start = self.low_fidelity_start or max(10 * box.dim, 40)
            cheap = CheapFidelity(self.low_fidelity, box, n_start=n_start,
                                  entropy=self._start_entropy, name=self.low_fidelity_name,
                                  seed=self.seed)
            self._cache["cheap"] = cheap
        return cheap

    def _mf_sample(self, study, trial, box, search_space) -> dict:
        """A proposal with a cheap fidelity (``low_fidelity``): the model is
        :class:`explore.fidelity.PriorMeanModel`, the cheap GP as the prior mean of the costly
        objective. It replaces the start-up design: the first costly design is the cheap
        model's best. Before a design is proposed its cheap value is computed; when it falls
        outside the cheap GP's 3-sigma band (the model was wrong there) the models are refitted
        and the proposal is made again (at most twice: "screened" designs, counted). The
        cheap evaluations and their time are recorded with the trial
        (``chicane:fidelity``)."""
        def to_params(u):
            return self._to_params(u, box, search_space)

        cheap = self._cheap_for(box)
        n0, s0 = cheap.n_evals, cheap.seconds
        cheap.start(to_params)
        finished = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL))
        # the costly results on the scale of _warp (log with gradients: a far-off lap among
        # close ones otherwise sets the GP's scales and EI proposes box corners, measured on
        # Norisring: a 103.6 s lap among 48-50 s ones); the cheap GP on the same kind of scale
        table = self._warp(self._table(finished, box), box)
        n_feas = int(table["feasible"].sum()) if len(table) else 0
        cheap.log_warp = self._warp_params is not None if n_feas >= 3 else self.warp != "none"
        names = list(box.names)
        done = box.to_unit(table[names].to_numpy(float)) if len(table) else np.empty((0, box.dim))
        if len(done):
            cheap.evaluate(done, to_params)  # the cheap value at every costly design
        feas = table[table["feasible"]] if len(table) else table
        n_local = box.dim if self.low_fidelity_local is None else int(self.low_fidelity_local)
        if len(feas) and n_local > 0:  # cheap points around the best designs: g sharp there
            top = box.to_unit(feas.nsmallest(min(3, len(feas)), TARGET)[names].to_numpy(float))
            local = top[self._rng.integers(0, len(top), n_local)] + \
                0.05 * self._rng.standard_normal((n_local, box.dim))
            cheap.evaluate(np.clip(local, 0.0, 1.0), to_params)
        pending = [t for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
                   if t.number != trial.number and all(n in t.params for n in names)]
        P = box.to_unit(np.array([[t.params[n] for n in names] for t in pending])) \
            if pending else np.empty((0, box.dim))
        screened, q = 0, math.nan
        for _ in range(3):
            model, clf = self._mf_models(box, table, cheap)
            # the incumbent for EI and the designs to perturb: the costly results' best and the
            # cheap model's best designs (before any costly result, those alone)
            Uc = np.array(cheap.U)
            mc = model.predict_unit(Uc)[0]
            top = Uc[np.argsort(mc)[:3]]
            best = float(mc.min())
            if model.residual is not None:
                y = feas[TARGET].to_numpy(float)
                Uf = box.to_unit(feas[names].to_numpy(float))
                top = np.concatenate([Uf[np.argsort(y)[:5]], top])
                best = float(y.min())
            # before the residual model exists, designs already solved are penalised too
            Pall = P if model.residual is not None else np.concatenate([P, done])
            u, mu = self._propose(box, table, model, clf, Pall, best=best, top=top)
            u = box.to_unit(np.array([[to_params(u)[n] for n in names]], float))[0]
            q = float(cheap.evaluate(u[None], to_params)[0])
            mg, sg = model.cheap.predict_unit(u[None])
            if not math.isfinite(q) or abs(float(cheap.warp(q)) - float(mg[0])) <= 3.0 * max(
                    float(sg[0]), 1e-9):
                break
            screened += 1
        self._record(study, trial, "multi-fidelity",
                     self._unwarp(mu) if model.residual is not None else None)
        study._storage.set_trial_system_attr(trial._trial_id, "chicane:model", model.kind)
        study._storage.set_trial_system_attr(trial._trial_id, "chicane:fidelity", {
            "name": cheap.name, "evals": cheap.n_evals - n0, "failed_total": cheap.n_failed,
            "seconds": round(cheap.seconds - s0, 6), "value": q if math.isfinite(q) else None,
            "screened": screened, "prior": bool(model.b > 0)})
        return self._claim(study, trial, box, self._to_params(u, box, search_space),
                           search_space)

    def _mf_models(self, box, table, cheap):
        """:class:`explore.fidelity.PriorMeanModel` and the feasibility classifier."""
        from .fidelity import PriorMeanModel, calibrate

        g = cheap.model()
        seed = self.seed
        names = list(box.names)
        clf = None
        if len(table) and 0 < int(table["feasible"].sum()) < len(table):
            clf = FeasibilityClassifier(box, seed=seed).fit(table)
        feas = table[table["feasible"]] if len(table) else table
        y = feas[TARGET].to_numpy(float) if len(feas) else np.zeros(0)
        gx = g.predict_unit(box.to_unit(feas[names].to_numpy(float)))[0] if len(y) else y
        if len(y) < 3:
            # no residual model yet: the cheap model alone, on its own scale (the costly results
            # are only penalised designs; their scale is not yet known to _warp)
            spread = float(np.std(cheap.warp(cheap.y)))
            return PriorMeanModel(g, 0.0, 1.0, None, 0.0, 0.1 * spread), clf
        a, b = calibrate(gx, y)
        rows = feas
        grads = _has_gradients(feas, box)
        if grads:  # beyond GEK_MAX data: the best designs only, as in _models
            keep = max(GEK_MAX // (box.dim + 1), 10)
            if len(rows) > keep:
                rows = rows.nsmallest(keep, TARGET)
        y_s = rows[TARGET].to_numpy(float)
        g_s = g.predict_unit(box.to_unit(rows[names].to_numpy(float)))[0]
        dg = g.gradient(rows[names].to_numpy(float)) if grads else None
        gcols = [gradient_column(TARGET, n) for n in names]
        state = self._cache.get("mf_state")
        if state is None or state["box"] != box or state["grads"] != grads:
            state = {"box": box, "grads": grads, "theta": {}, "n": 0}
        full = len(y) - state["n"] >= self.full_retrain_every
        n_obs = len(rows) * (1 + (box.dim if grads else 0))
        fits = {}
        # Two models of the same data: the cheap prior (a + b g) and none (b = 0, the plain
        # GP on f). The one with the higher marginal likelihood of f is used (the residual
        # is f minus a known function, so the likelihoods compare directly; the
        # standardisation's Jacobian n_obs log std is added). Measured on Norisring, 8
        # variables: the QSS lap ranks designs near the optimum poorly (Kendall tau < 0 on
        # the first 15 solves), and a forced prior made the residual rougher than f itself.
        for kind, (aa, bb) in (("prior", (a, b)), ("plain", (0.0, 0.0))):
            resid = rows.copy()
            resid[TARGET] = y_s - aa - bb * g_s
            if grads:
                for j, c in enumerate(gcols):
                    resid[c] = resid[c].to_numpy(float) - bb * dg[:, j]
            else:
                resid = resid.drop(columns=[c for c in gcols if c in resid.columns])
            init = None if full else state["theta"].get(kind)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = GradientGP(box, target=TARGET, gradients=grads, seed=seed, init=init,
                               steps=80).fit(resid)
            state["theta"][kind] = r.theta.numpy()
            fits[kind] = (r.metadata["nll"] + n_obs * math.log(r.y_std), aa, bb, r)
        if full:
            state["n"] = len(y)
        self._cache["mf_state"] = state
        kind = min(fits, key=lambda k: fits[k][0])
        _, a, b, r = fits[kind]
        self.last_calibration = (a, b, kind)
        return PriorMeanModel(g, a, b, r), clf

    # -- learning ------------------------------------------------------------------------------
    def _warp(self, table: pd.DataFrame, box: DesignBox) -> pd.DataFrame:
        """Models learn z = log(y - min(y) + delta), delta = 10% of (median - min), and its
        gradient dz = dy / (y - min + delta), when the warping is chosen (below); else y.

        The warping is monotone (the ranking, and so the acquisition's choice, is that of y)
        and tames the far-off results a design box always holds (a lap twice as long as the
        best one), which otherwise dominate the fitted length scales. Measured on a
        4-variable lap-time campaign: one 30 s lap among 15 s laps drove the unwarped model
        to propose box corners. With gradients it is always applied.

        With values only (``warp="auto"``) it is chosen by the marginal likelihood of the
        observed y under a GP on each scale (ARD Matern-5/2 on standardised values, the
        log-likelihood of the warped model including its Jacobian sum log dz/dy), re-decided
        every ``full_retrain_every`` results. It matters, both ways (Optuna 5.1 GP-EI, 10
        seeds, 40 evaluations, median regret, identity -> log): rotated 8-D quadratic
        718 -> 415, Styblinski-Tang 6-D 67 -> 31, but Hartmann-6 0.02 -> 0.42 (the
        warping's greed keeps it in a local basin). The likelihood picks the log scale on
        the quadratic (8 of 10 random 15- and 30-point designs) and never on Hartmann-6
        (0 of 10). ``warp="log"`` or ``"none"`` fix the choice. Choosing delta by the same
        likelihood (1%, 10% or 100% of median - min) was tried and dropped: it picked 100% on
        Styblinski-Tang, whose median regret after 40 evaluations went from 45 to 56 (10
        seeds), and on Branin the repeat guard of :meth:`_gp_proposal` alone was enough."""
        self._warp_params = None
        feas = table["feasible"].to_numpy(bool) if len(table) else np.zeros(0, bool)
        if feas.sum() < 3:
            return table
        y = table.loc[feas, TARGET].to_numpy()
        lo, delta = log_shift(y)
        if not delta > 0:
            return table
        grads = _has_gradients(table.loc[feas], box)
        if not self._use_log_warp(table.loc[feas, list(box.names)], y, lo, delta, box, grads):
            return table
        out = table.copy()
        shifted = y - lo + delta
        out.loc[feas, TARGET] = np.log(shifted)
        for n in box.names:
            col = gradient_column(TARGET, n)
            if col in out.columns:
                out.loc[feas, col] = out.loc[feas, col].to_numpy() / shifted
        self._warp_params = (lo, delta)
        return out

    def _use_log_warp(self, X, y, lo, delta, box, grads) -> bool:
        if self.warp != "auto":
            return self.warp == "log"
        if grads:
            return True
        cached = self._cache.get("warp")
        if cached is not None and cached[0] == box and len(y) < cached[1] + self.full_retrain_every:
            return cached[2]
        U, n = box.to_unit(X.to_numpy(float)), len(y)
        if len(y) > 200:  # the choice needs the shape, not every point
            keep = np.random.default_rng(len(y)).choice(len(y), 200, replace=False)
            U, y = U[keep], y[keep]
        shifted = y - lo + delta
        use = _gp_log_density(U, np.log(shifted)) - float(np.log(shifted).sum()) > \
            _gp_log_density(U, y)
        self._cache["warp"] = (box, n, bool(use))
        self.last_warp = "log" if use else "none"
        return bool(use)

    def _unwarp(self, z: float) -> float:
        if self._warp_params is None:
            return float(z)
        lo, delta = self._warp_params
        return float(np.exp(z) + lo - delta)

    def _table(self, trials, box: DesignBox) -> pd.DataFrame:
        rows = []
        for t in trials:
            if not all(n in t.params for n in box.names):
                continue
            row = {n: float(t.params[n]) for n in box.names}
            feas = is_feasible(t)
            row["feasible"] = feas
            row[TARGET] = float(t.value) if feas else np.nan
            grad = t.user_attrs.get("gradient")
            if feas and isinstance(grad, Mapping):
                for n in box.names:
                    if n in grad:
                        row[gradient_column(TARGET, n)] = float(grad[n])
            rows.append(row)
        df = pd.DataFrame(rows)
        if len(df):
            ok = df["feasible"] & np.isfinite(df[TARGET].where(df["feasible"], 0.0))
            df = df[ok | ~df["feasible"]]
        return df

    def _models(self, box: DesignBox, table: pd.DataFrame):
        """The regressor (and classifier) for this table, retrained only when it grew.

        ``model="auto"``: when the results carry gradients, the gradient-enhanced GP
        (:class:`surrogates.gek.GradientGP`, n (d + 1) data; the Sobolev-trained ensemble
        takes over beyond 3000 of them). With values only, both the deep ensemble and the GP
        baseline are fitted at each full retrain and the one with the lower held-out error is
        kept (the ensemble's out-of-bag RMSE, once it
        has at least 10 out-of-bag rows, against the GP's closed-form leave-one-out RMSE);
        between full retrains only the
        chosen one is updated (the ensemble by continued training of its weights). On a few
        value-only points the GP usually wins: measured on Branin, an ensemble-only sampler
        stalled at a regret of 0.24 after 40 evaluations where the GP reached 1e-3.
        """
        key = (box, len(table))
        cached = self._cache.get("models")
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        n_feas = int(table["feasible"].sum())
        seed = self.seed
        feas_table = table[table["feasible"]]
        grads = _has_gradients(feas_table, box)
        state = self._cache.get("state")
        if state is None or state["box"] != box or state["grads"] != grads:
            state = {"box": box, "grads": grads, "since": self.full_retrain_every, "kind": None,
                     "ensemble": None}
        state["since"] += 1
        full = state["since"] >= self.full_retrain_every
        if grads and self.model in ("auto", "gek"):
            # Results with gradients: the gradient-enhanced GP conditions on n (d + 1) data
            # (hyperparameters re-optimised at each full retrain, otherwise warm-started).
            # Beyond GEK_MAX data it keeps the best designs only (a local model around the
            # incumbent, where the acquisition looks), so a suggestion stays ~1 s at 300 trials.
            keep = max(GEK_MAX // (box.dim + 1), 10)
            sub = feas_table.nsmallest(keep, TARGET) if len(feas_table) > keep else feas_table
            init = None if full else state.get("gek_theta")
            # between full retrains: 3 Adam steps from the last hyperparameters once the
            # system is large (one new result among hundreds barely moves them; a step costs
            # ~0.15 s at 1200 data); at 300 trials in 8-D on one core a suggestion took 5.6 s
            # with 10 steps through the Cholesky backward, 1.2 s now (profiled side by side)
            warm = 3 if len(sub) * (box.dim + 1) > 600 else None
            n_data = len(sub) * (box.dim + 1)
            model = GradientGP(box, target=TARGET, seed=seed, init=init, steps=200,
                               warm_steps=warm, starts=5 if n_data <= 600 else 2,
                               **GEK_SETTINGS).fit(sub)
            state["gek_theta"] = model.theta.numpy()
            if full:
                state["since"] = 0
            state["kind"] = "gek"
            self._cache["state"] = state
            clf = FeasibilityClassifier(box, seed=seed).fit(table) if n_feas < len(table) else None
            self._cache["models"] = (key, model, clf)
            return model, clf
        kinds = {"auto": ("ensemble", "gp"), "ensemble": ("ensemble",), "gp": ("gp",)}[self.model]
        fitted = {}
        if full or state["kind"] == "gp" or self.model == "gp":
            if "gp" in kinds:
                fitted["gp"] = GaussianProcessSurrogate(box, target=TARGET, seed=seed,
                                                        n_restarts=1).fit(feas_table)
        if "ensemble" in kinds:
            if full or state["ensemble"] is None:
                fitted["ensemble"] = DeepEnsemble(box, target=TARGET, gradients=grads,
                                                  seed=seed + n_feas, **self.model_options
                                                  ).fit(feas_table)
            elif state["kind"] == "ensemble":
                fitted["ensemble"] = state["ensemble"].refit(feas_table, max_iter=150)
        if full:
            state["since"] = 0
            if len(fitted) == 2:
                meta = fitted["ensemble"].metadata
                need = 3 if grads else 10  # with gradients each row carries d + 1 data
                e_err = meta.get("oob_rmse", np.inf) if meta.get("oob_n", 0) >= need else np.inf
                g_err = fitted["gp"].loo_rmse()
                state["kind"] = "ensemble" if e_err < g_err and _clearly_better(
                    fitted["ensemble"], fitted["gp"]) else "gp"
                self.last_model_errors = {"ensemble_oob_rmse": e_err, "gp_loo_rmse": g_err}
            else:
                state["kind"] = next(iter(fitted))
        if "ensemble" in fitted:
            state["ensemble"] = fitted["ensemble"]
        model = fitted.get(state["kind"]) or state["ensemble"]
        self._cache["state"] = state
        clf = None
        if n_feas < len(table):
            clf = FeasibilityClassifier(box, seed=seed).fit(table)
        self._cache["models"] = (key, model, clf)
        return model, clf

    def _ranks_badly(self, finished) -> bool:
        pairs = [(t.system_attrs[PREDICTED], t.value) for t in finished
                 if PREDICTED in t.system_attrs and is_feasible(t)]
        pairs = pairs[-self.tau_window:]
        if len(pairs) < max(5, self.tau_window // 2):
            return False
        pred, real = np.array(pairs).T
        if np.ptp(real) == 0 or np.ptp(pred) == 0:
            return False
        tau = float(kendalltau(pred, real).statistic)
        self.last_tau = tau
        return tau < self.tau_threshold

    # -- acquisition ---------------------------------------------------------------------------
    def _score_np(self, model, clf, U, best, P, radius):
        mu, sd = model.predict_unit(U)
        if self.acquisition == "ei":
            score = _log_ei_np(mu, sd, best)
        else:
            score = -(mu - self.kappa * sd)
        if clf is not None:
            score = score + np.log(np.clip(clf.predict_proba_unit(U), 1e-12, 1.0))
        if len(P):
            d2 = ((U[:, None, :] - P[None, :, :]) ** 2).sum(-1)
            score = score + np.log(np.clip(1 - np.exp(-d2 / (2 * radius**2)), 1e-12, 1)).sum(1)
        return score, mu

    def _score_torch(self, model, clf, u, best, P, radius):
        mu, sd = model.torch_predict(u)
        if self.acquisition == "ei":
            score = _log_ei_torch(mu, sd, best)
        else:
            score = -(mu - self.kappa * sd)
        if clf is not None:
            score = score + torch.log(clf.torch_proba(u).clamp(1e-12, 1.0))
        if len(P):
            Pt = torch.as_tensor(P)
            d2 = ((u[:, None, :] - Pt[None]) ** 2).sum(-1)
            score = score + torch.log((1 - torch.exp(-d2 / (2 * radius**2))).clamp(1e-12, 1)).sum(1)
        return score

    def _polish_fd(self, model, clf, start, best, P, radius):
        """L-BFGS-B on the acquisition with finite-difference gradients, from each start."""
        from scipy.optimize import minimize as scipy_minimize

        def neg(u):
            return -float(self._score_np(model, clf, u[None, :], best, P, radius)[0][0])

        results = [start[0]]
        for u0 in start[:3]:
            r = scipy_minimize(neg, u0, method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(u0),
                               options={"maxiter": 30, "eps": 1e-6})
            results.append(np.clip(r.x, 0.0, 1.0))
        cand = np.concatenate([start, np.array(results)])
        s2, mu2 = self._score_np(model, clf, cand, best, P, radius)
        i = int(np.argmax(s2))
        return cand[i], float(mu2[i])

    def _stalled(self, y: np.ndarray) -> bool:
        """No gain of 0.1% of the value range over the last ``stall_window`` results; then
        every other proposal explores (the others stay with EI)."""
        w = self.stall_window
        if len(y) < w + 5:
            return False
        before, recent = y[:-w].min(), y[-w:].min()
        self._stall_count = getattr(self, "_stall_count", 0) + 1
        return before - recent < 1e-3 * float(np.ptp(y)) and self._stall_count % 2 == 0

    def _propose(self, box, table, model, clf, P, best=None, top=None):
        """The acquisition's best design in the unit box and its predicted value; ``best``
        (the incumbent for EI) and ``top`` (the designs the local candidates perturb) default
        to those of the feasible results in ``table``."""
        d = box.dim
        feas = table[table["feasible"]] if len(table) else table
        y = feas[TARGET].to_numpy() if len(feas) else np.zeros(0)
        if best is None:
            best = float(y.min())
        self.exploring = self.acquisition == "ei" and len(y) > 0 and self._stalled(y)
        if top is None:
            Uf = box.to_unit(feas[list(box.names)].to_numpy())
            top = Uf[np.argsort(y)[: min(5, len(y))]]
        pool = [qmc.Sobol(d=d, scramble=True, seed=self._rng).random(self.n_candidates)]
        per = max(1, self.n_local // (3 * len(top)))
        for scale in (0.1, 0.02, 0.004):
            pool.append(np.repeat(top, per, axis=0) + scale * self._rng.standard_normal(
                (per * len(top), d)))
        U = np.clip(np.concatenate(pool), 0.0, 1.0)
        radius = 0.05 * math.sqrt(d)
        if self.exploring:
            # Stalled (typically refining one basin while EI sees nothing better elsewhere):
            # one space-filling step, the Sobol candidate the model knows least about (its
            # largest predictive std, times P(feasible)), then back to EI.
            Us = pool[0]
            _, sd = model.predict_unit(Us)
            score = np.log(np.maximum(sd, 1e-300))
            if clf is not None:
                score = score + np.log(np.clip(clf.predict_proba_unit(Us), 1e-12, 1.0))
            if len(P):
                d2 = ((Us[:, None, :] - P[None, :, :]) ** 2).sum(-1)
                score = score + np.log(np.clip(1 - np.exp(-d2 / (2 * radius**2)), 1e-12, 1)).sum(1)
            i = int(np.argmax(score))
            return Us[i], float(model.predict_unit(Us[i:i + 1])[0][0])
        score, mu = self._score_np(model, clf, U, best, P, radius)
        order = np.argsort(-score)[:5]
        start = U[order]
        if not hasattr(model, "torch_predict"):
            return self._polish_fd(model, clf, start, best, P, radius)
        u = torch.as_tensor(start).clone().requires_grad_(True)
        opt = torch.optim.Adam([u], lr=0.01)
        with torch.enable_grad():
            for _ in range(30):
                opt.zero_grad()
                (-self._score_torch(model, clf, u, best, P, radius).sum()).backward()
                opt.step()
                with torch.no_grad():
                    u.clamp_(0.0, 1.0)
        cand = np.concatenate([start, u.detach().numpy()])
        s2, mu2 = self._score_np(model, clf, cand, best, P, radius)
        i = int(np.argmax(s2))
        return cand[i], float(mu2[i])



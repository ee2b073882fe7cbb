"""``SurrogateSampler``: an Optuna sampler whose proposals are screened by surrogates.

Each proposal: a start-up design for the first ``n_startup_trials`` trials (uniform random by
default, keyed by seed and trial number so that campaign workers share it; ``startup="sobol"``
for scrambled Sobol; space-filling designs are known to be poor for estimating covariance
parameters, Zhu & Stein, "Spatial sampling design for prediction with estimated parameters",
JABES 2006); then the models are refitted when new results exist and the acquisition's best
design is proposed. The parts, each a module with one job:

* :mod:`explore.results`: the finished trials as the models' table (feasible COMPLETE trials
  train the regressor, infeasible COMPLETE and FAIL trials the classifier; no penalty value);
* :mod:`explore.warping`: the output scale the models learn;
* :mod:`explore.models`: which regressor (gradient-enhanced GP with gradients; deep ensemble
  or GP with values only, chosen on held-out error) and its fit;
* :mod:`explore.acquisition`: log EI (or LCB) plus log P(feasible) plus the local penalty of
  pending designs, maximised over a candidate pool and polished;
* :mod:`explore.optuna_gp`: Optuna's GP-EI on the sampler's output scale, which proposes when
  the values-only choice picks the GP (``chicane:proposal = "gp"``) and when a values-only
  model ranks the latest results badly (Kendall tau below ``tau_threshold`` over the last
  ``tau_window`` predicted results: ``"gp-fallback"``; never from the gradient-enhanced GP,
  which knows more than a values-only GP); a GP-EI proposal that repeats an evaluated design is
  replaced by the sampler's own (``chicane:gp_repeat``);
* :mod:`explore.claims`: every model-based proposal is claimed before it is returned
  (``chicane:design``, checked and written under ``design_lock``, a campaign's budget gate),
  so that concurrent workers never propose one design twice;
* :mod:`explore.multifidelity`: with a cheap fidelity of the objective (``low_fidelity``, e.g.
  the QSS lap or a coarse-mesh solve) proposals are made on the cheap GP as the prior mean of
  the costly objective (``chicane:proposal = "multi-fidelity"``), and the cheap start design
  replaces the costly start-up;
* :mod:`explore.records`: what each proposal records with its trial (how it was made, the
  predicted value, the model).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from optuna.distributions import BaseDistribution
from optuna.samplers import BaseSampler, RandomSampler
from optuna.search_space import IntersectionSearchSpace
from optuna.trial import TrialState
from scipy.stats import kendalltau

from . import acquisition
from .claims import claim, repeats, seen_designs
from .models import GEK_MAX, GEK_SETTINGS, ModelChoice
from .multifidelity import MultiFidelity
from .optuna_gp import OptunaGP
from .records import (
    FIDELITY,
    FINISHED,
    GP_REPEAT,
    MODEL,
    PREDICTED,
    PROPOSAL,
    constraints_of,
    is_feasible,
    record,
)
from .results import TARGET, results_table
from .space import as_distributions, is_numeric, numeric_box, params_from_unit, sobol_points
from .warping import OutputWarp

__all__ = ["GEK_MAX", "GEK_SETTINGS", "PROPOSAL", "SurrogateSampler", "constraints_of",
           "is_feasible"]


class SurrogateSampler(BaseSampler):
    """Surrogate-screened proposals; see the module docstring.

    Parameters: ``space`` (optional, dict as for :func:`explore.minimize`; without it the
    intersection search space of past trials is used), ``seed``, ``n_startup_trials``,
    ``acquisition`` (``"ei"`` or ``"lcb"``), ``kappa`` (LCB width), ``n_candidates`` (Sobol
    pool), ``n_local`` (perturbations of the best designs), ``tau_threshold``/``tau_window``
    (fallback rule), ``full_retrain_every``, ``model`` (``"auto"``, ``"ensemble"``, ``"gp"``,
    ``"gek"``) and ``model_options`` (settings of :class:`surrogates.DeepEnsemble`),
    ``stall_window`` (see :meth:`_stalled`), ``startup`` (``"random"`` or ``"sobol"``),
    ``warp`` (``"auto"``, ``"log"``, ``"none"``), ``low_fidelity`` (``params -> value``) with
    ``low_fidelity_start``, ``low_fidelity_local``, ``low_fidelity_name`` (see
    :class:`explore.multifidelity.MultiFidelity`), ``design_lock`` (``acquire``/``release``,
    held while a proposal is checked against the designs seen and claimed; None: one process,
    one trial at a time).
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
        if startup not in ("random", "sobol"):
            raise ValueError(f"startup must be 'random' or 'sobol', but got {startup!r}")
        if acquisition not in ("ei", "lcb"):
            raise ValueError(f"acquisition must be 'ei' or 'lcb', but got {acquisition!r}")
        if n_startup_trials < 2:
            raise ValueError(f"n_startup_trials must be >= 2, but got {n_startup_trials}")
        if low_fidelity is not None and not callable(low_fidelity):
            raise ValueError(f"low_fidelity must be callable (params -> value), got "
                             f"{low_fidelity!r}")
        self.warp, self.startup, self.model = warp, startup, model
        self.output = OutputWarp(warp, full_retrain_every)
        self.stall_window, self._stall_count, self.exploring = int(stall_window), 0, False
        self._space = None if space is None else as_distributions(space)
        self._seed = seed
        # the start-up stream: the seed, or (unseeded) fresh entropy for this sampler
        self._start_entropy = int(seed) if seed is not None else int(
            np.random.SeedSequence().entropy)
        self.n_startup_trials = int(n_startup_trials)
        self.acquisition, self.kappa = acquisition, float(kappa)
        self.n_candidates, self.n_local = int(n_candidates), int(n_local)
        self.tau_threshold, self.tau_window = float(tau_threshold), int(tau_window)
        self.models = ModelChoice(model, seed=self.seed, full_retrain_every=full_retrain_every,
                                  model_options=model_options)
        self.gp = OptunaGP(seed, subset_seed=self.seed)
        self.reseed_rng(seed)
        self._intersection = IntersectionSearchSpace(include_pruned=True)
        self._sobol_points: dict = {}
        self.multi_fidelity = None if low_fidelity is None else MultiFidelity(
            low_fidelity, start=low_fidelity_start, local=low_fidelity_local,
            name=low_fidelity_name, entropy=self._start_entropy, seed=self.seed,
            every=full_retrain_every)
        self.design_lock = design_lock

    def reseed_rng(self, seed: int | None = None) -> None:
        """New random streams for the candidate pool and the helper samplers (the start-up
        design keeps the constructor's seed: it is indexed by trial number)."""
        self._rng = np.random.default_rng(seed)
        self._independent = RandomSampler(seed=seed)
        self.gp.reseed(seed)

    @property
    def seed(self) -> int:
        """The constructor's seed as an int for the models and subsets it seeds (0 when the
        sampler is unseeded: their fits stay deterministic given the trials)."""
        return 0 if self._seed is None else int(self._seed)

    def infer_relative_search_space(self, study, trial) -> dict[str, BaseDistribution]:
        space = self._space if self._space is not None else self._intersection.calculate(study)
        return {n: d for n, d in space.items() if is_numeric(d)}

    def sample_independent(self, study, trial, param_name, param_distribution):
        return self._independent.sample_independent(study, trial, param_name, param_distribution)

    # -- proposals -----------------------------------------------------------------------------
    def _start_point(self, index: int, dim: int) -> np.ndarray:
        """Start-up design point ``index``: uniform random from a stream keyed by the seed and
        the trial number (every worker of a campaign agrees on it), or scrambled Sobol."""
        if self.startup == "random":
            return np.random.default_rng([self._start_entropy, index, dim]).random(dim)
        pts = self._sobol_points.get(dim)
        if pts is None or len(pts) <= index:
            pts = sobol_points(2 * (index + 1), dim, self._seed)
            self._sobol_points[dim] = pts
        return pts[index]

    def _record(self, study, trial, how: str, predicted: float | None = None, model=None):
        record(study, trial, PROPOSAL, how)
        if predicted is not None:
            record(study, trial, PREDICTED, float(predicted))
        if model is not None:
            record(study, trial, MODEL, model.kind)

    def sample_relative(self, study, trial, search_space) -> dict:
        if not search_space:
            return {}
        box = numeric_box(search_space)
        if self.multi_fidelity is None and trial.number < self.n_startup_trials:
            self._record(study, trial, self.startup)
            return params_from_unit(self._start_point(trial.number, box.dim), box, search_space)
        finished = study.get_trials(deepcopy=False, states=FINISHED)
        table = self.output.apply(results_table(finished, box), box)
        if self.multi_fidelity is not None:
            u = self._mf_proposal(study, trial, box, table, search_space)
        elif (int(table["feasible"].sum()) if len(table) else 0) < 3:
            self._record(study, trial, self.startup)  # nothing to learn a regression from yet
            return params_from_unit(self._start_point(trial.number, box.dim), box, search_space)
        else:
            model, clf = self.models.fit(box, table)
            params = None
            if model.kind == "gaussian-process" and self.model == "auto":
                # the GP won on held-out error: Optuna's tuned GP-EI proposes
                params = self._gp_proposal(study, trial, box, model, "gp", search_space)
            # not with the gradient-enhanced GP: Optuna's GP sees one number per solve where
            # it sees d + 1, so falling back to it discards what the model knows (README,
            # "Lap-time campaigns": its fallback proposals did not improve on the incumbent)
            if not params and model.kind != "gradient-gp" and self._ranks_badly(finished):
                params = self._gp_proposal(study, trial, box, model, "gp-fallback",
                                           search_space)
            if params:
                return params
            u, mu = self._propose(box, table, model, clf, self._pending(study, trial, box))
            self._record(study, trial, "surrogate-explore" if self.exploring else "surrogate",
                         self.output.unwarp(mu), model)
        return self._claim(study, trial, box, params_from_unit(u, box, search_space),
                           search_space)

    @staticmethod
    def _pending(study, trial, box) -> np.ndarray:
        """The unit-box designs of the other RUNNING trials (their params, or their claims
        while Optuna has not stored the params)."""
        return seen_designs(study, trial, box, states=(TrialState.RUNNING,))[0]

    def _claim(self, study, trial, box, params: dict, search_space) -> dict:
        """``params`` claimed for ``trial`` (:func:`explore.claims.claim`)."""
        return claim(study, trial, params, box=box, distributions=search_space, rng=self._rng,
                     lock=self.design_lock)

    def _gp_proposal(self, study, trial, box, model, how: str, search_space) -> dict | None:
        """Optuna's GP-EI proposal, claimed; None when it gives none or repeats a design seen
        (on a deterministic objective a wasted evaluation: on Branin the same box-edge design
        9 times in 40 evaluations; EI is ~0 at a design the GP has seen, so the sampler's own
        acquisition on the same model proposes instead). The model still predicts the design,
        so that its ranking of the coming results is measured (the sampler returns to its own
        proposals once it ranks well again)."""
        params = self.gp.propose(study, trial, box, self.output)
        if params is None:
            return None
        u = box.to_unit(np.array([[params[n] for n in box.names]], dtype=float))
        if repeats(seen_designs(study, trial, box)[0], u[0]):
            record(study, trial, GP_REPEAT, True)
            return None
        self._record(study, trial, how, self.output.unwarp(float(model.predict_unit(u)[0][0])),
                     model)
        return self._claim(study, trial, box, params, search_space)

    def _mf_proposal(self, study, trial, box, table, search_space) -> np.ndarray:
        """The multi-fidelity proposal's unit-box design (recorded with its cheap evaluations,
        ``chicane:fidelity``)."""
        n_feas = int(table["feasible"].sum()) if len(table) else 0
        # the costly results on the scale the output warping chose (log with gradients: a
        # far-off lap among close ones otherwise sets the GP's scales and EI proposes box
        # corners); the cheap GP on the same kind of scale
        warped = self.output.params is not None if n_feas >= 3 else self.warp != "none"

        def choose(model, clf, P, best, top):
            return self._propose(box, table, model, clf, P, best=best, top=top)

        u, mu, model, info = self.multi_fidelity.propose(
            box, table, warped, self._pending(study, trial, box),
            lambda v: params_from_unit(v, box, search_space), choose, self._rng)
        self._record(study, trial, "multi-fidelity",
                     None if mu is None else self.output.unwarp(mu), model)
        record(study, trial, FIDELITY, info)
        return u

    def _ranks_badly(self, finished) -> bool:
        """Kendall tau of the model's predictions against the results over the last
        ``tau_window`` predicted results is below ``tau_threshold``."""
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

    def _stalled(self, y: np.ndarray) -> bool:
        """No gain of 0.1% of the value range over the last ``stall_window`` results; then
        every other proposal explores (the others stay with EI)."""
        w = self.stall_window
        if len(y) < w + 5:
            return False
        before, recent = y[:-w].min(), y[-w:].min()
        self._stall_count += 1
        return before - recent < 1e-3 * float(np.ptp(y)) and self._stall_count % 2 == 0

    def _propose(self, box, table, model, clf, P, best=None, top=None):
        """The acquisition's best design in the unit box and its predicted value; ``best``
        (the incumbent for EI) and ``top`` (the designs the local candidates perturb) default
        to those of the feasible results in ``table``."""
        feas = table[table["feasible"]] if len(table) else table
        y = feas[TARGET].to_numpy() if len(feas) else np.zeros(0)
        if best is None:
            best = float(y.min())
        self.exploring = self.acquisition == "ei" and len(y) > 0 and self._stalled(y)
        if top is None:
            Uf = box.to_unit(feas[list(box.names)].to_numpy())
            top = Uf[np.argsort(y)[: min(5, len(y))]]
        sobol, pool = acquisition.candidate_pool(self._rng, top, box.dim, self.n_candidates,
                                                 self.n_local)
        acq = acquisition.Acquisition(model, clf, best, P, box.dim, kind=self.acquisition,
                                      kappa=self.kappa)
        if self.exploring:
            return acquisition.most_uncertain(acq, sobol)
        return acquisition.maximise(acq, pool)

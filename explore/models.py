"""Which regressor a surrogate-screened proposal uses, and its fit.

Owns :class:`ModelChoice`. With gradients in every result, the gradient-enhanced GP
(:class:`surrogates.gek.GradientGP`, n (d + 1) data; beyond ``GEK_MAX`` data it keeps the best
designs, a local model around the incumbent, where the acquisition looks). With values only,
the deep ensemble and the GP baseline are both fitted at each full retrain and the one with
the lower held-out error is kept (the ensemble's out-of-bag RMSE, once it has enough
out-of-bag rows, against the GP's closed-form leave-one-out RMSE), the ensemble only when it
is :func:`clearly_better`; between full retrains only the chosen one is updated (the ensemble
by continued training of its weights). Infeasible and failed results train the feasibility
classifier.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from surrogates import DeepEnsemble, DesignBox, FeasibilityClassifier, GaussianProcessSurrogate
from surrogates.gek import GradientGP

from .results import TARGET, has_gradients

GEK_MAX = 1200  # value + gradient data the gradient-enhanced GP conditions on, at most
#: the gradient-enhanced GP's kernel and fit: Matern-5/2 fitted by multi-start L-BFGS-B, which
#: on real campaigns' cross-validation (``bench/gek_folds.py``) beat the squared exponential,
#: whose infinite smoothness extrapolates wildly where a limit starts to bind; in the
#: gradients' principal axes when that frame's likelihood is higher (``rotate="auto"``: a lap
#: that depends on a ratio of two variables, base speed over gear ratio, is a valley across
#: the box's diagonal, which an axis-aligned kernel fits poorly).
GEK_SETTINGS = dict(kernel="matern52", optimizer="lbfgs", rotate="auto")
MODELS = ("auto", "ensemble", "gp", "gek")


def clearly_better(ensemble, gp) -> bool:
    """The ensemble's out-of-bag squared errors are below the GP's leave-one-out ones on the
    same rows by more than two standard errors of the mean paired difference.

    The burden of proof is on the ensemble: on a few value-only points the GP and its Optuna
    GP-EI proposals are the better default, and a lower RMSE on 10-20 held-out rows is often
    noise (on Branin the ensemble won an unpaired comparison at 20 results and its proposals
    then found nothing better)."""
    idx, r_e = getattr(ensemble, "oob_residuals", (np.zeros(0, int), np.zeros(0)))
    r_g = gp.loo_residuals()
    if len(idx) < 2 or idx.max() >= len(r_g):
        return False
    diff = r_e**2 - r_g[idx] ** 2
    return float(diff.mean()) + 2.0 * float(diff.std(ddof=1)) / math.sqrt(len(diff)) < 0.0


class ModelChoice:
    """The regressor and classifier for a results table (:meth:`fit`), refitted only when the
    table grew; ``model`` is ``"auto"`` (above), ``"ensemble"``, ``"gp"`` or ``"gek"``;
    hyperparameters are re-optimised every ``full_retrain_every`` results, warm-started in
    between. ``latest`` is the latest (model, classifier)."""

    def __init__(self, model: str = "auto", *, seed: int = 0, full_retrain_every: int = 10,
                 model_options: Mapping | None = None):
        if model not in MODELS:
            raise ValueError(
                f"model must be 'auto', 'ensemble', 'gp' or 'gek', but got {model!r}")
        self.model, self.seed, self.every = model, int(seed), int(full_retrain_every)
        self.model_options = {"hidden": 32, "max_iter": 800, **(model_options or {})}
        self.latest = None
        self.last_errors: dict | None = None  # held-out errors of the latest values-only choice
        self._key = None
        self._state: dict | None = None

    def fit(self, box: DesignBox, table: pd.DataFrame):
        """(model, classifier or None) for ``table`` (see :mod:`explore.results`)."""
        key = (box, len(table))
        if self._key == key:
            return self.latest
        feas_table = table[table["feasible"]]
        grads = has_gradients(feas_table, box)
        state = self._state
        if state is None or state["box"] != box or state["grads"] != grads:
            state = {"box": box, "grads": grads, "since": self.every, "kind": None,
                     "ensemble": None}
        state["since"] += 1
        full = state["since"] >= self.every
        if grads and self.model in ("auto", "gek"):
            model = self._gek(box, feas_table, state, full)
        else:
            model = self._values_only(box, feas_table, grads, state, full)
        if full:
            state["since"] = 0
        self._state = state
        clf = None
        if len(feas_table) < len(table):
            clf = FeasibilityClassifier(box, seed=self.seed).fit(table)
        self._key, self.latest = key, (model, clf)
        return self.latest

    def _gek(self, box, feas_table, state, full):
        """The gradient-enhanced GP on the best ``GEK_MAX // (d + 1)`` results at most. Between
        full retrains it starts from the last hyperparameters in the last frame, with 3
        L-BFGS-B iterations once the system is large (one new result among hundreds barely
        moves them)."""
        keep = max(GEK_MAX // (box.dim + 1), 10)
        sub = feas_table.nsmallest(keep, TARGET) if len(feas_table) > keep else feas_table
        init = None if full else state.get("gek_theta")
        n_data = len(sub) * (box.dim + 1)
        # the frame (box axes or the gradients' axes) is chosen at a full retrain and kept in
        # between, where the warm start's hyperparameters belong to it
        settings = dict(GEK_SETTINGS)
        if not full and state.get("gek_rotate") is not None:
            settings["rotate"] = state["gek_rotate"]
        model = GradientGP(box, target=TARGET, seed=self.seed, init=init, steps=200,
                           warm_steps=3 if n_data > 600 else None,
                           starts=5 if n_data <= 600 else 2, **settings).fit(sub)
        state["gek_theta"] = model.theta.numpy()
        if settings["rotate"] == "auto":
            state["gek_rotate"] = "gradients" if model.metadata.get("rotated") else "none"
        state["kind"] = "gek"
        return model

    def _values_only(self, box, feas_table, grads, state, full):
        kinds = {"auto": ("ensemble", "gp"), "ensemble": ("ensemble",), "gp": ("gp",),
                 "gek": ("ensemble",)}[self.model]
        fitted = {}
        if "gp" in kinds and (full or state["kind"] == "gp" or self.model == "gp"):
            fitted["gp"] = GaussianProcessSurrogate(box, target=TARGET, seed=self.seed,
                                                    n_restarts=1).fit(feas_table)
        if "ensemble" in kinds:
            if full or state["ensemble"] is None:
                fitted["ensemble"] = DeepEnsemble(
                    box, target=TARGET, gradients=grads, seed=self.seed + len(feas_table),
                    **self.model_options).fit(feas_table)
            elif state["kind"] == "ensemble":
                fitted["ensemble"] = state["ensemble"].refit(feas_table, max_iter=150)
        if full:
            state["kind"] = self._choose(fitted, grads) if len(fitted) == 2 else next(iter(fitted))
        if "ensemble" in fitted:
            state["ensemble"] = fitted["ensemble"]
        return fitted.get(state["kind"]) or state["ensemble"]

    def _choose(self, fitted, grads) -> str:
        meta = fitted["ensemble"].metadata
        need = 3 if grads else 10  # with gradients each row carries d + 1 data
        e_err = meta.get("oob_rmse", np.inf) if meta.get("oob_n", 0) >= need else np.inf
        g_err = fitted["gp"].loo_rmse()
        self.last_errors = {"ensemble_oob_rmse": e_err, "gp_loo_rmse": g_err}
        return "ensemble" if e_err < g_err and clearly_better(fitted["ensemble"],
                                                               fitted["gp"]) else "gp"

"""Multi-fidelity proposals: the cheap fidelity's GP as the prior mean of the costly objective.

Owns :class:`MultiFidelity`, what :class:`explore.sampler.SurrogateSampler` does with a
``low_fidelity``: keep the cheap evaluations (:class:`explore.fidelity.CheapFidelity`), fit
:class:`explore.fidelity.PriorMeanModel` (the cheap GP ``g``, the calibration ``a + b g`` and a
gradient-enhanced GP on the residual) and screen each proposal by its cheap value. It replaces
the start-up design: the first costly design is the cheap model's best. The models are in
:mod:`explore.fidelity`; the acquisition is the sampler's.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from surrogates import FeasibilityClassifier, gradient_column
from surrogates.gek import GradientGP

from .fidelity import CheapFidelity, PriorMeanModel, calibrate
from .models import GEK_MAX
from .results import TARGET, has_gradients


class MultiFidelity:
    """The cheap fidelity ``fn`` (params -> value) of a study: ``start`` random start points
    (default ``max(10 d, 40)``), ``local`` cheap points around the best designs per proposal
    (default ``d``), ``name`` in the trial records; ``entropy`` and ``seed`` key its streams
    and fits; the residual GP's hyperparameters are re-optimised every ``every`` results."""

    def __init__(self, fn, *, start=None, local=None, name="cheap", entropy=0, seed=0,
                 every=10):
        self.fn, self.start, self.local, self.name = fn, start, local, str(name)
        self.entropy, self.seed, self.every = entropy, int(seed), int(every)
        self.cheap: CheapFidelity | None = None
        self.last_calibration = None  # (a, b, "prior" or "plain") of the latest fit
        self._state = None

    def cheap_for(self, box) -> CheapFidelity:
        if self.cheap is None or self.cheap.box != box:
            self.cheap = CheapFidelity(self.fn, box, n_start=self.start or max(10 * box.dim, 40),
                                       entropy=self.entropy, name=self.name, seed=self.seed)
        return self.cheap

    def propose(self, box, table, warped: bool, P, to_params, choose, rng):
        """(unit design, predicted value or None, model, record) of one proposal from the
        warped results ``table`` (``warped``: on the log scale; with fewer than 3 feasible
        results the cheap GP's own scale follows the sampler's mode ``warped``), pending
        designs ``P`` and ``choose(model, clf, P, best, top) -> (u, mu)``, the acquisition's
        maximiser. Before a design is proposed its cheap value is computed; when it falls
        outside the cheap GP's 3-sigma band (the model was wrong there) the models are refitted
        and the proposal is made again (at most twice: "screened" designs, counted)."""
        cheap = self.cheap_for(box)
        n0, s0 = cheap.n_evals, cheap.seconds
        cheap.start(to_params)
        cheap.log_warp = warped
        names = list(box.names)
        done = box.to_unit(table[names].to_numpy(float)) if len(table) else np.empty((0, box.dim))
        if len(done):
            cheap.evaluate(done, to_params)  # the cheap value at every costly design
        feas = table[table["feasible"]] if len(table) else table
        n_local = box.dim if self.local is None else int(self.local)
        if len(feas) and n_local > 0:  # cheap points around the best designs: g sharp there
            top = box.to_unit(feas.nsmallest(min(3, len(feas)), TARGET)[names].to_numpy(float))
            local = top[rng.integers(0, len(top), n_local)] + \
                0.05 * rng.standard_normal((n_local, box.dim))
            cheap.evaluate(np.clip(local, 0.0, 1.0), to_params)
        screened, q = 0, math.nan
        for _ in range(3):
            model, clf = self.models(box, table, cheap)
            # the incumbent for EI and the designs to perturb: the costly results' best and the
            # cheap model's best designs (before any costly result, those alone)
            Uc = np.array(cheap.U)
            mc = model.predict_unit(Uc)[0]
            top, best = Uc[np.argsort(mc)[:3]], float(mc.min())
            if model.residual is not None:
                y = feas[TARGET].to_numpy(float)
                Uf = box.to_unit(feas[names].to_numpy(float))
                top, best = np.concatenate([Uf[np.argsort(y)[:5]], top]), float(y.min())
            # before the residual model exists, designs already solved are penalised too
            Pall = P if model.residual is not None else np.concatenate([P, done])
            u, mu = choose(model, clf, Pall, best, top)
            u = box.to_unit(np.array([[to_params(u)[n] for n in names]], float))[0]
            q = float(cheap.evaluate(u[None], to_params)[0])
            mg, sg = model.cheap.predict_unit(u[None])
            if not math.isfinite(q) or abs(float(cheap.warp(q)) - float(mg[0])) <= 3.0 * max(
                    float(sg[0]), 1e-9):
                break
            screened += 1
        info = {"name": cheap.name, "evals": cheap.n_evals - n0, "failed_total": cheap.n_failed,
                "seconds": round(cheap.seconds - s0, 6),
                "value": q if math.isfinite(q) else None, "screened": screened,
                "prior": bool(model.b > 0)}
        return u, (mu if model.residual is not None else None), model, info

    def models(self, box, table, cheap):
        """:class:`explore.fidelity.PriorMeanModel` and the feasibility classifier."""
        g = cheap.model()
        names = list(box.names)
        clf = None
        if len(table) and 0 < int(table["feasible"].sum()) < len(table):
            clf = FeasibilityClassifier(box, seed=self.seed).fit(table)
        feas = table[table["feasible"]] if len(table) else table
        y = feas[TARGET].to_numpy(float) if len(feas) else np.zeros(0)
        gx = g.predict_unit(box.to_unit(feas[names].to_numpy(float)))[0] if len(y) else y
        if len(y) < 3:
            # no residual model yet: the cheap model alone, on its own scale (the costly results
            # are only penalised designs; their scale is not yet known)
            spread = float(np.std(cheap.warp(cheap.y)))
            return PriorMeanModel(g, 0.0, 1.0, None, 0.0, 0.1 * spread), clf
        a, b, r = self._residual(box, feas, g, calibrate(gx, y), len(y))
        return PriorMeanModel(g, a, b, r), clf

    def _residual(self, box, feas, g, ab, n_results):
        """(a, b, residual GP): two models of the same data, the cheap prior (a + b g) and
        none (b = 0, the plain GP on f); the one with the higher marginal likelihood of f is
        used (the residual is f minus a known function, so the likelihoods compare directly,
        with the standardisation's Jacobian n_obs log std added). A prior that ranks designs
        near the optimum poorly makes the residual rougher than f itself; then the plain GP
        wins."""
        names = list(box.names)
        rows, grads = feas, has_gradients(feas, box)
        if grads:  # beyond GEK_MAX data: the best designs only, as in explore.models
            keep = max(GEK_MAX // (box.dim + 1), 10)
            if len(rows) > keep:
                rows = rows.nsmallest(keep, TARGET)
        y_s = rows[TARGET].to_numpy(float)
        g_s = g.predict_unit(box.to_unit(rows[names].to_numpy(float)))[0]
        dg = g.gradient(rows[names].to_numpy(float)) if grads else None
        gcols = [gradient_column(TARGET, n) for n in names]
        state = self._state
        if state is None or state["box"] != box or state["grads"] != grads:
            state = {"box": box, "grads": grads, "theta": {}, "n": 0}
        full = n_results - state["n"] >= self.every
        n_obs = len(rows) * (1 + (box.dim if grads else 0))
        fits = {}
        for kind, (aa, bb) in (("prior", ab), ("plain", (0.0, 0.0))):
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
                r = GradientGP(box, target=TARGET, gradients=grads, seed=self.seed, init=init,
                               steps=80).fit(resid)
            state["theta"][kind] = r.theta.numpy()
            fits[kind] = (r.metadata["nll"] + n_obs * math.log(r.y_std), aa, bb, r)
        if full:
            state["n"] = n_results
        self._state = state
        kind = min(fits, key=lambda k: fits[k][0])
        _, a, b, r = fits[kind]
        self.last_calibration = (a, b, kind)
        return a, b, r

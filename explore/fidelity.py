"""Multi-fidelity screening: a cheap fidelity of the objective as the prior mean of the costly one.

The model is the autoregressive one of Kennedy & O'Hagan ("Predicting the output from a complex
computer code when fast approximations are available", Biometrika 87(1), 2000)::

    f(x) = a + b g(x) + r(x)

* ``g``: a Gaussian process fitted to many cheap evaluations (a random start design, points
  around the best designs found so far, and the cheap value at every costly design);
* ``a``, ``b``: least squares on the costly results, shrunk towards ``b = 1`` by the weight
  of two results (with a handful of results the slope alone is noise);
* ``r``: a GP on the residuals ``f - a - b g``; gradient-enhanced when the costly results carry
  gradients (``dr = df - b dg``, with ``dg`` the cheap GP's own derivative).

The predictive standard deviation combines ``r``'s and ``b`` times ``g``'s. With the QSS lap as the
cheap fidelity of the 14-DOF lap (milliseconds against seconds), the cheap model knows the
design box before the first costly solve, so the costly start-up design is replaced by the cheap
one (see :class:`explore.SurrogateSampler`, ``low_fidelity``).
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Callable

import numpy as np
import pandas as pd
import torch

from surrogates import DesignBox, gradient_column
from surrogates.gek import GradientGP

from .errors import ExploreError

__all__ = ["CheapFidelity", "PriorMeanModel", "calibrate", "log_shift"]

log = logging.getLogger("chicane.explore")
CHEAP = "cheap"
MAX_POINTS = 800  # cheap values the cheap GP conditions on, at most
GEK_POINTS = 120  # cheap values with gradients, at most (120 (d + 1) data in d dimensions)


class CheapFidelity:
    """Cheap evaluations of the objective on the unit box, and the GP fitted to them.

    ``fn(params) -> float`` is the cheap fidelity (a non-finite value or an exception: no value
    at that design; the first exception is logged). It may also return ``(value, gradient)``
    with ``gradient`` a mapping of ``d value / d name`` in physical units (a coarse-mesh solve
    has them at no extra cost); when every stored value has one, the cheap GP is
    gradient-enhanced (:class:`surrogates.gek.GradientGP`), so that a few costly cheap
    evaluations in 8 dimensions give a usable model. ``n_start`` random designs are evaluated
    before the first costly proposal, drawn from a stream keyed by ``entropy`` (so that every
    worker of a campaign evaluates the same ones). Every evaluation is counted, with its time.
    """

    def __init__(self, fn: Callable[[dict], float], box: DesignBox, *, n_start: int,
                 entropy: int, name: str = CHEAP, seed: int = 0):
        if not callable(fn):
            raise ExploreError(f"low_fidelity must be callable (params -> value), got {fn!r}")
        if n_start < 2:
            raise ExploreError(f"low_fidelity_start must be >= 2, got {n_start}")
        self.fn, self.box, self.n_start, self.name = fn, box, int(n_start), name
        self.entropy, self.seed = int(entropy), int(seed)
        self.U: list[np.ndarray] = []
        self.y: list[float] = []
        self.G: list[np.ndarray | None] = []  # gradients in physical units, or None
        self._known: dict[tuple, float] = {}
        self.n_evals = 0
        self.n_failed = 0
        self.seconds = 0.0
        self._gp = None
        self._gp_n = -1
        self._gp_warp = None
        self._gp_grads = None
        self._theta = None
        self._warned = False
        self.log_warp = False
        self.warp_params = None

    @staticmethod
    def _key(u) -> tuple:
        return tuple(np.round(np.asarray(u, float), 9).tolist())

    def evaluate(self, U, to_params: Callable[[np.ndarray], dict]) -> np.ndarray:
        """Cheap values at unit points ``U`` (cached: a design is evaluated once)."""
        out = []
        for u in np.atleast_2d(np.asarray(U, float)):
            k = self._key(u)
            if k not in self._known:
                t0 = time.perf_counter()
                g = None
                try:
                    v = self.fn(to_params(u))
                    if isinstance(v, tuple):
                        v, grad = v
                        if grad is not None:
                            g = np.array([float(grad[n]) for n in self.box.names])
                            g = g if np.all(np.isfinite(g)) else None
                    v = float(v)
                except Exception as exc:  # a cheap model that fails at a design: no value there
                    if not self._warned:
                        log.warning("cheap fidelity %s failed at %s: %s", self.name,
                                    to_params(u), exc)
                        self._warned = True
                    v = math.nan
                self.seconds += time.perf_counter() - t0
                self.n_evals += 1
                if not math.isfinite(v):
                    self.n_failed += 1
                    v = math.nan
                else:
                    self.U.append(np.array(u, float))
                    self.y.append(v)
                    self.G.append(g)
                self._known[k] = v
            out.append(self._known[k])
        return np.array(out)

    def start(self, to_params) -> None:
        """The start design (once)."""
        if self._gp_n >= 0 or len(self.y) >= self.n_start:
            return
        rng = np.random.default_rng([self.entropy, 0x6368, self.box.dim])
        self.evaluate(rng.random((self.n_start, self.box.dim)), to_params)
        if len(self.y) < 2:
            raise ExploreError(
                f"cheap fidelity {self.name!r} gave no value at {self.n_evals} of "
                f"{self.n_evals} start designs (expected a finite value at most designs)")

    def warp(self, v):
        """The scale the cheap GP models: ``log(v - min + delta)`` (``delta`` = 10% of median -
        min of the cheap values) when ``log_warp``, else ``v`` (see ``explore.warping.OutputWarp``:
        a box holds laps twice as long as the best, which otherwise set the GP's scales)."""
        v = np.asarray(v, float)
        if self.warp_params is None:
            return v
        lo, delta = self.warp_params
        return np.log(np.maximum(v - lo + delta, 1e-300))

    @property
    def has_gradients(self) -> bool:
        """Every stored cheap value carries its gradient."""
        return bool(self.G) and all(g is not None for g in self.G)

    def model(self) -> GradientGP:
        """The GP on the (warped) cheap values, refitted when they grew (warm-started after
        the first); gradient-enhanced when every value has its gradient (at most
        ``GEK_POINTS`` points then: the start design and the best of the rest)."""
        grads = self.has_gradients
        if self._gp is not None and self._gp_n == len(self.y) and self._gp_warp == self.log_warp:
            return self._gp
        U, y = np.array(self.U), np.array(self.y)
        G = np.array(self.G, float) if grads else None
        cap = GEK_POINTS if grads else MAX_POINTS
        if len(y) > cap:  # the start design and the best of the rest
            n0 = min(self.n_start, cap // 2)
            rest = n0 + np.argsort(y[n0:])[:cap - n0]
            keep = np.concatenate([np.arange(n0), rest])
            U, y = U[keep], y[keep]
            G = G[keep] if grads else None
        names = list(self.box.names)
        table = pd.DataFrame(self.box.from_unit(U), columns=names)
        lo, delta = log_shift(self.y)
        self.warp_params = (lo, delta) if self.log_warp and delta > 0 else None
        table[CHEAP] = self.warp(y)
        if grads:  # d log(v - lo + delta) = dv / (v - lo + delta)
            scale = 1.0 / (y - lo + delta) if self.warp_params is not None else np.ones(len(y))
            for j, n in enumerate(names):
                table[gradient_column(CHEAP, n)] = G[:, j] * scale
        same = self._gp_warp == self.log_warp and self._gp_grads == grads
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gp = GradientGP(self.box, target=CHEAP, gradients=grads, seed=self.seed,
                            init=self._theta if same else None, steps=80).fit(table)
        self._theta = gp.theta.numpy()
        self._gp, self._gp_n, self._gp_warp, self._gp_grads = gp, len(self.y), self.log_warp, grads
        return gp


def log_shift(y) -> tuple[float, float]:
    """``(lo, delta)`` of the output warping ``z = log(y - lo + delta)``: ``lo`` the smallest
    value, ``delta`` 10% of median - smallest (``explore.warping.OutputWarp`` and the cheap GP)."""
    y = np.asarray(y, float)
    lo = float(y.min())
    return lo, 0.1 * (float(np.median(y)) - lo)


def calibrate(g: np.ndarray, y: np.ndarray, prior_weight: float = 2.0) -> tuple[float, float]:
    """``a, b`` of ``y ~ a + b g`` by least squares, the slope shrunk towards 1 with the weight
    of ``prior_weight`` results; ``b`` is kept >= 0 (a cheap model that ranks designs the
    other way round is no prior). With no result: ``(0, 1)``."""
    g, y = np.asarray(g, float), np.asarray(y, float)
    if len(y) == 0:
        return 0.0, 1.0
    gm, ym = g.mean(), y.mean()
    sgg = float(((g - gm) ** 2).sum())
    sgy = float(((g - gm) * (y - ym)).sum())
    k = prior_weight * (sgg / len(g) if sgg > 0 else 1.0)
    b = max((sgy + k) / (sgg + k), 0.0)
    return float(ym - b * gm), float(b)


class PriorMeanModel:
    """``a + b g(x) + r(x)`` (see the module docstring); ``residual=None``: ``r`` is the
    constant ``r_mean`` with standard deviation ``r_sd`` (before three costly results)."""

    kind = "multi-fidelity"

    def __init__(self, cheap: GradientGP, a: float, b: float, residual=None,
                 r_mean: float = 0.0, r_sd: float = 0.0):
        self.cheap, self.a, self.b, self.residual = cheap, float(a), float(b), residual
        self.r_mean, self.r_sd = float(r_mean), float(r_sd)

    def predict_unit(self, U):
        U = np.atleast_2d(np.asarray(U, float))
        mg, sg = self.cheap.predict_unit(U)
        if self.residual is None:
            mr, sr = np.full(len(U), self.r_mean), np.full(len(U), self.r_sd)
        else:
            mr, sr = self.residual.predict_unit(U)
        return self.a + self.b * mg + mr, np.sqrt(sr**2 + (self.b * sg) ** 2)

    def torch_predict(self, u: torch.Tensor):
        mg, sg = self.cheap.torch_predict(u)
        if self.residual is None:
            mr = torch.full_like(mg, self.r_mean)
            sr = torch.full_like(mg, self.r_sd)
        else:
            mr, sr = self.residual.torch_predict(u)
        return self.a + self.b * mg + mr, torch.sqrt(sr**2 + (self.b * sg) ** 2)

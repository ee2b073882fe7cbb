"""The acquisition: what a surrogate-screened proposal maximises, and how.

Owns: log expected improvement (or a lower confidence bound) plus log probability of
feasibility plus the local penalty of pending designs, written once in torch (so it is
differentiable where the model is) and evaluated on numpy candidates through the same code;
the candidate pool (fresh Sobol points and Gaussian perturbations of the best designs at three
scales); the polish of the best few by gradient ascent (models with ``torch_predict``) or
L-BFGS-B with finite differences; and the space-filling step a stalled search takes.

The local penalty (González et al., "Batch Bayesian optimization via local penalization",
AISTATS 2016, in a simple isotropic form of radius ``0.05 sqrt(d)``) keeps parallel workers off
one another's pending designs.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.stats import qmc

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def log_ei(mu: torch.Tensor, sd: torch.Tensor, best: float) -> torch.Tensor:
    """log E[max(best - f, 0)] for f ~ N(mu, sd^2); below z = -6 the asymptotic form
    log phi(z) - 2 log(-z), where the direct one underflows."""
    sd = sd.clamp_min(1e-12)
    z = (best - mu) / sd
    zs = torch.where(z < -6, torch.full_like(z, -6.0), z)
    near = torch.log((zs * torch.special.ndtr(zs) + torch.exp(-0.5 * zs**2 - _LOG_SQRT_2PI)
                      ).clamp_min(1e-300))
    zf = torch.where(z < -6, z, torch.full_like(z, -7.0))
    far = -0.5 * zf**2 - _LOG_SQRT_2PI - 2 * torch.log(-zf)
    return torch.where(z < -6, far, near) + torch.log(sd)


def local_penalty(u: torch.Tensor, P, radius: float) -> torch.Tensor:
    """sum over pending designs p of log(1 - exp(-|u - p|^2 / (2 radius^2)))."""
    if not len(P):
        return torch.zeros(u.shape[0], dtype=u.dtype)
    d2 = ((u[:, None, :] - torch.as_tensor(P, dtype=u.dtype)[None]) ** 2).sum(-1)
    return torch.log((1 - torch.exp(-d2 / (2 * radius**2))).clamp(1e-12, 1)).sum(1)


class Acquisition:
    """The score of ``d``-dimensional unit-box designs under ``model`` (``predict_unit``, and
    ``torch_predict`` when differentiable) and the feasibility classifier ``clf`` (or None):
    ``kind`` ``"ei"`` (log EI below ``best``) or ``"lcb"`` (-(mu - kappa sd)), plus log
    P(feasible) and the local penalty of the pending designs ``P``."""

    def __init__(self, model, clf, best: float, P, d: int, *, kind: str = "ei",
                 kappa: float = 2.0):
        self.model, self.clf, self.best, self.kind, self.kappa = model, clf, best, kind, kappa
        self.P = np.asarray(P, dtype=float).reshape(-1, d)
        self.radius = 0.05 * math.sqrt(d)
        self.differentiable = hasattr(model, "torch_predict")

    def _value(self, mu, sd) -> torch.Tensor:
        return log_ei(mu, sd, self.best) if self.kind == "ei" else -(mu - self.kappa * sd)

    def torch_score(self, u: torch.Tensor) -> torch.Tensor:
        mu, sd = self.model.torch_predict(u)
        score = self._value(mu, sd)
        if self.clf is not None:
            score = score + torch.log(self.clf.torch_proba(u).clamp(1e-12, 1.0))
        return score + local_penalty(u, self.P, self.radius)

    def score(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(score, predicted mean) of the rows of ``U``, without gradients."""
        U = np.asarray(U, dtype=float)
        mu, sd = self.model.predict_unit(U)
        with torch.no_grad():
            score = self._value(torch.as_tensor(mu, dtype=torch.float64),
                                torch.as_tensor(sd, dtype=torch.float64))
            score = score + local_penalty(torch.as_tensor(U), self.P, self.radius)
        score = score.numpy()
        if self.clf is not None:
            score = score + np.log(np.clip(self.clf.predict_proba_unit(U), 1e-12, 1.0))
        return score, np.asarray(mu)


def candidate_pool(rng, top: np.ndarray, d: int, n_candidates: int, n_local: int):
    """(Sobol points, the whole pool): ``n_candidates`` scrambled Sobol points and about
    ``n_local`` Gaussian perturbations of the designs ``top`` at scales 0.1, 0.02 and 0.004,
    clipped to the unit box."""
    sobol = qmc.Sobol(d=d, scramble=True, seed=rng).random(n_candidates)
    pool = [sobol]
    per = max(1, n_local // (3 * len(top)))
    for scale in (0.1, 0.02, 0.004):
        pool.append(np.repeat(top, per, axis=0) + scale * rng.standard_normal((per * len(top), d)))
    return sobol, np.clip(np.concatenate(pool), 0.0, 1.0)


def maximise(acq: Acquisition, U: np.ndarray) -> tuple[np.ndarray, float]:
    """The best design of the pool ``U`` after polishing its five best: 30 Adam steps on the
    differentiable score, or L-BFGS-B with finite differences from the three best; (design,
    predicted mean)."""
    score, _ = acq.score(U)
    start = U[np.argsort(-score)[:5]]
    if acq.differentiable:
        polished = _adam(acq, start)
    else:
        polished = np.array([start[0]] + [_lbfgs(acq, u0) for u0 in start[:3]])
    cand = np.concatenate([start, polished])
    s2, mu2 = acq.score(cand)
    i = int(np.argmax(s2))
    return cand[i], float(mu2[i])


def _adam(acq: Acquisition, start: np.ndarray) -> np.ndarray:
    u = torch.as_tensor(start).clone().requires_grad_(True)
    opt = torch.optim.Adam([u], lr=0.01)
    with torch.enable_grad():
        for _ in range(30):
            opt.zero_grad()
            (-acq.torch_score(u).sum()).backward()
            opt.step()
            with torch.no_grad():
                u.clamp_(0.0, 1.0)
    return u.detach().numpy()


def _lbfgs(acq: Acquisition, u0: np.ndarray) -> np.ndarray:
    from scipy.optimize import minimize

    r = minimize(lambda u: -float(acq.score(u[None, :])[0][0]), u0, method="L-BFGS-B",
                 bounds=[(0.0, 1.0)] * len(u0), options={"maxiter": 30, "eps": 1e-6})
    return np.clip(r.x, 0.0, 1.0)


def most_uncertain(acq: Acquisition, U: np.ndarray) -> tuple[np.ndarray, float]:
    """The space-filling step of a stalled search (typically refining one basin while EI sees
    nothing better elsewhere): the design of ``U`` the model knows least about (its largest
    predictive std, times P(feasible), with the local penalty); (design, predicted mean)."""
    mu, sd = acq.model.predict_unit(U)
    score = np.log(np.maximum(sd, 1e-300))
    if acq.clf is not None:
        score = score + np.log(np.clip(acq.clf.predict_proba_unit(U), 1e-12, 1.0))
    with torch.no_grad():
        score = score + local_penalty(torch.as_tensor(U), acq.P, acq.radius).numpy()
    i = int(np.argmax(score))
    return U[i], float(np.asarray(mu)[i])

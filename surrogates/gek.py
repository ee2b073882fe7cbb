"""Gradient-enhanced Gaussian process (GEK): a GP conditioned on values and gradients.

For an ARD kernel of the scaled squared distance, k(x, x') = s2 kappa(s) with
s = sum_i (x_i - x'_i)^2 / l_i^2, the covariances of a function and its derivatives follow by
differentiating the kernel (Rasmussen & Williams, "Gaussian Processes for Machine Learning",
2006, sec. 9.4; Solak et al., "Derivative observations in Gaussian process models of dynamic
systems", NIPS 2002). With D_i = (x_i - x'_i) / l_i^2:

    cov(f(x), df(x')/dx'_j)          = -2 kappa'(s) D_j
    cov(df(x)/dx_i, f(x'))           =  2 kappa'(s) D_i
    cov(df(x)/dx_i, df(x')/dx'_j)    = -4 kappa''(s) D_i D_j - 2 kappa'(s) delta_ij / l_i^2

so n results with gradients in d dimensions condition the GP on n (d + 1) data. Two kernels:
the squared exponential, kappa = exp(-s/2), and Matern-5/2, kappa = (1 + sqrt(5) r + 5 r^2/3)
exp(-sqrt(5) r) with r = sqrt(s) (twice differentiable, so its derivative process exists;
kappa' = -5/6 (1 + sqrt(5) r) exp(-sqrt(5) r), kappa'' = 25/12 exp(-sqrt(5) r)). A lap time is
smooth within one regime but bends where a limit starts to bind, which the infinitely smooth
squared exponential can only follow with short length scales. Hyperparameters (length scales,
signal variance, value and gradient noise) maximise the log marginal likelihood on their
logarithms, by Adam or by L-BFGS-B within the same bounds from several starts. Written in torch
so that the predictive mean and standard deviation are differentiable for acquisition
optimisation. Without gradient columns it is an ordinary GP with the same kernel.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .base import Surrogate
from .box import DesignBox, SurrogateError
from .table import TrainingData

__all__ = ["GradientGP"]

_DEFAULTS = dict(steps=80, lr=0.05, seed=0, init=None, warm_steps=None, max_data=None,
                 kernel="se", optimizer="adam", starts=1, rotate="none")
KERNELS = ("se", "matern52")
OPTIMIZERS = ("adam", "lbfgs")
ROTATIONS = ("none", "gradients", "auto")
_SQRT5 = math.sqrt(5.0)


def _matern52(s: torch.Tensor):
    """kappa(s), kappa'(s), kappa''(s) of Matern-5/2 as a function of the scaled squared
    distance s (module docstring)."""
    r = torch.sqrt(s.clamp_min(1e-30))  # clamped: no infinite d r / d s at r = 0
    e = torch.exp(-_SQRT5 * r)
    return (1.0 + _SQRT5 * r + 5.0 / 3.0 * s) * e, -5.0 / 6.0 * (1.0 + _SQRT5 * r) * e, \
        25.0 / 12.0 * e


class GradientGP(Surrogate):
    """GEK on the unit box. Settings: steps=80 (Adam steps, or L-BFGS-B iterations per start,
    on the hyperparameters), lr=0.05 (Adam's), seed=0, init=None (hyperparameters of a
    previous fit to start from: fewer steps needed, one start), warm_steps=None (the steps
    from ``init``; default max(10, steps // 4)), max_data=None (at most this many values plus
    gradient components, n (d + 1): beyond it the fit uses a seeded random subset of the rows,
    see ``Surrogate._max_rows``; None conditions on all), kernel="se" or "matern52",
    optimizer="adam" or "lbfgs", starts=1 (L-BFGS-B: the default start, then seeded random
    ones; the best likelihood wins), rotate="none", "gradients" or "auto" (below).

    ``rotate="gradients"`` gives the ARD kernel the axes of the gradients' outer-product
    matrix C = mean(g g^T) (the active-subspace directions, Constantine, "Active Subspaces",
    SIAM 2015) instead of the box's: a lap that depends on a combination of variables (the
    motor's base speed over the gear ratio, a valley across the box's diagonal) is then
    smooth along one kernel axis and steep along another, where an axis-aligned kernel needs
    short length scales on both. Inputs are rotated about the box centre, z = (u - 1/2) W +
    1/2, and gradients with them, g_z = g_u W (W orthogonal). ``"auto"`` fits both frames
    and keeps the higher marginal likelihood (the same data under two kernels; W comes from
    the data, not from the likelihood, so the rotated frame has no extra fitted
    hyperparameters). Without gradients there is nothing to rotate by.

    The cost of a fit grows as (n (d + 1))^3, so a campaign of thousands of solves needs
    ``max_data``."""

    kind = "gradient-gp"

    def __init__(self, box: DesignBox, **kwargs):
        base = {k: kwargs.pop(k) for k in ("target", "gradients", "feasible_column") if k in kwargs}
        unknown = set(kwargs) - set(_DEFAULTS)
        if unknown:
            raise SurrogateError(f"GradientGP: unknown settings {sorted(unknown)}; known are "
                                 f"{sorted(_DEFAULTS)}")
        settings = {**_DEFAULTS, **kwargs}
        for name, allowed in (("kernel", KERNELS), ("optimizer", OPTIMIZERS),
                              ("rotate", ROTATIONS)):
            if settings[name] not in allowed:
                raise SurrogateError(f"GradientGP: {name} = {settings[name]!r}; expected one "
                                     f"of {allowed}")
        if int(settings["starts"]) < 1:
            raise SurrogateError(f"GradientGP: starts = {settings['starts']!r}; expected >= 1")
        super().__init__(box, **base, **settings)
        self._W = None  # the kernel's frame: None for the box's axes (see rotate)

    # -- kernel --------------------------------------------------------------------------------
    def _blocks(self, A, B, ell, grads_a: bool, grads_b: bool):
        """Unit-variance kernel blocks between points A (m, d) and B (n, d): values first,
        then the gradient components point by point (module docstring)."""
        inv2 = 1.0 / ell**2
        diff = A[:, None, :] - B[None, :, :]  # (m, n, d)
        # the squared exponential's -2 kappa' = kappa and -4 kappa'' = -kappa, factored as
        # they always were: the same floating-point operations and autograd graph (its
        # gradient sums in the same order), so bitwise the same fits and predictions
        se = self.params.get("kernel", "se") == "se"
        s = (diff**2 * inv2).sum(-1)
        k, k1, k2 = (torch.exp(-0.5 * s), None, None) if se else _matern52(s)
        D = diff * inv2  # (m, n, d): (a_i - b_i) / l_i^2
        m, n, d = D.shape
        kd = k[..., None] * D if se else -2.0 * k1[..., None] * D  # cov(f(a), grad f(b))
        rows = [k]
        if grads_b:
            rows = [torch.cat([k, kd.reshape(m, n * d)], dim=1)]
        if not grads_a:
            return rows[0]
        kgf = -(k[..., None] * D).permute(0, 2, 1).reshape(m * d, n) if se else (
            2.0 * k1[..., None] * D).permute(0, 2, 1).reshape(m * d, n)
        if not grads_b:
            return torch.cat([rows[0], kgf], dim=0)
        outer = D[..., :, None] * D[..., None, :]
        if se:
            kgg = k[:, :, None, None] * (torch.diag(inv2)[None, None] - outer)
        else:
            kgg = (-4.0 * k2[:, :, None, None] * outer
                   - 2.0 * k1[:, :, None, None] * torch.diag(inv2)[None, None])
        kgg = kgg.permute(0, 2, 1, 3).reshape(m * d, n * d)
        return torch.cat([rows[0], torch.cat([kgf, kgg], dim=1)], dim=0)

    def _unpack(self, theta):
        d = self.box.dim
        ell = torch.exp(theta[:d].clamp(math.log(0.01), math.log(20.0)))
        sf2 = torch.exp(theta[d].clamp(-6.0, 6.0))
        sn2 = torch.exp(theta[d + 1].clamp(math.log(1e-8), 0.0))
        sg2 = torch.exp(theta[d + 2].clamp(math.log(1e-8), 0.0))
        return ell, sf2, sn2, sg2

    def _kernel_matrix(self, theta, U, n, with_g):
        ell, sf2, sn2, sg2 = self._unpack(theta)
        K = sf2 * self._blocks(U, U, ell, with_g, with_g)
        noise = torch.full((K.shape[0],), 0.0, dtype=K.dtype)
        noise[:n] = sn2
        noise[n:] = sg2
        return K + torch.diag(noise + 1e-10 * sf2)

    def _factor(self, theta, U, target, n, with_g):
        L, info = torch.linalg.cholesky_ex(self._kernel_matrix(theta, U, n, with_g))
        return L, int(info)

    def _max_rows(self, data: TrainingData) -> int | None:
        cap = self.params.get("max_data")
        if cap is None:
            return None
        per_row = 1 + (data.U.shape[1] if data.G is not None else 0)
        return max(int(cap) // per_row, 1)

    # log bounds of (length scales, signal variance, value noise, gradient noise): those of
    # _unpack's clamps, so that L-BFGS-B never sees a flat clamped region
    def _bounds(self, d: int) -> list[tuple[float, float]]:
        return [(math.log(0.01), math.log(20.0))] * d + [(-6.0, 6.0), (math.log(1e-8), 0.0),
                                                         (math.log(1e-8), 0.0)]

    def _nll(self, theta, U, target, n, with_g):
        """(negative log marginal likelihood, its gradient in ``theta``), or None where the
        kernel matrix is not positive definite. d nll / dK = (K^-1 - alpha alpha^T) / 2
        (Rasmussen & Williams eq. 5.9), so the gradient in theta is that of sum(W * K) with W
        held fixed: the same gradient as autograd through the Cholesky factor, whose backward
        pass is ~16x its forward one in torch (n = 1200: 0.67 s against 0.04 s)."""
        theta = theta.detach().clone().requires_grad_(True)
        with torch.enable_grad():
            K = self._kernel_matrix(theta, U, n, with_g)
            L, info = torch.linalg.cholesky_ex(K.detach())
            if info:
                return None
            alpha = torch.cholesky_solve(target[:, None], L)
            nll = 0.5 * float((target[:, None] * alpha).sum()) + float(
                torch.log(torch.diagonal(L)).sum())
            W = 0.5 * (torch.cholesky_inverse(L) - alpha @ alpha.T)
            (W * K).sum().backward()
        return nll, theta.grad

    def _adam(self, theta0, steps, U, target, n, with_g):
        theta = theta0.clone().requires_grad_(True)
        opt = torch.optim.Adam([theta], lr=float(self.params["lr"]))
        best, best_theta = math.inf, theta0.clone()
        for _ in range(steps):
            opt.zero_grad()
            out = self._nll(theta, U, target, n, with_g)
            if out is None:
                break
            if out[0] < best:
                best, best_theta = out[0], theta.detach().clone()
            theta.grad = out[1]
            opt.step()
        return best, best_theta

    def _lbfgs(self, theta0, steps, U, target, n, with_g):
        from scipy.optimize import minimize

        def f(x):
            out = self._nll(torch.as_tensor(x, dtype=torch.float64), U, target, n, with_g)
            return (1e30, np.zeros_like(x)) if out is None else (out[0], out[1].numpy())

        res = minimize(f, theta0.numpy(), jac=True, method="L-BFGS-B",
                       bounds=self._bounds(len(theta0) - 3), options={"maxiter": steps})
        return (float(res.fun), torch.as_tensor(res.x, dtype=torch.float64)) if np.isfinite(
            res.fun) and res.fun < 1e29 else (math.inf, theta0.clone())

    def _starts(self, d: int) -> list[torch.Tensor]:
        """The fit's starting hyperparameters: ``init`` alone, else the default start and,
        for L-BFGS-B, ``starts - 1`` seeded random ones inside the bounds."""
        init = self.params.get("init")
        if init is not None:
            return [torch.as_tensor(init, dtype=torch.float64)]
        out = [torch.tensor([math.log(0.3)] * d + [0.0, math.log(1e-4), math.log(1e-4)],
                            dtype=torch.float64)]
        if self.params.get("optimizer", "adam") == "lbfgs":
            rng = np.random.default_rng(int(self.params["seed"]))
            lo = np.array([math.log(0.05)] * d + [-2.0, math.log(1e-6), math.log(1e-6)])
            hi = np.array([math.log(2.0)] * d + [3.0, math.log(1e-2), math.log(1e-2)])
            out += [torch.as_tensor(rng.uniform(lo, hi)) for _ in
                    range(int(self.params.get("starts", 1)) - 1)]
        return out

    @staticmethod
    def _gradient_axes(G: np.ndarray) -> np.ndarray:
        """Orthonormal W whose columns are the eigenvectors of mean(g g^T), largest first
        (signs fixed so that each column's largest entry is positive: a deterministic frame)."""
        C = G.T @ G / max(len(G), 1)
        w, V = np.linalg.eigh(C)
        V = V[:, np.argsort(w)[::-1]]
        return V * np.sign(V[np.argmax(np.abs(V), axis=0), np.arange(V.shape[1])])

    def _frame(self, U: torch.Tensor) -> torch.Tensor:
        """Unit-box points in the kernel's frame (the identity unless rotated)."""
        return U if self._W is None else (U - 0.5) @ self._W + 0.5

    def _fit(self, data: TrainingData) -> None:
        rotate = self.params.get("rotate", "none")
        if data.G is None or rotate == "none":
            self._W = None
            return self._fit_frame(data)
        frames = [self._gradient_axes(data.G)] if rotate == "gradients" else [
            None, self._gradient_axes(data.G)]
        best = None
        for W in frames:
            self._W = None if W is None else torch.as_tensor(W, dtype=torch.float64)
            self._fit_frame(data)
            if best is None or self.metadata["nll"] < best[0]:
                best = (self.metadata["nll"], self._state(), dict(self.metadata))
        self._set_state(best[1])
        self.metadata.update(best[2], rotated=self._W is not None)

    def _fit_frame(self, data: TrainingData) -> None:
        torch.manual_seed(int(self.params["seed"]))
        U = torch.as_tensor(data.U, dtype=torch.float64)
        n, d = U.shape
        self.y_mean = float(np.mean(data.y))
        self.y_std = float(np.std(data.y)) or 1.0
        y = torch.as_tensor((data.y - self.y_mean) / self.y_std)
        with_g = data.G is not None
        G = data.G
        if with_g and self._W is not None:
            U, G = self._frame(U), G @ self._W.numpy()
        target = torch.cat([y, torch.as_tensor(G / self.y_std).reshape(-1)]) if with_g else y
        warm = self.params.get("warm_steps")
        steps = int(self.params["steps"]) if self.params.get("init") is None else (
            int(warm) if warm is not None else max(10, int(self.params["steps"]) // 4))
        run = self._lbfgs if self.params.get("optimizer", "adam") == "lbfgs" else self._adam
        best, best_theta = math.inf, None
        for theta0 in self._starts(d):
            nll, theta = run(theta0, steps, U, target, n, with_g)
            if best_theta is None or nll < best:
                best, best_theta = nll, theta
        self.theta = best_theta
        with torch.no_grad():
            L, info = self._factor(self.theta, U, target, n, with_g)
            if info:
                raise SurrogateError("GradientGP: kernel matrix not positive definite even "
                                     "with noise; the table may hold repeated designs")
            self._L = L
            self._alpha = torch.cholesky_solve(target[:, None], L)
        self._U, self._with_g = U, with_g
        self.metadata.update({"nll": best, "length_scales": self._unpack(self.theta)[0].tolist()})

    def torch_predict(self, u: torch.Tensor):
        ell, sf2, _, _ = self._unpack(self.theta)
        ks = sf2 * self._blocks(self._frame(u), self._U, ell, False, self._with_g)  # (m, N)
        mean = (ks @ self._alpha).squeeze(-1)
        v = torch.linalg.solve_triangular(self._L, ks.T, upper=False)
        var = (sf2 - (v**2).sum(0)).clamp_min(1e-12 * sf2)
        return mean * self.y_std + self.y_mean, torch.sqrt(var) * self.y_std

    def _predict_unit(self, U):
        with torch.no_grad():
            mean, std = self.torch_predict(torch.as_tensor(np.asarray(U, dtype=np.float64)))
        return mean.numpy(), std.numpy()

    def loo_rmse(self) -> float:
        """Leave-one-out RMSE of the values (closed form on the full value+gradient system)."""
        N = self._L.shape[0]
        Kinv = torch.cholesky_solve(torch.eye(N, dtype=torch.float64), self._L)
        n = self._U.shape[0]
        resid = self._alpha[:n, 0] / torch.diagonal(Kinv)[:n] * self.y_std
        return float(torch.sqrt((resid**2).mean()))

    def _state(self):
        return {"theta": self.theta.numpy(), "U": self._U.numpy(), "L": self._L.numpy(),
                "alpha": self._alpha.numpy(), "with_g": self._with_g, "y_mean": self.y_mean,
                "y_std": self.y_std,
                "W": None if self._W is None else self._W.numpy()}

    def _set_state(self, state) -> None:
        self.theta = torch.as_tensor(state["theta"])
        self._U, self._L = torch.as_tensor(state["U"]), torch.as_tensor(state["L"])
        self._alpha, self._with_g = torch.as_tensor(state["alpha"]), bool(state["with_g"])
        self.y_mean, self.y_std = state["y_mean"], state["y_std"]
        W = state.get("W")
        self._W = None if W is None else torch.as_tensor(W)
        self._fitted = True

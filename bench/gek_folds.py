"""Gradient-enhanced GPs against the deep ensemble, on the same folds of real campaign solves.

For each campaign folder given, the regression data the campaign's report trains on
(``campaigns.campaign.train_surrogates``: feasible solves, slow outliers beyond Q3 + 3 IQR
left out, unit-box inputs, unit-box gradients of the lap) and the same 5 folds
(``surrogates.validation.cross_validate``'s permutation with the spec's seed). Models:

* ``ensemble``: chicane's deep ensemble (values and gradients, the report's default);
* ``gek``: chicane's GEK as the report and sampler build it (squared exponential, Adam, 80
  steps, one start); ``gek-se-lbfgs`` / ``gek-m52-lbfgs``: the same class with L-BFGS-B (200
  iterations, 5 starts) and the squared-exponential or Matern-5/2 kernel;
* ``gp``: chicane's values-only GP;
* ``se-lbfgs`` / ``m52-lbfgs``: a GEK with a squared-exponential or Matern-5/2 kernel whose
  derivative blocks come from ``torch.func`` (kernel differentiated, not written out),
  hyperparameters by L-BFGS-B within bounds from 5 starts;
* ``gpytorch-rbf`` / ``gpytorch-m52``: gpytorch's ``RBFKernelGrad`` / ``Matern52KernelGrad``
  with a multitask likelihood (one noise per output), Adam 150 steps, 3 starts (skipped when
  gpytorch is not installed).

Prints per folder R2 / Kendall tau of the pooled out-of-fold predictions, and the median R2
and tau per model over the folders. Run: ``.venv/bin/python bench/gek_folds.py DIR [DIR ...]``
(a campaign folder each; ``--models`` picks some). Small data (10-40 rows): a minute or two
per folder on one core.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def campaign_data(root: Path):
    """(U, y, G, seed) of a campaign folder, as its report's surrogates see them."""
    from campaigns.campaign import lap_outliers, load_study
    from campaigns.folder import CampaignFolder
    from campaigns.table import TARGET, surrogate_box, training_frame, trials_frame
    from surrogates.table import prepare_regression

    folder = CampaignFolder.open(root)
    spec = folder.spec
    data = training_frame(trials_frame(load_study(folder), spec), spec)
    feasible = data["feasible"].to_numpy(dtype=bool)
    out = np.zeros(len(data), dtype=bool)
    out[np.flatnonzero(feasible)] = lap_outliers(data.loc[feasible, TARGET].to_numpy(float))
    td = prepare_regression(data[~out], surrogate_box(spec), TARGET, gradients=True)
    return td.U, td.y, td.G, int(spec.seed)


def folds_of(n: int, seed: int) -> np.ndarray:
    """The fold of each row, as ``surrogates.validation.cross_validate`` draws them."""
    folds = min(5, n)
    return np.random.default_rng(seed).permutation(np.arange(n) % folds)


def cross_validate(U, y, G, seed, fit_predict) -> dict:
    from surrogates.validation import metrics

    fold = folds_of(len(y), seed)
    mean, std = np.empty(len(y)), np.empty(len(y))
    for k in np.unique(fold):
        test = fold == k
        mean[test], std[test] = fit_predict(U[~test], y[~test], G[~test], U[test])
    return metrics(y, mean, std)


# -- chicane's own models -------------------------------------------------------------------
GEK_SETTINGS = {"gek": {},
                "gek-se-lbfgs": dict(optimizer="lbfgs", starts=5, steps=200),
                "gek-m52-lbfgs": dict(kernel="matern52", optimizer="lbfgs", starts=5, steps=200)}

def _unit_box(d: int):
    from surrogates.box import DesignBox

    return DesignBox.from_bounds({f"x{i}": (0.0, 1.0) for i in range(d)})


def chicane_model(kind: str, seed: int):
    def fit_predict(Ut, yt, Gt, Uq):
        import surrogates as S  # noqa: N812
        from surrogates.table import TrainingData

        cls = {"ensemble": S.DeepEnsemble, "gp": S.GaussianProcessSurrogate}.get(
            kind, S.GradientGP)
        m = cls(_unit_box(Ut.shape[1]), target="y", seed=seed, **GEK_SETTINGS.get(kind, {}))
        m._fit(TrainingData(U=Ut, y=yt, G=None if kind == "gp" else Gt, digest=""))
        return m._predict_unit(Uq)
    return fit_predict


# -- a GEK whose derivative blocks come from differentiating the kernel ----------------------
def _k_se(r2):
    return torch.exp(-0.5 * r2)


def _k_m52(r2):
    r = torch.sqrt(r2 + 1e-12)
    s5 = math.sqrt(5.0) * r
    return (1.0 + s5 + 5.0 / 3.0 * r2) * torch.exp(-s5)


def derivative_cov(A, B, ell, kernel, grads_a=True, grads_b=True):
    """Covariance of (f, grad f) at A with (f, grad f) at B for the stationary kernel
    ``kernel(r2)`` of the scaled squared distance, by torch.func differentiation."""
    from torch.func import grad, jacrev, vmap

    def k(a, b):
        return kernel((((a - b) / ell) ** 2).sum())

    pairs = lambda f: vmap(vmap(f, (None, 0)), (0, None))(A, B)  # noqa: E731
    m, n, d = len(A), len(B), A.shape[1]
    top = [pairs(k)]
    if grads_b:
        top.append(pairs(grad(k, 1)).reshape(m, n * d))
    rows = [torch.cat(top, 1)]
    if grads_a:
        low = [pairs(grad(k, 0)).permute(0, 2, 1).reshape(m * d, n)]
        if grads_b:
            low.append(pairs(jacrev(grad(k, 0), 1)).permute(0, 2, 1, 3).reshape(m * d, n * d))
        rows.append(torch.cat(low, 1))
    return torch.cat(rows, 0)


class FuncGEK:
    """GEK with hyperparameters (log length scales, signal, value and gradient noise) by
    L-BFGS-B from ``starts`` points inside fixed bounds."""

    def __init__(self, kernel, starts: int = 5):
        self.kernel, self.starts = kernel, starts

    def _nll(self, th, X, t, n, d):
        ell, sf2, sn2, sg2 = torch.exp(th[:d]), torch.exp(th[d]), torch.exp(th[d + 1]), \
            torch.exp(th[d + 2])
        K = sf2 * derivative_cov(X, X, ell, self.kernel)
        K = K + torch.diag(torch.cat([sn2.expand(n), sg2.expand(len(t) - n)]) + 1e-9)
        L, info = torch.linalg.cholesky_ex(K)
        if info:
            return None, None
        a = torch.cholesky_solve(t[:, None], L)
        return 0.5 * (t[:, None] * a).sum() + torch.log(torch.diagonal(L)).sum(), (L, a)

    def fit(self, U, y, G):
        from scipy.optimize import minimize

        X = torch.as_tensor(U, dtype=torch.float64)
        n, d = X.shape
        self.mu, self.sd = float(y.mean()), float(y.std()) or 1.0
        t = torch.cat([torch.as_tensor((y - self.mu) / self.sd),
                       torch.as_tensor(G / self.sd).reshape(-1)])
        lo = np.log([0.05] * d + [1e-2, 1e-6, 1e-6])
        hi = np.log([10.0] * d + [1e2, 1.0, 1.0])
        rng = np.random.default_rng(0)
        best = (np.inf, None)
        for r in range(self.starts):
            th0 = np.log([0.5] * d + [1.0, 1e-3, 1e-3]) if r == 0 else rng.uniform(lo, hi)

            def f(th):
                tt = torch.tensor(th, requires_grad=True)
                v, _ = self._nll(tt, X, t, n, d)
                if v is None:
                    return 1e10, np.zeros_like(th)
                v.backward()
                return float(v), tt.grad.numpy()

            res = minimize(f, th0, jac=True, method="L-BFGS-B",
                           bounds=list(zip(lo, hi, strict=True)), options=dict(maxiter=200))
            if res.fun < best[0]:
                best = (res.fun, res.x)
        self.th, self.X, self.d = torch.tensor(best[1]), X, d
        _, (self.L, self.a) = self._nll(self.th, X, t, n, d)
        return self

    def predict(self, Uq):
        ell, sf2 = torch.exp(self.th[: self.d]), torch.exp(self.th[self.d])
        ks = sf2 * derivative_cov(torch.as_tensor(Uq), self.X, ell, self.kernel, False, True)
        mean = (ks @ self.a).squeeze(-1)
        v = torch.linalg.solve_triangular(self.L, ks.T, upper=False)
        var = (sf2 - (v**2).sum(0)).clamp_min(1e-12)
        return (mean * self.sd + self.mu).detach().numpy(), (
            torch.sqrt(var) * self.sd).detach().numpy()


def func_gek(kernel):
    return lambda Ut, yt, Gt, Uq: FuncGEK(kernel).fit(Ut, yt, Gt).predict(Uq)


# -- gpytorch's derivative kernels ----------------------------------------------------------
def gpytorch_gek(kind: str, steps: int = 150, starts: int = 3):
    import gpytorch

    class DerivativeGP(gpytorch.models.ExactGP):
        def __init__(self, X, T, likelihood):
            super().__init__(X, T, likelihood)
            d = X.shape[1]
            base = (gpytorch.kernels.Matern52KernelGrad(ard_num_dims=d) if kind == "m52"
                    else gpytorch.kernels.RBFKernelGrad(ard_num_dims=d))
            self.mean_module = gpytorch.means.ConstantMeanGrad()
            self.covar_module = gpytorch.kernels.ScaleKernel(base)

        def forward(self, x):
            return gpytorch.distributions.MultitaskMultivariateNormal(
                self.mean_module(x), self.covar_module(x))

    def fit_predict(Ut, yt, Gt, Uq):
        mu, sd = float(yt.mean()), float(yt.std()) or 1.0
        X = torch.as_tensor(Ut, dtype=torch.float64)
        T = torch.as_tensor(np.column_stack([(yt - mu) / sd, Gt / sd]))
        d = X.shape[1]
        best = (math.inf, None)
        for r in range(starts):
            torch.manual_seed(r)
            lik = gpytorch.likelihoods.MultitaskGaussianLikelihood(num_tasks=d + 1).double()
            m = DerivativeGP(X, T, lik).double()
            scale = 1.0 if r == 0 else float(np.exp(np.random.default_rng(r).uniform(-1.5, 1.0)))
            m.covar_module.base_kernel.lengthscale = torch.full((1, d), 0.5 * scale)
            m.train()
            lik.train()
            opt = torch.optim.Adam(m.parameters(), lr=0.05)
            mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, m)
            try:
                for _ in range(steps):
                    opt.zero_grad()
                    loss = -mll(m(X), T)
                    loss.backward()
                    opt.step()
            except Exception:  # noqa: BLE001 -- a start whose kernel matrix broke down
                continue
            if float(loss) < best[0]:
                best = (float(loss), (m, lik))
        m, lik = best[1]
        m.eval()
        lik.eval()
        with torch.no_grad():
            p = lik(m(torch.as_tensor(Uq, dtype=torch.float64)))
            return p.mean[:, 0].numpy() * sd + mu, p.variance[:, 0].sqrt().numpy() * sd
    return fit_predict


def models(seed: int) -> dict:
    """The models, the campaign's own with its seed (as its report builds them)."""
    out = {"ensemble": chicane_model("ensemble", seed), "gp": chicane_model("gp", seed),
           **{k: chicane_model(k, seed) for k in GEK_SETTINGS}, "se-lbfgs": func_gek(_k_se),
           "m52-lbfgs": func_gek(_k_m52)}
    try:
        import gpytorch  # noqa: F401

        out |= {"gpytorch-rbf": gpytorch_gek("rbf"), "gpytorch-m52": gpytorch_gek("m52")}
    except ImportError:
        pass  # gpytorch not installed: its models are left out
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--models", nargs="*", default=None)
    args = parser.parse_args()
    torch.set_default_dtype(torch.float64)
    torch.set_num_threads(1)
    names = [k for k in models(0) if not args.models or k in args.models]
    scores = {k: [] for k in names}
    for root in args.folders:
        U, y, G, seed = campaign_data(root)
        chosen = {k: v for k, v in models(seed).items() if k in names}
        cells = []
        for name, fp in chosen.items():
            r = cross_validate(U, y, G, seed, fp)
            scores[name].append((r["r2"], r["kendall_tau"]))
            cells.append(f"{name} {r['r2']:.3f}/{r['kendall_tau']:.2f}")
        print(f"{root} ({len(y)} rows, {U.shape[1]}-D): " + "  ".join(cells), flush=True)
    print("\nmedian over folders, R2 / Kendall tau:")
    for name, v in scores.items():
        r2, tau = np.median([a for a, _ in v]), np.median([b for _, b in v])
        wins = sum(a >= max(s[i][0] for s in scores.values()) - 1e-12 for i, (a, _) in
                   enumerate(v))
        print(f"  {name:14s} {r2:.3f} / {tau:.2f}  (best R2 on {wins} of {len(v)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

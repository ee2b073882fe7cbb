"""Gradient-enhanced GPs against the deep ensemble, on the same folds of real campaign solves.

For each campaign folder given, the regression data the campaign's report trains on
(``campaigns.campaign.train_surrogates``: feasible solves, slow outliers beyond Q3 + 3 IQR
left out, unit-box inputs, unit-box gradients of the lap) and the same 5 folds
(``surrogates.validation.cross_validate``'s permutation with the spec's seed). Models:

* ``ensemble``: chicane's deep ensemble (values and gradients, the report's default);
* ``gek``: chicane's GEK with the class's defaults (squared exponential, Adam, 80 steps, one
  start); ``gek-se-lbfgs`` / ``gek-m52-lbfgs``: the same class with L-BFGS-B (200
  iterations, 5 starts) and the squared-exponential or Matern-5/2 kernel (the latter is what
  the report and the sampler build, ``explore.models.GEK_SETTINGS``); ``gek-m52-rot`` /
  ``gek-m52-auto``: Matern-5/2 in the gradients' principal axes, always or when its
  likelihood is higher (``GradientGP(rotate=...)``);
* ``gp``: chicane's values-only GP;
* ``gpytorch-rbf`` / ``gpytorch-m52``: gpytorch's ``RBFKernelGrad`` / ``Matern52KernelGrad``
  with a multitask likelihood (one noise per output), Adam 150 steps, 3 starts (skipped when
  gpytorch is not installed).

Prints per folder R2 / Kendall tau of the pooled out-of-fold predictions, and the median R2
and tau per model over the folders; with ``--worst``, per model also the row with the largest
out-of-fold error, its share of the squared error and the R2 of the other rows (does one
design, a kink at a bound, decide the score?). Run:
``.venv/bin/python bench/gek_folds.py DIR [DIR ...]`` (a campaign folder each; ``--models``
picks some). Small data (10-40 rows): a minute or two per folder on one core.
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
    out = metrics(y, mean, std)
    sq = (mean - y) ** 2
    worst = int(np.argmax(sq))
    rest = np.arange(len(y)) != worst
    out["worst_row"], out["worst_share"] = worst, float(sq[worst] / sq.sum())
    out["r2_without_worst"] = float(1.0 - sq[rest].sum() / ((y[rest] - y[rest].mean()) ** 2).sum())
    return out


# -- chicane's own models -------------------------------------------------------------------
GEK_SETTINGS = {"gek": {},
                "gek-se-lbfgs": dict(optimizer="lbfgs", starts=5, steps=200),
                "gek-m52-lbfgs": dict(kernel="matern52", optimizer="lbfgs", starts=5, steps=200),
                "gek-m52-rot": dict(kernel="matern52", optimizer="lbfgs", starts=5, steps=200,
                                    rotate="gradients"),
                "gek-m52-auto": dict(kernel="matern52", optimizer="lbfgs", starts=5, steps=200,
                                     rotate="auto")}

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
           **{k: chicane_model(k, seed) for k in GEK_SETTINGS}}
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
    parser.add_argument("--worst", action="store_true")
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
            if args.worst:
                cells[-1] += (f" (row {r['worst_row']} {r['worst_share']:.0%} of the squared "
                              f"error; R2 without it {r['r2_without_worst']:.3f})")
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

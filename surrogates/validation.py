"""Cross-validated accuracy of any surrogate: R2, RMSE, Kendall tau, 90% interval coverage,
and the error where a design search needs it: among the best quarter of the rows, against the
spread of their values (a model whose RMSE there exceeds that spread cannot rank the good
designs, whatever its R2 over the whole box)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.stats import kendalltau

from .base import Z90
from .box import SurrogateError
from .table import prepare_regression

__all__ = ["CVReport", "cross_validate", "metrics"]


@dataclass(frozen=True)
class CVReport:
    model: str
    n: int
    folds: int
    r2: float
    rmse: float
    kendall_tau: float
    coverage90: float
    rmse_best_quarter: float = float("nan")
    spread_best_quarter: float = float("nan")

    def to_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        return (f"{self.model}: {self.folds}-fold CV on {self.n} rows: R2 {self.r2:.4f}, "
                f"RMSE {self.rmse:.4g}, Kendall tau {self.kendall_tau:.3f}, "
                f"90% coverage {100 * self.coverage90:.1f}%")


def metrics(y, mean, std) -> dict:
    """R2, RMSE, Kendall tau, the share of ``y`` inside ``mean +- 1.645 std`` and, with 8
    rows or more, the RMSE over the best quarter of the rows (smallest ``y``) and the range of
    their ``y``."""
    y, mean, std = (np.asarray(a, dtype=float) for a in (y, mean, std))
    ss = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float(((y - mean) ** 2).sum()) / ss if ss > 0 else float("nan")
    tau = float(kendalltau(y, mean).statistic) if len(y) > 1 else float("nan")
    best = y <= np.quantile(y, 0.25) if len(y) >= 8 else np.zeros(len(y), dtype=bool)
    near = {"rmse_best_quarter": float(np.sqrt(np.mean((y[best] - mean[best]) ** 2))),
            "spread_best_quarter": float(np.ptp(y[best]))} if best.sum() >= 2 else {}
    return {"r2": r2, "rmse": float(np.sqrt(np.mean((y - mean) ** 2))), "kendall_tau": tau,
            "coverage90": float(np.mean(np.abs(y - mean) <= Z90 * std)), **near}


def cross_validate(model, table, *, folds: int = 5, seed: int = 0) -> CVReport:
    """K-fold cross-validation of ``model`` (refitted per fold from ``model.clone()``).

    Folds split the feasible rows; the model's own gradient and feasibility settings apply.
    Out-of-fold predictions of all rows are pooled before the metrics are computed.
    """
    data = prepare_regression(table, model.box, model.target, gradients=model.gradients,
                              feasible_column=model.feasible_column)
    n = len(data.y)
    if not 2 <= folds <= n:
        raise SurrogateError(f"folds must be between 2 and the {n} usable rows, but got {folds}")
    rng = np.random.default_rng(seed)
    fold_of = rng.permutation(np.arange(n) % folds)
    mean, std = np.empty(n), np.empty(n)
    for k in range(folds):
        test = fold_of == k
        m = model.clone()
        from .table import TrainingData

        sub = TrainingData(U=data.U[~test], y=data.y[~test],
                           G=None if data.G is None else data.G[~test], digest="")
        m._fit(sub)
        m._fitted = True
        mean[test], std[test] = m._predict_unit(data.U[test])
    return CVReport(model=model.kind, n=n, folds=folds, **metrics(data.y, mean, std))

"""The default surrogate: a deep ensemble of small tanh MLPs, optionally trained with gradients.

Lakshminarayanan et al., "Simple and scalable predictive uncertainty estimation using deep
ensembles" (NeurIPS 2017) for the ensemble; Czarnecki et al., "Sobolev training for neural
networks" (NeurIPS 2017) for the value-plus-gradient loss. Each member holds out its own random
``holdout`` share of the rows for early stopping; the rows a member did not train on give
out-of-bag residuals, from which the ensemble spread is scaled (variance scaling, as in Kuleshov
et al., "Accurate uncertainties for deep learning using calibrated regression", ICML 2018, in
its simplest one-parameter form); deterministic solve results carry no noise, so the spread is
all model uncertainty.
"""

from __future__ import annotations

import numpy as np
import torch

from ._mlp import StackedMLP, train_stacked
from .base import Surrogate
from .box import DesignBox, SurrogateError
from .io import Persistent
from .table import TrainingData, prepare_classification

__all__ = ["DeepEnsemble", "FeasibilityClassifier"]

_DEFAULTS = dict(n_members=5, hidden=64, n_layers=2, max_iter=1500, weight_decay=1e-3,
                 holdout=0.2, grad_weight=1.0, patience=200, seed=0, calibrate=True)


def _masks(n: int, M: int, holdout: float, rng: np.random.Generator):
    train = np.ones((M, n))
    k = int(round(holdout * n)) if n >= 10 else 0
    if k:
        for m in range(M):
            train[m, rng.choice(n, size=k, replace=False)] = 0.0
    return train, 1.0 - train


class DeepEnsemble(Surrogate):
    """Mean and uncertainty from ``n_members`` MLPs; Sobolev loss when gradient columns exist.

    Keyword settings (defaults): n_members=5, hidden=64, n_layers=2, max_iter=1500 (L-BFGS
    iterations), weight_decay=1e-3 (L2 on the weights), holdout=0.2, grad_weight=1.0,
    patience=200, seed=0, calibrate=True.
    """

    kind = "deep-ensemble"

    def __init__(self, box: DesignBox, **kwargs):
        base = {k: kwargs.pop(k) for k in ("target", "gradients", "feasible_column") if k in kwargs}
        unknown = set(kwargs) - set(_DEFAULTS)
        if unknown:
            raise SurrogateError(
                f"DeepEnsemble: unknown settings {sorted(unknown)}; known are {sorted(_DEFAULTS)}"
            )
        params = {**_DEFAULTS, **kwargs}
        if int(params["n_members"]) < 2:
            raise SurrogateError(f"n_members must be >= 2, but got {params['n_members']}")
        if not 0 <= float(params["holdout"]) < 1:
            raise SurrogateError(f"holdout must be in [0, 1), but got {params['holdout']}")
        super().__init__(box, **base, **params)
        self.net: StackedMLP | None = None
        self.y_mean = 0.0
        self.y_std = 1.0
        self.scale = 1.0

    def _new_net(self) -> StackedMLP:
        p = self.params
        return StackedMLP(int(p["n_members"]), self.box.dim, int(p["hidden"]),
                          int(p["n_layers"]), seed=int(p["seed"]))

    def _fit(self, data: TrainingData, warm: bool = False) -> None:
        p = self.params
        torch.manual_seed(int(p["seed"]))
        rng = np.random.default_rng(int(p["seed"]))
        n = len(data.y)
        self.y_mean = float(np.mean(data.y))
        self.y_std = float(np.std(data.y)) or 1.0
        ys = (data.y - self.y_mean) / self.y_std
        Gs = None if data.G is None else data.G / self.y_std
        train, val = _masks(n, int(p["n_members"]), float(p["holdout"]), rng)
        if not (warm and self.net is not None):
            self.net = self._new_net()
        self._net32 = None
        with torch.enable_grad():
            info = train_stacked(self.net, data.U, ys, Gs, train, val,
                                 max_iter=int(p["max_iter"]), l2=float(p["weight_decay"]),
                                 patience=int(p["patience"]), grad_weight=float(p["grad_weight"]))
        self.scale = 1.0
        if p["calibrate"] and val.sum() > 0:
            self.scale = self._calibration_scale(data.U, data.y, val)
        self.metadata.update({"iterations": info["iterations"], "std_scale": self.scale})

    def _calibration_scale(self, U, y, val) -> float:
        members = self._members_unit(U)  # (M, n) physical units
        spread = members.std(axis=0, ddof=1)
        counts = val.sum(axis=0)
        have = counts > 0
        if have.sum() < 5:
            return 1.0
        oob = (members * val).sum(axis=0)[have] / counts[have]
        resid, spread = y[have] - oob, spread[have]
        self.metadata["oob_rmse"] = float(np.sqrt(np.mean(resid**2)))
        self.metadata["oob_n"] = int(have.sum())
        self.oob_residuals = (np.flatnonzero(have), resid)  # rows of the table, residuals
        # Variance scaling: the factor that makes the mean squared standardised out-of-bag
        # residual equal to one: one factor for the whole model, which on held-out points
        # covers the 90% interval better than a per-point quantile of |z| (tests pin it).
        return float(max(np.sqrt(np.mean(resid**2) / max(np.mean(spread**2), 1e-300)), 1.0))

    def refit(self, table, *, max_iter: int | None = None) -> DeepEnsemble:
        """Continue training the current weights on a (grown) table, for at most ``max_iter``
        L-BFGS iterations: much cheaper than ``fit`` when a few rows were added."""
        if self.net is None:
            return self.fit(table)
        from .table import prepare_regression

        data = prepare_regression(table, self.box, self.target, gradients=self.gradients,
                                  feasible_column=self.feasible_column)
        saved = self.params["max_iter"]
        if max_iter is not None:
            self.params["max_iter"] = int(max_iter)
        try:
            self._fit(data, warm=True)
        finally:
            self.params["max_iter"] = saved
        self.metadata.update({"n_train": int(len(data.y)), "used_gradients": data.G is not None,
                              "training_set_sha256": data.digest})
        return self

    # -- prediction ----------------------------------------------------------------------------
    _BATCH32 = 4096  # batches at least this large are screened in single precision

    def _members_unit(self, U) -> np.ndarray:
        U = np.asarray(U, dtype=np.float64)
        with torch.no_grad():
            if len(U) >= self._BATCH32:
                if getattr(self, "_net32", None) is None:
                    self._net32 = self.net.float32_copy()
                out = self._net32(torch.as_tensor(U, dtype=torch.float32)).double()
            else:
                out = self.net(torch.as_tensor(U))
        return out.numpy() * self.y_std + self.y_mean

    def _predict_unit(self, U):
        m = self._members_unit(U)
        return m.mean(axis=0), self.scale * m.std(axis=0, ddof=1)

    def predict_members(self, X) -> np.ndarray:
        """Each member's prediction, shape ``(n_members, n)``."""
        self._check_fitted()
        return self._members_unit(self.box.to_unit(X))

    def torch_predict(self, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Differentiable mean and std at unit points ``u`` (``(n, d)`` float64 tensor)."""
        self._check_fitted()
        m = self.net(u) * self.y_std + self.y_mean
        return m.mean(dim=0), self.scale * m.std(dim=0, unbiased=True)

    # -- persistence ---------------------------------------------------------------------------
    def _state(self):
        return {
            "weights": {k: v.detach().numpy().copy() for k, v in self.net.state_dict().items()},
            "y_mean": self.y_mean, "y_std": self.y_std, "scale": self.scale,
        }

    def export_lite(self, path, *, classifier: FeasibilityClassifier | None = None,
                    meta: dict | None = None):
        """Write a numpy-only copy for :class:`surrogates.lite.LiteModel` (no torch needed)."""
        from .lite import write_lite

        self._check_fitted()
        reg = {k: v.detach().numpy() for k, v in self.net.state_dict().items()}
        clf_state, const = None, None
        if classifier is not None:
            if classifier.net is not None:
                clf_state = {k: v.detach().numpy() for k, v in classifier.net.state_dict().items()}
            const = classifier.constant
        return write_lite(path, self.box, reg, self.y_mean, self.y_std, self.scale,
                          classifier_state=clf_state, classifier_constant=const, meta=meta)

    def _set_state(self, state) -> None:
        self.net = self._new_net()
        self.net.load_state_dict({k: torch.as_tensor(v) for k, v in state["weights"].items()})
        self._net32 = None
        self.y_mean, self.y_std, self.scale = state["y_mean"], state["y_std"], state["scale"]
        self._fitted = True


_CLS_DEFAULTS = dict(n_members=5, hidden=32, n_layers=2, max_iter=500, weight_decay=1e-2,
                     holdout=0.2, patience=100, seed=0)


class FeasibilityClassifier(Persistent):
    """Probability that a design solves and is feasible: an ensemble of logistic MLPs.

    Trained on every row of the table (feasible, infeasible and failed designs alike), labelled
    by the boolean ``column``. With a single class in the data it returns the Laplace estimate
    ``(k + 1) / (n + 2)`` everywhere instead of pretending to know a boundary.
    """

    kind = "feasibility-classifier"

    def __init__(self, box: DesignBox, *, column: str = "feasible", **kwargs):
        unknown = set(kwargs) - set(_CLS_DEFAULTS)
        if unknown:
            raise SurrogateError(f"FeasibilityClassifier: unknown settings {sorted(unknown)}")
        self.box = box
        self.column = column
        self.params = {**_CLS_DEFAULTS, **kwargs}
        self.net: StackedMLP | None = None
        self.constant: float | None = None
        self.metadata: dict = {}
        self._fitted = False

    def clone(self) -> FeasibilityClassifier:
        return type(self)(self.box, column=self.column, **self.params)

    def fit(self, table) -> FeasibilityClassifier:
        data = prepare_classification(table, self.box, self.column)
        n, k = len(data.y), float(data.y.sum())
        self.metadata = {"n_train": n, "n_feasible": int(k), "training_set_sha256": data.digest}
        self._fitted = True
        if k == 0 or k == n:
            self.constant, self.net = (k + 1) / (n + 2), None
            return self
        p = self.params
        self.constant = None
        self._net32 = None
        rng = np.random.default_rng(int(p["seed"]))
        self.net = StackedMLP(int(p["n_members"]), self.box.dim, int(p["hidden"]),
                              int(p["n_layers"]), seed=int(p["seed"]))
        train, val = _masks(n, int(p["n_members"]), float(p["holdout"]), rng)
        with torch.enable_grad():
            train_stacked(self.net, data.U, data.y, None, train, val, kind="bce",
                          max_iter=int(p["max_iter"]), l2=float(p["weight_decay"]),
                          patience=int(p["patience"]))
        return self

    def predict_proba_unit(self, U) -> np.ndarray:
        U = np.atleast_2d(np.asarray(U, dtype=np.float64))
        if self.constant is not None:
            return np.full(len(U), self.constant)
        with torch.no_grad():
            if len(U) >= DeepEnsemble._BATCH32:
                if getattr(self, "_net32", None) is None:
                    self._net32 = self.net.float32_copy()
                logits = self._net32(torch.as_tensor(U, dtype=torch.float32)).double()
            else:
                logits = self.net(torch.as_tensor(U))
        return torch.sigmoid(logits).mean(dim=0).numpy()

    def predict_proba(self, X) -> np.ndarray:
        if not self._fitted:
            raise SurrogateError("FeasibilityClassifier is not fitted; call fit(table) first")
        return self.predict_proba_unit(self.box.to_unit(X))

    def torch_proba(self, u: torch.Tensor) -> torch.Tensor:
        if self.constant is not None:
            return torch.full((u.shape[0],), self.constant, dtype=u.dtype)
        return torch.sigmoid(self.net(u)).mean(dim=0)

    def _state(self):
        weights = None if self.net is None else {
            k: v.detach().numpy().copy() for k, v in self.net.state_dict().items()}
        return {"weights": weights, "constant": self.constant}

    def _set_state(self, state) -> None:
        self.constant = state["constant"]
        if state["weights"] is not None:
            p = self.params
            self.net = StackedMLP(int(p["n_members"]), self.box.dim, int(p["hidden"]),
                                  int(p["n_layers"]), seed=int(p["seed"]))
            self.net.load_state_dict({k: torch.as_tensor(v) for k, v in state["weights"].items()})
        self._fitted = True

    def save(self, path, *, validation: dict | None = None):
        from .io import save_model

        return save_model(self, path, validation=validation)

"""scikit-learn baselines with the same interface as the deep ensemble."""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.ensemble import GradientBoostingRegressor
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

from .base import Z90, Surrogate
from .box import DesignBox, SurrogateError
from .table import TrainingData

__all__ = ["GaussianProcessSurrogate", "GradientBoostingSurrogate"]


def _check(kind: str, params: dict, defaults: dict) -> dict:
    unknown = set(params) - set(defaults)
    if unknown:
        raise SurrogateError(
            f"{kind}: unknown settings {sorted(unknown)}; known are {sorted(defaults)}")
    return {**defaults, **params}


class GaussianProcessSurrogate(Surrogate):
    """GP with an ARD Matern-5/2 kernel (plus a small white-noise term) on the unit box.

    Settings: nu=2.5, n_restarts=3, seed=0, max_rows=None (beyond it the fit uses a seeded
    random subset of the rows, see ``Surrogate._max_rows``; None uses all). Gradients of the
    mean by central differences.

    The fit costs O(n^3) per likelihood evaluation. The campaign report bounds
    the rows of all its surrogates instead (``campaigns.campaign.REGRESSION_ROWS_MAX``);
    ``max_rows`` is for a user fitting this model on a large table directly.
    """

    kind = "gaussian-process"
    _DEFAULTS = dict(nu=2.5, n_restarts=3, seed=0, max_rows=None)

    def __init__(self, box: DesignBox, **kwargs):
        base = {k: kwargs.pop(k) for k in ("target", "gradients", "feasible_column") if k in kwargs}
        super().__init__(box, **base, **_check("GaussianProcessSurrogate", kwargs, self._DEFAULTS))
        self.model: GaussianProcessRegressor | None = None

    def _kernel(self):
        return ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
            np.full(self.box.dim, 0.5), (1e-2, 1e2), nu=float(self.params["nu"])
        ) + WhiteKernel(1e-6, (1e-10, 1e-1))

    def _max_rows(self, data: TrainingData) -> int | None:
        cap = self.params.get("max_rows")
        return None if cap is None else int(cap)

    def _fit(self, data: TrainingData) -> None:
        self.model = GaussianProcessRegressor(
            self._kernel(), normalize_y=True, n_restarts_optimizer=int(self.params["n_restarts"]),
            random_state=int(self.params["seed"]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.model.fit(data.U, data.y)
        self._train = (np.array(data.U, dtype=float), np.array(data.y, dtype=float))
        self.metadata["kernel"] = str(self.model.kernel_)

    def _predict_unit(self, U):
        mean, std = self.model.predict(U, return_std=True)
        return mean, std

    def loo_rmse(self) -> float:
        """Leave-one-out RMSE in closed form (Rasmussen & Williams 2006, eq. 5.12) at the
        fitted hyperparameters: residual_i = [K^-1 y]_i / [K^-1]_ii."""
        return float(np.sqrt(np.mean(self.loo_residuals() ** 2)))

    def loo_residuals(self) -> np.ndarray:
        """The leave-one-out residuals of :meth:`loo_rmse`, one per training row."""
        self._check_fitted()
        from scipy.linalg import cho_solve

        L = self.model.L_
        Kinv = cho_solve((L, True), np.eye(L.shape[0]))
        alpha = np.asarray(self.model.alpha_).ravel()
        return alpha / np.diag(Kinv) * float(np.ravel(self.model._y_train_std)[0])

    def _state(self):
        """The training table and the fitted kernel's log-hyperparameters: enough to rebuild
        the same posterior without pickling scikit-learn objects."""
        U, y = self._train
        return {"U": U, "y": y, "theta": np.asarray(self.model.kernel_.theta, dtype=float)}

    def _set_state(self, state) -> None:
        U, y = np.asarray(state["U"], dtype=float), np.asarray(state["y"], dtype=float)
        kernel = self._kernel().clone_with_theta(np.asarray(state["theta"], dtype=float))
        self.model = GaussianProcessRegressor(kernel, normalize_y=True, optimizer=None)
        self.model.fit(U, y)
        self._train = (U, y)
        self._fitted = True


class GradientBoostingSurrogate(Surrogate):
    """Gradient-boosted trees for the mean, two quantile models (5% and 95%) for the spread.

    The reported std is the 90% interval width over ``2 * 1.645``, so the interval of
    ``interval(level=0.9)`` is the quantile models' interval. Settings: n_estimators=300,
    learning_rate=0.05, max_depth=3, subsample=0.8, seed=0. The mean is piecewise constant, so
    its gradient (central differences) is zero almost everywhere: do not use it for gradients.
    """

    kind = "gradient-boosting"
    _DEFAULTS = dict(n_estimators=300, learning_rate=0.05, max_depth=3, subsample=0.8, seed=0)

    def __init__(self, box: DesignBox, **kwargs):
        base = {k: kwargs.pop(k) for k in ("target", "gradients", "feasible_column") if k in kwargs}
        super().__init__(box, **base, **_check("GradientBoostingSurrogate", kwargs, self._DEFAULTS))
        self.models: dict | None = None

    def _fit(self, data: TrainingData) -> None:
        p = self.params
        common = dict(n_estimators=int(p["n_estimators"]), learning_rate=float(p["learning_rate"]),
                      max_depth=int(p["max_depth"]), subsample=float(p["subsample"]),
                      random_state=int(p["seed"]))
        self._train = (np.array(data.U, dtype=float), np.array(data.y, dtype=float))
        self.models = {
            "mean": GradientBoostingRegressor(loss="squared_error", **common).fit(data.U, data.y),
            "lo": GradientBoostingRegressor(loss="quantile", alpha=0.05, **common).fit(
                data.U, data.y),
            "hi": GradientBoostingRegressor(loss="quantile", alpha=0.95, **common).fit(
                data.U, data.y),
        }

    def _predict_unit(self, U):
        mean = self.models["mean"].predict(U)
        lo, hi = self.models["lo"].predict(U), self.models["hi"].predict(U)
        return mean, np.maximum(hi - lo, 0.0) / (2 * Z90)

    def _state(self):
        """The training table (with the stored settings and seed the refit is deterministic):
        trees are rebuilt on load instead of unpickling scikit-learn objects."""
        U, y = self._train
        return {"U": U, "y": y}

    def _set_state(self, state) -> None:
        U, y = np.asarray(state["U"], dtype=float), np.asarray(state["y"], dtype=float)
        self._fit(TrainingData(U=U, y=y, G=None, digest=""))
        self._fitted = True

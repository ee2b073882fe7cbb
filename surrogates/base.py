"""The interface every surrogate shares: fit on a table, predict mean and uncertainty, gradients."""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from scipy.stats import norm

from .box import DesignBox, SurrogateError
from .io import Persistent
from .table import TrainingData, at_most, prepare_regression

__all__ = ["Surrogate", "one_torch_thread"]

Z90 = float(norm.ppf(0.95))


@contextmanager
def one_torch_thread():
    """Run the block (or, as a decorator, the function) with torch on one intra-op thread,
    then restore the caller's setting, also on an error.

    For batches of small fits (the campaign's surrogates: MLPs of 32 units, at most a few
    hundred rows), which gain nothing from a second thread alone and lose much beside other
    work (likely because torch's spare threads spin-wait for cores the busy processes hold;
    ``bench/report_threads.py`` measures it). The solver processes of a campaign pin
    themselves to one thread for the same reason. torch is imported only when the block
    runs."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class Surrogate(Persistent):
    """Base class. Subclasses implement ``_fit(data)`` and ``_predict_unit(U) -> (mean, std)``.

    Inputs to ``predict``/``gradient`` may be a DataFrame with the box's columns, a dict of
    name to value(s), or an ``(n, d)`` array in the box's order, all in physical units.
    """

    def __init__(self, box: DesignBox, *, target: str = "lap_time",
                 gradients: bool | str = "auto", feasible_column: str | None = "feasible",
                 **params):
        if not isinstance(box, DesignBox):
            raise SurrogateError(f"box must be a DesignBox, but got {type(box).__name__}")
        self.box = box
        self.target = target
        self.gradients = gradients
        self.feasible_column = feasible_column
        self.params = dict(params)
        self.metadata: dict = {}
        self._fitted = False

    # -- construction --------------------------------------------------------------------------
    def clone(self) -> Surrogate:
        """An unfitted copy with the same settings (used by cross-validation)."""
        return type(self)(self.box, target=self.target, gradients=self.gradients,
                          feasible_column=self.feasible_column, **self.params)

    def fit(self, table) -> Surrogate:
        data = prepare_regression(table, self.box, self.target, gradients=self.gradients,
                                  feasible_column=self.feasible_column)
        self.metadata.pop("rows_used", None)
        cap = self._max_rows(data)
        if cap is not None and len(data.y) > cap:
            used = at_most(data, cap, int(self.params.get("seed", 0)))
            self.metadata["rows_used"] = [len(used.y), len(data.y)]
        else:
            used = data
        self._fit(used)
        self._fitted = True
        self.metadata.update({
            "n_train": int(len(data.y)),
            "used_gradients": data.G is not None,
            "training_set_sha256": data.digest,
        })
        return self

    def _max_rows(self, data: TrainingData) -> int | None:
        """The most rows this model is fitted on (None: all of them). Beyond it, ``fit`` uses a
        seeded random subset (:func:`surrogates.table.at_most`) and records ``rows_used``
        (subset, whole table) in the metadata; ``n_train`` and the digest name the whole
        table. For the exact GPs, whose fit costs O(n^3)."""
        return None

    def _fit(self, data: TrainingData) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _predict_unit(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _check_fitted(self) -> None:
        if not self._fitted:
            raise SurrogateError(f"{type(self).__name__} is not fitted; call fit(table) first")

    # -- prediction ----------------------------------------------------------------------------
    def predict(self, X, *, return_std: bool = True):
        """Mean (and standard deviation) of the outcome at physical designs ``X``."""
        self._check_fitted()
        mean, std = self._predict_unit(self.box.to_unit(X))
        return (mean, std) if return_std else mean

    def interval(self, X, level: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """Central predictive interval (Gaussian with the predicted mean and std)."""
        mean, std = self.predict(X)
        z = float(norm.ppf(0.5 + level / 2))
        return mean - z * std, mean + z * std

    def predict_unit(self, U) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std at unit-box points (no unit conversion; used by samplers)."""
        self._check_fitted()
        return self._predict_unit(np.atleast_2d(np.asarray(U, dtype=float)))

    def gradient_unit(self, U) -> np.ndarray:
        """d mean / d u: by autograd for models with a differentiable ``torch_predict``,
        by central differences otherwise."""
        U = np.atleast_2d(np.asarray(U, dtype=float))
        if hasattr(self, "torch_predict"):
            import torch

            u = torch.as_tensor(U, dtype=torch.float64).requires_grad_(True)
            with torch.enable_grad():
                mean, _ = self.torch_predict(u)
                (g,) = torch.autograd.grad(mean.sum(), u)
            return g.numpy()
        h = 1e-4
        out = np.empty_like(U)
        for j in range(U.shape[1]):
            up, dn = U.copy(), U.copy()
            up[:, j] += h
            dn[:, j] -= h
            out[:, j] = (self._predict_unit(up)[0] - self._predict_unit(dn)[0]) / (2 * h)
        return out

    def gradient(self, X) -> np.ndarray:
        """d mean / d x in physical units, shape ``(n, d)``."""
        self._check_fitted()
        x = self.box.as_array(X)
        return self.gradient_unit(self.box.to_unit(x)) / self.box.unit_jacobian(x)

    # -- persistence ---------------------------------------------------------------------------
    def _state(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def _set_state(self, state) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def save(self, path, *, validation: dict | None = None):
        """Write the fitted model and its metadata; see :func:`surrogates.load`."""
        from .io import save_model

        self._check_fitted()
        return save_model(self, path, validation=validation)

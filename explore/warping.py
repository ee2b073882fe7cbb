"""The output scale the models learn: z = log(y - min(y) + delta), or y itself.

Owns :class:`OutputWarp`. delta is 10% of (median - min) (:func:`explore.fidelity.log_shift`);
gradients are warped with the values (dz = dy / (y - min + delta)). min - delta is the lowest
value the models can predict, so delta is also how much better than the incumbent they believe
a design can be. With gradients, delta is at least the incumbent's improvement over the last
``PROGRESS_WINDOW`` results (:func:`recent_progress`): a search that keeps improving by more
than delta shows that the floor is too shallow, and under it EI takes steps that each gain
about delta (a lap 0.1 s off the best, improving 5-10 ms per solve for 20 solves, is what
that looks like); once the improvements stop, the floor returns to the 10% rule. The warping
is monotone (the ranking, and so the acquisition's choice, is that of y) and tames the far-off
results a design box always holds (a lap twice as long as the best one), which otherwise
dominate the fitted length scales and drive EI to the box's corners. With gradients it is
always applied.

With values only (``mode="auto"``) it is chosen by the marginal likelihood of the observed y
under a GP on each scale (ARD Matern-5/2 on standardised values; the warped one's
log-likelihood includes its Jacobian, sum log dz/dy), re-decided every ``every`` results: it
matters both ways (on a rotated quadratic the log scale halves the regret, on Hartmann-6 its
greed keeps the search in a local basin), and the likelihood tells the two apart.
``mode="log"`` or ``"none"`` fix the choice.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from surrogates import DesignBox, gradient_column

from .fidelity import log_shift
from .results import TARGET, has_gradients

MODES = ("auto", "log", "none")
#: the results over which the incumbent's improvement bounds delta from below (with gradients)
PROGRESS_WINDOW = 3


def recent_progress(y, window: int = PROGRESS_WINDOW) -> float:
    """How much the running minimum of ``y`` (in trial order) fell over its
    last ``window`` entries (0 with ``window`` or fewer)."""
    y = np.asarray(y, float)
    if len(y) <= window:
        return 0.0
    running = np.minimum.accumulate(y)
    return float(running[-(window + 1)] - running[-1])


def gp_log_density(U: np.ndarray, y: np.ndarray) -> float:
    """Log marginal likelihood of ``y`` (not standardised) under a GP fitted to it: ARD
    Matern-5/2 plus white noise on standardised values, with the standardisation's Jacobian
    (-n log std), so that scales of y can be compared."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    sd = float(np.std(y))
    if not sd > 0:
        return -np.inf
    kernel = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
        np.ones(U.shape[1]), (1e-2, 1e2), nu=2.5) + WhiteKernel(1e-6, (1e-9, 1e-1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gp = GaussianProcessRegressor(kernel, normalize_y=False, n_restarts_optimizer=1,
                                      random_state=0).fit(U, (y - y.mean()) / sd)
    return float(gp.log_marginal_likelihood_value_) - len(y) * math.log(sd)


class OutputWarp:
    """The warping of the latest table (:meth:`apply`): ``params`` is (lo, delta) when the log
    scale is in use, else None."""

    def __init__(self, mode: str = "auto", every: int = 10):
        if mode not in MODES:
            raise ValueError(f"warp must be 'auto', 'log' or 'none', but got {mode!r}")
        self.mode, self.every = mode, int(every)
        self.params: tuple[float, float] | None = None
        self.last: str | None = None  # the likelihood's latest choice, "log" or "none"
        self._cached = None  # (box, n results, choice) of the latest likelihood decision

    def apply(self, table: pd.DataFrame, box: DesignBox) -> pd.DataFrame:
        """``table`` on the chosen scale (a copy when warped)."""
        self.params = None
        feas = table["feasible"].to_numpy(bool) if len(table) else np.zeros(0, bool)
        if feas.sum() < 3:
            return table
        y = table.loc[feas, TARGET].to_numpy()
        lo, delta = log_shift(y)
        grads = has_gradients(table.loc[feas], box)
        if grads:
            delta = max(delta, recent_progress(y))
        if not delta > 0:
            return table
        if not self._use_log(table.loc[feas, list(box.names)], y, lo, delta, box, grads):
            return table
        out = table.copy()
        shifted = y - lo + delta
        out.loc[feas, TARGET] = np.log(shifted)
        for n in box.names:
            col = gradient_column(TARGET, n)
            if col in out.columns:
                out.loc[feas, col] = out.loc[feas, col].to_numpy() / shifted
        self.params = (lo, delta)
        return out

    def _use_log(self, X, y, lo, delta, box, grads) -> bool:
        if self.mode != "auto":
            return self.mode == "log"
        if grads:
            return True
        cached = self._cached
        if cached is not None and cached[0] == box and len(y) < cached[1] + self.every:
            return cached[2]
        U, n = box.to_unit(X.to_numpy(float)), len(y)
        if len(y) > 200:  # the choice needs the shape, not every point
            keep = np.random.default_rng(len(y)).choice(len(y), 200, replace=False)
            U, y = U[keep], y[keep]
        shifted = y - lo + delta
        use = gp_log_density(U, np.log(shifted)) - float(np.log(shifted).sum()) > \
            gp_log_density(U, y)
        self._cached = (box, n, bool(use))
        self.last = "log" if use else "none"
        return bool(use)

    def scale(self, v: float) -> float:
        """A value on the models' scale."""
        if self.params is None:
            return float(v)
        lo, delta = self.params
        return math.log(max(v - lo + delta, 1e-300))

    def unwarp(self, z: float) -> float:
        """A value of the models' scale back on the objective's."""
        if self.params is None:
            return float(z)
        lo, delta = self.params
        return float(np.exp(z) + lo - delta)

"""The design box a surrogate learns over: names, bounds and linear/log scaling.

Surrogates work in the unit box: a linear variable maps ``x -> (x - low) / (high - low)``, a
log variable ``x -> log(x / low) / log(high / low)``. Everything a model learns or predicts
passes through these two maps, so a model never sees physical units.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

__all__ = ["SurrogateError", "Variable", "DesignBox"]


class SurrogateError(ValueError):
    """Bad input to a surrogate: the message names the column, variable or value at fault."""


@dataclass(frozen=True)
class Variable:
    """One design variable: ``low < high`` (both finite), ``log`` needs ``low > 0``."""

    name: str
    low: float
    high: float
    log: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise SurrogateError(f"variable name must be a non-empty string, but got {self.name!r}")
        low, high = float(self.low), float(self.high)
        if not (math.isfinite(low) and math.isfinite(high)):
            raise SurrogateError(
                f"variable {self.name!r}: bounds must be finite, but got low={low}, high={high}"
            )
        if not low < high:
            raise SurrogateError(
                f"variable {self.name!r}: `low < high` must hold, but got low={low}, high={high}"
            )
        if self.log and low <= 0:
            raise SurrogateError(
                f"variable {self.name!r}: a log variable needs low > 0, but got low={low}"
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "log", bool(self.log))

    def to_dict(self) -> dict:
        return {"name": self.name, "low": self.low, "high": self.high, "log": self.log}


class DesignBox:
    """An ordered set of :class:`Variable`; maps between physical values and the unit box."""

    def __init__(self, variables: Iterable[Variable | Mapping | tuple]):
        items = []
        for v in variables:
            if isinstance(v, Variable):
                items.append(v)
            elif isinstance(v, Mapping):
                items.append(Variable(**v))
            else:
                items.append(Variable(*v))
        if not items:
            raise SurrogateError("design box is empty: at least one variable is needed")
        names = [v.name for v in items]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SurrogateError(f"design box names must be unique, but {dup} repeat")
        self.variables: tuple[Variable, ...] = tuple(items)
        self.names: tuple[str, ...] = tuple(names)
        self.low = np.array([v.low for v in items])
        self.high = np.array([v.high for v in items])
        self.is_log = np.array([v.log for v in items])
        self._lo = np.where(self.is_log, np.log(np.where(self.is_log, self.low, 1.0)), self.low)
        self._hi = np.where(self.is_log, np.log(np.where(self.is_log, self.high, 1.0)), self.high)

    @classmethod
    def from_bounds(cls, bounds: Mapping[str, tuple], log: Iterable[str] = ()) -> DesignBox:
        """``{"a": (0, 1), "b": (1, 10)}`` with the names in ``log`` log-scaled."""
        log = set(log)
        unknown = log - set(bounds)
        if unknown:
            raise SurrogateError(f"log variables {sorted(unknown)} are not in the box")
        out = []
        for name, b in bounds.items():
            try:
                low, high = b
            except (TypeError, ValueError):
                raise SurrogateError(
                    f"variable {name!r}: bounds must be a pair (low, high), but got {b!r}"
                ) from None
            out.append(Variable(name, low, high, name in log))
        return cls(out)

    @property
    def dim(self) -> int:
        return len(self.variables)

    def __len__(self) -> int:
        return self.dim

    def __eq__(self, other: object) -> bool:
        return isinstance(other, DesignBox) and self.variables == other.variables

    def __hash__(self) -> int:
        return hash(self.variables)

    def __repr__(self) -> str:
        parts = ", ".join(
            f"{v.name}=[{v.low:g}, {v.high:g}]{' log' if v.log else ''}" for v in self.variables
        )
        return f"DesignBox({parts})"

    def to_dict(self) -> list[dict]:
        return [v.to_dict() for v in self.variables]

    @classmethod
    def from_dict(cls, data: Iterable[Mapping]) -> DesignBox:
        return cls([Variable(**d) for d in data])

    def differences(self, other: DesignBox) -> list[str]:
        """Human-readable list of what differs between two boxes (empty when equal)."""
        out = []
        mine, theirs = {v.name: v for v in self.variables}, {v.name: v for v in other.variables}
        missing = [n for n in mine if n not in theirs]
        extra = [n for n in theirs if n not in mine]
        if missing:
            out.append(f"names only in the model: {missing}")
        if extra:
            out.append(f"names only in the requested box: {extra}")
        for n in mine:
            if n in theirs and mine[n] != theirs[n]:
                a, b = mine[n], theirs[n]
                out.append(
                    f"{n!r}: model [{a.low:g}, {a.high:g}]{' log' if a.log else ''} vs "
                    f"requested [{b.low:g}, {b.high:g}]{' log' if b.log else ''}"
                )
        if not out and self.names != other.names:
            out.append(f"order differs: model {list(self.names)} vs requested {list(other.names)}")
        return out

    # -- maps ----------------------------------------------------------------------------------
    def as_array(self, X, *, what: str = "X") -> np.ndarray:
        """Physical values as an ``(n, d)`` float array from a DataFrame, dict, or array."""
        if hasattr(X, "columns"):  # DataFrame
            missing = [n for n in self.names if n not in X.columns]
            if missing:
                raise SurrogateError(
                    f"{what} lacks the design-variable columns {missing}; it has {list(X.columns)}"
                )
            arr = X.loc[:, list(self.names)].to_numpy(dtype=float)
        elif isinstance(X, Mapping):
            missing = [n for n in self.names if n not in X]
            unknown = [k for k in X if k not in self.names]
            if missing or unknown:
                raise SurrogateError(
                    f"{what}: design variables missing {missing}, unknown {unknown}; "
                    f"expected {list(self.names)}"
                )
            arr = np.atleast_1d(np.broadcast_arrays(*[np.asarray(X[n], float) for n in self.names]))
            arr = np.stack([np.ravel(a) for a in arr], axis=1)
        else:
            arr = np.asarray(X, dtype=float)
            if arr.ndim == 1:
                arr = arr[None, :]
            if arr.ndim != 2 or arr.shape[1] != self.dim:
                raise SurrogateError(
                    f"{what} must have shape (n, {self.dim}) for {list(self.names)}, "
                    f"but got shape {arr.shape}"
                )
        bad = ~np.isfinite(arr)
        if bad.any():
            j = int(np.argwhere(bad)[0][1])
            raise SurrogateError(f"{what}: column {self.names[j]!r} has NaN or infinite values")
        return arr

    def to_unit(self, X) -> np.ndarray:
        x = self.as_array(X)
        t = np.where(self.is_log, np.log(np.where(self.is_log, np.maximum(x, 1e-300), 1.0)), x)
        return (t - self._lo) / (self._hi - self._lo)

    def from_unit(self, U) -> np.ndarray:
        u = np.asarray(U, dtype=float)
        t = self._lo + u * (self._hi - self._lo)
        return np.where(self.is_log, np.exp(np.where(self.is_log, t, 0.0)), t)

    def unit_jacobian(self, X) -> np.ndarray:
        """``dx/du`` per point and variable (shape ``(n, d)``): converts gradients between maps."""
        x = self.as_array(X)
        return np.where(self.is_log, x * (self._hi - self._lo), self._hi - self._lo)

    def contains(self, X, rtol: float = 1e-9) -> np.ndarray:
        x = self.as_array(X)
        span = self.high - self.low
        return np.all((x >= self.low - rtol * span) & (x <= self.high + rtol * span), axis=1)

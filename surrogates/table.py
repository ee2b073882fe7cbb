"""Turning a results table into training arrays, with the checks that name the bad column."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .box import DesignBox, SurrogateError

__all__ = ["gradient_column", "TrainingData", "prepare_regression", "prepare_classification",
           "at_most", "subset_rows"]


def gradient_column(target: str, name: str) -> str:
    """Column holding ``d target / d name`` in physical units, e.g. ``"dlap_time/dm_s"``."""
    return f"d{target}/d{name}"


@dataclass(frozen=True)
class TrainingData:
    U: np.ndarray  # (n, d) designs in the unit box
    y: np.ndarray  # (n,) outcome (regression) or 0/1 labels (classification)
    G: np.ndarray | None  # (n, d) outcome gradients w.r.t. the unit coordinates, or None
    digest: str  # sha256 of the arrays: identifies the training set in saved metadata


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        if a is not None:
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def subset_rows(n: int, rows: int | None, seed: int | Sequence[int] = 0) -> np.ndarray | None:
    """The sorted indices of a uniformly random ``rows`` of ``n`` rows (seeded, so the same
    table always gives the same subset), or None when there are no more than ``rows``.
    ``seed`` is an int or a sequence of ints (numpy's ``SeedSequence`` entropy, for a stream
    keyed by several numbers, e.g. a sampler's seed and a trial number)."""
    if rows is None or n <= rows:
        return None
    if rows < 1:
        raise SurrogateError(f"a training subset needs at least 1 row, but got rows={rows}")
    return np.sort(np.random.default_rng(seed).choice(n, int(rows), replace=False))


def at_most(data: TrainingData, rows: int | None, seed: int = 0) -> TrainingData:
    """``data``, or a random subset of ``rows`` of its rows (:func:`subset_rows`) when it has
    more. For the exact GPs, whose fit costs O(n^3) and whose memory grows as n^2: the model
    stays a deterministic function of the whole table, and ``digest`` still names the whole
    table."""
    keep = subset_rows(len(data.y), rows, seed)
    if keep is None:
        return data
    return TrainingData(U=data.U[keep], y=data.y[keep],
                        G=None if data.G is None else data.G[keep], digest=data.digest)


def _check_frame(df, what: str) -> pd.DataFrame:
    if not isinstance(df, pd.DataFrame):
        raise SurrogateError(f"{what} must be a pandas DataFrame, but got {type(df).__name__}")
    if len(df) == 0:
        raise SurrogateError(f"{what} is empty: no rows to learn from")
    return df


def _feasible_mask(df: pd.DataFrame, column: str | None) -> np.ndarray:
    if column is None or column not in df.columns:
        return np.ones(len(df), dtype=bool)
    col = df[column]
    if col.isna().any():
        raise SurrogateError(f"column {column!r} has missing values; expected True/False per row")
    return col.to_numpy().astype(bool)


def prepare_regression(
    df, box: DesignBox, target: str, *, gradients: bool | str = "auto",
    feasible_column: str | None = "feasible",
) -> TrainingData:
    """Rows that solved and are feasible, as unit-box inputs, outcome and unit-box gradients.

    ``gradients="auto"`` uses the gradient columns when all of them are present and finite in
    every used row (otherwise values only); ``gradients=True`` requires them. NaN in the outcome,
    or in a gradient when gradients are required, is an error that names the column.
    """
    df = _check_frame(df, "training table")
    if target not in df.columns:
        raise SurrogateError(
            f"training table has no outcome column {target!r}; it has {list(df.columns)}"
        )
    rows = _feasible_mask(df, feasible_column)
    if not rows.any():
        raise SurrogateError(
            f"training table has no feasible rows (column {feasible_column!r} is all False)"
        )
    sub = df.loc[rows]
    X = box.as_array(sub, what="training table")
    y = sub[target].to_numpy(dtype=float)
    if not np.all(np.isfinite(y)):
        raise SurrogateError(
            f"column {target!r} has {int((~np.isfinite(y)).sum())} NaN or infinite values "
            "in feasible rows; expected a finite outcome for every feasible design"
        )
    gcols = [gradient_column(target, n) for n in box.names]
    present = [c for c in gcols if c in df.columns]
    use_g = gradients is True or (
        gradients == "auto" and len(present) == len(gcols)
        and bool(np.isfinite(sub[gcols].to_numpy(dtype=float)).all()))
    G = None
    if use_g:
        missing = [c for c in gcols if c not in df.columns]
        if missing:
            raise SurrogateError(f"gradients requested but the table lacks columns {missing}")
        Gx = sub[gcols].to_numpy(dtype=float)
        bad = ~np.isfinite(Gx)
        if bad.any():
            j = int(np.argwhere(bad)[0][1])
            raise SurrogateError(f"gradient column {gcols[j]!r} has NaN or infinite values")
        G = Gx * box.unit_jacobian(X)
    U = box.to_unit(X)
    return TrainingData(U=U, y=y, G=G, digest=_digest(U, y, G))


def prepare_classification(df, box: DesignBox, column: str) -> TrainingData:
    """All rows, labelled 1 when the design solved and is feasible."""
    df = _check_frame(df, "training table")
    if column not in df.columns:
        raise SurrogateError(
            f"training table has no feasibility column {column!r}; it has {list(df.columns)}"
        )
    labels = _feasible_mask(df, column).astype(float)
    U = box.to_unit(box.as_array(df, what="training table"))
    return TrainingData(U=U, y=labels, G=None, digest=_digest(U, labels))

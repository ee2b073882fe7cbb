"""The finished trials as the models' table: one row per design, its value and gradient.

Owns :func:`results_table` (feasible COMPLETE trials give a value and, when the objective
returned one, its gradient; infeasible COMPLETE and FAIL trials give feasible = False; the
models never see a penalty value) and :func:`has_gradients`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from surrogates import DesignBox, gradient_column

from .records import is_feasible

TARGET = "value"


def results_table(trials, box: DesignBox) -> pd.DataFrame:
    """The trials that carry every variable of ``box``: the variables, ``feasible``, the value
    (NaN when infeasible) and the gradient columns; a feasible row with a non-finite value is
    dropped."""
    rows = []
    for t in trials:
        if not all(n in t.params for n in box.names):
            continue
        row = {n: float(t.params[n]) for n in box.names}
        feas = is_feasible(t)
        row["feasible"] = feas
        row[TARGET] = float(t.value) if feas else np.nan
        grad = t.user_attrs.get("gradient")
        if feas and isinstance(grad, Mapping):
            for n in box.names:
                if n in grad:
                    row[gradient_column(TARGET, n)] = float(grad[n])
        rows.append(row)
    df = pd.DataFrame(rows)
    if len(df):
        ok = df["feasible"] & np.isfinite(df[TARGET].where(df["feasible"], 0.0))
        df = df[ok | ~df["feasible"]]
    return df


def has_gradients(rows: pd.DataFrame, box: DesignBox) -> bool:
    """Every row (the feasible results) carries the objective's gradient in every variable."""
    cols = [gradient_column(TARGET, n) for n in box.names]
    return bool(len(rows)) and all(c in rows.columns for c in cols) and bool(
        rows[cols].notna().all().all())

"""Campaign trials as a table: for export, surrogates, reports and what-if."""

from __future__ import annotations

import numpy as np
import pandas as pd
from optuna.trial import TrialState

from surrogates import gradient_column

__all__ = ["trials_frame", "surrogate_box", "training_frame", "pareto_front", "TARGET",
           "ENERGY_COLUMNS", "attempt_log"]

TARGET = "lap_time"
ENERGY_COLUMNS = ("energy_per_lap_mj", "regenerated_share", "losses_mj", "budget_mj",
                  "dlap_denergy_s_per_mj")


def trials_frame(study, spec) -> pd.DataFrame:
    """One row per trial: design, outcome, lap time, gradient, solver statistics."""
    names = [d.name for d in spec.design] + list(spec.grid)
    from .folder import corrupt_trials

    corrupt = corrupt_trials(study.user_attrs)
    rows = []
    for t in study.get_trials(deepcopy=False):
        feasible = t.state == TrialState.COMPLETE and all(
            v <= 0 for v in t.constraints.values())
        outcome = {TrialState.COMPLETE: "solved" if feasible else "infeasible",
                   TrialState.FAIL: "failed", TrialState.RUNNING: "running",
                   TrialState.WAITING: "queued"}.get(t.state, t.state.name.lower())
        if t.state == TrialState.FAIL and t.user_attrs.get("requeued"):
            outcome = "interrupted"  # redone as the trial with retry_of = this number
        if str(t.number) in corrupt:  # its stored result failed its checksum: solved again
            outcome, feasible = "corrupt", False
        row = {"trial": t.number, "outcome": outcome,
               "proposal": t.system_attrs.get("chicane:proposal", ""),
               "refined_from": t.user_attrs.get("refined_from"),
               "retry_of": t.user_attrs.get("retry_of"),
               TARGET: t.value if t.state == TrialState.COMPLETE else np.nan,
               "feasible": bool(feasible)}
        for n in names:
            row[n] = t.params.get(n, np.nan)
        for k in ("status", "iterations", "solve_time_s", "warm_started", "fail_reason",
                  "infeasible_reason", "attempts", "artifact", "chicane:worker",
                  "resolve_of"):
            if k in t.user_attrs:
                row[k.replace("chicane:", "")] = t.user_attrs[k]
        runs = t.user_attrs.get("ipopt_attempts")
        if runs:  # every IPOPT run of every attempt, in order
            row["attempt_log"] = attempt_log(runs)
        for k in ENERGY_COLUMNS:  # every solve's energy (fullmodel.energy)
            if k in t.user_attrs:
                row[k] = t.user_attrs[k]
        for n, g in (t.user_attrs.get("gradient") or {}).items():
            row[gradient_column(TARGET, n)] = g
        rows.append(row)
    return pd.DataFrame(rows)


def attempt_log(runs) -> str:
    """The IPOPT runs of a trial as one cell: ``layer:start[/coarse] status iterations it
    seconds s [watch's reason]`` per run, ``; ``-separated (layer 1 is the loop's retry)."""
    cells = []
    for r in runs:
        where = f"{r.get('layer', 0)}:{r.get('start', '?')}"
        if r.get("mesh") == "coarse":
            where += "/coarse"
        cell = (f"{where} {r.get('status', '?')} {r.get('iterations', -1)} it "
                f"{r.get('seconds', 0):g} s")
        if r.get("stopped"):
            cell += f" [{r['stopped']}]"
        cells.append(cell)
    return "; ".join(cells)


def pareto_front(frame: pd.DataFrame, energy: str = "energy_per_lap_mj") -> pd.DataFrame:
    """The feasible trials no other feasible trial beats in both lap time and energy per lap
    (less or equal in both, less in one), by increasing energy: along it the lap time falls
    strictly. Trials without an energy (solved before it was reported) are left out."""
    if energy not in frame or frame.empty:
        return frame.iloc[0:0]
    rows = frame[frame["feasible"] & frame[energy].notna() & frame[TARGET].notna()]
    rows = rows.sort_values([energy, TARGET])
    keep, best = [], np.inf
    for idx, lap in zip(rows.index, rows[TARGET], strict=True):
        if lap < best:  # faster than every trial that uses no more energy
            keep.append(idx)
            best = lap
    return rows.loc[keep]


def surrogate_box(spec):
    """The design box the campaign's surrogates learn over (categoricals as 0..k-1 codes)."""
    from surrogates import DesignBox, Variable

    out = []
    for d in spec.design:
        if d.categorical:
            out.append(Variable(d.name, 0.0, max(len(d.choices) - 1, 1)))
        else:
            out.append(Variable(d.name, d.low, d.high, d.scale == "log"))
    for k, vals in spec.grid.items():
        if isinstance(vals[0], str):
            out.append(Variable(k, 0.0, max(len(vals) - 1, 1)))
        else:
            lo, hi = float(min(vals)), float(max(vals))
            out.append(Variable(k, lo, hi if hi > lo else lo + 1.0))
    return DesignBox(out)


def choices_of(spec) -> dict:
    ch = {d.name: list(d.choices) for d in spec.design if d.categorical}
    ch.update({k: list(v) for k, v in spec.grid.items() if isinstance(v[0], str)})
    return ch


def training_frame(frame: pd.DataFrame, spec) -> pd.DataFrame:
    """Finished trials with categoricals coded, ready for ``surrogates`` (refinements out)."""
    df = frame[frame["outcome"].isin(["solved", "infeasible", "failed"])].copy()
    df = df[df["proposal"] != "refine"]
    names = [d.name for d in spec.design] + list(spec.grid)
    df = df.dropna(subset=[n for n in names if n in df])  # asked, never given a design
    for name, choices in choices_of(spec).items():
        df[name] = df[name].map({c: float(i) for i, c in enumerate(choices)})
    return df.reset_index(drop=True)

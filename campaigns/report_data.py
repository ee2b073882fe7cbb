"""The report's data: what it gathers from a campaign and what it concludes from it.

:func:`gather` reads (the study, the surrogates and cross-validation the campaign trained, a
baseline campaign's trials; it trains nothing); the ``*_section`` functions each turn the
gathered data into one section's content (tables as HTML, sentences as text or
:class:`markupsafe.Markup`), and :func:`summary` states what an engineer reads first. The
template (``templates/report.html.j2``) lays them out; :mod:`campaigns.report` runs the steps.
"""

from __future__ import annotations

import json
import subprocess
import time
from dataclasses import dataclass, field
from functools import cached_property
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
from markupsafe import Markup

from .folder import CampaignFolder, load_study
from .table import TARGET, surrogate_box, trials_frame

__all__ = ["Gathered", "gather", "summary"]

NOT_TRAINED = ("no surrogate was trained for this campaign (too few feasible solves, or not "
               "trained yet: `chicane campaign report` trains first)")


def table_html(df: pd.DataFrame) -> Markup:
    """A data frame as the report's HTML table (pandas escapes the cells)."""
    return Markup(df.to_html(index=False, float_format=lambda v: f"{v:.5g}", border=0,
                             classes="t", na_rep=""))


@dataclass
class Gathered:
    """Everything the report reads, read once."""

    folder: CampaignFolder
    study: object
    frame: pd.DataFrame
    baselines: list = field(default_factory=list)  # [(label, trials frame)]
    model: object = None  # the campaign's lap-time surrogate, None when not trained
    cv: dict = field(default_factory=dict)

    @property
    def spec(self):
        return self.folder.spec

    @property
    def names(self) -> list[str]:
        return [d.name for d in self.spec.design] + list(self.spec.grid)

    @cached_property
    def best_row(self):
        feas = self.frame[self.frame["feasible"]].sort_values(TARGET)
        return None if feas.empty else feas.iloc[0]

    @cached_property
    def best_trial(self):
        row = self.best_row
        return None if row is None else self.study.trials[int(row["trial"])]


def gather(root, *, baseline=None, storage_url: str | None = None) -> Gathered:
    """The campaign at ``root`` as the report needs it (surrogates as the campaign trained
    them: ``surrogates/lap_time.npz`` and ``cv.json``; none when missing)."""
    import surrogates as S  # noqa: N812

    folder = CampaignFolder.open(root)
    study = load_study(folder, storage_url)
    data = Gathered(folder, study, trials_frame(study, folder.spec))
    if baseline:
        other = CampaignFolder.open(baseline)
        data.baselines.append((Path(baseline).name, trials_frame(load_study(other), other.spec)))
    model_path = folder.root / "surrogates" / "lap_time.npz"
    cv_path = folder.root / "surrogates" / "cv.json"
    if model_path.exists():
        data.model = S.load(model_path, box=surrogate_box(folder.spec))
    if cv_path.exists():
        data.cv = json.loads(cv_path.read_text())
    return data


# -- provenance ---------------------------------------------------------------------------------
def _commit() -> str:
    try:
        here = Path(__file__).parent
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=here, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True,
                               cwd=here, timeout=5).stdout.strip()
        return out.stdout.strip() + ("+dirty" if dirty else "") if out.returncode == 0 else "?"
    except (OSError, subprocess.SubprocessError):
        return "?"


def _version() -> str:
    try:
        return metadata.version("chicane")
    except metadata.PackageNotFoundError:
        return "?"


def provenance_section(data: Gathered) -> Markup:
    spec, frame = data.spec, data.frame
    fid = f", fidelities {' -> '.join(spec.fidelities)})" if spec.cheap_fidelity else ")"
    return table_html(pd.DataFrame([
        ("vehicle", spec.vehicle_ref), ("fixed", json.dumps(spec.fixed)),
        ("track", spec.track_ref),
        ("evaluator", f"{spec.scheme}, {spec.spacing:g} m mesh, tol {spec.tol:g}, "
                      f"limit {spec.time_limit_s:g} s per solve"),
        ("sampler", f"{spec.sampler} (seed {spec.seed}, {spec.n_startup} start-up" + fid),
        ("solves", f"{int((frame['outcome'] != 'running').sum())} trials, "
                   f"{int(frame['feasible'].sum())} feasible"),
        ("package", f"chicane {_version()}, commit {_commit()}"),
        ("written", time.strftime("%Y-%m-%d %H:%M:%S %Z")), ("folder", str(data.folder.root)),
    ], columns=["item", "value"]))


# -- best design against the preset -------------------------------------------------------------
def symbol_unit(name: str) -> tuple[str, str]:
    """Symbol and unit of a design column (a catalogue variable or the energy axis)."""
    from fullmodel.vehicle import CATALOGUE

    from .spec import ENERGY_AXIS

    if name == ENERGY_AXIS:
        return "E_lap", "MJ"
    var = CATALOGUE[name]
    return var.symbol, var.unit


def bound_flag(value, bounds, rel: float = 0.005) -> str:
    """'at the lower bound' / 'at the upper bound' when ``value`` lies within ``rel`` of the
    range from it (cpsr 5.994 of [2, 6] is at it), else ''."""
    if bounds is None or not isinstance(value, float | int):
        return ""
    lo, hi = bounds
    if value <= lo + rel * (hi - lo):
        return "at the lower bound"
    if value >= hi - rel * (hi - lo):
        return "at the upper bound"
    return ""


def preset_values(spec, names: list[str]) -> dict:
    """The preset car's values of the campaign's design columns (the energy axis: the most
    energy the campaign allows)."""
    from fullmodel import load_vehicle
    from fullmodel.vehicle import apply_design
    from fullmodel.vehicle.design import design_values

    from .spec import ENERGY_AXIS

    vehicle = apply_design(load_vehicle(spec.vehicle_ref), spec.fixed)
    vals = design_values(vehicle, [n for n in names if n != ENERGY_AXIS])
    if spec.energy_axis is not None:
        vals[ENERGY_AXIS] = spec.energy_axis.high
    return vals


def preset_lap(folder: CampaignFolder, values: dict) -> float | None:
    """Lap time of the preset design: solved once by the campaign's own evaluator (the same
    design split, warm start and retries as every trial) and cached in the folder."""
    from explore import Infeasible, SolveFailed

    from .evaluator import LapTimeEvaluator

    stem = folder.root / "solves" / "preset"
    if stem.with_suffix(".json").exists():
        meta = json.loads(stem.with_suffix(".json").read_text())
        return meta["lap_time_s"] if meta.get("success") else None
    try:
        return float(LapTimeEvaluator(folder.spec, folder).solve(values, stem=stem)[0])
    except (Infeasible, SolveFailed):
        return None


def best_section(data: Gathered, *, solve_preset: bool) -> dict:
    """The best design against the preset: the table, the one best-lap sentence, the
    variables at a bound, the preset's lap."""
    best = data.best_row
    box = {d.name: (d.low, d.high) for d in data.spec.numeric}
    vals = preset_values(data.spec, data.names)
    rows = []
    for n in data.names:
        symbol, unit = symbol_unit(n)
        pv, bv = vals.get(n), best[n]
        change = (bv - pv) if isinstance(bv, float) and isinstance(pv, float) else ""
        rows.append((n, symbol, unit, pv, bv, change, bound_flag(bv, box.get(n))))
    lap = float(best[TARGET])
    preset = preset_lap(data.folder, vals) if solve_preset else None
    rows.append(("lap time", "t_f", "s", np.nan if preset is None else preset, lap,
                 "" if preset is None else lap - preset, ""))
    src = best.get("refined_from")
    refined = (f", the final refinement of trial {int(src)}"
               if best["proposal"] == "refine" and pd.notna(src) else "")
    return {"line": f"Best lap {lap:.3f} s: trial {int(best['trial'])} "
                    f"({best['proposal']}{refined}).",
            "lap": lap, "preset_lap": preset, "refined": bool(refined),
            "at_bound": [r[0] for r in rows if r[-1]],
            "table": table_html(pd.DataFrame(rows, columns=[
                "name", "symbol", "unit", "preset", "best", "change", "in the box"]))}


# -- surrogate ----------------------------------------------------------------------------------
def surrogate_section(data: Gathered) -> dict:
    """The surrogate's accuracy (where it matters: near the optimum, beside R2 and Kendall
    tau), and whether the report may draw on it (``usable``; ``warning`` when not)."""
    from .whatif import MIN_R2, usability_warning

    model, cv = data.model, data.cv
    out: dict = {"paragraphs": [], "candidates": None, "near": None, "min_r2": MIN_R2,
                 "warning": usability_warning(cv) if model is not None else NOT_TRAINED}
    if model is None:
        out["paragraphs"].append(NOT_TRAINED[0].upper() + NOT_TRAINED[1:] + ".")
    elif cv and "r2" in cv:
        drawn = (f" (a random {cv['n']} of {cv['sampled_from']}: the report's surrogates "
                 "learn from a bounded subset)") if cv.get("sampled_from") else ""
        out["paragraphs"].append(Markup(
            "Chosen by {}-fold cross-validation on {} feasible solves{}: <b>{}</b> (gradients "
            "{}): R<sup>2</sup> {:.4f}, RMSE {:.4g} s, Kendall tau {:.3f}, 90% interval "
            "coverage {:.0f}%.").format(
            cv["folds"], cv["n"], drawn, model.kind,
            "used" if model.metadata.get("used_gradients") else "not used", cv["r2"],
            cv["rmse"], cv["kendall_tau"], 100 * cv["coverage90"]))
        spread = cv.get("spread_best_quarter")
        if spread == spread and spread is not None and "rmse_best_quarter" in cv:
            near = cv["rmse_best_quarter"]
            out["near"] = {"rmse": near, "spread": spread, "ranks": near < 0.5 * spread}
            verdict = ("it can rank them" if near < 0.5 * spread else
                       "it cannot rank them: solve the candidates rather than trust its order")
            out["paragraphs"].append(
                f"Near the optimum, where a design choice is made: among the best quarter of "
                f"the solves (laps within {spread:.4g} s of each other) its out-of-fold RMSE "
                f"is {near:.4g} s; {verdict}.")
        cand = cv.get("candidates", {})
        if cand:
            out["candidates"] = table_html(pd.DataFrame(
                [(k, v["r2"], v["rmse"], v["kendall_tau"], v["coverage90"],
                  v.get("rmse_best_quarter", np.nan)) for k, v in cand.items()],
                columns=["model", "R2", "RMSE [s]", "Kendall tau", "90% coverage",
                         "RMSE, best quarter [s]"]))
    else:
        out["paragraphs"].append("Fewer than 10 feasible solves: not cross-validated.")
    if cv.get("outlier_trials"):
        out["paragraphs"].append(
            f"Left out of the regression as far slower than the rest (beyond Q3 + 3 IQR of "
            f"the feasible laps): trials {cv['outlier_trials']}.")
    out["usable"] = model is not None and not out["warning"]
    return out


# -- importance ---------------------------------------------------------------------------------
def importance_section(data: Gathered, model) -> dict:
    """fANOVA, Sobol and local sensitivities (``campaigns.importance``) as tables, the one
    sentence on whether they agree, and the variables that matter."""
    from .importance import importance_agreement, importances

    trial = data.best_trial
    best = {"params": dict(trial.params), "gradient": trial.user_attrs.get("gradient")}
    imp = importances(data.folder, data.study, model, best,
                      left_out=tuple(data.cv.get("outlier_trials", ())))
    out = {"raw": imp, "story": importance_agreement(imp), "tables": []}
    if "fanova" in imp:
        out["tables"].append(("fANOVA (Optuna, on the feasible solves the surrogate learns "
                              "from)", None, table_html(pd.DataFrame(
                                  [(n, v["importance"], v["lo90"], v["hi90"])
                                   for n, v in imp["fanova"].items()],
                                  columns=["parameter", "importance", "90% lo", "90% hi"]))))
    if "sobol" in imp:
        sob = pd.DataFrame([(n, v["S1"], v["S1_conf"], v["ST"], v["ST_conf"])
                            for n, v in imp["sobol"].items()],
                           columns=["parameter", "S1", "S1 95% ci", "ST", "ST 95% ci"])
        out["tables"].append(("Sobol indices (SALib, on the surrogate over the whole box)",
                              None, table_html(sob.sort_values("ST", ascending=False))))
    if "local" in imp:
        loc = pd.DataFrame([(n, v["dT_dx"], v["over_range_s"], v["per_1pct_s"])
                            for n, v in imp["local"].items()],
                           columns=["parameter", "d t_f / d x", "x over its range [s]",
                                    "+1% of x [s]"])
        out["tables"].append((
            "Local sensitivities at the best design (solver gradients)",
            "Envelope-theorem gradients of the best solve. At a refined design (design "
            "variables free inside their bounds) they vanish for every variable not at a "
            "bound: that is the optimality condition, not a lack of influence.",
            table_html(loc)))
    out["matter"] = _variables_that_matter(imp)
    return out


def _variables_that_matter(imp: dict, matter: float = 0.05) -> list[tuple[str, str]]:
    """(name, its index as text) of the variables whose index is above ``matter``, largest
    first: Sobol total indices when the surrogate is usable, else fANOVA's."""
    if "sobol" in imp:
        pairs = [(n, v["ST"], f"Sobol ST {v['ST']:.2f}") for n, v in imp["sobol"].items()]
    elif "fanova" in imp:
        pairs = [(n, v["importance"], f"fANOVA {v['importance']:.2f}")
                 for n, v in imp["fanova"].items()]
    else:
        return []
    return [(n, text) for n, v, text in sorted(pairs, key=lambda p: -p[1]) if v > matter]


# -- energy and fidelities ----------------------------------------------------------------------
def energy_section(data: Gathered) -> dict | None:
    """Energy per lap of the solves: for an energy-limited campaign the front of lap time
    against energy, else a line on the best design's energy."""
    from .table import pareto_front

    frame = data.frame
    if "energy_per_lap_mj" not in frame:
        return None
    feas = frame[frame["feasible"] & frame["energy_per_lap_mj"].notna()]
    if feas.empty:
        return None
    best = feas.sort_values(TARGET).iloc[0]
    regen = (f", {100 * best['regenerated_share']:.1f}% of it given back by regeneration"
             if "regenerated_share" in best and np.isfinite(best["regenerated_share"]) else "")
    out = {"line": f"Best lap: {best['energy_per_lap_mj']:.3f} MJ per lap{regen}.",
           "limited": bool(data.spec.energy_limited), "front": None}
    if out["limited"]:
        front = pareto_front(frame)
        cols = [c for c in ("trial", "energy_per_lap_mj", TARGET, "dlap_denergy_s_per_mj",
                            "budget_mj", "regenerated_share") if c in front]
        out.update(front=front, n_front=len(front), n_feasible=len(feas),
                   table=table_html(front[cols]))
    return out


def fidelity_section(data: Gathered) -> dict | None:
    """How each fidelity was used and how well the cheap one predicted the full one."""
    from .fidelity import fidelity_summary

    fid = fidelity_summary(data.study)
    if fid is None:
        return None
    c, f = fid["cheap"], fid["full"]
    rows = [(c["fidelity"], c["evaluations"], c["seconds"], c.get("full_solve_equivalents", "")),
            ("full", f["solves"], f["seconds"], f["solves"])]
    out = {"raw": fid, "cheap": c, "table": table_html(pd.DataFrame(rows, columns=[
        "fidelity", "solves", "seconds", "cost in full solves (median)"])), "prediction": None}
    p = fid.get("prediction")
    if p:
        r2 = "n/a" if p["r2"] is None else f"{p['r2']:.4f}"
        tau = "n/a" if p["kendall_tau"] is None else f"{p['kendall_tau']:.3f}"
        out["prediction"] = Markup(
            "How well the {0} lap predicted the full one over {1} solved designs: full = "
            "{2:.4g} + {3:.4g} x {0}, R<sup>2</sup> {4}, RMSE {5:.4g} s, Kendall tau {6}."
        ).format(c["fidelity"], p["n"], p["a"], p["b"], r2, p["rmse_s"], tau)
    return out


# -- all trials and the summary -----------------------------------------------------------------
def trials_table(data: Gathered) -> Markup:
    frame = data.frame
    cols = ["trial", "outcome", "proposal", TARGET] + data.names + [
        c for c in ("energy_per_lap_mj", "regenerated_share", "status", "iterations",
                    "solve_time_s") if c in frame.columns]
    return table_html(frame[cols])


def summary(best: dict, surrogate: dict, importance: dict) -> list[str]:
    """What an engineer reads first: the best design and its gain over the preset, the
    variables at a bound, how far the surrogate can be trusted near the optimum, the
    variables that matter."""
    gain = ("" if best["preset_lap"] is None else
            f", {best['preset_lap'] - best['lap']:.3f} s faster than the preset "
            f"({best['preset_lap']:.3f} s)")
    out = [best["line"].rstrip(".") + gain + "."]
    if best["at_bound"]:
        out.append(f"At a bound of the box: {', '.join(best['at_bound'])} (the optimum may "
                   "lie beyond it).")
    near = surrogate.get("near")
    if not surrogate["usable"]:
        out.append(f"The surrogate is not usable ({surrogate['warning']}): nothing below is "
                   "drawn from it.")
    elif near is not None:
        out.append(f"The surrogate's error near the optimum is {near['rmse']:.3g} s against a "
                   f"spread of {near['spread']:.3g} s among the best quarter of the solves: "
                   + ("it can rank them." if near["ranks"] else
                      "it cannot rank them; solve the candidates."))
    if importance["matter"]:
        out.append("The variables that matter: " + ", ".join(
            f"{n} ({text})" for n, text in importance["matter"]) + ".")
    return out

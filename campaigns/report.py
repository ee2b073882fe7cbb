"""The campaign report: one HTML page with PNG figures beside it.

Contents: provenance (vehicle, track, evaluator, sampler, package version and commit); the best
design against the preset with units and lap times; convergence of the best lap time against
solves (and a baseline campaign's); parameter importance by three named methods: Optuna's
fANOVA on the feasible trials, Sobol first-order and total indices with 95% confidence intervals
(SALib, Saltelli sampling) on the cross-validated surrogate over the whole box, and local
sensitivities at the best design from the recorded lap-time gradients; partial-dependence plots
of the most important parameters; the best design's racing line, speed profile, normal loads
and average tire forces (paper Figs. 8-11); the surrogate's cross-validated accuracy.
"""

from __future__ import annotations

import html
import json
import subprocess
import time
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from surrogates.base import one_torch_thread

from .folder import CampaignFolder, load_study
from .table import TARGET, surrogate_box, trials_frame

__all__ = ["write_report", "importances"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=Path(__file__).parent, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True,
                               cwd=Path(__file__).parent, timeout=5).stdout.strip()
        return out.stdout.strip() + ("+dirty" if dirty else "") if out.returncode == 0 else "?"
    except (OSError, subprocess.SubprocessError):
        return "?"


def _version() -> str:
    try:
        return metadata.version("chicane")
    except metadata.PackageNotFoundError:
        return "?"


def _table(df: pd.DataFrame) -> str:
    return df.to_html(index=False, float_format=lambda v: f"{v:.5g}", border=0,
                      classes="t", na_rep="")


def _feasible_trials(study):
    from optuna.trial import TrialState

    from .folder import corrupt_trials

    corrupt = corrupt_trials(study.user_attrs)
    return [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE
            and all(v <= 0 for v in t.constraints.values()) and str(t.number) not in corrupt
            and t.system_attrs.get("chicane:proposal") != "refine"]


def _bound_flag(value, bounds, rel: float = 0.005) -> str:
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


FANOVA_RESAMPLES = 10  # bootstrap resamples of the trials for fANOVA's interval


def _fanova(feas, varying, seed: int = 0) -> dict:
    """fANOVA importances of ``varying`` over the trials ``feas`` (Optuna's evaluator), with
    a bootstrap 90% interval: the trials resampled with replacement ``FANOVA_RESAMPLES``
    times (the forest's own seed spread is far smaller than the data's)."""
    import optuna

    def run(trials, s):
        tmp = optuna.create_study(direction="minimize")
        for t in trials:
            tmp.add_trial(optuna.trial.create_trial(
                params={n: t.params[n] for n in varying},
                distributions={n: t.distributions[n] for n in varying}, value=t.value))
        ev = optuna.importance.FanovaImportanceEvaluator(seed=s)
        return optuna.importance.get_param_importances(tmp, evaluator=ev, normalize=True)

    point = run(feas, seed)
    rng = np.random.default_rng(seed)
    draws = {n: [] for n in varying}
    for b in range(FANOVA_RESAMPLES):
        pick = [feas[i] for i in rng.integers(0, len(feas), len(feas))]
        if any(len({t.params[n] for t in pick}) < 2 for n in varying):
            continue  # a resample where a variable does not vary has no importance for it
        for n, v in run(pick, seed + 1 + b).items():
            draws[n].append(v)
    return {n: {"importance": float(point[n]),
                "lo90": float(np.quantile(draws[n], 0.05)) if draws[n] else float("nan"),
                "hi90": float(np.quantile(draws[n], 0.95)) if draws[n] else float("nan")}
            for n in sorted(point, key=point.get, reverse=True)}


def importance_agreement(imp: dict, matter: float = 0.05) -> str:
    """One sentence: whether fANOVA and the Sobol total indices put the variables that matter
    (an index above ``matter`` in either) in the same order, and if not, where they differ and
    why, with the numbers."""
    fan, sob = imp.get("fanova"), imp.get("sobol")
    if not fan or not sob:
        return ""
    common = [n for n in fan if n in sob]
    top = [n for n in common if fan[n]["importance"] > matter or sob[n]["ST"] > matter]
    by_f = sorted(top, key=lambda n: -fan[n]["importance"])
    by_s = sorted(top, key=lambda n: -sob[n]["ST"])
    if by_f == by_s:
        return (f"fANOVA and the Sobol total indices agree on the order of the variables "
                f"that matter: {', '.join(by_f)}.")
    diffs = [f"{n} (fANOVA {fan[n]['importance']:.2f} [{fan[n]['lo90']:.2f}, "
             f"{fan[n]['hi90']:.2f}], Sobol ST {sob[n]['ST']:.2f} +- {sob[n]['ST_conf']:.2f})"
             for n in top if by_f.index(n) != by_s.index(n)]
    return ("fANOVA and Sobol order the variables that matter differently: " + "; ".join(diffs)
            + ". fANOVA measures how the lap varies over the solved designs, which the sampler "
            "concentrated near the optimum, Sobol how the surrogate varies over the whole box: "
            "a variable that matters far from the optimum and little near it ranks higher in "
            "Sobol. Where the fANOVA interval is wide, the solves are too few to rank it.")


def importances(folder: CampaignFolder, study, model, best: dict,
                left_out: tuple = ()) -> dict:
    """fANOVA (with a bootstrap interval), Sobol (S1, ST with confidence) and local gradient
    sensitivities; fANOVA on the feasible sampled trials the surrogate learns from (the
    ``left_out`` outliers excluded), Sobol on that surrogate."""
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import sobol as sobol_sample

    spec = folder.spec
    out = {}
    feas = [t for t in _feasible_trials(study) if t.number not in set(left_out)]
    names = [d.name for d in spec.numeric] + [k for k, v in spec.grid.items()
                                              if not isinstance(v[0], str)]
    varying = [n for n in names if len({t.params.get(n) for t in feas}) > 1]
    if len(feas) >= 4 and varying:
        out["fanova"] = _fanova(feas, varying)
    if model is not None:
        box = model.box
        problem = {"num_vars": box.dim, "names": list(box.names),
                   "bounds": [[0.0, 1.0]] * box.dim}
        U = sobol_sample.sample(problem, 1024, calc_second_order=False, seed=0)
        Y = model.predict_unit(U)[0]
        r = sobol_analyze.analyze(problem, Y, calc_second_order=False, seed=0)
        out["sobol"] = {n: {"S1": float(r["S1"][i]), "S1_conf": float(r["S1_conf"][i]),
                            "ST": float(r["ST"][i]), "ST_conf": float(r["ST_conf"][i])}
                        for i, n in enumerate(box.names)}
    grad = best.get("gradient") or {}
    if grad:
        ranges = {d.name: (d.low, d.high) for d in spec.numeric}
        out["local"] = {n: {"dT_dx": g, "over_range_s": g * (ranges[n][1] - ranges[n][0])
                            if n in ranges else float("nan"),
                            "per_1pct_s": g * 0.01 * abs(float(best["params"][n]))}
                        for n, g in grad.items() if n in best["params"]}
    return out


@one_torch_thread()  # the surrogates' fits and queries: see its docstring
def write_report(root, *, baseline=None, storage_url: str | None = None,
                 solve_preset: bool = True) -> Path:
    import surrogates as S  # noqa: N812
    from fullmodel import load_vehicle
    from fullmodel.track import load_track
    from fullmodel.vehicle import apply_design
    from fullmodel.vehicle.design import design_values

    from .figures import solution_pngs

    plt = _plt()
    folder = CampaignFolder.open(root)
    spec = folder.spec
    study = load_study(folder, storage_url)
    out = folder.root / "report"
    out.mkdir(exist_ok=True)
    frame = trials_frame(study, spec)
    feas = frame[frame["feasible"]].sort_values(TARGET)
    if feas.empty:
        page = out / "index.html"
        page.write_text(f"<html><body><h1>{html.escape(spec.name)}</h1><p>No feasible solve yet."
                        "</p></body></html>")
        return page
    best_row = feas.iloc[0]
    best_trial = study.trials[int(best_row["trial"])]
    names = [d.name for d in spec.design] + list(spec.grid)
    parts = [f"<h1>Campaign {html.escape(spec.name)}</h1>",
             f"<p>{html.escape(spec.description)}</p>"]

    # -- provenance
    prov = pd.DataFrame([
        ("vehicle", spec.vehicle_ref), ("fixed", json.dumps(spec.fixed)),
        ("track", spec.track_ref),
        ("evaluator", f"{spec.scheme}, {spec.spacing:g} m mesh, tol {spec.tol:g}, "
                      f"limit {spec.time_limit_s:g} s per solve"),
        ("sampler", f"{spec.sampler} (seed {spec.seed}, {spec.n_startup} start-up"
                    + (f", fidelities {' -> '.join(spec.fidelities)})" if spec.cheap_fidelity
                       else ")")),
        ("solves", f"{int((frame['outcome'] != 'running').sum())} trials, "
                   f"{int(frame['feasible'].sum())} feasible"),
        ("package", f"chicane {_version()}, commit {_commit()}"),
        ("written", time.strftime("%Y-%m-%d %H:%M:%S %Z")), ("folder", str(folder.root)),
    ], columns=["item", "value"])
    parts += ["<h2>Provenance</h2>", _table(prov)]

    # -- best vs preset
    preset_vehicle = apply_design(load_vehicle(spec.vehicle_ref), spec.fixed)
    from .spec import ENERGY_AXIS

    preset_vals = design_values(preset_vehicle, [n for n in names if n != ENERGY_AXIS])
    if spec.energy_axis is not None:  # the preset on the most energy the campaign allows
        preset_vals[ENERGY_AXIS] = spec.energy_axis.high
    rows = []
    box = {d.name: (d.low, d.high) for d in spec.numeric}
    for n in names:
        symbol, unit = _symbol_unit(n)
        pv, bv = preset_vals.get(n), best_row[n]
        change = (bv - pv) if isinstance(bv, float) and isinstance(pv, float) else ""
        rows.append((n, symbol, unit, pv, bv, change, _bound_flag(bv, box.get(n))))
    preset_lap = _preset_lap(folder, preset_vals) if solve_preset else None
    rows.append(("lap time", "t_f", "s", preset_lap if preset_lap is not None else np.nan,
                 float(best_row[TARGET]),
                 float(best_row[TARGET]) - preset_lap if preset_lap is not None else "", ""))
    at_bound = [r[0] for r in rows if r[-1]]
    src = best_row.get("refined_from")
    refined = (f", the final refinement of trial {int(src)}"
               if best_row["proposal"] == "refine" and pd.notna(src) else "")
    parts += ["<h2>Best design against the preset</h2>",
              f"<p>Best lap {float(best_row[TARGET]):.3f} s: trial {int(best_row['trial'])} "
              f"({best_row['proposal']}{refined}).</p>",
              _table(pd.DataFrame(rows, columns=["name", "symbol", "unit", "preset", "best",
                                                 "change", "in the box"]))]
    if at_bound:
        parts.append(f"<p class=\"warn\">At a bound of the design box: {', '.join(at_bound)}. "
                     "The optimum may lie outside it; widen the box there if the car allows."
                     "</p>")

    # -- convergence
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for label, fr in [(spec.name, frame)] + ([(Path(baseline).name, trials_frame(
            load_study(CampaignFolder.open(baseline)), CampaignFolder.open(baseline).spec))]
            if baseline else []):
        fr = fr[(fr["proposal"] != "refine") & fr["outcome"].isin(
            ["solved", "infeasible", "failed"])].sort_values("trial")
        best_so_far = fr[TARGET].where(fr["feasible"]).cummin().to_numpy()
        ax.plot(np.arange(1, len(best_so_far) + 1), best_so_far, marker=".", label=label)
    fin = frame[(frame["proposal"] == "refine") & frame["feasible"]]
    if len(fin):  # the final refinement: the best lap the campaign reports, after the solves
        n_sampled = int(((frame["proposal"] != "refine") & frame["outcome"].isin(
            ["solved", "infeasible", "failed"])).sum())
        ax.plot([n_sampled], [float(fin[TARGET].min())], marker="*", markersize=12,
                linestyle="none", label="final refinement (design free)")
    ax.set(xlabel="solves", ylabel="best feasible lap time [s]", title="convergence")
    ax.legend()
    fig.savefig(out / "convergence.png", dpi=100)
    plt.close(fig)
    parts += ["<h2>Convergence</h2>", '<img src="convergence.png">']

    # -- energy
    if "energy_per_lap_mj" in frame:
        parts += _energy_section(spec, frame, out)

    # -- fidelities
    from .fidelity import fidelity_summary

    fid = fidelity_summary(study)
    if fid is not None:
        (out / "fidelities.json").write_text(json.dumps(fid, indent=2))
        c, f = fid["cheap"], fid["full"]
        rows = [(c["fidelity"], c["evaluations"], c["seconds"], c.get("full_solve_equivalents",
                                                                      "")),
                ("full", f["solves"], f["seconds"], f["solves"])]
        parts += ["<h2>Fidelities</h2>", _table(pd.DataFrame(rows, columns=[
            "fidelity", "solves", "seconds", "cost in full solves (median)"])),
                  f"<p>{c['screened_proposals']} proposals were screened out by their cheap "
                  "value (outside the cheap model's 3-sigma band) before a full solve.</p>"]
        p = fid.get("prediction")
        if p:
            r2 = "n/a" if p["r2"] is None else f"{p['r2']:.4f}"
            tau = "n/a" if p["kendall_tau"] is None else f"{p['kendall_tau']:.3f}"
            parts.append(f"<p>How well the {html.escape(c['fidelity'])} lap predicted the full "
                         f"one over {p['n']} solved designs: full = {p['a']:.4g} + {p['b']:.4g} "
                         f"x {html.escape(c['fidelity'])}, R<sup>2</sup> {r2}, RMSE "
                         f"{p['rmse_s']:.4g} s, Kendall tau {tau}.</p>")

    # -- surrogate
    cv_path = folder.root / "surrogates" / "cv.json"
    model_path = folder.root / "surrogates" / "lap_time.npz"  # trained by the campaign
    model = S.load(model_path, box=surrogate_box(spec)) if model_path.exists() else None
    cv = json.loads(cv_path.read_text()) if cv_path.exists() else {}
    parts.append("<h2>Surrogate accuracy</h2>")
    from .whatif import MIN_R2, usability_warning

    warning = usability_warning(cv) if model is not None else (
        "too few feasible solves to train a surrogate")
    if model is None:
        parts.append("<p>Too few feasible solves to train a surrogate.</p>")
    elif cv and "r2" in cv:
        drawn = (f" (a random {cv['n']} of {cv['sampled_from']}: the report's surrogates "
                 "learn from a bounded subset)") if cv.get("sampled_from") else ""
        parts.append(f"<p>Chosen by {cv['folds']}-fold cross-validation on {cv['n']} feasible "
                     f"solves{drawn}: <b>{html.escape(model.kind)}</b> (gradients "
                     f"{'used' if model.metadata.get('used_gradients') else 'not used'}): "
                     f"R<sup>2</sup> {cv['r2']:.4f}, RMSE {cv['rmse']:.4g} s, Kendall tau "
                     f"{cv['kendall_tau']:.3f}, 90% interval coverage "
                     f"{100 * cv['coverage90']:.0f}%.</p>")
        if cv.get("spread_best_quarter") == cv.get("spread_best_quarter") and \
                "rmse_best_quarter" in cv:
            near, spread = cv["rmse_best_quarter"], cv["spread_best_quarter"]
            verdict = ("it can rank them" if near < 0.5 * spread else
                       "it cannot rank them: solve the candidates rather than trust its order")
            parts.append(f"<p>Near the optimum, where a design choice is made: among the best "
                         f"quarter of the solves (laps within {spread:.4g} s of each other) its "
                         f"out-of-fold RMSE is {near:.4g} s; {verdict}.</p>")
        cand = cv.get("candidates", {})
        if cand:
            parts.append(_table(pd.DataFrame(
                [(k, v["r2"], v["rmse"], v["kendall_tau"], v["coverage90"],
                  v.get("rmse_best_quarter", np.nan)) for k, v in cand.items()],
                columns=["model", "R2", "RMSE [s]", "Kendall tau", "90% coverage",
                         "RMSE, best quarter [s]"])))
    else:
        parts.append("<p>Fewer than 10 feasible solves: not cross-validated.</p>")
    if cv.get("outlier_trials"):
        parts.append(f"<p>Left out of the regression as far slower than the rest (beyond "
                     f"Q3 + 3 IQR of the feasible laps): trials {cv['outlier_trials']}.</p>")
    if warning:
        # the first lines of the report say it, and nothing below is drawn from that model
        parts.insert(2, f'<p class="warn"><b>Surrogate not usable:</b> {html.escape(warning)}. '
                        f"Sobol indices, partial dependence and what-if answers need a "
                        f"cross-validated R<sup>2</sup> of at least {MIN_R2}; they are not shown "
                        "here. fANOVA and the local gradients below come from the solves "
                        "themselves.</p>")
        model = None
    else:
        parts.append("<p>Sobol indices and partial dependence below are drawn from this "
                     "model.</p>")

    # -- importance
    best = {"params": dict(best_trial.params), "gradient": best_trial.user_attrs.get("gradient")}
    imp = importances(folder, study, model, best, left_out=tuple(cv.get("outlier_trials", ())))
    (out / "importance.json").write_text(json.dumps(imp, indent=2))
    parts.append("<h2>Parameter importance</h2>")
    story = importance_agreement(imp)
    if story:
        parts.append(f"<p><b>{html.escape(story)}</b></p>")
    if "fanova" in imp:
        parts += ["<h3>fANOVA (Optuna, on the feasible solves the surrogate learns from)</h3>",
                  _table(pd.DataFrame([(n, v["importance"], v["lo90"], v["hi90"])
                                       for n, v in imp["fanova"].items()],
                                      columns=["parameter", "importance", "90% lo",
                                               "90% hi"]))]
    if "sobol" in imp:
        sob = pd.DataFrame([(n, v["S1"], v["S1_conf"], v["ST"], v["ST_conf"])
                            for n, v in imp["sobol"].items()],
                           columns=["parameter", "S1", "S1 95% ci", "ST", "ST 95% ci"])
        parts += ["<h3>Sobol indices (SALib, on the surrogate over the whole box)</h3>",
                  _table(sob.sort_values("ST", ascending=False))]
    if "local" in imp:
        loc = pd.DataFrame([(n, v["dT_dx"], v["over_range_s"], v["per_1pct_s"])
                            for n, v in imp["local"].items()],
                           columns=["parameter", "d t_f / d x", "x over its range [s]",
                                    "+1% of x [s]"])
        parts += ["<h3>Local sensitivities at the best design (solver gradients)</h3>",
                  "<p>Envelope-theorem gradients of the best solve. At a refined design "
                  "(design variables free inside their bounds) they vanish for every "
                  "variable not at a bound: that is the optimality condition, not a lack "
                  "of influence.</p>", _table(loc)]

    # -- partial dependence
    if model is not None and "sobol" in imp:
        top = sorted(imp["sobol"], key=lambda n: -imp["sobol"][n]["ST"])[:3]
        fig, axes = plt.subplots(1, len(top), figsize=(4 * len(top), 3.5), squeeze=False,
                                 constrained_layout=True)
        rng = np.random.default_rng(0)
        base = rng.random((256, model.box.dim))
        for ax, n in zip(axes[0], top, strict=True):
            j = model.box.names.index(n)
            grid = np.linspace(0, 1, 25)
            means = []
            for g in grid:
                U = base.copy()
                U[:, j] = g
                means.append(model.predict_unit(U)[0].mean())
            x = model.box.from_unit(np.tile(grid[:, None], (1, model.box.dim)))[:, j]
            ax.plot(x, means)
            ax.set(xlabel=f"{n} [{_symbol_unit(n)[1]}]", ylabel="lap time [s]")
        fig.suptitle("partial dependence (surrogate, averaged over the box)")
        fig.savefig(out / "partial_dependence.png", dpi=100)
        plt.close(fig)
        parts += ["<h3>Partial dependence</h3>", '<img src="partial_dependence.png">']

    # -- best design figures
    art = best_trial.user_attrs.get("artifact")
    if art:
        result = folder.load_solve(folder.root / Path(art).with_suffix(""),
                                   json_sha256=best_trial.user_attrs.get("artifact_sha256"))
        track = load_track(spec.track_ref)
        pngs = solution_pngs(result, track, out)
        parts.append("<h2>Best design: racing line, speed, normal loads, tire forces</h2>")
        parts += [f'<img src="{p.name}">' for p in pngs]

    parts.append("<h2>All trials</h2>")
    cols = ["trial", "outcome", "proposal", TARGET] + names + [
        c for c in ("energy_per_lap_mj", "regenerated_share", "status", "iterations",
                    "solve_time_s") if c in frame.columns]
    parts.append(_table(frame[cols]))
    style = ("<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "table.t{border-collapse:collapse}table.t td,table.t th{padding:2px 8px;"
             "border-bottom:1px solid #ddd;text-align:right}img{max-width:100%}"
             ".warn{background:#fee;border:1px solid #c00;padding:6px}</style>")
    page = out / "index.html"
    page.write_text(f"<html><head><meta charset='utf-8'><title>{html.escape(spec.name)}</title>"
                    f"{style}</head><body>{''.join(parts)}</body></html>")
    return page


def _symbol_unit(name: str) -> tuple[str, str]:
    """Symbol and unit of a design column (a catalogue variable or the energy axis)."""
    from fullmodel.vehicle import CATALOGUE

    from .spec import ENERGY_AXIS

    if name == ENERGY_AXIS:
        return "E_lap", "MJ"
    var = CATALOGUE[name]
    return var.symbol, var.unit


def _energy_section(spec, frame, out: Path) -> list[str]:
    """Energy per lap of the solves: for an energy-limited campaign the front of lap time
    against energy (every non-dominated trial with its solve's dT/dE), else a line on the
    best design's energy."""
    from .figures import pareto_png
    from .table import pareto_front

    feas = frame[frame["feasible"] & frame["energy_per_lap_mj"].notna()]
    if feas.empty:
        return []
    best = feas.sort_values(TARGET).iloc[0]
    parts = ["<h2>Energy per lap</h2>",
             f"<p>Best lap: {best['energy_per_lap_mj']:.3f} MJ per lap"
             + (f", {100 * best['regenerated_share']:.1f}% of it given back by regeneration"
                if "regenerated_share" in best and np.isfinite(best["regenerated_share"])
                else "") + ".</p>"]
    if not spec.energy_limited:
        parts.append("<p>Laps without an energy bound: where the car is grip-limited with "
                     "power to spare the fastest lap's energy is not unique, so compare designs "
                     "on energy with an energy-limited campaign.</p>")
        return parts
    front = pareto_front(frame)
    pareto_png(frame, front, out / "pareto.png")
    cols = [c for c in ("trial", "energy_per_lap_mj", TARGET, "dlap_denergy_s_per_mj",
                        "budget_mj", "regenerated_share") if c in front]
    parts += [f"<p>{len(front)} of {len(feas)} feasible trials are on the front: none of the "
              "others is faster for as little energy. dT/dE is each solve's own slope, the "
              "lap one more MJ per lap would buy at that design.</p>",
              '<img src="pareto.png">', _table(front[cols])]
    return parts


def _preset_lap(folder: CampaignFolder, preset_vals: dict) -> float | None:
    """Lap time of the preset design (solved once and cached in the folder)."""
    stem = folder.root / "solves" / "preset"
    if stem.with_suffix(".json").exists():
        meta = json.loads(stem.with_suffix(".json").read_text())
        return meta["lap_time_s"] if meta.get("success") else None
    from .evaluator import LapTimeEvaluator

    ev = LapTimeEvaluator(folder.spec, folder)
    structural, design, budget = ev.split(preset_vals)
    problem = ev.problem_for(structural)
    here = {k: float(preset_vals[k]) for k in ev.numeric if k in preset_vals}
    result = problem.solve(design, warm_start=ev.nearest(here, structural),
                           energy_per_lap_mj=budget)
    folder.save_solve(stem, result, {"structural": structural, "spacing": folder.spec.spacing,
                                     "preset": True})
    return result.lap_time_s if result.success else None

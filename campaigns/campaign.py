"""Running a campaign: workers, progress, the final refinement, surrogates; status, export."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import optuna
from optuna.trial import TrialState

from surrogates.base import one_torch_thread

from .errors import CampaignError
from .folder import CampaignFolder, corrupt_trials, load_study, was_redone
from .paths import OUTPUT_ROOT
from .spec import CampaignSpec, load_spec
from .storage import is_transient, retrying
from .table import TARGET, surrogate_box, training_frame, trials_frame
from .worker import budget_used

__all__ = ["run_campaign", "campaign_status", "export_campaign", "finish_campaign",
           "train_surrogates", "default_dir", "load_study"]


_PACKAGES = ("fullmodel", "surrogates", "explore", "campaigns")


def inside_package(path) -> bool:
    """Whether ``path`` lies inside one of chicane's installed (or editable) packages."""
    path = Path(path).resolve()
    root = Path(__file__).resolve().parent.parent
    return any(path.is_relative_to(root / pkg) for pkg in _PACKAGES)


def default_dir(spec: CampaignSpec) -> Path:
    """Beside the user's own spec, by its name; for a spec inside the package (a preset, also
    when named by its path) ``./chicane-output/NAME``: nothing is ever written into the
    package."""
    if inside_package(spec.path):
        return Path.cwd() / OUTPUT_ROOT / spec.name
    return Path(spec.path).parent / spec.name


def _summary(study) -> dict:
    trials = study.get_trials(deepcopy=False)
    corrupt = corrupt_trials(study.user_attrs)
    done = [t for t in trials if t.state == TrialState.COMPLETE
            and t.system_attrs.get("chicane:proposal") != "refine"
            and str(t.number) not in corrupt]
    feas = [t for t in done if all(v <= 0 for v in t.constraints.values())]
    failed = [t for t in trials if t.state == TrialState.FAIL and not was_redone(t)]
    running = [t for t in trials if t.state == TrialState.RUNNING]
    times = [t.user_attrs.get("solve_time_s") for t in done if t.user_attrs.get("solve_time_s")]
    # the best lap, one definition everywhere (console, status, report, what-if): every
    # feasible result, the final refinements included and marked
    refined = [t for t in trials if t.state == TrialState.COMPLETE
               and t.system_attrs.get("chicane:proposal") == "refine"
               and str(t.number) not in corrupt]
    top = min(feas + refined, key=lambda t: t.value, default=None)
    best = top.value if top is not None else math.nan
    return {"done": len(done), "feasible": len(feas), "failed": len(failed),
            "running": len(running), "best": best,
            "best_trial": top.number if top is not None else None,
            "best_note": (f" (refinement of trial {top.user_attrs.get('refined_from')})"
                          if top is not None and top in refined else ""),
            "median_solve_s": float(np.median(times)) if times else math.nan,
            "used": budget_used(study, corrupt)}


def _check_mesh(spec, workers: int) -> None:
    """Refuse a mesh whose problem would not fit the machine ``workers`` times, before any
    worker starts (each would fail every trial on it otherwise: the budget spent on errors)."""
    from fullmodel.ocp.sizing import check_fits
    from fullmodel.track import load_track

    track = load_track(spec.track_ref)
    check_fits(len(track.mesh(spec.spacing)) - 1, track=track.name, length_m=track.length,
               spacing=spec.spacing, workers=workers,
               override="[evaluator] spacing in the spec, or fewer workers")


def _show_progress(bar, study, solves: int | None, workers: int) -> None:
    """One refresh of the progress bar from the study (an outage is shown, not raised)."""
    try:
        s = _summary(study)
    except Exception as exc:  # noqa: BLE001 - an outage: the workers ride it out
        if not is_transient(exc):
            raise
        bar.set_postfix_str("storage unreachable; workers retrying", refresh=True)
        return
    bar.n = s["done"] + s["failed"]
    if bar.n == 0:  # nothing back yet: say what is going on
        bar.set_postfix_str("workers building the problem (the first run on a machine "
                            "compiles the node kernels, about a minute)", refresh=True)
        return
    left = ""
    if solves and s["median_solve_s"] == s["median_solve_s"]:
        rem = max(solves - s["used"], 0) + s["running"]
        left = f"{rem * s['median_solve_s'] / workers / 60:.1f} min"
    best = f"{s['best']:.3f} s" if s["best"] == s["best"] else "none feasible yet"
    bar.set_postfix(running=s["running"], failed=s["failed"], best=best, left=left or "?",
                    refresh=False)
    bar.refresh()


def run_campaign(spec_path, *, root=None, workers: int | None = None,
                 storage_url: str | None = None, budget: int | None = None,
                 hours: float | None = None, progress: bool = True, refine: bool = True,
                 report: bool = False) -> CampaignFolder:
    """Create or resume the campaign of ``spec_path`` and run it to its budget."""
    spec = load_spec(spec_path)
    root = Path(root) if root is not None else default_dir(spec)
    if budget is not None and budget < 1:
        raise CampaignError(f"--budget {budget}: expected a positive number of solves")
    k = workers or spec.workers
    _check_mesh(spec, k)
    folder = CampaignFolder.create_or_open(spec, root, storage_url)
    study = load_study(folder, storage_url)
    folder.set_budget(study, solves=budget, hours=hours if hours is not None else spec.hours)
    _verify(folder, study)
    solves = folder.solves_budget(study.user_attrs)
    cmd = [sys.executable, "-m", "campaigns.worker", str(folder.root)]
    if storage_url:
        cmd.append(storage_url)
    procs = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for _ in range(k)]
    t0 = time.time()
    interrupted = False
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=solves, unit="solve", desc=spec.name, dynamic_ncols=True,
                   file=sys.stdout)
    try:
        while any(p.poll() is None for p in procs):
            time.sleep(2.0)
            if bar is not None:
                _show_progress(bar, study, solves, k)
    except KeyboardInterrupt:
        interrupted = True
        print("\nstopping: the running solves finish first (Ctrl-C again to kill)", flush=True)
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        try:
            for p in procs:
                p.wait()
        except KeyboardInterrupt:
            for p in procs:
                p.kill()
    finally:
        if bar is not None:
            bar.close()
    errors = [p.stderr.read().decode(errors="replace").strip() for p in procs
              if p.returncode not in (0, -signal.SIGTERM)]
    errors = [e for e in errors if e] or errors
    if errors and not interrupted:
        tail = errors[0].splitlines()[-1] if errors[0] else "no output"
        raise CampaignError(f"a worker of {spec.name!r} stopped with an error: {tail} "
                            f"(logs in {folder.root / 'logs'})")
    s = retrying(lambda: _summary(study), what="reading the results", url=folder.storage_url,
                 budget_s=spec.outage_s)
    print(f"{spec.name}: {s['done']} solves ({s['feasible']} feasible, {s['failed']} failed) "
          f"in {(time.time() - t0) / 60:.1f} min; best lap {s['best']:.3f} s{s['best_note']}",
          flush=True)
    if not interrupted and refine:
        finish_campaign(folder, study)
        after = _summary(study)
        if after["best_note"] and after["best"] != s["best"]:
            print(f"{spec.name}: best lap {after['best']:.3f} s{after['best_note']}", flush=True)
    if report and not interrupted:
        from .report import write_report

        path = write_report(folder.root)
        print(f"report: {path}")
    return folder


def _verify(folder: CampaignFolder, study) -> list[dict]:
    from .integrity import verify_campaign

    found = verify_campaign(folder, study)
    for f in found:
        print(f"corrupt result of trial {f['trial']}: {f['reason']}; queued to be solved again",
              flush=True)
    return found


def finish_campaign(folder: CampaignFolder, study=None) -> None:
    """Final refinement of the top designs (design variables free), then the surrogates."""
    study = study or load_study(folder)
    spec = folder.spec
    if _verify(folder, study):
        print("corrupted results were found after the workers stopped; run the campaign again "
              "to re-solve them", flush=True)
    if spec.refine_top > 0 and spec.numeric:
        refine_top(folder, study, spec.refine_top)
    train_surrogates(folder, study)


def _optimal_in_box(trial, free, bounds, rel: float = 1e-9) -> bool:
    """True when every free variable of ``trial`` sits on a bound (within ``rel`` of its
    range) that its lap-time gradient pushes against: the first-order optimality conditions
    of the box hold, and a refinement from there could only return the same design."""
    grad = trial.user_attrs.get("gradient") or {}
    if not free or any(n not in grad or n not in trial.params for n in free):
        return False
    for n in free:
        lo, hi = bounds[n]
        x, g = float(trial.params[n]), float(grad[n])
        at_lo, at_hi = x <= lo + rel * (hi - lo), x >= hi - rel * (hi - lo)
        if not ((at_lo and g > 0) or (at_hi and g < 0)):  # lap falls into the box: refine
            return False
    return True


def refine_top(folder: CampaignFolder, study, top: int) -> list:
    """Re-solve the ``top`` best feasible designs with the numeric design variables free."""
    from .evaluator import LapTimeEvaluator

    spec = folder.spec
    trials = study.get_trials(deepcopy=False)
    done = {t.user_attrs.get("refined_from") for t in trials
            if t.system_attrs.get("chicane:proposal") == "refine"}
    corrupt = corrupt_trials(study.user_attrs)
    feas = sorted((t for t in trials if t.state == TrialState.COMPLETE
                   and all(v <= 0 for v in t.constraints.values())
                   and str(t.number) not in corrupt
                   and t.system_attrs.get("chicane:proposal") != "refine"),
                  key=lambda t: t.value)[:top]
    todo = [t for t in feas if t.number not in done]
    if not todo:
        return []
    ev = LapTimeEvaluator(spec, folder)
    from .spec import ENERGY_AXIS

    # the energy axis stays at the trial's budget (more energy is always faster)
    free = [d.name for d in spec.numeric if d.name != ENERGY_AXIS]
    bounds = {d.name: (d.low, d.high) for d in spec.numeric}
    from .worker import distributions_of

    dists = distributions_of(spec)
    out = []
    for src in todo:
        if _optimal_in_box(src, free, bounds):
            print(f"trial {src.number} (lap {src.value:.3f} s) sits on the bounds its gradient "
                  "pushes against: already optimal in the box, not refined", flush=True)
            continue
        structural, design, budget = ev.split(src.params)
        problem = ev.problem_for(structural)
        warm = None
        art = src.user_attrs.get("artifact")
        if art:
            try:
                warm = folder.load_solve(folder.root / Path(art).with_suffix(""),
                                         json_sha256=src.user_attrs.get("artifact_sha256"))
            except CampaignError as exc:  # corrupt: reported, a cold start then
                print(f"  not warm-starting from trial {src.number}: {exc}", flush=True)
                warm = None
        print(f"refining trial {src.number} (lap {src.value:.3f} s) with {free} free ...",
              flush=True)
        result = problem.refine(design, free=free, bounds=bounds, warm_start=warm,
                                energy_per_lap_mj=budget)
        stem = folder.solve_stem(src.number, tag="refine")
        js = folder.save_solve(stem, result, {"structural": structural, "spacing": spec.spacing,
                                              "refined_from": src.number})
        if not result.success:
            print(f"  refinement of trial {src.number}: {result.status}; not recorded as a "
                  "design", flush=True)
            continue
        params = dict(src.params)
        for n in free:
            lo, hi = bounds[n]
            params[n] = float(min(max(result.design[n], lo), hi))
        if all(abs(params[n] - src.params[n]) <= 1e-9 * (bounds[n][1] - bounds[n][0])
               for n in free):  # the same design: a second trial of it would repeat trial N
            print(f"  refinement of trial {src.number}: the design did not move; not recorded "
                  "again", flush=True)
            continue
        study.add_trial(optuna.trial.create_trial(
            params=params, distributions={k: dists[k] for k in params}, value=result.lap_time_s,
            user_attrs={"refine": True, "refined_from": src.number,
                        "gradient": ev.gradient_of(result),
                        "status": result.status, "iterations": result.iterations,
                        "solve_time_s": round(result.solve_time_s, 3),
                        "artifact": str(js.relative_to(folder.root)),
                        **{k: v for k, v in result.energy.items() if np.isfinite(v)}},
            system_attrs={"chicane:proposal": "refine", "constraints:violation": 0.0}))
        print(f"  refined: lap {result.lap_time_s:.3f} s ({result.lap_time_s - src.value:+.3f} s)"
              f", {result.status}", flush=True)
        out.append(result)
    return out


#: model kinds cross-validated for the report and what-if; the best R2 is used
SURROGATE_CANDIDATES = ("deep-ensemble", "gradient-gp", "gaussian-process")


def lap_outliers(y: np.ndarray) -> np.ndarray:
    """Laps far slower than the rest: above Tukey's far-out fence, Q3 + 3 IQR.

    A campaign's feasible laps cluster within a second or two; one design that only just
    solves (a motor at its limit on every straight) can be many seconds slower and pulls a
    smooth model's fit over the whole box. Such laps stay in the table and in the feasibility
    classifier's data; the regression model is fitted without them and the report names them.
    Only the slow side is fenced: a fast lap is what a campaign looks for.
    """
    y = np.asarray(y, dtype=float)
    if len(y) < 8:
        return np.zeros(len(y), dtype=bool)
    q1, q3 = np.percentile(y, [25, 75])
    return y > q3 + 3.0 * max(q3 - q1, 1e-9)


# The report's surrogates learn from at most REGRESSION_ROWS_MAX feasible solves (a seeded
# random subset beyond it, :func:`surrogates.table.subset_rows`; the GEK conditions on at most
# GEK_MAX values plus gradient components, the sampler's own limit): the exact GPs' fits grow
# as n^3 and the report cross-validates every candidate, so an overnight campaign's thousands
# of solves would take hours (README, "Surrogates"). A random subset of a campaign's solves is
# densest where the sampler searched most, near the best.
REGRESSION_ROWS_MAX = 400


def _candidate(kind: str, box, spec):
    import surrogates as S  # noqa: N812

    if kind == "deep-ensemble":
        return S.DeepEnsemble(box, target=TARGET, seed=spec.seed, **dict(spec.surrogate))
    if kind == "gradient-gp":
        from explore.models import GEK_MAX, GEK_SETTINGS

        return S.GradientGP(box, target=TARGET, seed=spec.seed, max_data=GEK_MAX, starts=5,
                            steps=200, **GEK_SETTINGS)
    return S.GaussianProcessSurrogate(box, target=TARGET, seed=spec.seed)


@one_torch_thread()  # many small fits: see its docstring
def train_surrogates(folder: CampaignFolder, study=None) -> dict | None:
    """Fit the lap-time model and the feasibility classifier on the campaign's results.

    With at least 10 feasible solves every kind of :data:`SURROGATE_CANDIDATES` is
    cross-validated (5 folds, the same folds for all) and the one with the best R2 is saved
    as ``surrogates/lap_time.npz`` for the report and what-if; laps beyond
    :func:`lap_outliers` are left out of the regression, which uses at most
    :data:`REGRESSION_ROWS_MAX` feasible solves (a seeded random subset), and the GEK at most
    ``explore.models.GEK_MAX`` values plus gradient components. The deep ensemble is
    also exported numpy-only (``lap_time.lite.npz``) so that a what-if answered by it needs no
    torch. Files are ``.npz`` + JSON, never pickle. Returns the chosen model's cross-validation
    (with the candidates' scores under ``"candidates"``), or None with too few solves.
    """
    import surrogates as S  # noqa: N812
    from surrogates.table import subset_rows

    study = study or load_study(folder)
    spec = folder.spec
    frame = trials_frame(study, spec)
    data = training_frame(frame, spec)
    feas = data[data["feasible"]]
    box = surrogate_box(spec)
    if len(feas) < 5:
        print(f"surrogates: {len(feas)} feasible solves, too few to train (need 5)")
        return None
    digest = _training_digest(data)
    stored = _trained_on(folder.root / "surrogates", digest, len(feas))
    if stored is not None:
        return stored
    outlier = np.zeros(len(data), dtype=bool)
    outlier[np.flatnonzero(data["feasible"].to_numpy())] = lap_outliers(feas[TARGET].to_numpy())
    regression = data[~outlier]
    feasible_rows = regression[regression["feasible"]]
    n_usable = len(feasible_rows)
    keep = subset_rows(n_usable, REGRESSION_ROWS_MAX, spec.seed)
    if keep is not None:
        regression = feasible_rows.iloc[keep]
    n_reg = int(regression["feasible"].sum())
    outlier_trials = [int(t) for t in data.loc[outlier, "trial"]]
    scores: dict = {}
    if n_reg >= 10:
        for kind in SURROGATE_CANDIDATES:
            try:
                cv = S.cross_validate(_candidate(kind, box, spec), regression,
                                      folds=min(5, n_reg), seed=spec.seed)
            except (S.SurrogateError, RuntimeError, ValueError) as exc:  # a kind that cannot fit
                print(f"surrogate {kind}: not cross-validated ({exc})")
                continue
            scores[kind] = cv.to_dict()
        chosen = max(scores, key=lambda k: scores[k]["r2"]) if scores else "deep-ensemble"
    else:
        chosen = "deep-ensemble"
    ensemble = _candidate("deep-ensemble", box, spec).fit(regression)
    model = ensemble if chosen == "deep-ensemble" else _candidate(chosen, box, spec).fit(
        regression)
    clf = S.FeasibilityClassifier(box, seed=spec.seed).fit(data)
    validation = dict(scores.get(chosen, {}))
    if validation:
        validation["candidates"] = {k: {m: v[m] for m in ("r2", "rmse", "kendall_tau",
                                                          "coverage90", "rmse_best_quarter")
                                        if m in v}
                                    for k, v in scores.items()}
    validation["outlier_trials"] = outlier_trials
    validation["data_digest"] = digest
    if n_usable > n_reg:
        validation["sampled_from"] = n_usable  # the feasible solves the subset was drawn from
    out = folder.root / "surrogates"
    model.save(out / "lap_time.npz", validation=validation)
    clf.save(out / "feasibility.npz")
    ensemble.export_lite(out / "lap_time.lite.npz", classifier=clf, meta=_lite_meta(
        frame, spec, box, chosen, validation,
        validation if chosen == "deep-ensemble" else scores.get("deep-ensemble", {})))
    (out / "cv.json").write_text(json.dumps(validation, indent=2))
    if scores:
        print("surrogates (cross-validated R2): " + ", ".join(
            f"{k} {v['r2']:.3f}" for k, v in scores.items()) + f"; using {chosen}")
    if outlier_trials:
        print(f"surrogates: trials {outlier_trials} left out of the regression (laps beyond "
              "Q3 + 3 IQR)")
    return validation


def _lite_meta(frame, spec, box, chosen: str, validation: dict, ensemble_cv: dict) -> dict:
    """What the numpy-only what-if model carries beside its weights: the best design and
    lap (the refinements included), the model chosen and the cross-validations."""
    from .table import choices_of

    best_row = frame[frame["feasible"]].sort_values(TARGET).iloc[0]
    best = {n: (best_row[n] if not isinstance(best_row[n], np.floating) else float(best_row[n]))
            for n in box.names}
    return {"best_design": best, "best_lap_time_s": float(best_row[TARGET]),
            "best_trial": int(best_row["trial"]), "choices": choices_of(spec),
            "cv": ensemble_cv, "model": chosen, "chosen_cv": validation, "campaign": spec.name,
            **{f"best_{k}": float(best_row[k]) for k in ("energy_per_lap_mj",
                                                          "regenerated_share")
               if k in best_row and np.isfinite(best_row[k])}}


def _training_digest(data) -> str:
    """What the surrogates were fitted on: the training rows, the candidate kinds and the
    package version (a new chicane trains again)."""
    import hashlib
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("chicane")
    except PackageNotFoundError:
        ver = "source"
    text = data.to_csv(index=False) + repr(SURROGATE_CANDIDATES) + ver
    return hashlib.sha256(text.encode()).hexdigest()


def _trained_on(out: Path, digest: str, n_feasible: int) -> dict | None:
    """The stored validation when the surrogates in ``out`` were fitted on ``digest``'s
    data and every file is there (a re-run with nothing new), else None; says which."""
    names = ("lap_time.npz", "feasibility.npz", "lap_time.lite.npz", "cv.json")
    stored = None
    if all((out / n).is_file() for n in names):
        try:
            stored = json.loads((out / "cv.json").read_text())
        except (OSError, json.JSONDecodeError):
            stored = None
    if stored is not None and stored.get("data_digest") == digest:
        print(f"surrogates: up to date ({n_feasible} feasible solves, none new since trained)",
              flush=True)
        return stored
    print(f"surrogates: training on {n_feasible} feasible solves (cross-validating "
          f"{len(SURROGATE_CANDIDATES)} kinds of model) ...", flush=True)
    return None


def campaign_status(root, storage_url: str | None = None) -> str:
    folder = CampaignFolder.open(root)
    study = load_study(folder, storage_url)
    spec = folder.spec
    frame = trials_frame(study, spec)
    s = _summary(study)
    solves = folder.solves_budget(study.user_attrs)
    lines = [f"campaign {spec.name}  ({folder.root})",
             f"  vehicle {spec.vehicle_ref}, track {spec.track_ref}, {spec.scheme} "
             f"{spec.spacing:g} m, sampler {spec.sampler}",
             f"  solves {s['done'] + s['failed']}/{solves or '-'}: {s['feasible']} feasible, "
             f"{s['done'] - s['feasible']} infeasible, {s['failed']} failed, {s['running']} "
             f"running; best lap {s['best']:.3f} s{s['best_note']}; median solve "
             f"{s['median_solve_s']:.1f} s"]
    names = [d.name for d in spec.design] + list(spec.grid)
    cols = ["trial", "outcome", "proposal", TARGET] + names + [
        c for c in ("status", "iterations", "solve_time_s") if c in frame.columns]
    if len(frame):
        lines.append(frame[cols].to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    return "\n".join(lines)


def export_campaign(root, out=None, fmt: str | None = None,
                    storage_url: str | None = None) -> Path:
    folder = CampaignFolder.open(root)
    study = load_study(folder, storage_url)
    frame = trials_frame(study, folder.spec)
    fmt = fmt or (Path(out).suffix.lstrip(".") if out else "csv")
    if fmt not in ("csv", "parquet"):
        raise CampaignError(f"export format {fmt!r}: expected 'csv' or 'parquet'")
    out = Path(out) if out else folder.root / f"trials.{fmt}"
    if fmt == "csv":
        frame.to_csv(out, index=False)
    else:
        frame.to_parquet(out, index=False)
    return out

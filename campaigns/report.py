"""The campaign report: one HTML page with PNG figures beside it, in three steps.

* gather (:func:`campaigns.report_data.gather`): the study, the stored solves, the surrogates
  and cross-validation the campaign trained (the report trains nothing);
* analyse (the ``*_section`` functions of :mod:`campaigns.report_data`, importance from
  :mod:`campaigns.importance`): provenance, the best design against the preset (whose lap
  comes from the campaign's own evaluator), convergence, energy, fidelities, the surrogate's
  accuracy near the optimum, parameter importance by fANOVA, Sobol and local gradients, and a
  summary of what an engineer reads first;
* render: the figures (:mod:`campaigns.figures`) and the page from a jinja2 template
  (``templates/report.html.j2``, autoescaped).

A surrogate the cross-validation calls unusable is named at the top and nothing is drawn
from it (no Sobol indices, no partial dependence).
"""

from __future__ import annotations

import json
from pathlib import Path

from surrogates.base import one_torch_thread

from .report_data import (
    Gathered,
    best_section,
    energy_section,
    fidelity_section,
    gather,
    importance_section,
    provenance_section,
    summary,
    surrogate_section,
    symbol_unit,
    trials_table,
)
from .table import TARGET

__all__ = ["write_report", "analyse", "draw", "render"]


@one_torch_thread()  # the surrogates' queries: see its docstring
def write_report(root, *, baseline=None, storage_url: str | None = None,
                 solve_preset: bool = True) -> Path:
    """Write ``root``/report/index.html (and its figures); the page's path."""
    data = gather(root, baseline=baseline, storage_url=storage_url)
    out = data.folder.root / "report"
    out.mkdir(exist_ok=True)
    view = {"name": data.spec.name, "description": data.spec.description,
            "empty": data.best_row is None}
    if not view["empty"]:
        view.update(analyse(data, solve_preset=solve_preset))
        view["figures"] = draw(data, view, out)
        (out / "importance.json").write_text(json.dumps(view["importance"]["raw"], indent=2))
        if view["fidelities"]:
            (out / "fidelities.json").write_text(json.dumps(view["fidelities"]["raw"],
                                                            indent=2))
    page = out / "index.html"
    page.write_text(render(view))
    return page


def analyse(data: Gathered, *, solve_preset: bool = True) -> dict:
    """Every section's content (see :mod:`campaigns.report_data`)."""
    surrogate = surrogate_section(data)
    model = data.model if surrogate["usable"] else None
    best = best_section(data, solve_preset=solve_preset)
    importance = importance_section(data, model)
    return {"provenance": provenance_section(data), "best": best, "surrogate": surrogate,
            "model": model, "importance": importance, "energy": energy_section(data),
            "fidelities": fidelity_section(data), "trials": trials_table(data),
            "summary": summary(best, surrogate, importance)}


def draw(data: Gathered, view: dict, out: Path) -> dict:
    """The report's PNGs in ``out``; their file names by figure."""
    from fullmodel.track import load_track

    from .figures import convergence_png, pareto_png, partial_dependence_png, solution_pngs

    frame = data.frame
    figs: dict = {"pareto": None, "partial_dependence": None, "solution": []}
    fin = frame[(frame["proposal"] == "refine") & frame["feasible"]]
    star = None if fin.empty else (int(((frame["proposal"] != "refine") & frame["outcome"].isin(
        ["solved", "infeasible", "failed"])).sum()), float(fin[TARGET].min()))
    figs["convergence"] = convergence_png([(data.spec.name, frame)] + data.baselines,
                                          out / "convergence.png", refinement=star).name
    energy, imp, model = view["energy"], view["importance"]["raw"], view["model"]
    if energy and energy["front"] is not None:
        figs["pareto"] = pareto_png(frame, energy["front"], out / "pareto.png").name
    if model is not None and "sobol" in imp:
        top = sorted(imp["sobol"], key=lambda n: -imp["sobol"][n]["ST"])[:3]
        figs["partial_dependence"] = partial_dependence_png(
            model, top, {n: symbol_unit(n)[1] for n in top}, out / "partial_dependence.png").name
    trial = data.best_trial
    art = trial.user_attrs.get("artifact")
    if art:
        result = data.folder.load_solve(data.folder.root / Path(art).with_suffix(""),
                                        json_sha256=trial.user_attrs.get("artifact_sha256"))
        figs["solution"] = [p.name for p in solution_pngs(result, load_track(
            data.spec.track_ref), out)]
    return figs


def render(view: dict) -> str:
    """The page from ``templates/report.html.j2`` (autoescaped)."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(Path(__file__).parent / "templates"),
        autoescape=True, undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    return env.get_template("report.html.j2").render(view)

"""What-if queries answered by a campaign's surrogate, with numpy alone (no torch import).

``whatif(DIR, gear_ratio=8.5)`` starts from the campaign's best design, applies the given
values and returns the predicted lap time, its standard deviation, the probability that the
design solves and is feasible, and the difference to the best design's predicted lap time.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np

from .errors import CampaignError

__all__ = ["whatif"]


def whatif(root, **values) -> dict:
    from surrogates.lite import LiteModel

    path = Path(root) / "surrogates" / "lap_time.lite.npz"
    if not path.is_file():
        raise CampaignError(f"{str(root)!r} has no trained surrogate ({path.name}); run the "
                            "campaign (or `chicane campaign report`) first")
    model = LiteModel(path)
    meta = model.meta
    choices = meta.get("choices", {})
    best = dict(meta["best_design"])
    design = dict(best)
    for name, value in values.items():
        if name not in model.box.names:
            close = difflib.get_close_matches(name, model.box.names, n=3, cutoff=0.5)
            hint = ("best matches are " + ", ".join(map(repr, close))) if close else (
                "the design variables are " + ", ".join(map(repr, model.box.names)))
            raise CampaignError(f"what-if: {name!r} is not a design variable of this campaign; "
                                f"{hint}")
        if name in choices:
            if value not in choices[name]:
                raise CampaignError(f"what-if: {name} = {value!r}; expected one of "
                                    f"{choices[name]}")
            design[name] = float(choices[name].index(value))
            continue
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise CampaignError(f"what-if: {name} = {value!r}; expected a number") from None
        v = model.box.variables[model.box.names.index(name)]
        if not v.low <= x <= v.high:
            raise CampaignError(f"what-if: {name} = {x:g} lies outside the campaign's box "
                                f"[{v.low:g}, {v.high:g}]; the surrogate would extrapolate")
        design[name] = x
    for name, ch in choices.items():  # stored best designs hold the category's name
        if isinstance(best.get(name), str):
            best[name] = float(ch.index(best[name]))
        if isinstance(design.get(name), str):
            design[name] = float(ch.index(design[name]))
    X = np.array([[float(design[n]) for n in model.box.names],
                  [float(best[n]) for n in model.box.names]])
    mean, std, p = model.predict(X)
    shown = {n: (choices[n][int(round(design[n]))] if n in choices else float(design[n]))
             for n in model.box.names}
    return {"design": shown, "lap_time_s": float(mean[0]), "lap_time_std_s": float(std[0]),
            "p_feasible": float(p[0]), "best_lap_time_s": float(meta["best_lap_time_s"]),
            "predicted_best_lap_time_s": float(mean[1]),
            "delta_to_best_s": float(mean[0] - mean[1]),
            "surrogate_cv": meta.get("cv", {})}

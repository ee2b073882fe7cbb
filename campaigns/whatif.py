"""What-if queries answered by a campaign's surrogate (numpy alone when it is the ensemble).

``whatif(DIR, gear_ratio=8.5)`` starts from the campaign's best design, applies the given
values and returns the predicted lap time, its standard deviation, the probability that the
design solves and is feasible, and the difference to the best design's predicted lap time.
In a campaign with the energy budget as a design axis it also answers "how much lap for how
much energy" at that design: the predicted lap at five budgets across the axis and the
surrogate's dT/dE at the design's own budget.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np

from fullmodel.errors import UnknownNameError, VehicleError
from fullmodel.vehicle.design import check_design_value

from .errors import CampaignError

__all__ = ["whatif"]


def _lite_model_path(root) -> Path:
    """The numpy-only what-if model of campaign folder ``root``; a one-line error naming
    what is missing (no campaign at all: nothing to advise; no model: how to train it)."""
    from .folder import IDENTITY

    if not (Path(root) / IDENTITY).is_file():
        raise CampaignError(f"{str(root)!r} is not a campaign folder (no {IDENTITY}); give "
                            "the folder `chicane campaign run` made")
    path = Path(root) / "surrogates" / "lap_time.lite.npz"
    if not path.is_file():
        raise CampaignError(f"{str(root)!r} has no trained surrogate ({path.name}); run the "
                            "campaign (or `chicane campaign report`) first")
    return path


def whatif(root, **values) -> dict:
    from surrogates.lite import LiteModel

    model = LiteModel(_lite_model_path(root))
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
        v = model.box.variables[model.box.names.index(name)]
        try:
            x = check_design_value(name, value, low=v.low, high=v.high, where="what-if:")
        except UnknownNameError:  # a campaign variable the catalogue lacks: plain check
            x = float(value)
        except VehicleError as exc:
            raise CampaignError(f"{exc} of the campaign's box (the surrogate would "
                                "extrapolate)") from None
        design[name] = x
    for name, ch in choices.items():  # stored best designs hold the category's name
        if isinstance(best.get(name), str):
            best[name] = float(ch.index(best[name]))
        if isinstance(design.get(name), str):
            design[name] = float(ch.index(design[name]))
    X = np.array([[float(design[n]) for n in model.box.names],
                  [float(best[n]) for n in model.box.names]])
    mean, std, p = model.predict(X)
    chosen = meta.get("model", "deep-ensemble")
    reg = None
    if chosen != "deep-ensemble":  # cross-validation chose another kind: ask it (needs torch)
        import surrogates as S  # noqa: N812

        reg = S.load(Path(root) / "surrogates" / "lap_time.npz", box=model.box)
        mean, std = reg.predict(X)
    shown = {n: (choices[n][int(round(design[n]))] if n in choices else float(design[n]))
             for n in model.box.names}
    best_solved = float(meta["best_lap_time_s"])
    out = {"design": shown, "lap_time_s": float(mean[0]), "lap_time_std_s": float(std[0]),
           "p_feasible": float(p[0]), "best_lap_time_s": best_solved,
           "best_trial": meta.get("best_trial"),
           "predicted_best_lap_time_s": float(mean[1]),
           # against the best lap actually solved (the number an engineer compares with)
           "delta_to_best_s": float(mean[0]) - best_solved,
           # against the surrogate's own prediction at the best design (cancels its bias there)
           "delta_to_predicted_best_s": float(mean[0] - mean[1]),
           # the best solve's own energy (the surrogate learns the lap, not the energy)
           **{k: meta[k] for k in ("best_energy_per_lap_mj", "best_regenerated_share")
              if k in meta},
           "surrogate": chosen,
           "surrogate_cv": meta.get("chosen_cv", meta.get("cv", {}))}
    from .spec import ENERGY_AXIS

    if ENERGY_AXIS in model.box.names:
        j = model.box.names.index(ENERGY_AXIS)
        axis = model.box.variables[j]
        here = float(design[ENERGY_AXIS])
        step = 0.01 * (axis.high - axis.low)
        budgets = list(np.linspace(axis.low, axis.high, 5)) + [
            max(here - step, axis.low), min(here + step, axis.high)]
        E = np.tile(X[0], (len(budgets), 1))
        E[:, j] = budgets
        laps = reg.predict(E)[0] if reg is not None else model.predict(E)[0]
        out["energy_trade"] = [{"energy_per_lap_mj": float(b), "lap_time_s": float(t)}
                               for b, t in zip(budgets[:5], laps[:5], strict=True)]
        out["dlap_denergy_s_per_mj"] = float((laps[6] - laps[5]) / (budgets[6] - budgets[5]))
    warning = usability_warning(out["surrogate_cv"])
    if warning:
        out["warning"] = warning
    return out


#: cross-validated R2 below which a surrogate's answers are flagged as not usable
MIN_R2 = 0.9


def usability_warning(cv: dict) -> str | None:
    """A one-line warning when the surrogate is not cross-validated or its R2 < ``MIN_R2``."""
    if not cv or "r2" not in cv:
        return ("the surrogate is not cross-validated (fewer than 10 feasible solves): treat "
                "its answers as indicative only")
    if cv.get("r2", 0.0) < MIN_R2:
        return (f"the surrogate's cross-validated R2 is {cv['r2']:.2f} (RMSE {cv['rmse']:.3g} s)"
                f", below {MIN_R2}: its answers are not reliable; solve the design instead "
                "(--solve)")
    return None

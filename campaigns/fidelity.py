"""The cheap fidelities of a campaign's lap (``[sampler] fidelities``) as functions of a design.

* ``"qss"``: the quasi-steady-state lap of :mod:`fullmodel.qss` on the campaign's track and
  vehicle (a point-mass speed profile from the g-g-speed envelope; a fraction of a second);
* ``"coarse"``: the 14-DOF minimum-lap-time solve on a mesh twice as coarse as the campaign's
  (same model, track and tolerances), warm-started from the nearest coarse solve this process
  made before when it lies within ``NEAR`` (root-mean-square distance in the unit box), else
  cold from the QSS guess (also the solve's own retry after a failed warm start): a far
  design's solution can be a worse start than the QSS guess, so the random start design costs
  what it costs cold, and the warm starts pay near the optimum, where designs are close.

Each returns the lap time [s], or NaN where it has none (a QSS lap that does not close, an
unsolved coarse problem); the coarse one returns its gradient in the design variables too
(from the same solve), so the cheap GP is gradient-enhanced. The sampler
(:class:`explore.SurrogateSampler`, ``low_fidelity``) learns the costly lap from it
(:mod:`explore.fidelity`). Categorical design variables are not allowed with a cheap
fidelity (checked by the spec).
"""

from __future__ import annotations

import math

from .spec import CampaignSpec

__all__ = ["cheap_lap"]

NEAR = 0.2  # a coarse solve warm-starts from one this close (RMS distance, unit box)


def cheap_lap(spec: CampaignSpec, fidelity: str):
    """``params -> lap time`` of ``fidelity`` (``"qss"`` or ``"coarse"``) for ``spec``."""
    from fullmodel import apply_design, load_vehicle

    vehicle = apply_design(load_vehicle(spec.vehicle_ref), spec.fixed)
    if fidelity == "qss":
        from fullmodel.qss import qss_lap
        from fullmodel.track import load_track

        track = load_track(spec.track_ref)

        def qss(params: dict) -> float:
            return float(qss_lap(apply_design(vehicle, dict(params)), track).lap_time_s)

        return qss
    if fidelity == "coarse":
        import numpy as np

        from .evaluator import LapTimeEvaluator

        evaluator = LapTimeEvaluator(spec, None, warm_start=False)
        solved: list[tuple[np.ndarray, object]] = []  # (unit design, coarse result)

        def coarse(params: dict):
            problem = evaluator.problem_for({}, spacing=2 * spec.spacing)
            design = {k: float(v) for k, v in params.items()}
            u = evaluator._unit(design)
            # a warm start from a far design can be worse than the cold one from the QSS guess
            dist, warm = min(((float(np.linalg.norm(v - u)), r) for v, r in solved),
                             key=lambda dr: dr[0], default=(math.inf, None))
            warm = warm if dist <= NEAR * math.sqrt(len(u)) else None
            # a warm start that fails is followed by a cold one inside the solve (its ladder)
            result = problem.solve(design, warm_start=warm)
            if not result.success:
                return math.nan
            solved.append((u, result))
            return float(result.lap_time_s), (dict(result.gradient) if result.gradient else None)

        return coarse
    raise ValueError(f"unknown cheap fidelity {fidelity!r}; expected 'qss' or 'coarse'")


def fidelity_summary(study) -> dict | None:
    """How many solves of each fidelity a campaign ran, what they cost, and how well the
    cheap one predicted the full lap (None without a cheap fidelity).

    Read from the trials: each proposal records its cheap evaluations, their time and the cheap
    value at the proposed design (``chicane:fidelity``; several workers each evaluate the
    cheap start design, so the counts are what was run, not what was unique). The prediction
    figures compare the cheap value with the full lap over the solved trials: Kendall tau, and
    R^2 and RMSE after the linear calibration ``full ~ a + b cheap`` (least squares)."""
    from optuna.trial import TrialState
    from scipy.stats import kendalltau

    from explore.records import is_feasible

    name, evals, seconds, screened, pairs = None, 0, 0.0, 0, []
    full_n, full_s = 0, []
    for t in study.get_trials(deepcopy=False):
        if t.system_attrs.get("chicane:proposal") == "refine":
            continue
        if t.state in (TrialState.COMPLETE, TrialState.FAIL):
            full_n += 1
            if "solve_time_s" in t.user_attrs:
                full_s.append(float(t.user_attrs["solve_time_s"]))
        rec = t.system_attrs.get("chicane:fidelity")
        if not isinstance(rec, dict):
            continue
        name = rec.get("name", name)
        evals += int(rec.get("evals", 0))
        seconds += float(rec.get("seconds", 0.0))
        screened += int(rec.get("screened", 0))
        if is_feasible(t) and rec.get("value") is not None and math.isfinite(t.value):
            pairs.append((float(rec["value"]), float(t.value)))
    if name is None:
        return None
    import numpy as np

    out = {"cheap": {"fidelity": name, "evaluations": evals, "seconds": round(seconds, 3),
                     "screened_proposals": screened},
           "full": {"solves": full_n, "seconds": round(float(np.sum(full_s)), 3),
                    "median_solve_s": float(np.median(full_s)) if full_s else None}}
    if full_s:
        out["cheap"]["full_solve_equivalents"] = round(seconds / float(np.median(full_s)), 3)
    if len(pairs) >= 3:
        q, y = np.array(pairs).T
        b, a = np.polyfit(q, y, 1) if np.ptp(q) > 0 else (0.0, float(y.mean()))
        res = y - (a + b * q)
        ss = float(((y - y.mean()) ** 2).sum())
        out["prediction"] = {"n": len(pairs), "a": float(a), "b": float(b),
                             "rmse_s": float(np.sqrt((res**2).mean())),
                             "r2": 1 - float((res**2).sum()) / ss if ss > 0 else None,
                             "kendall_tau": float(kendalltau(q, y).statistic)
                             if np.ptp(q) > 0 and np.ptp(y) > 0 else None}
    return out

"""Parameter importance of a campaign: fANOVA on the solves, Sobol on the surrogate, local
gradients at the best design, and one sentence on whether they agree.

fANOVA (Optuna's evaluator) runs on the feasible sampled trials the surrogate learns from (the
outliers it leaves out excluded here too), with a bootstrap interval; Sobol first-order and
total indices with their confidence (SALib, Saltelli sampling) on that surrogate over the whole
box; local sensitivities from the best solve's envelope-theorem gradients.
"""

from __future__ import annotations

import numpy as np

__all__ = ["feasible_trials", "importances", "importance_agreement"]


def feasible_trials(study):
    """The feasible sampled trials: COMPLETE, no violated constraint, not corrupt, not a
    refinement."""
    from optuna.trial import TrialState

    from .folder import corrupt_trials

    corrupt = corrupt_trials(study.user_attrs)
    return [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE
            and all(v <= 0 for v in t.constraints.values()) and str(t.number) not in corrupt
            and t.system_attrs.get("chicane:proposal") != "refine"]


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


def importances(folder, study, model, best: dict,
                left_out: tuple = ()) -> dict:
    """fANOVA (with a bootstrap interval), Sobol (S1, ST with confidence) and local gradient
    sensitivities; fANOVA on the feasible sampled trials the surrogate learns from (the
    ``left_out`` outliers excluded), Sobol on that surrogate."""
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import sobol as sobol_sample

    spec = folder.spec
    out = {}
    feas = [t for t in feasible_trials(study) if t.number not in set(left_out)]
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

"""``explore.minimize``: the Optuna loop with the three outcomes and an optional refinement."""

from __future__ import annotations

import inspect
import math
import multiprocessing
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import optuna
from optuna.distributions import BaseDistribution, FloatDistribution
from optuna.samplers import BaseSampler, GPSampler, RandomSampler, TPESampler
from optuna.trial import TrialState
from scipy.optimize import minimize as scipy_minimize

from .errors import ExploreError, Infeasible, SolveFailed
from .records import PROPOSAL, is_feasible
from .sampler import SurrogateSampler
from .space import as_distributions, numeric_box

__all__ = ["minimize", "make_sampler", "evaluate_trial", "run_objective", "record_outcome",
           "Outcome", "refine_lbfgsb"]

SAMPLERS = ("surrogate", "gp", "tpe", "random")


def make_sampler(name: str | BaseSampler, distributions: Mapping, seed: int | None,
                 **options) -> BaseSampler:
    """A sampler by name: ``surrogate``, ``gp``, ``tpe`` (Optuna 5 defaults) or ``random``."""
    if isinstance(name, BaseSampler):
        return name
    if name == "surrogate":
        return SurrogateSampler(distributions, seed=seed, **options)
    if name == "gp":
        return GPSampler(seed=seed, **options)
    if name == "tpe":
        return TPESampler(seed=seed, **options)
    if name == "random":
        return RandomSampler(seed=seed, **options)
    raise ExploreError(f"sampler must be one of {SAMPLERS} or an Optuna sampler, got {name!r}")


def _accepts_attempt(fn: Callable) -> bool:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return "attempt" in sig.parameters or any(
        p.kind == p.VAR_KEYWORD for p in sig.parameters.values())


def _split(out, names) -> tuple[float, dict | None]:
    """An objective's return value as (value, gradient dict or None)."""
    if isinstance(out, tuple) and len(out) == 2:
        value, grad = out
        if grad is None:
            return float(value), None
        if isinstance(grad, Mapping):
            unknown = set(grad) - set(names)
            if unknown:
                raise ExploreError(f"objective gradient has unknown names {sorted(unknown)}")
            g = {k: float(v) for k, v in grad.items()}
        else:
            arr = np.asarray(grad, dtype=float).ravel()
            if arr.size != len(names):
                raise ExploreError(f"objective gradient has {arr.size} entries, "
                                   f"expected {len(names)} ({list(names)})")
            g = dict(zip(names, arr.tolist(), strict=True))
        return float(value), g
    return float(out), None


@dataclass
class Outcome:
    """What one evaluation of a trial produced, before it is told to the study.

    ``kind`` is ``"complete"``, ``"infeasible"``, ``"fail"`` or ``"error"`` (an exception that
    is a bug, not an outcome: ``error`` holds it, to be raised after the trial is recorded)."""

    kind: str
    value: float | None = None
    violation: float | None = None
    attrs: dict = field(default_factory=dict)
    error: BaseException | None = None


def run_objective(objective: Callable, params: Mapping, on_attempt=None) -> Outcome:
    """Evaluate ``objective`` on ``params`` with the loop's retry rule, touching no storage.

    A :class:`SolveFailed` is retried once (with ``attempt=1`` when the objective accepts it).
    ``on_attempt(attempt)`` is called before each attempt (a worker reports it to its
    supervisor's watchdog)."""
    params = dict(params)
    with_attempt = _accepts_attempt(objective)
    reason = None
    for attempt in (0, 1):
        if on_attempt is not None:
            on_attempt(attempt)
        try:
            out = objective(params, attempt=attempt) if with_attempt else objective(params)
        except Infeasible as exc:
            return Outcome("infeasible", exc.value, exc.violation,
                           {"infeasible_reason": exc.reason, "attempts": attempt + 1})
        except SolveFailed as exc:
            reason = exc.reason
            continue
        except BaseException as exc:
            return Outcome("error", attrs={"fail_reason": f"{type(exc).__name__}: {exc}"},
                           error=exc)
        value, grad = _split(out, list(params))
        if not math.isfinite(value):
            return Outcome("fail", attrs={
                "fail_reason": f"objective returned a non-finite value {value}"})
        attrs = {"attempts": attempt + 1}
        if grad is not None:
            attrs["gradient"] = grad
        return Outcome("complete", value, 0.0, attrs)
    return Outcome("fail", attrs={"fail_reason": str(reason), "attempts": 2})


def record_outcome(study: optuna.Study, trial: optuna.Trial, outcome: Outcome) -> str:
    """Tell the study ``outcome`` of ``trial``: COMPLETE with a value (and the constraint
    ``violation``: 0 feasible, > 0 infeasible) or FAIL; user attributes first."""
    for key, value in outcome.attrs.items():
        trial.set_user_attr(key, value)
    if outcome.kind in ("complete", "infeasible"):
        trial.set_constraint("violation", outcome.violation)
        study.tell(trial, outcome.value)
    else:
        study.tell(trial, state=TrialState.FAIL)
    return "fail" if outcome.kind == "error" else outcome.kind


def evaluate_trial(study: optuna.Study, trial: optuna.Trial, objective: Callable) -> str:
    """Run ``objective`` on ``trial.params`` and tell the study one of the three outcomes.

    Returns ``"complete"``, ``"infeasible"`` or ``"fail"``. A :class:`SolveFailed` is retried
    once (with ``attempt=1`` when the objective accepts it). Any other exception marks the
    trial FAIL and propagates: it is a bug, not an outcome.
    """
    outcome = run_objective(objective, trial.params)
    kind = record_outcome(study, trial, outcome)
    if outcome.error is not None:
        raise outcome.error
    return kind


def _worker(study: optuna.Study, objective, distributions, n_trials: int, lock) -> None:
    while True:
        with lock:
            used = len(study.get_trials(deepcopy=False, states=(
                TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING, TrialState.PRUNED)))
            if used >= n_trials:
                return
            trial = study.ask(distributions)
        evaluate_trial(study, trial, objective)


def _process_worker(storage, study_name, sampler, objective, distributions, n_trials, lock):
    study = optuna.load_study(study_name=study_name, storage=storage, sampler=sampler)
    _worker(study, objective, distributions, n_trials, lock)


def refine_lbfgsb(objective: Callable, params: Mapping, distributions: Mapping, *,
                  max_evaluations: int = 30) -> tuple[dict, float, dict | None]:
    """Local refinement from ``params`` by SciPy L-BFGS-B in the unit box of the float variables.

    Uses the objective's gradients when it returns them, finite differences otherwise (each
    costs d evaluations). Infeasible or failed points count as +inf for the line search.
    Returns the best feasible (params, value, gradient) seen.
    """
    box = numeric_box({n: d for n, d in distributions.items()
                       if isinstance(d, FloatDistribution)})
    fixed = {k: v for k, v in params.items() if k not in box.names}
    best = {"value": math.inf, "params": dict(params), "grad": None}
    with_attempt = _accepts_attempt(objective)

    def f(u):
        x = dict(zip(box.names, box.from_unit(np.clip(u, 0, 1)).tolist(), strict=True))
        p = {**fixed, **x}
        try:
            out = objective(p, attempt=0) if with_attempt else objective(p)
        except (Infeasible, SolveFailed):
            return math.inf, np.zeros(box.dim)
        value, grad = _split(out, list(p))
        if value < best["value"]:
            best.update(value=value, params=p, grad=grad)
        if grad is None:
            return value, None
        g = np.array([grad[n] for n in box.names]) * box.unit_jacobian(
            np.array([[x[n] for n in box.names]]))[0]
        return value, g

    u0 = box.to_unit(np.array([[params[n] for n in box.names]]))[0]
    v0, g0 = f(u0)
    if g0 is not None:
        scipy_minimize(f, u0, jac=True, method="L-BFGS-B", bounds=[(0, 1)] * box.dim,
                       options={"maxfun": max_evaluations})
    else:
        scipy_minimize(lambda u: f(u)[0], u0, method="L-BFGS-B", bounds=[(0, 1)] * box.dim,
                       options={"maxfun": max_evaluations})
    return best["params"], best["value"], best["grad"]


def minimize(objective: Callable, space: Mapping, n_trials: int, *, seed: int | None = None,
             sampler: str | BaseSampler = "surrogate", storage=None,
             study_name: str | None = None, n_workers: int = 1,
             refine: bool | str | Callable | None = None, refine_top: int = 3,
             sampler_options: Mapping | None = None) -> optuna.Study:
    """Minimise ``objective`` over ``space`` with an Optuna study; returns the study.

    ``objective(values: dict)`` returns a value, or ``(value, gradient)`` with the gradient as
    a dict of name to derivative (or a sequence in the space's order), or raises
    :class:`Infeasible` / :class:`SolveFailed`. ``space`` maps names to ``(low, high)``,
    ``(low, high, "log")`` or Optuna distributions. ``n_workers > 1`` runs worker threads on
    the same study (in-memory or ``storage``); with a storage URL, worker processes. ``refine``:
    ``True``/``"lbfgsb"`` refines the ``refine_top`` best feasible designs with SciPy L-BFGS-B
    (:func:`refine_lbfgsb`); a callable ``refine(params) -> (params, value[, gradient])``
    plugs in another method (the lap-time problem's ``refine``). Refined designs are added as
    trials with ``chicane:proposal = "refine"`` and ``refined_from`` = the source trial.
    """
    if not isinstance(n_trials, int) or n_trials < 1:
        raise ExploreError(f"n_trials must be a positive integer, but got {n_trials!r}")
    if not isinstance(n_workers, int) or n_workers < 1:
        raise ExploreError(f"n_workers must be a positive integer, but got {n_workers!r}")
    distributions: dict[str, BaseDistribution] = as_distributions(space)
    smp = make_sampler(sampler, distributions, seed, **(sampler_options or {}))
    study = optuna.create_study(storage=storage, sampler=smp, study_name=study_name,
                                direction="minimize", load_if_exists=True)
    lock = threading.Lock()
    if n_workers == 1:
        _worker(study, objective, distributions, n_trials, lock)
    elif isinstance(storage, str):
        ctx = multiprocessing.get_context("fork")
        # one lock shared by every process: count-then-ask is atomic, so the processes never
        # run more than n_trials between them (a lock per process let each count the same
        # total and ask, K - 1 trials too many)
        plock = ctx.Lock()
        procs = [ctx.Process(target=_process_worker, args=(
            storage, study.study_name, smp, objective, distributions, n_trials, plock))
            for _ in range(n_workers)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
    else:
        threads = [threading.Thread(target=_worker, args=(
            study, objective, distributions, n_trials, lock)) for _ in range(n_workers)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    if refine:
        _refine(study, objective, distributions, refine, refine_top)
    return study


def _refine(study, objective, distributions, refine, top: int) -> None:
    feasible = sorted((t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                       if is_feasible(t)), key=lambda t: t.value)[:top]
    for src in feasible:
        if callable(refine) and not isinstance(refine, str):
            out = refine(dict(src.params))
            params, value = out[0], out[1]
            grad = out[2] if len(out) > 2 else None
        elif refine in (True, "lbfgsb"):
            params, value, grad = refine_lbfgsb(objective, src.params, distributions)
        else:
            raise ExploreError(f"refine must be True, 'lbfgsb' or a callable, got {refine!r}")
        if not math.isfinite(value):
            continue
        attrs = {"refined_from": src.number}
        if grad is not None:
            attrs["gradient"] = grad
        study.add_trial(optuna.trial.create_trial(
            params=params, distributions={k: distributions[k] for k in params},
            value=value, user_attrs=attrs,
            system_attrs={PROPOSAL: "refine", "constraints:violation": 0.0}))

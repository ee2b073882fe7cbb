"""What a proposal records with its trial, and how a finished trial reads: one place.

Owns the system-attribute keys a proposal writes (how it was made, the predicted value, the
model, the claimed design and the events of a claim) and :func:`record`, the one write. Optuna
has no public API for a sampler to write a trial's system attributes (``Trial.set_system_attr``
was removed in Optuna 4, and a sampler holds a ``FrozenTrial``); its own samplers write through
the study's storage, and so does :func:`record`, the only place in :mod:`explore` that does.
Reads go through ``study.get_trials``.
"""

from __future__ import annotations

from optuna.trial import FrozenTrial, TrialState

PROPOSAL = "chicane:proposal"  # random, sobol, surrogate(-explore), gp, gp-fallback, ...
PREDICTED = "chicane:predicted"  # the model's prediction of the proposed design's value
MODEL = "chicane:model"  # the regressor's kind
DESIGN = "chicane:design"  # the design a proposal claimed, before Optuna writes the params
REPEAT_MOVED = "chicane:repeat_moved"  # a repeated design was moved off by this scale
CLAIM_RACE = "chicane:claim_race"  # the repeat was another worker's claim, not yet stored
GP_REPEAT = "chicane:gp_repeat"  # Optuna's GP-EI repeated a design; the sampler's own took over
GP_ROWS = "chicane:gp_rows"  # finished trials Optuna's GP was fitted on: [kept, finished]
FIDELITY = "chicane:fidelity"  # the cheap evaluations a multi-fidelity proposal made

FINISHED = (TrialState.COMPLETE, TrialState.FAIL)
SEEN = (TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING)


def record(study, trial: FrozenTrial, key: str, value) -> None:
    """Store ``value`` under ``key`` with ``trial`` (a system attribute)."""
    study._storage.set_trial_system_attr(trial._trial_id, key, value)


def constraints_of(trial: FrozenTrial) -> list[float]:
    """Constraint values of a trial for Optuna's constrained samplers (feasible when <= 0)."""
    c = trial.constraints
    return [float(c["violation"])] if "violation" in c else [0.0]


def is_feasible(trial: FrozenTrial) -> bool:
    return trial.state == TrialState.COMPLETE and all(v <= 0 for v in trial.constraints.values())

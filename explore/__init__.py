"""chicane.explore: the Optuna loop over design variables, screened by surrogates.

:class:`SurrogateSampler` is an Optuna sampler (so storages, heartbeats and the dashboard work
unchanged); :func:`minimize` runs a study with the three outcomes (COMPLETE, COMPLETE but
infeasible through ``trial.set_constraint``, FAIL with a reason after one retry) and an optional
gradient-based refinement of the best designs.
"""

from .errors import ExploreError, Infeasible, SolveFailed
from .minimize import (
    Outcome,
    evaluate_trial,
    make_sampler,
    minimize,
    record_outcome,
    refine_lbfgsb,
    run_objective,
)
from .records import constraints_of, is_feasible
from .sampler import SurrogateSampler
from .space import as_distributions, numeric_box

__all__ = [
    "ExploreError",
    "Outcome",
    "Infeasible",
    "SolveFailed",
    "SurrogateSampler",
    "as_distributions",
    "constraints_of",
    "evaluate_trial",
    "is_feasible",
    "make_sampler",
    "minimize",
    "numeric_box",
    "record_outcome",
    "refine_lbfgsb",
    "run_objective",
]

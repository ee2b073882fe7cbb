"""Outcomes an objective reports besides a value: an infeasible design, a failed solve."""

from __future__ import annotations

from fullmodel.errors import ChicaneError

__all__ = ["ExploreError", "Infeasible", "SolveFailed"]


class ExploreError(ChicaneError, ValueError):
    """Bad input to the exploration loop (space, budget, sampler name...)."""


class Infeasible(Exception):  # noqa: N818 - an outcome, not an error of the program
    """The design was evaluated but violates a constraint.

    ``value`` is the objective at the (violating) point the evaluator reached, e.g. the lap time
    of the solver's final iterate, never a penalty; ``violation`` > 0 measures by how much. The
    trial is recorded COMPLETE with ``trial.set_constraint("violation", violation)``.
    """

    def __init__(self, reason: str, *, value: float, violation: float = 1.0):
        super().__init__(reason)
        if not violation > 0:
            raise ValueError(f"Infeasible: violation must be > 0, but got {violation}")
        self.reason, self.value, self.violation = reason, float(value), float(violation)


class SolveFailed(Exception):  # noqa: N818 - an outcome, not an error of the program
    """The evaluator failed to produce an answer (solver divergence, time limit...).

    The loop retries once with ``attempt=1`` (objectives that accept an ``attempt`` keyword
    should then use another initial guess); a second failure records the trial as FAIL with
    the reason in its ``fail_reason`` user attribute.
    """

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason

"""The watch on one IPOPT run of a lap-time solve: stop it early when it shows a stall.

Owns: :class:`AttemptWatch`, the iteration callback every lap-time solver carries, and the
rules that end a run before IPOPT's own limits: the solve's deadline (one wall-clock budget for
all the attempts of a call, so a retry gets what the first attempt left), an iteration cap a
few times the problem's typical cold count (:func:`stall_cap`), and an objective that has
stopped moving while the run goes on (:data:`STALL_WINDOW` iterations unchanged to
:data:`STALL_RTOL`). A stopped run ends with IPOPT's ``User_Requested_Stop``; the watch says
why in :attr:`AttemptWatch.reason`, which the attempt record carries. Touches nothing else:
the start ladder that decides what runs next is :mod:`fullmodel.ocp.ladder`'s.

Why these rules: a cold solve of this problem class takes 30-50 iterations; the designs that
failed in campaigns ran to IPOPT's 1,500 (370 s) with the lap converged to every printed digit
after 44 and the dual infeasibility cycling at 6.5e-5 (the objective within 4.4e-10 of itself
over every 40 iterations), and the retry then ran the same start again. A run that is still
converging moves its objective by more than 1e-8 over 40 iterations, or ends.
"""

from __future__ import annotations

import math
import time
from collections import deque

import casadi as ca
import numpy as np

__all__ = ["AttemptWatch", "stall_cap", "STALL_FACTOR", "STALL_FLOOR", "STALL_WINDOW",
           "STALL_RTOL"]

_F_INDEX = ca.nlpsol_out().index("f")
STALL_FACTOR = 4  # a cold run past 4x the problem's median cold iterations has met a stall
STALL_FLOOR = 100  # ... but never capped below 100 (cold solves take 30-50)
STALL_WINDOW = 40  # iterations over which an unchanged objective is a stall
STALL_RTOL = 1e-8  # the stalled runs measured cycled within 4.4e-10 of their lap


def stall_cap(cold_iterations, max_iter: int) -> int:
    """The iteration cap of a cold run: ``STALL_FACTOR`` x the median of the problem's
    successful cold runs (at least ``STALL_FLOOR``), ``max_iter`` before the first one."""
    if not cold_iterations:
        return int(max_iter)
    return int(min(max_iter, max(STALL_FLOOR, STALL_FACTOR * float(np.median(cold_iterations)))))


class AttemptWatch(ca.Callback):
    """IPOPT's iteration callback (``iteration_callback``): returns 1 (stop) when the run is
    past its deadline or its cap, or its objective has stalled. :meth:`arm` sets the rules
    of the next run; :attr:`reason` is None for a run the watch let finish."""

    def __init__(self, nx: int, ng: int, np_: int):
        ca.Callback.__init__(self)
        self._sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_}
        self.arm(math.inf, 10**9)
        self.construct("attempt_watch", {})

    def arm(self, deadline: float, cap: int) -> None:
        """Rules of the next run: stop at ``time.perf_counter() >= deadline`` or after
        ``cap`` iterations."""
        self.deadline, self.cap = float(deadline), int(cap)
        self.iterations = 0
        self.reason: str | None = None
        self._objective: deque[float] = deque(maxlen=STALL_WINDOW + 1)

    # casadi.Callback interface: the inputs are nlpsol's outputs
    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):  # noqa: ARG002
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        n = self._sizes.get(name, 0)
        return ca.Sparsity.dense(n) if n else ca.Sparsity(0, 0)

    def eval(self, arg):
        f = float(np.asarray(arg[_F_INDEX]).reshape(-1)[0])
        self.iterations += 1
        self._objective.append(f)
        if time.perf_counter() >= self.deadline:
            self.reason = "deadline: the solve's time limit is spent"
        elif self.iterations - 1 > self.cap:  # the first call is IPOPT's iteration 0
            self.reason = f"stall: past {self.cap} iterations"
        elif len(self._objective) > STALL_WINDOW:
            spread = max(self._objective) - min(self._objective)
            if math.isfinite(f) and spread <= STALL_RTOL * max(1.0, abs(f)):
                self.reason = (
                    f"stall: objective unchanged to {STALL_RTOL:g} over {STALL_WINDOW} iterations"
                )
        return [1 if self.reason else 0]

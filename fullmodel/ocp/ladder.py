"""Where a solve starts and what it tries next: the warm-start policy and the start ladder.

Owns: the choice of the first start (a near neighbour's primal-dual solution on the same
mesh, a near design's trajectory on another mesh, or the QSS guess), the iteration caps of
warm and cold runs, the ladder of IPOPT runs after a failure (warm -> QSS -> the neighbour's
trajectory at any distance -> the monotone barrier), one deadline for all of them, and the
record of every run (:class:`Attempt`). Touches the solvers (:mod:`fullmodel.ocp.solver`) and
the guesses (:mod:`fullmodel.ocp.guess`); knows nothing of the result's post-processing.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from fullmodel.watch import stall_cap

# a neighbour within WARM_NEAR of a range restarts the barrier at warm_mu_init, farther ones
# within the problem's warm-start radius at 1e-4 (StartLadder.learn); the radius starts at
# WARM_RADIUS and stays within [WARM_NEAR, WARM_FAR]; a trajectory from another mesh is used
# up to WARM_FAR
WARM_NEAR = 0.05
WARM_RADIUS = 0.05
WARM_FAR = 0.25


@dataclass
class Start:
    """The first run of a solve: ``kind`` "warm", "neighbour" or "qss", its solver and NLP
    functions, start point ``x0``, multipliers ``duals`` (warm only) and the neighbour's
    ``distance`` (largest design change as a share of its catalogue range)."""

    kind: str
    solver: object
    functions: object
    x0: np.ndarray
    duals: dict
    distance: float
    cap: int = 0  # a warm start's iteration cap


class StartLadder:
    """The starts of one problem's solves; ``cold_iterations`` collects the iteration counts
    of its successful cold runs (the caps follow them)."""

    def __init__(self, solvers, guesses, options):
        self.solvers, self.guesses, self.options = solvers, guesses, options
        self.ocp = guesses.ocp
        self.cold_iterations: list[int] = []
        self.warm_radius = WARM_RADIUS

    def learn(self, distance: float, success: bool, iterations: int, cap: int) -> None:
        """The warm-start radius as a trust region, from the problem's own warm starts: it
        starts at ``WARM_RADIUS`` (``WARM_NEAR``, where the barrier restarts at 1e-8 and a
        warm start takes 4-5 iterations), a quick success (at most half its cap) near its edge
        (beyond 0.7 of it) widens it 1.5-fold, an abandoned one shrinks it below its distance
        (x 0.7), within [``WARM_NEAR``, ``WARM_FAR``].

        Why: in live set-up campaigns (anti-roll bars, mass centre, rear power; the surrogate
        sampler) the primal-dual warm starts from neighbours beyond 0.05 of a range ran into
        their cap (half a cold solve) and were followed by a cold solve anyway: on Catalunya
        13 of 13 (at 0.055-0.19), on Norisring 9 of 12, a quarter of all solver time; a cold
        start from the neighbour's trajectory took as many iterations as the QSS guess
        (28/28, 43/30, 36/37). How far a warm start carries depends on the problem (which
        variables, which circuit: a 2% gear-ratio change takes 4 iterations), so each
        problem widens its own radius where its warm starts succeed."""
        if not success:
            self.warm_radius = max(WARM_NEAR, 0.7 * min(self.warm_radius, distance))
        elif distance >= 0.7 * self.warm_radius and iterations <= cap // 2:
            self.warm_radius = min(WARM_FAR, 1.5 * self.warm_radius)

    def warm_cap(self) -> int:
        """Iteration cap of a warm start: half the median iteration count of this problem's
        successful cold solves (rounded to 5, at least 10), ``warm_max_iter`` before the first
        one. A warm start is only worth running while it can beat a cold one; one that is
        still going at half a cold solve has met a change of regime (Norisring, 3 powertrain
        variables: warm starts that converged took 3-34 iterations, the two that ran into a
        40-iteration cap changed the lap by 0.2 s and 7 s for a 2-10% design change; cold
        solves took 29-44)."""
        if not self.cold_iterations:
            return self.options.warm_max_iter
        half = 0.5 * float(np.median(self.cold_iterations))
        return int(min(self.options.warm_max_iter, max(10, 5 * round(half / 5))))

    def cold_start(self, layout, p, free, neighbour, budget=None) -> np.ndarray:
        """A start without multipliers: the neighbour's trajectory interpolated onto this
        mesh, else the QSS guess."""
        if neighbour is not None:
            w0 = self.guesses.from_result(neighbour, layout, p, budget)
        else:
            w0, _ = self.guesses.qss(layout, p, budget)
        design = self.ocp.design_variables
        return np.concatenate([w0, [p[design.index(f)] for f in free]])

    def _distance(self, p, warm_start, budget):
        """(distance, whether the budget moved) of the neighbour: a budget change counts as
        a design change of its share of the budget."""
        distance = self.ocp.distance(p, warm_start.design) if warm_start is not None else 0.0
        moved_budget = False
        if budget is not None and warm_start is not None:
            old_budget = (warm_start.energy or {}).get("budget_mj", budget)
            distance = max(distance, abs(budget - old_budget) / budget)
            moved_budget = abs(budget - old_budget) > 1e-9 * budget
        return distance, moved_budget

    def start(self, free, p, lbx, warm_start, budget) -> Start:
        """Where the first IPOPT run starts (:class:`Start`)."""
        solver, fns = self.solvers.get(free)
        layout, track = fns.layout, self.ocp.track.name
        raw = getattr(warm_start, "raw", None) or {}
        same_mesh = (
            warm_start is not None
            and warm_start.free == free
            and len(raw.get("x", ())) == len(lbx)
            and warm_start.n_nodes == layout.n_nodes
            and warm_start.track == track
        )
        distance, moved_budget = self._distance(p, warm_start, budget)
        if same_mesh and distance <= self.warm_radius:
            # same mesh and variables, a near neighbour: reuse the primal and dual solution;
            # the barrier restarts at warm_mu_init for a small change (<= 5% of a range: 4-5
            # iterations on Catalunya and Norisring for 2%), at 1e-4 for a larger one (from
            # 1e-8 such starts ran into the iteration cap on Norisring)
            mu0 = self.options.warm_mu_init if distance <= WARM_NEAR else 1e-4
            cap = self.warm_cap()
            if moved_budget:
                # a new budget moves the lift-and-coast points all round the lap (an
                # active-set change at many nodes): from 1e-8 and 1e-6 a 2% change ran past
                # 15-20 iterations, from 1e-4 it took 22 where a cold solve takes 33-42
                # (Norisring): restart at 1e-4 and let it run as long as a cold solve
                mu0 = 1e-4
                cap = max(cap, int(np.median(self.cold_iterations or [cap])))
            solver, fns = self.solvers.get(free, warm=mu0, cap=cap)
            w0 = raw["x"].copy()
            design = self.ocp.design_variables
            w0[len(w0) - len(free) :] = [p[design.index(f)] for f in free]
            duals = dict(lam_x0=raw["lam_x"], lam_g0=raw["lam_g"])
            return Start("warm", solver, fns, w0, duals, distance, cap)
        if (not same_mesh and warm_start is not None and distance <= WARM_FAR
                and warm_start.track == track):
            # a near design on another mesh (or with other freed variables): its trajectory
            w0 = self.cold_start(layout, p, free, warm_start, budget)
            return Start("neighbour", solver, fns, w0, {}, distance)
        # a far neighbour's trajectory is a worse start than the QSS guess (Norisring, 3
        # powertrain variables, far Sobol designs: 24-65 iterations from the neighbour,
        # 29-44 from the QSS guess); a same-mesh neighbour beyond the warm-start radius too
        w0 = self.cold_start(layout, p, free, None, budget)
        return Start("qss", solver, fns, w0, {}, distance)

    def _attempt(self, run, mu_strategy, x0, duals, kind, distance, bounds, *, last, deadline,
                 attempts):
        """One IPOPT run, recorded in ``attempts``. A cold run with a rung after it is capped
        at a few times the problem's typical count (:mod:`fullmodel.watch`); the last one may
        use IPOPT's max_iter; a warm one has its own cap (:meth:`warm_cap`); all stop at the
        call's deadline."""
        p, lbx, ubx, lbg, ubg = bounds
        ta = time.perf_counter()
        max_iter = self.options.max_iter
        cap = max_iter if duals or last else stall_cap(self.cold_iterations, max_iter)
        run.watch.arm(deadline, cap)
        out = run(x0=np.clip(x0, lbx, ubx), p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **duals)
        st = run.stats()
        attempts.append(
            dict(
                mu_strategy=mu_strategy,
                warm=bool(duals),
                start=kind,
                distance=round(distance, 4),
                status=st.get("return_status", "unknown"),
                iterations=int(st.get("iter_count", -1)),
                seconds=round(time.perf_counter() - ta, 3),
                stopped=run.watch.reason,
            )
        )
        if not duals and st.get("success", False):
            self.cold_iterations.append(int(st.get("iter_count", 0)))

        return out, st

    def rungs(self, start: Start, warm_start) -> list[str]:
        """The runs after the first, each tried while the runs before failed and the call has
        time left: a failed warm start -> cold from the QSS guess; a failed cold one -> the
        neighbour's trajectory at any distance (another operating point, not the same start
        again); with the adaptive barrier -> the monotone one (OCP_NOTES: the adaptive update
        is faster but not always robust)."""
        near = warm_start is not None and warm_start.track == self.ocp.track.name
        out = ["qss"] if start.duals else []
        if near and start.kind != "neighbour":
            out.append("neighbour")
        if self.options.mu_strategy == "adaptive":
            out.append("monotone")
        return out

    def run(self, free, p, lbx, ubx, start: Start, warm_start, budget, *, deadline,
            fallback=False):
        """The IPOPT runs of one solve until one succeeds or ``deadline`` passes: the first
        from ``start``, then the :meth:`rungs`; returns ``(sol, stats, solver, functions,
        attempts)`` of the last run."""
        attempts: list[dict] = []
        mu = self.options.mu_strategy
        rungs = self.rungs(start, warm_start)
        final = None if fallback else (rungs[-1] if rungs else start.kind)
        solver, fns = start.solver, start.functions
        bounds = (p, lbx, ubx, fns.lbg, fns.ubg)
        common = dict(deadline=deadline, attempts=attempts)
        sol, stats = self._attempt(solver, mu, start.x0, start.duals, start.kind,
                                   start.distance, bounds, last=not rungs and not fallback,
                                   **common)
        first = attempts[0]
        if start.duals and not str(first["stopped"] or "").startswith("deadline"):
            # (a run the call's deadline stopped says nothing about the start)
            self.learn(start.distance, bool(stats.get("success", False)), first["iterations"],
                       start.cap)
        for kind in rungs:
            if stats.get("success", False) or time.perf_counter() >= deadline:
                break
            if kind == "monotone":
                retry, fns = self.solvers.get(free, mu_strategy="monotone")
                again = warm_start if start.kind == "neighbour" else None
                x0 = self.cold_start(fns.layout, p, free, again, budget)
                name = "neighbour" if again is not None else "qss"
                sol, stats = self._attempt(retry, "monotone", x0, {}, name, start.distance,
                                           bounds, last=kind == final, **common)
                continue
            solver, fns = self.solvers.get(free)
            x0 = self.cold_start(fns.layout, p, free,
                                 warm_start if kind == "neighbour" else None, budget)
            sol, stats = self._attempt(solver, mu, x0, {}, kind, start.distance, bounds,
                                       last=kind == final, **common)
        return sol, stats, solver, fns, attempts

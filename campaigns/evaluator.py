"""The 14-DOF lap-time evaluator of a campaign worker: build once, warm-start, persist.

A worker builds one :class:`fullmodel.LapTimeProblem` per structural choice (mounting) with the
campaign's numeric design variables as NLP parameters, then solves many designs with it. Each
solve starts from the stored solution nearest in the (unit) design box, primal and dual (same
mesh, so IPOPT restarts close to the answer; a run that stalls moves down the solve's start
ladder); the retry after a failure starts from a solve on a mesh twice as coarse, and one
clock (the spec's ``time_limit_s``) bounds the trial's attempts together. Outcomes map to the
loop's three: a solved lap, an infeasible design (IPOPT proved local infeasibility:
``Infeasible`` with the last iterate's lap time and constraint violation), or a failed solve
(``SolveFailed`` with IPOPT's status). Every solve is written to the campaign folder before it
is reported.

Energy-limited campaigns (``[evaluator] energy_per_lap_mj`` or the budget as a design axis,
``[design] energy_budget_mj``) build energy-limited problems; the axis is the solve's bound,
not an NLP parameter, and its gradient is the solve's dT/dE. Every solve's energy goes to the
trial's user attributes (``energy_per_lap_mj``, ``regenerated_share``, ...).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from explore import Infeasible, SolveFailed

from .folder import CampaignFolder
from .spec import ENERGY_AXIS, CampaignSpec

__all__ = ["LapTimeEvaluator", "INFEASIBLE_STATUSES"]

INFEASIBLE_STATUSES = ("Infeasible_Problem_Detected",)
log = logging.getLogger("chicane.evaluator")


class LapTimeEvaluator:
    #: a retry is not started with less than this share of the trial's time limit left
    RETRY_MIN_SHARE = 0.1

    def __init__(self, spec: CampaignSpec, folder: CampaignFolder | None = None, *,
                 warm_start: bool = True, reuse_problem: bool = True):
        from fullmodel import apply_design, load_vehicle

        self.spec = spec
        self.folder = folder
        self.warm_start = warm_start and spec.warm_start
        self.reuse_problem = reuse_problem
        self.base_vehicle = apply_design(load_vehicle(spec.vehicle_ref), spec.fixed)
        self.numeric = [d.name for d in spec.numeric] + [
            k for k, v in spec.grid.items() if not isinstance(v[0], str)]
        self.categorical = [d.name for d in spec.design if d.categorical] + [
            k for k, v in spec.grid.items() if isinstance(v[0], str)]
        self.ranges = {d.name: (d.low, d.high, d.scale) for d in spec.numeric}
        for k, v in spec.grid.items():
            if not isinstance(v[0], str):
                lo, hi = float(min(v)), float(max(v))
                self.ranges[k] = (lo, hi if hi > lo else lo + 1.0, "linear")
        self._problems: dict[tuple, object] = {}
        self.build_times: list[float] = []
        self.stats = {"warm": 0, "cold": 0, "corrupt": 0}
        self._bad: set[str] = set()  # stems found corrupted: never a warm start again
        self._trial: tuple = (None, 0.0, [])  # the trial being solved: key, start, IPOPT runs

    # -- problems ------------------------------------------------------------------------------
    def problem_for(self, structural: dict, spacing: float | None = None):
        from fullmodel import LapTimeProblem, apply_design
        from fullmodel.model import ModelOptions

        key = (tuple(sorted(structural.items())), spacing or self.spec.spacing)
        if self.reuse_problem and key in self._problems:
            return self._problems[key]
        t0 = time.perf_counter()
        vehicle = apply_design(self.base_vehicle, structural) if structural else self.base_vehicle
        axis = self.spec.energy_axis
        budget = self.spec.energy_per_lap_mj or (axis.high if axis is not None else None)
        problem = LapTimeProblem(
            vehicle, self.spec.track_ref,
            design_variables=[n for n in self.numeric if n != ENERGY_AXIS],
            energy_per_lap_mj=budget,
            spacing=spacing or self.spec.spacing, scheme=self.spec.scheme, tol=self.spec.tol,
            max_iter=self.spec.max_iter, max_wall_time=self.spec.time_limit_s,
            model_options=ModelOptions(reaction_torque=self.spec.reaction_torque,
                                       brakes=self.spec.brakes),
            control_rate_weight=self.spec.control_rate_weight)
        self.build_times.append(time.perf_counter() - t0)
        if self.reuse_problem:
            self._problems[key] = problem
        return problem

    def _unit(self, design: dict) -> np.ndarray:
        out = []
        for n in self.numeric:
            lo, hi, scale = self.ranges[n]
            x = float(design[n])
            out.append(np.log(x / lo) / np.log(hi / lo) if scale == "log" else (x - lo) / (hi - lo))
        return np.array(out)

    def nearest(self, design: dict, structural: dict):
        """The stored successful solve nearest to ``design`` (same structure and mesh)."""
        if self.folder is None:
            return None
        from .folder import CorruptArtifact

        u = self._unit(design)
        ranked = []
        for meta in self.folder.solve_index():
            if not meta.get("success") or meta.get("free") or meta["stem"] in self._bad:
                continue
            if meta.get("structural", {}) != structural or abs(
                    meta.get("spacing", -1) - self.spec.spacing) > 1e-12:
                continue
            stored = dict(meta["design"])
            if ENERGY_AXIS in self.numeric:  # the stored solve's budget is its axis value
                stored[ENERGY_AXIS] = meta.get("energy", {}).get("budget_mj")
            try:
                ranked.append((float(np.linalg.norm(self._unit(stored) - u)), meta["stem"]))
            except (KeyError, TypeError):
                continue
        for _, stem in sorted(ranked)[:5]:
            try:
                return self.folder.load_solve(stem)
            except CorruptArtifact as exc:  # reported, never read as data; try the next one
                self._bad.add(stem)
                self.stats["corrupt"] += 1
                log.warning("not used as a warm start: %s", exc)
        return None

    def split(self, params: dict) -> tuple[dict, dict, float | None]:
        """(structural choices, numeric design, energy budget) of a trial's ``params``: the
        budget is the energy axis's value, else the spec's fixed budget (None: no bound)."""
        structural = {k: params[k] for k in self.categorical if k in params}
        design = {k: float(params[k]) for k in self.numeric if k in params}
        return structural, design, design.pop(ENERGY_AXIS, self.spec.energy_per_lap_mj)

    def gradient_of(self, result) -> dict:
        """The solve's gradient with dT/dE as the energy axis's component (when it has one)."""
        gradient = dict(result.gradient)
        if ENERGY_AXIS in self.numeric:
            gradient[ENERGY_AXIS] = result.energy["dlap_denergy_s_per_mj"]
        return gradient

    # -- evaluation ----------------------------------------------------------------------------
    def solve(self, params: dict, *, attempt: int = 0, stem=None, trial=None,
              attrs: dict | None = None, timing: dict | None = None):
        """Solve one design; returns ``(lap_time, gradient)`` or raises an outcome.

        ``attempt`` 0 starts from the nearest stored solve (primal-dual when near, else its
        trajectory after the QSS guess: :meth:`fullmodel.LapTimeProblem.solve`'s ladder);
        ``attempt`` 1, the loop's retry after a failure, starts from a solve on a mesh twice
        as coarse (a start neither the warm nor the cold rung of attempt 0 had). The spec's
        ``time_limit_s`` bounds the trial: both attempts and all their IPOPT runs together;
        a retry with less than ``RETRY_MIN_SHARE`` of it left is not started.

        Solver statistics, every IPOPT run of both attempts (``ipopt_attempts``, each with
        its ``layer``: the loop's attempt) and the artifact's name and checksum go to
        ``trial``'s user attributes, or into ``attrs`` (the campaign worker writes them with the
        outcome, in one retried step); the stored solve carries the runs too. ``timing``: the
        seconds spent storing the solve are added to its ``save_s``."""
        structural, design, budget = self.split(params)
        problem = self.problem_for(structural)
        key = stem if stem is not None else id(params)
        if attempt == 0 or self._trial[0] != key:
            self._trial = (key, time.monotonic(), [])
        _, started, history = self._trial
        left = self.spec.time_limit_s - (time.monotonic() - started)
        if attempt > 0 and left < self.RETRY_MIN_SHARE * self.spec.time_limit_s:
            raise SolveFailed(
                f"no retry: {left:.0f} s of the trial's {self.spec.time_limit_s:g} s limit left "
                f"after attempt {attempt - 1} ({self._last_status(history)})")
        warm = None
        if attempt == 0 and self.warm_start:
            here = dict(design, **({ENERGY_AXIS: budget} if ENERGY_AXIS in self.numeric else {}))
            warm = self.nearest(here, structural)
        if (attempt == 0 and warm is None and self.spec.coarse_to_fine) or attempt > 0:
            coarse = self.problem_for(structural, spacing=2 * self.spec.spacing)
            first = coarse.solve(design, energy_per_lap_mj=budget, time_limit_s=left / 2)
            history.extend(dict(a, layer=attempt, mesh="coarse") for a in first.attempts)
            warm = first if first.success else None
            left = self.spec.time_limit_s - (time.monotonic() - started)
        self.stats["warm" if warm is not None else "cold"] += 1
        # attempt 0 has the loop's retry behind it: its last run gives up at the stall cap
        result = problem.solve(design, warm_start=warm, energy_per_lap_mj=budget,
                               time_limit_s=max(left, 1.0), fallback=attempt == 0)
        history.extend(dict(a, layer=attempt) for a in result.attempts)
        extra = {"structural": structural, "spacing": self.spec.spacing, "attempt": attempt,
                 "warm_started": warm is not None, "trial_attempts": list(history)}
        out = {}
        if stem is not None and self.folder is not None:
            t0 = time.perf_counter()
            js = self.folder.save_solve(stem, result, extra)
            if timing is not None:
                timing["save_s"] = timing.get("save_s", 0.0) + time.perf_counter() - t0
            out["artifact"] = str(js.relative_to(self.folder.root))
            out["artifact_sha256"] = self.folder.last_sha256
        out.update(status=result.status, iterations=result.iterations,
                   solve_time_s=round(result.solve_time_s, 3), warm_started=warm is not None,
                   ipopt_attempts=[dict(a) for a in history],
                   **{k: v for k, v in result.energy.items() if np.isfinite(v)})
        if attrs is not None:
            attrs.update(out)
        if trial is not None:
            for k, v in out.items():
                trial.set_user_attr(k, v)
        if result.success:
            return result.lap_time_s, self.gradient_of(result)
        if result.status in INFEASIBLE_STATUSES:
            # violation 1.0: a flag, not a measure (the solve result does not carry IPOPT's
            # final primal infeasibility); the value is the last iterate's lap time
            raise Infeasible(f"IPOPT: {result.status}", value=result.lap_time_s, violation=1.0)
        raise SolveFailed(f"IPOPT: {self._last_status(history)} after {result.iterations} "
                          "iterations")

    @staticmethod
    def _last_status(history: list) -> str:
        """The last IPOPT run's status, with the watch's reason when it stopped the run."""
        if not history:
            return "no run"
        last = history[-1]
        return last["status"] + (f" ({last['stopped']})" if last.get("stopped") else "")

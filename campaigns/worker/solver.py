"""The solver process: builds the NLP once, then claims, solves and reports designs until the
budget is spent.

Owns: the ask-solve-tell loop, the claim of each solve against the budget (through
:class:`.budget.BudgetGate`), the reporting thread (the upload of a solve's artifacts and the
report of its outcome run beside the next solve; at most one in flight; the trial stays
RUNNING and leased until it is reported, and its artifacts are stored before its outcome), the
per-trial ledger and the test fault hook. May touch: the trials it claimed (attributes, state),
the queue (a design whose result could not be stored is queued again), the reaping of dead
workers' trials (:mod:`.leases`) and the campaign folder's ``solves/`` and ``logs/``. It talks
to its supervisor by lines on a pipe (``ASK n id``, ``SOLVE n attempt``, ``WAIT``, ``TOLD n``)
and never renews leases itself.

Run as ``python -m campaigns.worker --child DIR URL MAX_SOLVES`` by the supervisor; it dies
with its supervisor (``PR_SET_PDEATHSIG``).

Test hooks: ``CHICANE_FAULT=abort@N`` or ``hang@N`` makes the first solver process abort or
hang at its N-th solve (to exercise the crash and time-limit paths);
``CHICANE_CLAIM_DELAY_S=S`` sleeps S seconds between the budget count and the ask (a slow
storage: the window in which workers without the budget lock would overrun the budget).
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import sys
import threading
import time

import optuna
from optuna.trial import TrialState

from ..errors import CampaignError
from ..storage import set_trial_attrs
from .budget import BudgetGate, budget_used
from .common import (
    EXIT_INPUT,
    EXIT_STORAGE,
    LEASE,
    STARTED,
    SUPERVISOR,
    WORKER,
    host_name,
    setup_logging,
)
from .leases import fail_and_requeue, may_requeue, reap_dead_trials, requeue_attrs
from .sampling import TimedSampler, distributions_of, make_campaign_sampler

__all__ = ["child_main"]

log = logging.getLogger("chicane.worker")


class _Control:
    """The solver process's line channel to its supervisor (a pipe; absent when run alone)."""

    def __init__(self):
        fd = os.environ.get("CHICANE_CONTROL_FD")
        self.fh = os.fdopen(int(fd), "w", buffering=1) if fd else None

        self.lock = threading.Lock()

    def send(self, *words) -> None:
        if self.fh is not None:
            with self.lock:  # the main thread and the reporting thread both send
                self.fh.write(" ".join(str(w) for w in words) + "\n")
                self.fh.flush()


def _die_with_parent() -> None:
    """Linux: this process gets SIGKILL when its parent (the supervisor) dies."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class _Solver:
    def __init__(self, root, storage_url, max_solves):
        from ..folder import CampaignFolder

        # the storage is opened (with retries) in run(); the database uploads are made by the
        # reporting thread, before the report
        self.folder = CampaignFolder.open(root, storage_url=storage_url or None,
                                          retry=self.retry, defer_uploads=True)
        self.spec = self.folder.spec
        self.url = self.folder.storage_url
        self.outage_s = self.spec.outage_s
        self.max_solves = max_solves
        self.control = _Control()
        self.me = f"{host_name()}:{os.getpid()}"
        self.supervisor = int(os.environ.get("CHICANE_SUPERVISOR_PID", "0")) or None
        self.connected_since = time.monotonic()
        self.stop = False
        self.fault = os.environ.get("CHICANE_FAULT", "")
        self.claim_delay_s = float(os.environ.get("CHICANE_CLAIM_DELAY_S") or 0.0)
        self._asking = None  # the trial of an ask in progress (failed if its reply is lost)
        self._gate_held = False  # the budget gate, held by an ask until its trial exists
        self.ledger = self.folder.root / "logs" / f"ledger-{host_name()}-{os.getpid()}.jsonl"

    def retry(self, fn, what):
        from ..storage import retrying

        def lost(_exc):
            self.connected_since = None
            self.control.send("WAIT")  # waiting for the storage, not hung in a solve

        out = retrying(fn, what=what, url=self.url, budget_s=self.outage_s, on_retry=lost)
        if self.connected_since is None:
            self.connected_since = time.monotonic()
            log.info("storage reachable again")
        return out

    def run(self) -> int:
        """Solve until the budget, the deadline or ``max_solves`` says stop; the number of
        solves this process made."""
        study, sampler, evaluator = self._start()
        done, last_reap = 0, -math.inf
        while not self.stop and (self.max_solves is None or done < self.max_solves):
            t_loop = time.perf_counter()
            if time.monotonic() - last_reap >= self.spec.lease_s / 3:  # leases move no faster
                self._reap(study)
                last_reap = time.monotonic()
            t_ask = time.perf_counter()
            trial = self.retry(lambda: self._claim_solve(study, sampler),
                               "claiming a solve against the budget")
            if trial is None:
                break
            if trial == "wait":
                # the budget is spoken for, but by trials of other workers that may still die
                # and be re-queued: stay (reaping) until they are finished. Our own last
                # trial is reported first, or two waiting workers would wait on each other.
                self._submit_deferred()
                self._drain()
                time.sleep(min(5.0, self.spec.lease_s / 3))
                continue
            done += 1
            self._solve(study, trial, evaluator, done, (t_loop, t_ask), sampler.seconds)
        self._submit_deferred()
        self._drain()
        self.gate.close()
        log.info("solver %s stops after %d solves", self.me, done)
        return done

    def _start(self):
        """(study, sampler, evaluator), the storage opened and the folder checked (both
        through outages and a full disk)."""
        from concurrent.futures import ThreadPoolExecutor

        import torch

        from ..evaluator import LapTimeEvaluator

        torch.set_num_threads(1)
        folder, spec = self.folder, self.spec
        self.retry(folder.check_writable, "checking that the folder is writable")
        self._reporter = ThreadPoolExecutor(max_workers=1, thread_name_prefix="report")
        self._pending = self._deferred = None
        storage = self.retry(lambda: folder.storage(), "opening the storage")
        self.gate = BudgetGate(folder, spec.name)
        # every sampler checks and claims its proposal under the gate: two workers that fitted
        # the same models at once would otherwise propose one design twice; the gate is
        # released as soon as Optuna has created the trial (see _claim_solve)
        sampler = TimedSampler(make_campaign_sampler(spec, lock=self.gate),
                               on_created=self._created)
        study = self.retry(lambda: optuna.load_study(study_name=spec.name, storage=storage,
                                                     sampler=sampler), "loading the study")
        self._dists = distributions_of(spec)
        log.info("solver %s started on %s (storage %s)", self.me, folder.root,
                 folder.store.kind)
        return study, sampler, LapTimeEvaluator(spec, folder)

    def _reap(self, study) -> None:
        """Fail and re-queue the trials of dead workers (leases judged only after a full
        lease of our own connection: after an outage every lease looks expired)."""
        judge = (self.connected_since is not None
                 and time.monotonic() - self.connected_since >= self.spec.lease_s)
        reaped = self.retry(lambda: reap_dead_trials(
            study, self.spec.lease_s, judge_leases=judge, gate=self.gate),
            "reaping trials of dead workers")
        if reaped:
            log.info("reaped trials %s of dead workers; their designs are re-queued", reaped)

    def _solve(self, study, trial, evaluator, n: int, started: tuple, sampling_s: float):
        """Lease ``trial``, solve it (the loop's retry after a failure) and leave its report
        to run beside the next solve; a storage error that outlived the outage budget, or a
        result that could not be stored, is reported and raised. ``started``: the loop's and
        the ask's start (perf_counter), for the ledger's timing."""
        from explore import run_objective

        (t_loop, t_ask), t_claim = started, time.perf_counter()
        claim = {WORKER: self.me, SUPERVISOR: self.supervisor, STARTED: time.time(),
                 LEASE: time.time() + self.spec.lease_s}
        self.retry(lambda: set_trial_attrs(study._storage, trial._trial_id, claim),
                   f"claiming trial {trial.number}")
        self.control.send("ASK", trial.number, trial._trial_id)
        self._submit_deferred()  # the previous trial's report, beside this solve
        stem = self.folder.solve_stem(trial.number)
        timing = {"reap_budget_s": t_ask - t_loop, "ask_s": t_claim - t_ask,
                  "sampling_s": sampling_s, "claim_s": time.perf_counter() - t_claim,
                  "solve_s": 0.0, "save_s": 0.0}
        attrs: dict = {}

        def objective(params, attempt=0):
            self._fault(n)
            t0, saved = time.perf_counter(), timing["save_s"]
            try:
                return evaluator.solve(params, attempt=attempt, stem=stem, attrs=attrs,
                                       timing=timing)
            finally:
                timing["solve_s"] += time.perf_counter() - t0 - (timing["save_s"] - saved)

        outcome = run_objective(objective, trial.params, on_attempt=lambda a: self.control.send(
            "SOLVE", trial.number, a))
        outcome.attrs.update(attrs)
        if isinstance(outcome.error, CampaignError):
            # the solve ran but its result could not be stored (a read-only folder, a disk
            # full for longer than outage_s): not the design's fault, so it is solved again
            outcome.attrs["requeued"] = may_requeue(trial)
        uploads = self.folder.take_uploads()
        self._drain()  # at most one report in flight: the previous trial's is done
        if outcome.error is not None:
            self._report(study, trial, outcome, timing, uploads, t_loop)
            log.error("trial %d raised %s", trial.number, outcome.attrs.get("fail_reason"))
            raise outcome.error
        # The upload of the artifacts and the report run beside the next solve (started once
        # the next design is claimed, so that they do not compete with the ask); the trial
        # stays RUNNING (and leased) until both are done, artifacts first.
        self._deferred = (study, trial, outcome, timing, uploads, t_loop)

    def _created(self, frozen) -> None:
        """The sampler's ``on_created`` hook: Optuna created the trial of our ask, so the
        budget gate is released (held only by an ask in progress, ``_claim_solve``)."""
        if self._gate_held:
            self._gate_held = False
            self.gate.release()
            self._asking = frozen

    def _claim_solve(self, study, sampler):
        """The next trial, claimed against the budget; None when the budget or the deadline
        is spent; ``"wait"`` when the budget is spent only by counting trials other workers
        are running (they may yet die and be re-queued). The budget gate is held from the
        count until Optuna has created the trial (the sampler's ``on_created`` hook releases
        it before the sampler runs), so no two workers can both take the last slot."""
        from ..folder import corrupt_trials

        folder = self.folder
        if self._asking is not None:
            # the last ask created its trial, then lost its reply (a storage outage while the
            # sampler read the study or Optuna stored the params): fail that trial now rather
            # than leave it to be reaped minutes later. Nothing was solved for it, so it never
            # counts against the budget, even when some of its params were stored
            orphan, self._asking = self._asking, None
            fail_and_requeue(study, orphan, "trial was asked, but the reply was lost in a "
                             "storage outage; failed by the worker that asked", requeue=False,
                             unsolved=True, gate=self.gate)

        self.gate.acquire()
        self._gate_held = True
        try:
            attrs = study.user_attrs
            deadline = folder.deadline_of(attrs)
            if deadline is not None and time.time() >= deadline:
                return None
            solves = folder.solves_budget(attrs)
            if solves is not None and budget_used(study, corrupt_trials(attrs)) >= solves:
                others = [t for t in study.get_trials(deepcopy=False,
                                                      states=(TrialState.RUNNING,))
                          if t.user_attrs.get(WORKER) != self.me]
                return "wait" if others else None
            if self.claim_delay_s:  # test hook: a slow storage between the count and the ask
                time.sleep(self.claim_delay_s)
            sampler.seconds = 0.0
            trial = study.ask(self._dists)
            self._asking = None
            return trial
        finally:
            if self._gate_held:  # not released by _created: the ask failed before creating
                self._gate_held = False
                self.gate.release()

    def _submit_deferred(self) -> None:
        if self._deferred is not None:
            args, self._deferred = self._deferred, None
            self._pending = self._reporter.submit(self._report, *args)

    def _drain(self) -> None:
        """Wait for the report in flight; its error (storage gone for good) is raised here."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            pending.result()

    def _report(self, study, trial, outcome, timing, uploads, t_loop) -> None:
        t_rec = time.perf_counter()
        for name, items in uploads:  # the solve's artifacts exist before it is reported
            self.retry(lambda i=items: self.folder.store.put_many(i), f"storing solve {name}")
        timing["upload_s"] = time.perf_counter() - t_rec
        t_tell = time.perf_counter()
        if outcome.attrs.get("requeued"):
            # FAIL and re-queue as one step for the budget (see .budget). Only a solve whose
            # result could not be stored is re-queued, and it is reported from the main
            # thread (never from the reporting thread), which owns the gate.
            self.retry(self.gate.acquire, "taking the budget lock")
            try:
                told = self._record(study, trial, outcome)
                if told:
                    self.retry(lambda t=trial: study.enqueue_trial(
                        dict(t.params), user_attrs=requeue_attrs(t),
                        skip_if_exists=False), f"re-queueing trial {trial.number}")
            finally:
                self.gate.release()
        else:
            told = self._record(study, trial, outcome)
        timing["record_s"] = time.perf_counter() - t_tell
        self.control.send("TOLD", trial.number)
        if outcome.error is None:
            self._ledger(trial, outcome.kind if told else "lost", timing)
            log.info("trial %d: %s in %.1f s (solve %.1f s)", trial.number, outcome.kind,
                     time.perf_counter() - t_loop, timing["solve_s"])

    def _record(self, study, trial, outcome) -> bool:
        def tell():
            try:
                if outcome.kind in ("complete", "infeasible"):  # = trial.set_constraint
                    set_trial_attrs(study._storage, trial._trial_id, outcome.attrs, system={
                        "constraints:violation": float(outcome.violation)})
                    study.tell(trial, outcome.value)
                else:
                    set_trial_attrs(study._storage, trial._trial_id, outcome.attrs)
                    study.tell(trial, state=TrialState.FAIL)
            except (RuntimeError, ValueError, optuna.exceptions.UpdateFinishedTrialError):
                # the trial finished meanwhile: our own tell that committed before its reply
                # was lost, or a reaper that judged us dead
                state = study._storage.get_trial(trial._trial_id).state
                if state == TrialState.FAIL and study._storage.get_trial(
                        trial._trial_id).user_attrs.get("reaped"):
                    return False
            return True

        ok = self.retry(tell, f"reporting trial {trial.number}")
        if not ok:
            log.warning("trial %d was reaped while it ran (lease expired); its result stays in "
                        "%s but is not reported; the design was re-queued", trial.number,
                        outcome.attrs.get("artifact"))
        return ok

    def _ledger(self, trial, kind, timing) -> None:
        line = {"trial": trial.number, "outcome": kind, "params": trial.params,
                "time": time.time(), **{k: round(v, 6) for k, v in timing.items()}}
        try:
            with open(self.ledger, "a") as fh:
                fh.write(json.dumps(line) + "\n")
        except OSError as exc:
            log.warning("ledger %s not written: %s", self.ledger, exc)

    def _fault(self, n: int) -> None:
        kind, _, at = self.fault.partition("@")
        if not kind or not at.isdigit() or int(at) != n:
            return
        log.warning("CHICANE_FAULT: %s at solve %d", kind, n)
        if kind == "abort":
            os.abort()
        if kind == "hang":
            while True:
                time.sleep(3600)


def child_main(root, storage_url, max_solves) -> int:
    from ..storage import StorageUnavailable

    _die_with_parent()
    solver = None
    try:
        solver = _Solver(root, storage_url, max_solves)
        setup_logging(solver.folder.root, "solver")

        def on_term(signum, frame):  # noqa: ARG001
            solver.stop = True
            log.info("SIGTERM: stopping after the running solve")

        signal.signal(signal.SIGTERM, on_term)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        solver.run()
        return 0
    except StorageUnavailable as exc:
        log.error("%s", exc)
        print(f"chicane worker: {exc}; stopping", file=sys.stderr)
        return EXIT_STORAGE
    except CampaignError as exc:
        log.error("%s", exc)
        print(f"chicane worker: {exc}", file=sys.stderr)
        return EXIT_INPUT



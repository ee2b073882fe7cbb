"""A campaign worker: a supervisor process and the solver process it runs.

Started by ``chicane campaign run`` (several per machine), ``chicane campaign worker`` (another
machine, a batch scheduler, systemd) or directly with ``python -m campaigns.worker DIR``.

The **supervisor** (:func:`run_worker`) is small: it starts the **solver process**
(``python -m campaigns.worker --child ...``), which builds the NLP once and asks, solves and
tells designs until the budget is spent. The supervisor

* renews the lease of the running trial (user attribute ``chicane:lease_until``, every
  ``lease_s / 3``), from its own process, so a long IPOPT call never starves it;
* kills the solver process when an attempt overruns the time limit by a grace period
  (IPOPT's own ``max_wall_time`` is checked only between iterations; a hang inside a function
  evaluation is not) and records the trial FAIL with the reason;
* records the running trial FAIL with the exit status when the solver process dies (abort,
  segmentation fault, OOM kill), re-queues the design once, and starts a new solver process
  (at most three crashes in a row);
* forwards SIGTERM: the solver process stops after the running solve.

The solver process dies with its supervisor (``PR_SET_PDEATHSIG``). A worker killed as a whole
(SIGKILL, a lost machine) leaves its trial RUNNING with a lease that is no longer renewed;
before each ask every solver process reaps such trials: on its own host when neither process is
alive (at once), on any host when the lease has expired and the reaper itself has been
connected to the storage for a whole lease (so an outage that stopped renewals everywhere is
not mistaken for death). A reaped trial is FAIL with the reason and its design re-queued once.

The solver process overlaps storage with work: the database upload of a solve's artifacts and
the report of its outcome run in a reporting thread while the next design is asked and solved
(at most one report in flight; the trial stays RUNNING and leased until it is reported, and its
artifacts are stored before its outcome).

Storage calls of both processes are retried through outages (:func:`campaigns.storage.retrying`;
``[storage] outage_s`` in the spec, default 600 s); a longer outage stops the worker with a
one-line message. Every finished trial appends a line to ``logs/ledger-HOST-PID.jsonl``
(trial, outcome, time spent in storage, sampling and solving).

Test hook: ``CHICANE_FAULT=abort@N`` or ``hang@N`` makes the first solver process abort or hang
at its N-th solve (to exercise the crash and time-limit paths); ``CHICANE_HOST`` overrides the
host name a worker records (to play several machines on one).
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import optuna
from optuna.trial import TrialState

from .errors import CampaignError
from .storage import set_trial_attrs

__all__ = ["run_worker", "reap_dead_trials", "budget_used", "make_campaign_sampler",
           "distributions_of", "host_name", "WORKER", "LEASE", "STARTED"]

WORKER = "chicane:worker"
SUPERVISOR = "chicane:supervisor"
STARTED = "chicane:started"
LEASE = "chicane:lease_until"
log = logging.getLogger("chicane.worker")
EXIT_STORAGE = 3  # the solver process gave up on the storage: do not restart it
EXIT_INPUT = 2
MAX_CRASHES = 3


def host_name() -> str:
    return os.environ.get("CHICANE_HOST") or socket.gethostname()


def distributions_of(spec) -> dict:
    from optuna.distributions import CategoricalDistribution, FloatDistribution

    out = {}
    for d in spec.design:
        out[d.name] = (CategoricalDistribution(list(d.choices)) if d.categorical else
                       FloatDistribution(d.low, d.high, log=d.scale == "log"))
    for k, vals in spec.grid.items():
        out[k] = CategoricalDistribution(list(vals))
    return out


class _TimedSampler(optuna.samplers.BaseSampler):
    """Delegates to a sampler and adds up the time spent in it (for the per-trial ledger)."""

    def __init__(self, inner):
        self.inner = inner
        self.seconds = 0.0

    def _timed(self, fn, *args):
        t0 = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.seconds += time.perf_counter() - t0

    def infer_relative_search_space(self, study, trial):
        return self._timed(self.inner.infer_relative_search_space, study, trial)

    def sample_relative(self, study, trial, search_space):
        return self._timed(self.inner.sample_relative, study, trial, search_space)

    def sample_independent(self, study, trial, name, dist):
        return self._timed(self.inner.sample_independent, study, trial, name, dist)

    def before_trial(self, study, trial):
        return self._timed(self.inner.before_trial, study, trial)

    def after_trial(self, study, trial, state, values):
        return self._timed(self.inner.after_trial, study, trial, state, values)

    def reseed_rng(self):
        self.inner.reseed_rng()


def make_campaign_sampler(spec):
    """The campaign's sampler for this worker process.

    Workers of one campaign must not draw the same random numbers (a resumed or second worker
    seeded like the first would propose the first worker's designs again), so the random
    streams are seeded from the spec's seed and this process's id. The surrogate sampler's
    start-up design stays the spec seed's: it is keyed by trial number, one design shared by
    every worker.
    """
    from explore import make_sampler

    worker_seed = int(np.random.SeedSequence([spec.seed, os.getpid(),
                                              int(time.time() * 1e3) % 2**31]).generate_state(1)[0])
    if spec.sampler == "grid":  # the grid points are queued trials; nothing left to sample
        return optuna.samplers.RandomSampler(seed=worker_seed)
    dists = distributions_of(spec)
    if spec.sampler == "surrogate":
        cheap = {}
        if spec.cheap_fidelity is not None:
            from .fidelity import cheap_lap

            cheap = {"low_fidelity": cheap_lap(spec, spec.cheap_fidelity),
                     "low_fidelity_name": spec.cheap_fidelity}
            if spec.cheap_fidelity == "coarse":
                # A coarse solve costs a fair part of a full one at a random design and a
                # tenth to a fifth near the optimum (Norisring, 8 variables: 5-17 s cold at
                # random designs, 3-7 s warm near the optimum, against a median full solve
                # of 36 s), and it carries the gradient: a start design of
                # ceil(10 d / (d + 1)) solves gives the cheap GP the 10 d data of the QSS
                # start (values only). No local points (d // 2 of them per proposal were
                # tried: two campaigns had not reached the target after 9 and 7 full solves).
                d = len(dists)
                cheap.update(low_fidelity_start=max(4, math.ceil(10 * d / (d + 1))),
                             low_fidelity_local=0)
        sampler = make_sampler("surrogate", dists, spec.seed, n_startup_trials=spec.n_startup,
                               model_options=spec.surrogate or None, **cheap)
        sampler.reseed_rng(worker_seed)
        return sampler
    if spec.sampler in ("gp", "tpe"):
        return make_sampler(spec.sampler, dists, worker_seed, n_startup_trials=spec.n_startup)
    return make_sampler(spec.sampler, dists, worker_seed)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _fail_and_requeue(study, t, reason: str, *, requeue: bool = True) -> bool:
    """FAIL running trial ``t`` with ``reason``; re-queue its design unless it was itself the
    redo of an interrupted trial. False when another process finished it first."""
    storage = study._storage
    again = requeue and "retry_of" not in t.user_attrs and len(t.params) > 0
    try:
        storage.set_trial_user_attr(t._trial_id, "fail_reason", reason)
        storage.set_trial_user_attr(t._trial_id, "reaped", True)
        storage.set_trial_user_attr(t._trial_id, "requeued", again)
        storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
    except (RuntimeError, ValueError, optuna.exceptions.UpdateFinishedTrialError):
        return False  # finished meanwhile (told, or reaped by another worker)
    if again:
        study.enqueue_trial(dict(t.params), user_attrs={"retry_of": t.number},
                            skip_if_exists=False)
    return True


def reap_dead_trials(study, lease_s: float, *, judge_leases: bool = True) -> list[int]:
    """FAIL the RUNNING trials of dead workers and re-queue their designs; returns numbers.

    Dead: on this host, neither the solver process nor its supervisor is alive; on any host,
    the lease expired (only when ``judge_leases``: the caller saw the storage for a whole
    lease). Trials without a lease (an ask whose reply was lost) are dead two leases plus a
    minute after they started."""
    host = host_name()
    reaped = []
    now = time.time()
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        who = t.user_attrs.get(WORKER)
        sup = t.user_attrs.get(SUPERVISOR)
        lease = t.user_attrs.get(LEASE)
        reason = None
        if who:
            h, _, pid = who.rpartition(":")
            if h == host and pid.isdigit() and not _alive(int(pid)) and not (
                    isinstance(sup, int) and _alive(sup)):
                reason = f"worker {who} died during the solve"
        if reason is None and judge_leases:
            if lease is not None and now > lease:
                reason = (f"worker {who} stopped renewing its lease ({now - lease:.0f} s "
                          "overdue): presumed dead")
            elif lease is None:
                started = t.user_attrs.get(STARTED) or (
                    t.datetime_start.timestamp() if t.datetime_start else now)
                if now - started > 2 * lease_s + 60:
                    reason = "trial was asked but never claimed by a worker (lost reply)"
        if reason is None:
            continue
        if _fail_and_requeue(study, t, reason):
            reaped.append(t.number)
    return reaped


def budget_used(study, corrupt: dict | None = None) -> int:
    """Solves that count against the budget: finished (not interrupted and redone), running,
    not refinements, not results found corrupted (those are solved again)."""
    from .folder import corrupt_trials, was_redone

    corrupt = corrupt_trials(study.user_attrs) if corrupt is None else corrupt
    n = 0
    for t in study.get_trials(deepcopy=False):
        if t.system_attrs.get("chicane:proposal") == "refine" or t.user_attrs.get("refine"):
            continue
        if str(t.number) in corrupt:
            continue
        if t.state == TrialState.COMPLETE or t.state == TrialState.RUNNING:
            n += 1
        elif t.state == TrialState.FAIL and not was_redone(t):
            n += 1
    return n


# ---------------------------------------------------------------------------------------------
# the solver process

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
        from .folder import CampaignFolder

        self.folder = CampaignFolder.open(root)
        if storage_url:  # opened (with retries) in run()
            self.folder.identity = dict(self.folder.identity, storage_url=storage_url)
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
        self.ledger = self.folder.root / "logs" / f"ledger-{host_name()}-{os.getpid()}.jsonl"

    def retry(self, fn, what):
        from .storage import retrying

        def lost(_exc):
            self.connected_since = None
            self.control.send("WAIT")  # waiting for the storage, not hung in a solve

        out = retrying(fn, what=what, url=self.url, budget_s=self.outage_s, on_retry=lost)
        if self.connected_since is None:
            self.connected_since = time.monotonic()
            log.info("storage reachable again")
        return out

    def run(self) -> int:
        import torch

        from explore import run_objective

        from .evaluator import LapTimeEvaluator
        from .folder import corrupt_trials

        torch.set_num_threads(1)
        folder, spec = self.folder, self.spec
        folder.check_writable()
        folder.retry = self.retry
        folder.defer_uploads = True  # uploaded by the reporting thread, before the report
        from concurrent.futures import ThreadPoolExecutor

        self._reporter = ThreadPoolExecutor(max_workers=1, thread_name_prefix="report")
        self._pending = None
        self._deferred = None
        storage = self.retry(lambda: folder.storage(), "opening the storage")
        sampler = _TimedSampler(make_campaign_sampler(spec))
        study = self.retry(lambda: optuna.load_study(study_name=spec.name, storage=storage,
                                                     sampler=sampler), "loading the study")
        dists = distributions_of(spec)
        evaluator = LapTimeEvaluator(spec, folder)
        done = 0
        last_reap = -math.inf
        log.info("solver %s started on %s (storage %s)", self.me, folder.root,
                 folder.store.kind)
        while not self.stop:
            if self.max_solves is not None and done >= self.max_solves:
                break
            t_loop = time.perf_counter()
            judge = (self.connected_since is not None
                     and time.monotonic() - self.connected_since >= spec.lease_s)
            reaped = []
            if time.monotonic() - last_reap >= spec.lease_s / 3:  # leases move no faster
                reaped = self.retry(lambda j=judge: reap_dead_trials(study, spec.lease_s,
                                                                     judge_leases=j),
                                    "reaping trials of dead workers")
                last_reap = time.monotonic()
            if reaped:
                log.info("reaped trials %s of dead workers; their designs are re-queued",
                         reaped)
            attrs = self.retry(lambda: study.user_attrs, "reading the budget")
            deadline = folder.deadline_of(attrs)
            if deadline is not None and time.time() >= deadline:
                break
            solves = folder.solves_budget(attrs)
            if solves is not None and self.retry(
                    lambda a=attrs: budget_used(study, corrupt_trials(a)),
                    "counting the budget") >= solves:
                waiting = self.retry(lambda: study.get_trials(
                    deepcopy=False, states=(TrialState.WAITING,)), "reading queued trials")
                if not waiting:
                    break
            t_ask = time.perf_counter()
            sampler.seconds = 0.0
            trial = self.retry(lambda: study.ask(dists), "asking for a design")
            sampling_s = sampler.seconds
            t_claim = time.perf_counter()
            claim = {WORKER: self.me, SUPERVISOR: self.supervisor, STARTED: time.time(),
                     LEASE: time.time() + spec.lease_s}

            def _claim(tr=trial, c=claim):
                set_trial_attrs(study._storage, tr._trial_id, c)

            self.retry(_claim, f"claiming trial {trial.number}")
            self.control.send("ASK", trial.number, trial._trial_id)
            self._submit_deferred()  # the previous trial's report, beside this solve
            stem = folder.solve_stem(trial.number)
            timing = {"reap_budget_s": t_ask - t_loop, "ask_s": t_claim - t_ask,
                      "sampling_s": sampling_s, "claim_s": time.perf_counter() - t_claim,
                      "solve_s": 0.0, "save_s": 0.0}
            done += 1

            _attrs: dict = {}

            def objective(params, attempt=0, _stem=stem, _n=done, _t=timing, _a=_attrs):
                self._fault(_n)
                t0 = time.perf_counter()
                try:
                    return evaluator.solve(params, attempt=attempt, stem=_stem, trial=None,
                                           attrs=_a)
                finally:
                    _t["solve_s"] += time.perf_counter() - t0 - evaluator.last_save_s
                    _t["save_s"] += evaluator.last_save_s

            outcome = run_objective(objective, trial.params,
                                    on_attempt=lambda a, n=trial.number: self.control.send(
                                        "SOLVE", n, a))
            outcome.attrs.update(_attrs)
            if isinstance(outcome.error, CampaignError):
                # the solve ran but its result could not be stored (full disk, read-only
                # folder): not the design's fault, so it is solved again once there is room
                outcome.attrs["requeued"] = "retry_of" not in trial.user_attrs
            uploads = folder.take_uploads()
            self._drain()  # at most one report in flight: the previous trial's is done
            if outcome.error is not None:
                self._report(study, trial, outcome, timing, uploads, t_loop)
                log.error("trial %d raised %s", trial.number, outcome.attrs.get("fail_reason"))
                raise outcome.error
            # The upload of the artifacts and the report run beside the next solve (started
            # once the next design is claimed, so that they do not compete with the ask); the
            # trial stays RUNNING (and leased) until both are done, artifacts first.
            self._deferred = (study, trial, outcome, timing, uploads, t_loop)
        self._submit_deferred()
        self._drain()
        log.info("solver %s stops after %d solves", self.me, done)
        return done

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
        told = self._record(study, trial, outcome)
        if outcome.attrs.get("requeued"):
            self.retry(lambda t=trial: study.enqueue_trial(
                dict(t.params), user_attrs={"retry_of": t.number}, skip_if_exists=False),
                f"re-queueing trial {trial.number}")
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


def _child_main(root, storage_url, max_solves) -> int:
    from .storage import StorageUnavailable

    _die_with_parent()
    solver = None
    try:
        solver = _Solver(root, storage_url, max_solves)
        _setup_logging(solver.folder.root, "solver")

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


# ---------------------------------------------------------------------------------------------
# the supervisor

def _setup_logging(root: Path, role: str) -> None:
    path = Path(root) / "logs" / f"worker-{host_name()}-{os.getpid()}.log"
    try:
        handler: logging.Handler = logging.FileHandler(path)
    except OSError:
        handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"%(asctime)s {role} %(levelname)s %(message)s"))
    root_log = logging.getLogger()
    root_log.handlers[:] = [handler]
    root_log.setLevel(logging.INFO)
    optuna.logging.set_verbosity(optuna.logging.WARNING)


def _exit_reason(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class _Supervisor:
    def __init__(self, folder, storage_url, max_solves):
        self.folder = folder
        self.spec = folder.spec
        self.storage_url = storage_url
        self.max_solves = max_solves
        # trials of the solver process not yet reported: number -> {"trial_id", "attempt",
        # "since"}; at most two (one being reported while the next one solves)
        self.inflight: dict[int, dict] = {}
        self.lock = threading.Lock()
        self.child: subprocess.Popen | None = None
        self.stop = False
        self.storage = None
        self.told = 0  # trials the solver processes reported, in all

    def _storage(self):
        if self.storage is None:
            self.storage = self.folder.storage(self.storage_url)
        return self.storage

    def _read(self, fd: int) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(fd, 4096)
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                words = line.decode().split()
                with self.lock:
                    now = time.monotonic()
                    if words[0] == "ASK":
                        n = int(words[1])
                        self.inflight[n] = {"number": n, "trial_id": int(words[2]),
                                            "attempt": 0, "since": now, "renewed": now}
                    elif words[0] == "SOLVE" and int(words[1]) in self.inflight:
                        self.inflight[int(words[1])].update(attempt=int(words[2]), since=now)
                    elif words[0] == "WAIT":
                        for cur in self.inflight.values():
                            cur["since"] = now  # waiting for the storage: the clock restarts
                    elif words[0] == "TOLD":
                        self.inflight.pop(int(words[1]), None)
                        self.told += 1

    def _renew(self, cur: dict) -> None:
        try:
            self._storage().set_trial_user_attr(cur["trial_id"], LEASE,
                                                time.time() + self.spec.lease_s)
        except Exception as exc:  # noqa: BLE001 - finished meanwhile, or an outage: next time
            log.info("lease of trial %d not renewed: %s", cur["number"],
                     str(exc).splitlines()[0] if str(exc) else type(exc).__name__)

    def _recover(self, cur: dict) -> bool:
        """Report a trial whose solve finished and was written locally, but whose report the
        solver process did not make before it died (it reports one trial while solving the
        next): its checked local artifact is the result. False when there is none."""
        from .artifacts import sha256_bytes
        from .evaluator import INFEASIBLE_STATUSES
        from .storage import retrying

        stem = self.folder.solve_stem(cur["number"])
        js = stem.with_suffix(".json")
        if not js.is_file():
            return False
        try:
            meta = self.folder.verify_solve(stem)
        except CampaignError:
            return False
        if meta.get("success"):
            value, violation = meta["lap_time_s"], 0.0
        elif meta.get("status") in INFEASIBLE_STATUSES:
            value, violation = meta["lap_time_s"], 1.0
        else:
            return False  # a failed first attempt: the retry never ran
        raw = js.read_bytes()
        attrs = {"artifact": f"solves/{js.name}", "artifact_sha256": sha256_bytes(raw),
                 "status": meta.get("status"), "iterations": meta.get("iterations"),
                 "solve_time_s": round(float(meta.get("solve_time_s", 0.0)), 3),
                 "warm_started": meta.get("warm_started"),
                 "attempts": int(meta.get("attempt", 0)) + 1,
                 "recovered": "reported by the supervisor: the solver process died first"}
        if violation == 0.0:
            attrs["gradient"] = meta.get("gradient") or {}
        else:
            attrs["infeasible_reason"] = f"IPOPT: {meta.get('status')}"

        def do():
            storage = self._storage()
            if self.folder.store.kind == "database":
                names = [stem.name + sfx for sfx in (".parquet", ".npz", ".json")]
                self.folder.store.put_many([(n, (stem.parent / n).read_bytes()) for n in names])
            if storage.get_trial(cur["trial_id"]).state != TrialState.RUNNING:
                return False
            set_trial_attrs(storage, cur["trial_id"], attrs,
                            system={"constraints:violation": violation})
            storage.set_trial_state_values(cur["trial_id"], TrialState.COMPLETE, [value])
            return True

        try:
            done = retrying(do, what=f"reporting trial {cur['number']}",
                            url=self.folder.storage_url, budget_s=self.spec.outage_s)
        except (CampaignError, RuntimeError, ValueError, OSError) as exc:
            log.error("trial %d not recovered: %s", cur["number"], exc)
            return False
        if done:
            log.warning("trial %d: solved before the solver process died; reported from its "
                        "stored result", cur["number"])
        return done

    def _fail_current(self, cur: dict, reason: str, *, requeue: bool) -> None:
        from .storage import retrying

        if self._recover(cur):
            return

        def do():
            study = optuna.load_study(study_name=self.spec.name, storage=self._storage())
            t = study._storage.get_trial(cur["trial_id"])
            if t.state != TrialState.RUNNING:
                return False
            return _fail_and_requeue(study, t, reason, requeue=requeue)

        try:
            if retrying(do, what=f"recording the failure of trial {cur['number']}",
                        url=self.folder.storage_url, budget_s=self.spec.outage_s):
                log.warning("trial %d FAIL: %s", cur["number"], reason)
        except CampaignError as exc:
            log.error("%s (the lease of trial %d will expire instead)", exc, cur["number"])

    def _spawn(self, fault: str | None) -> tuple[subprocess.Popen, int]:
        r, w = os.pipe()
        env = dict(os.environ, CHICANE_CONTROL_FD=str(w), CHICANE_SUPERVISOR_PID=str(os.getpid()))
        env.pop("CHICANE_FAULT", None)
        if fault:
            env["CHICANE_FAULT"] = fault
        cmd = [sys.executable, "-m", "campaigns.worker", "--child", str(self.folder.root),
               self.storage_url or "", str(self.max_solves or "")]
        child = subprocess.Popen(cmd, env=env, pass_fds=(w,), stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE)
        os.close(w)
        return child, r

    def run(self) -> int:
        spec = self.spec
        grace = max(10.0, 0.25 * spec.time_limit_s)
        crashes = 0
        fault = os.environ.get("CHICANE_FAULT")

        def on_term(signum, frame):  # noqa: ARG001
            self.stop = True
            if self.child is not None and self.child.poll() is None:
                self.child.send_signal(signal.SIGTERM)

        signal.signal(signal.SIGTERM, on_term)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        while True:
            self.child, rfd = self._spawn(fault)
            fault = None  # the fault hook fires in the first solver process only
            reader = threading.Thread(target=self._read, args=(rfd,), daemon=True)
            reader.start()
            err_chunks: list[bytes] = []
            err_reader = threading.Thread(
                target=lambda c=self.child, e=err_chunks: e.append(c.stderr.read()), daemon=True)
            err_reader.start()
            told_at_spawn = self.told
            while self.child.poll() is None:
                time.sleep(0.2)
                with self.lock:
                    inflight = [dict(c) for c in self.inflight.values()]
                now = time.monotonic()
                for cur in inflight:
                    if now - cur["renewed"] >= spec.lease_s / 3:
                        self._renew(cur)
                        with self.lock:
                            if cur["number"] in self.inflight:
                                self.inflight[cur["number"]]["renewed"] = now
                overdue = [c for c in inflight if now - c["since"] > spec.time_limit_s + grace]
                if overdue:
                    self.child.kill()
                    self.child.wait()
                    for cur in overdue:
                        self._fail_current(cur, (
                            f"solve exceeded its time limit: attempt {cur['attempt']} ran "
                            f"{now - cur['since']:.0f} s, limit {spec.time_limit_s:g} s + "
                            f"{grace:g} s grace; the solver process was killed"), requeue=False)
                        with self.lock:
                            self.inflight.pop(cur["number"], None)
            code = self.child.wait()
            reader.join(timeout=5)
            err_reader.join(timeout=5)
            os.close(rfd)
            stderr = b"".join(err_chunks).decode(errors="replace").strip()
            with self.lock:
                left, self.inflight = list(self.inflight.values()), {}
            if self.told > told_at_spawn:
                crashes = 0  # it did useful work before it died
            if code == 0 or (self.stop and code in (0, -signal.SIGTERM)):
                return 0
            if code in (EXIT_STORAGE, EXIT_INPUT):
                if stderr:
                    print(stderr.splitlines()[-1], file=sys.stderr)
                return code
            for cur in left:
                self._fail_current(cur, f"solver process {_exit_reason(code)} during the solve",
                                   requeue=True)
            if left:
                crashes += 1
            elif code != -signal.SIGKILL:
                crashes += 1
            log.error("solver process %s%s", _exit_reason(code),
                      f": {stderr.splitlines()[-1]}" if stderr else "")
            if self.stop:
                return 0
            if crashes >= MAX_CRASHES:
                msg = (f"solver process crashed {crashes} times in a row (last: "
                       f"{_exit_reason(code)}); this worker stops")
                log.error(msg)
                print(f"chicane worker: {msg}", file=sys.stderr)
                return 1
            log.info("starting a new solver process")


def run_worker(root, storage_url: str | None = None, *, max_solves: int | None = None) -> int:
    """Run one worker (supervisor + solver process) on the campaign in ``root`` until the
    budget is spent; returns the exit status (0: budget spent or stopped by SIGTERM)."""
    from .folder import CampaignFolder

    folder = CampaignFolder.open(root)
    folder.check_writable()
    _setup_logging(folder.root, "supervisor")
    log.info("worker %s:%d starts on %s", host_name(), os.getpid(), folder.root)
    return _Supervisor(folder, storage_url, max_solves).run()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        root, url = argv[1], argv[2] if len(argv) > 2 else ""
        max_solves = int(argv[3]) if len(argv) > 3 and argv[3] else None
        return _child_main(Path(root), url or None, max_solves)
    if not argv:
        print("usage: python -m campaigns.worker DIR [STORAGE_URL]", file=sys.stderr)
        return 2
    try:
        return run_worker(Path(argv[0]), argv[1] if len(argv) > 1 else None)
    except CampaignError as exc:
        print(f"chicane worker: {exc}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())

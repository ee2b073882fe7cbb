"""The supervisor: the small process that runs one solver process and outlives its crashes.

Owns: the solver process's life (start, watch, kill on a time-limit overrun, restart after a
crash, at most three crashes in a row), the leases of the trials it runs (renewed every
``lease_s / 3`` from this process, so a long IPOPT call never starves them) and the record of
a trial its solver process could not finish: the trial is reported from its checked local
result when the solve had finished, otherwise FAIL with the reason (time limit, exit status)
and, after a crash, its design re-queued (under the budget gate, :mod:`.budget`). May
touch: only the trials its own solver process announced on the pipe. SIGTERM is forwarded:
the solver process stops after the running solve.

IPOPT's own ``max_wall_time`` is checked only between iterations; a hang inside a function
evaluation is not, hence the kill here after the time limit plus a grace period.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time

import optuna
from optuna.trial import TrialState

from ..errors import CampaignError
from ..storage import set_trial_attrs
from .budget import BudgetGate
from .common import EXIT_INPUT, EXIT_STORAGE, LEASE, MAX_CRASHES, host_name, setup_logging
from .leases import fail_and_requeue

__all__ = ["run_worker"]

log = logging.getLogger("chicane.worker")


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
        self.gate: BudgetGate | None = None

    def _storage(self):
        if self.storage is None:
            self.storage = self.folder.storage(self.storage_url)
        return self.storage

    def _gate(self) -> BudgetGate:
        if self.gate is None:
            self._storage()  # the folder's storage URL is the one in use
            self.gate = BudgetGate(self.folder, self.spec.name)
        return self.gate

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
                        # the trial's clock starts at its first attempt: a retry runs on what
                        # the first attempt left of the time limit, not on a new one
                        cur = self.inflight[int(words[1])]
                        cur["attempt"] = int(words[2])
                        if cur["attempt"] == 0:
                            cur["since"] = now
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
        from ..artifacts import sha256_bytes
        from ..evaluator import INFEASIBLE_STATUSES
        from ..storage import retrying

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

    def _fail_current(self, cur: dict, reason: str, *, requeue: bool,
                      crashed: bool = False) -> None:
        from ..storage import retrying

        if self._recover(cur):
            return

        def do():
            study = optuna.load_study(study_name=self.spec.name, storage=self._storage())
            t = study._storage.get_trial(cur["trial_id"])
            if t.state != TrialState.RUNNING:
                return False
            return fail_and_requeue(study, t, reason, requeue=requeue, crashed=crashed,
                                    gate=self._gate())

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

    def _kill_overdue(self, inflight: list, now: float, grace: float) -> None:
        """Kill the solver process when a trial's attempts together overran the time limit
        by ``grace`` (a hang the watch inside IPOPT cannot see), and fail those trials."""
        limit = self.spec.time_limit_s
        overdue = [c for c in inflight if now - c["since"] > limit + grace]
        if not overdue:
            return
        self.child.kill()
        self.child.wait()
        for cur in overdue:
            self._fail_current(cur, (
                f"solve exceeded its time limit: its attempts ran {now - cur['since']:.0f} s "
                f"(now attempt {cur['attempt']}), limit {limit:g} s + {grace:g} s grace; "
                "the solver process was killed"), requeue=False)
            with self.lock:
                self.inflight.pop(cur["number"], None)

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
                self._kill_overdue(inflight, now, grace)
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
                # SIGKILL comes from outside (an operator, the OOM killer, the chaos soak);
                # any other death may be the design's doing and counts toward its crash limit
                self._fail_current(cur, f"solver process {_exit_reason(code)} during the solve",
                                   requeue=True, crashed=code != -signal.SIGKILL)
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
    from ..folder import CampaignFolder

    folder = CampaignFolder.open(root)
    folder.check_writable()
    setup_logging(folder.root, "supervisor")
    log.info("worker %s:%d starts on %s", host_name(), os.getpid(), folder.root)
    return _Supervisor(folder, storage_url, max_solves).run()



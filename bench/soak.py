"""Chaos soak: a real campaign under many faults at once, then an audit of every record.

    python bench/soak.py --minutes 5                      # PostgreSQL (throwaway server)
    python bench/soak.py --minutes 5 --storage journal    # the default journal file
    python bench/soak.py --minutes 120 --require kill=40,restart=3,full=1,corrupt=1
    python bench/soak.py --mode full-disk --storage journal   # only a 3-minute full disk

A campaign on the short built-in track (2 design variables, the default surrogate sampler,
20 m mesh, real 14-DOF solves) runs with 4 worker processes. The soak restarts a worker that
exits before the budget is spent, as systemd's ``Restart=always`` would. A chaos loop, seeded
and logged to ``chaos.jsonl``, meanwhile

* SIGKILLs a random worker (supervisor and solver) or solver process every 30-120 s;
* restarts the database a few times (down 3-15 s; PostgreSQL only);
* fills the campaign folder's disk once (a small tmpfs; needs root) and frees it 20-40 s later;
* corrupts one stored solve (the database's copy, or the folder's file) and runs
  ``chicane campaign verify`` as a user who noticed it would.

When the chaos time is up the budget is set to the solves used so far plus 4, the workers
finish it, and the audit checks, from freshly opened storage:

* completed trials (not refinements, not corrupted) = the budget exactly, and no trial is
  RUNNING or WAITING;
* no design solved twice except the recorded re-queues (``retry_of``, ``resolve_of``);
* no completed solve lost: every ``complete`` line of the workers' ledgers is a COMPLETE trial,
  and no ledger line says ``lost`` (a solve finished but not recorded);
* every completed trial's stored solve passes its checksums;
* every FAIL trial has a reason;
* the best trial read by a fresh process equals the one in the report.

``--mode full-disk`` injects one fault only: with ``--solves`` (24) as the budget, the disk is
filled (every free byte) once a third of the budget is solved, for ``--full-s`` (180) seconds,
and then freed. No worker is restarted: the workers must wait for space and finish the budget
by themselves, so a worker that exits non-zero is a violation, beside the audit's own checks.

It prints a table (faults injected by kind, trials by outcome, solves lost, duplicates) and
exits 1 on any violation (or when ``--require`` counts of injected faults were not reached).
The figures go to ``bench/results/soak/`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE / "tests"))

import pgserver  # noqa: E402 - the throwaway PostgreSQL of the tests
from specs import TWO_VARIABLES, campaign_spec  # noqa: E402 - the one spec builder

WORKERS = 4


def log_event(fh, kind: str, **info) -> None:
    line = {"t": round(time.time(), 3), "kind": kind, **info}
    fh.write(json.dumps(line) + "\n")
    fh.flush()
    print(f"[soak {time.strftime('%H:%M:%S')}] {kind} {info}", flush=True)


def children_of(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            fields = (p / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(p.name))
    return out


class Soak:
    def __init__(self, args):
        self.args = args
        self.rng = random.Random(args.seed)
        self.base = Path(tempfile.mkdtemp(prefix="chicane-soak-"))
        self.base.chmod(0o755)  # the database server runs as its own user
        self.out = Path(args.out) if args.out else HERE / "bench" / "results" / "soak"
        self.out.mkdir(parents=True, exist_ok=True)
        tag = "" if args.mode == "chaos" else f"{args.mode}-"
        self.chaos = open(self.out / f"chaos-{tag}{args.storage}-{args.seed}.jsonl", "w")
        self.counts = {"kill_worker": 0, "kill_solver": 0, "db_restart": 0, "full_disk": 0,
                       "corrupt": 0, "worker_restarted": 0, "worker_exited": 0}
        self.workers: list[subprocess.Popen | None] = [None] * WORKERS
        self.mount = None
        self.pgdata = None
        self.url = ""

    # -- set-up ----------------------------------------------------------------------------------
    def setup(self) -> None:
        disk = self.base / "disk"
        disk.mkdir()
        # the campaign itself grows ~0.17 MB per solve (its local result copies and logs) at up
        # to ~50 solves a minute here: the disk must not fill without the fault (256 MB for 5
        # minutes, 3.6 GB for 2 hours)
        mb = self.args.disk_mb or max(256, int(30 * self.args.minutes))
        ok = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={mb}m", "tmpfs",
                             str(disk)], capture_output=True).returncode == 0
        self.mount = disk if ok else None
        if not ok:
            print("soak: cannot mount a tmpfs (needs root): the full-disk fault is skipped")
        if self.args.storage == "postgresql":
            import socket

            s = socket.socket()
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
            s.close()
            self.pgdata = self.base / "pg"
            self.url = pgserver.start(self.pgdata, port)
        spec = self.base / "soak.toml"
        spec.write_text(campaign_spec(
            "soak", solves=10_000, design=TWO_VARIABLES, seed=self.args.seed, refine_top=0,
            sampler=self.args.sampler,
            evaluator={"time_limit_s": 120, "lease_s": self.args.lease_s},
            storage={"outage_s": 300}))
        from campaigns.folder import CampaignFolder
        from campaigns.spec import load_spec

        self.root = disk / "campaign"
        CampaignFolder.create_or_open(load_spec(spec), self.root, self.url or None)

    def study(self):
        import optuna

        from campaigns.folder import CampaignFolder

        folder = CampaignFolder.open(self.root)
        return folder, optuna.load_study(study_name="soak", storage=folder.storage(
            self.url or None))

    # -- workers ---------------------------------------------------------------------------------
    def start_worker(self, i: int) -> None:
        cmd = [sys.executable, "-m", "campaigns.worker", str(self.root)] + (
            [self.url] if self.url else [])
        env = dict(os.environ, CHICANE_HOST=f"soak-{'ab'[i % 2]}")
        self.workers[i] = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                                           stderr=subprocess.DEVNULL, cwd=HERE)

    def tend_workers(self, *, restart: bool) -> None:
        """Start the missing workers; restart one that exited non-zero (``restart``), or else
        count its exit once (``worker_exited``)."""
        for i, w in enumerate(self.workers):
            if w is None:
                self.start_worker(i)
            elif w.poll() is not None and w.returncode != 0 and restart:
                log_event(self.chaos, "worker_restarted", slot=i, exit=w.returncode)
                self.counts["worker_restarted"] += 1
                self.start_worker(i)
            elif w.poll() is not None and w.returncode != 0 and not getattr(w, "counted", 0):
                w.counted = 1
                log_event(self.chaos, "worker_exited", slot=i, exit=w.returncode)
                self.counts["worker_exited"] += 1

    # -- faults ----------------------------------------------------------------------------------
    def kill(self) -> None:
        live = [w for w in self.workers if w is not None and w.poll() is None]
        if not live:
            return
        w = self.rng.choice(live)
        kids = children_of(w.pid)
        if kids and self.rng.random() < 0.5:
            os.kill(kids[0], signal.SIGKILL)
            self.counts["kill_solver"] += 1
            log_event(self.chaos, "kill_solver", pid=kids[0], supervisor=w.pid)
        else:
            w.kill()
            self.counts["kill_worker"] += 1
            log_event(self.chaos, "kill_worker", pid=w.pid)

    def db_restart(self) -> None:
        down = self.rng.uniform(3, 15)
        log_event(self.chaos, "db_restart", down_s=round(down, 1))
        pgserver.restart(self.pgdata, down_s=down)
        self.counts["db_restart"] += 1

    def full_disk(self, hold: float | None = None, restart: bool = True) -> None:
        """Fill the campaign's disk for ``hold`` s (default 20-40 s), tending the workers."""
        if self.mount is None:
            return
        hold = self.rng.uniform(20, 40) if hold is None else hold
        st = os.statvfs(self.mount)
        free = st.f_bavail * st.f_frsize
        filler = self.mount / "filler"
        try:
            with open(filler, "wb") as fh:
                fh.write(b"\0" * free)
        except OSError:
            pass  # full: what it could write stays
        log_event(self.chaos, "full_disk", filled_bytes=free, hold_s=round(hold, 1))
        self.counts["full_disk"] += 1
        end = time.time() + hold
        while time.time() < end:
            self.tend_workers(restart=restart)
            time.sleep(1)
        filler.unlink()
        log_event(self.chaos, "disk_freed")

    def corrupt(self) -> None:
        from optuna.trial import TrialState

        folder, study = self.study()
        done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if t.user_attrs.get("artifact")
                and str(t.number) not in study.user_attrs.get("chicane:corrupt", {})]
        if not done:
            return
        victim = self.rng.choice(done)
        name = Path(victim.user_attrs["artifact"]).with_suffix(".parquet").name
        local = self.root / "solves" / name
        if self.url:
            import sqlalchemy as sa

            from campaigns.storage import sqlalchemy_url

            eng = sa.create_engine(sqlalchemy_url(self.url))
            with eng.begin() as conn:
                conn.execute(sa.text("UPDATE chicane_artifact SET data = substring(data from 1 "
                                     "for 1000) WHERE name = :n"), {"n": name})
            eng.dispose()
            local.unlink(missing_ok=True)
        else:
            data = bytearray(local.read_bytes())
            data[len(data) // 2] ^= 0xFF
            local.write_bytes(bytes(data))
        self.counts["corrupt"] += 1
        log_event(self.chaos, "corrupt", trial=victim.number, artifact=name)
        cmd = [sys.executable, "-m", "campaigns.cli", "campaign", "verify", str(self.root)] + (
            ["--storage", self.url] if self.url else [])
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=HERE)
        log_event(self.chaos, "verify", exit=out.returncode,
                  found=f"trial {victim.number}: CORRUPT" in out.stdout)

    # -- the run ---------------------------------------------------------------------------------
    def schedule(self, seconds: float) -> list[tuple[float, str]]:
        """Every fault but the kills at a seeded time: database restarts spread over the run,
        the full disk in its second quarter, the corruption in its third."""
        plan = []
        if self.url:
            n = max(1, round(seconds / 1800)) + (1 if seconds >= 3600 else 0)
            for k in range(n):
                plan.append(((k + self.rng.uniform(0.3, 0.7)) * seconds / n, "db_restart"))
        plan.append((self.rng.uniform(0.25, 0.45) * seconds, "full_disk"))
        plan.append((self.rng.uniform(0.55, 0.75) * seconds, "corrupt"))
        return sorted(plan)

    def run_full_disk(self) -> int:
        """``--mode full-disk`` (module docstring)."""
        from campaigns.worker import budget_used

        self.setup()
        if self.mount is None:
            print("soak: the full-disk mode needs a tmpfs (root): nothing to test")
            return 1
        t0 = time.time()
        budget = self.args.solves
        folder, study = self.study()
        folder.set_budget(study, solves=budget)
        log_event(self.chaos, "start", mode="full-disk", storage=self.args.storage,
                  budget=budget, full_s=self.args.full_s)
        self.tend_workers(restart=False)
        end = t0 + 1800
        while budget_used(self.study()[1]) < budget // 3 and time.time() < end:
            self.tend_workers(restart=False)
            time.sleep(2)
        self.full_disk(hold=self.args.full_s, restart=False)
        while any(w is None or w.poll() is None for w in self.workers) and time.time() < end:
            self.tend_workers(restart=False)
            time.sleep(1)
        self.tend_workers(restart=False)
        return self.audit(budget, time.time() - t0)

    def run(self) -> int:
        if self.args.mode == "full-disk":
            return self.run_full_disk()
        from campaigns.worker import budget_used

        self.setup()
        seconds = 60 * self.args.minutes
        t0 = time.time()
        plan = self.schedule(seconds)
        next_kill = t0 + self.rng.uniform(self.args.kill_min, self.args.kill_max)
        log_event(self.chaos, "start", seed=self.args.seed, storage=self.args.storage,
                  minutes=self.args.minutes, plan=[(round(a), k) for a, k in plan])
        self.tend_workers(restart=True)
        while time.time() - t0 < seconds:
            now = time.time()
            if plan and now - t0 >= plan[0][0]:
                getattr(self, plan.pop(0)[1])()
            elif now >= next_kill:
                self.kill()
                next_kill = now + self.rng.uniform(self.args.kill_min, self.args.kill_max)
            self.tend_workers(restart=True)
            time.sleep(0.5)
        for _, kind in plan:  # faults the run was too short for (none, as scheduled)
            getattr(self, kind)()
        folder, study = self.study()
        budget = budget_used(study) + 4
        folder.set_budget(study, solves=budget)
        log_event(self.chaos, "chaos_over", budget=budget)
        end = time.time() + 1800
        while any(w is None or w.poll() is None or w.returncode != 0 for w in self.workers):
            if time.time() > end:
                print("soak: the workers did not finish the budget in 30 min")
                break
            self.tend_workers(restart=True)
            time.sleep(1)
        return self.audit(budget, time.time() - t0)

    # -- the audit -------------------------------------------------------------------------------
    def audit(self, budget: int, wall_s: float) -> int:
        from optuna.trial import TrialState

        from campaigns.folder import was_redone
        from campaigns.worker import budget_used

        violations: list[str] = []
        folder, study = self.study()
        trials = study.get_trials(deepcopy=False)
        corrupt = study.user_attrs.get("chicane:corrupt", {})
        complete = [t for t in trials if t.state == TrialState.COMPLETE
                    and str(t.number) not in corrupt and not t.user_attrs.get("refine")]
        by_state: dict[str, int] = {}
        for t in trials:
            key = t.state.name
            if t.state == TrialState.COMPLETE and str(t.number) in corrupt:
                key = "COMPLETE (corrupt, solved again)"
            elif t.state == TrialState.FAIL:
                key = "FAIL, re-queued" if t.user_attrs.get("requeued") else "FAIL"
            by_state[key] = by_state.get(key, 0) + 1
        if len(complete) != budget:
            # the trials that count against the budget without a completed solve, with why
            charged = [(t.number, t.state.name, t.user_attrs.get("fail_reason"))
                       for t in trials if t.state != TrialState.COMPLETE and t.params
                       and not (t.state == TrialState.FAIL and was_redone(t))
                       and not t.user_attrs.get("refine") and str(t.number) not in corrupt]
            violations.append(f"completed trials {len(complete)} != budget {budget}; charged "
                              f"without a completed solve: {charged}")
        if budget_used(study) != budget:
            violations.append(f"budget used {budget_used(study)} != budget {budget}")
        left = [t.number for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
        if left:
            violations.append(f"trials left running or queued: {left}")
        keys: dict = {}
        for t in complete:
            keys.setdefault(tuple(sorted(t.params.items())), []).append(t.number)
        dups = {k: v for k, v in keys.items() if len(v) > 1}
        if dups:
            violations.append(f"designs solved twice: {list(dups.values())}")
        # proposals that met another worker's claim on the same design (explore.claims.claim
        # in any sampler) and moved away from it: each would otherwise be solved twice
        claim_races = sum(1 for t in trials if t.system_attrs.get("chicane:claim_race"))
        requeues = sum(1 for t in trials if "retry_of" in t.user_attrs
                       or "resolve_of" in t.user_attrs)
        for t in trials:  # a re-queue copies the design of a trial that did not complete
            src = t.user_attrs.get("retry_of", t.user_attrs.get("resolve_of"))
            if src is not None and trials[src].params != t.params:
                violations.append(f"trial {t.number} re-queues trial {src} with other params")
        # the FAILs not re-queued, with their reasons (asks cut by an outage, or the design's)
        plain_fails = [{"trial": t.number, "params": bool(t.params),
                        "charged": bool(t.params) and not was_redone(t),
                        "reason": (t.user_attrs.get("fail_reason") or "")[:160]}
                       for t in trials if t.state == TrialState.FAIL
                       and not t.user_attrs.get("requeued")]
        no_reason = [t.number for t in trials
                     if t.state == TrialState.FAIL and not t.user_attrs.get("fail_reason")]
        if no_reason:
            violations.append(f"FAIL trials without a reason: {no_reason}")
        lost = self.lost_solves(trials)
        if lost:
            violations.append(f"completed solves lost: {sorted(lost)}")
        bad = self.bad_checksums(complete)
        if bad:
            violations.append(f"stored solves failing their checksums: {bad}")
        report_best, problem = self.best_trial_check()
        if problem:
            violations.append(problem)
        summary = {"mode": self.args.mode, "storage": self.args.storage, "seed": self.args.seed,
                   "minutes": self.args.minutes, "wall_s": round(wall_s), "budget": budget,
                   "faults": self.counts, "trials": by_state, "requeues_recorded": requeues,
                   "claim_races": claim_races, "plain_fails": plain_fails,
                   "solves_lost": len(lost), "duplicates": sum(len(v) - 1 for v in dups.values()),
                   "best_trial": report_best, "violations": violations}
        violations += self.fault_violations()
        tag = "" if self.args.mode == "chaos" else f"{self.args.mode}-"
        (self.out / f"soak-{tag}{self.args.storage}-{self.args.seed}.json").write_text(
            json.dumps(summary, indent=2))
        self.print_table(summary)
        return 1 if violations else 0

    def lost_solves(self, trials) -> list[int]:
        """Trials the workers' ledgers call complete (or lost) that are not COMPLETE."""
        from optuna.trial import TrialState

        lost = []
        for path in (self.root / "logs").glob("ledger-*.jsonl"):
            for line in path.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except ValueError:
                    continue  # a line cut by the full disk or a kill
                n = rec.get("trial")
                if rec.get("outcome") == "lost" or (
                        rec.get("outcome") == "complete"
                        and trials[n].state != TrialState.COMPLETE):
                    lost.append(n)
        return lost

    def bad_checksums(self, complete) -> list[tuple[int, str]]:
        """Every stored solve of ``complete`` against its checksums, from a fresh folder."""
        from campaigns.folder import CampaignFolder

        fresh = CampaignFolder.open(self.root)
        fresh.storage(self.url or None)
        bad = []
        for t in complete:
            try:
                fresh.verify_solve(self.root / Path(t.user_attrs["artifact"]).with_suffix(""),
                                   t.user_attrs.get("artifact_sha256"))
            except Exception as exc:  # noqa: BLE001 - every failure is a finding
                bad.append((t.number, str(exc).splitlines()[0]))
        return bad

    def best_trial_check(self) -> tuple[int | None, str | None]:
        """(the report's best trial, a violation or None): a fresh process reads the best
        trial, and the report, written by another, must name the same."""
        code = ("import json, sys; from campaigns.importance import feasible_trials; "
                "from campaigns.folder import CampaignFolder, load_study; "
                "f = CampaignFolder.open(sys.argv[1]); "
                "s = load_study(f, sys.argv[2] or None); "
                "b = min(feasible_trials(s), key=lambda t: t.value); print(b.number)")

        def run(cmd, timeout):  # a timed-out step is a violation in the table, not a crash
            try:
                return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                                      cwd=HERE)
            except subprocess.TimeoutExpired:
                return subprocess.CompletedProcess(cmd, -1, "", f"timed out after {timeout} s")

        fresh_best = run([sys.executable, "-c", code, str(self.root), self.url], 300)
        rep = run([sys.executable, "-c", "import sys; from campaigns.report import write_report; "
                   "print(write_report(sys.argv[1], storage_url=sys.argv[2] or None, "
                   "solve_preset=False))", str(self.root), self.url], self.args.report_timeout_s)
        page = Path(rep.stdout.strip().splitlines()[-1]) if rep.returncode == 0 else None
        m = re.search(r"Best lap [0-9.]+ s: trial (\d+)", page.read_text()) if page else None
        report_best = int(m.group(1)) if m else None
        if fresh_best.returncode != 0 or report_best is None or \
                int(fresh_best.stdout.strip()) != report_best:
            return report_best, (f"best trial: fresh process {fresh_best.stdout.strip() or '?'} "
                                 f"({fresh_best.stderr.strip()[-200:]}), report {report_best} "
                                 f"({rep.stderr.strip()[-200:]})")
        return report_best, None

    def fault_violations(self) -> list[str]:
        """The faults ``--require`` asked for and were not injected; in the full-disk mode
        also a worker that exited or was restarted, or a disk never filled."""
        out = []
        if self.args.mode == "full-disk":
            for k in ("worker_exited", "worker_restarted"):
                if self.counts[k]:
                    out.append(f"{k} = {self.counts[k]}: the workers were to wait out the full "
                               "disk by themselves")
            if not self.counts["full_disk"]:
                out.append("the disk was never filled")
        need = dict((k, int(v)) for k, v in (x.split("=") for x in self.args.require.split(",")
                                              if x)) if self.args.require else {}
        got = {"kill": self.counts["kill_worker"] + self.counts["kill_solver"],
               "restart": self.counts["db_restart"], "full": self.counts["full_disk"],
               "corrupt": self.counts["corrupt"]}
        for k, v in need.items():
            if got.get(k, 0) < v:
                out.append(f"faults injected: {k} = {got.get(k, 0)}, required {v}")
        return out

    @staticmethod
    def print_table(s: dict) -> None:
        what = (f"{s['minutes']} min of chaos" if s.get("mode", "chaos") == "chaos"
                else "one long full disk, no restarts")
        print(f"\nchaos soak: {s['storage']}, seed {s['seed']}, {what}, {s['wall_s']} s in "
              f"all, budget {s['budget']}")
        print("| faults injected | count |\n|---|---|")
        for k, v in s["faults"].items():
            print(f"| {k} | {v} |")
        print("| trials by outcome | count |\n|---|---|")
        for k, v in sorted(s["trials"].items()):
            print(f"| {k} | {v} |")
        print(f"| re-queues recorded | {s['requeues_recorded']} |")
        print(f"| completed solves lost | {s['solves_lost']} |")
        print(f"| designs solved twice | {s['duplicates']} |")
        print(f"| proposals moved off another worker's claim | {s.get('claim_races', 0)} |")
        for f in s.get("plain_fails", []):
            print(f"| FAIL trial {f['trial']} ({'charged' if f['charged'] else 'not charged'}) "
                  f"| {f['reason']} |")
        print("violations: " + ("none" if not s["violations"] else ""))
        for v in s["violations"]:
            print(f"  - {v}")

    def cleanup(self, keep: bool = False) -> None:
        for w in self.workers:
            if w is not None and w.poll() is None:
                w.kill()
                w.wait()
        self.chaos.close()
        if keep:
            print(f"soak: kept {self.base} (PostgreSQL still running: {self.url or 'none'})")
            return
        if self.pgdata is not None:
            pgserver.stop(self.pgdata, mode="immediate")
        if self.mount is not None:
            subprocess.run(["umount", "-l", str(self.mount)], check=False)
        shutil.rmtree(self.base, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("chaos", "full-disk"), default="chaos",
                    help="every fault (default), or only one long full disk")
    ap.add_argument("--solves", type=int, default=24, help="full-disk mode: the budget")
    ap.add_argument("--full-s", type=float, default=180.0,
                    help="full-disk mode: how long the disk stays full (default 180)")
    ap.add_argument("--minutes", type=float, default=5.0, help="chaos time (default 5)")
    ap.add_argument("--storage", choices=("postgresql", "journal"), default="postgresql")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sampler", default="surrogate")
    ap.add_argument("--kill-min", type=float, default=30.0)
    ap.add_argument("--kill-max", type=float, default=120.0)
    ap.add_argument("--lease-s", type=float, default=60.0)
    ap.add_argument("--disk-mb", type=int, default=None,
                    help="size of the campaign's tmpfs (default 30 MB per minute of chaos, at "
                         "least 256)")
    ap.add_argument("--require", default="", help="minimum faults, e.g. kill=40,restart=3")
    ap.add_argument("--report-timeout-s", type=float, default=900.0,
                    help="the audit's limit on writing the report (default 900)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--keep", action="store_true",
                    help="keep the campaign folder (and stop nothing else) when the audit fails")
    args = ap.parse_args(argv)
    soak = Soak(args)
    code = 1
    try:
        code = soak.run()
        return code
    finally:
        soak.cleanup(keep=args.keep and code != 0)


if __name__ == "__main__":
    sys.exit(main())

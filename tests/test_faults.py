"""Scale-out and faults, each with real worker processes, real 14-DOF solves (chicane-short,
20 m: about 1-10 s each) and a real storage: the journal file and PostgreSQL.

Marked ``faults`` (minutes in all): ``make test-faults``, a CI step of its own. PostgreSQL
comes from the ``pg_server`` fixture (tests/conftest.py).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState
from specs import TWO_VARIABLES, campaign_spec

from campaigns.campaign import run_campaign
from campaigns.folder import CampaignFolder
from campaigns.spec import load_spec
from campaigns.table import training_frame, trials_frame
from campaigns.worker import LEASE, WORKER, budget_used

pytestmark = pytest.mark.faults



def make_campaign(tmp_path, url="", *, name="f", solves=3, lease=6, time_limit=120, outage=120,
                  seed=1, root=None, warm=True):
    """A small campaign; ``warm=False``: every solve cold (about 7 s, long enough to be killed
    in the middle of one)."""
    path = tmp_path / f"{name}.toml"
    path.write_text(campaign_spec(
        name, solves=solves, design=TWO_VARIABLES, seed=seed, refine_top=0,
        evaluator={"time_limit_s": time_limit, "lease_s": lease, "warm_start": warm},
        storage={"outage_s": outage}))
    root = root or tmp_path / name
    CampaignFolder.create_or_open(load_spec(path), root, url)
    return path, root


def start_worker(root, url="", **env):
    cmd = [sys.executable, "-m", "campaigns.worker", str(root)] + ([url] if url else [])
    return subprocess.Popen(cmd, env=dict(os.environ, **env), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


_STORAGES: dict = {}


def study_of(root, url=""):
    folder = CampaignFolder.open(root)
    key = (str(root), url)
    if key not in _STORAGES:
        _STORAGES[key] = folder.storage(url or None)
    return optuna.load_study(study_name=folder.spec.name, storage=_STORAGES[key])


def wait_for(cond, timeout_s, what):
    t0 = time.time()
    while time.time() - t0 < timeout_s:
        out = cond()
        if out:
            return out
        time.sleep(0.3)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def worker_logs(root) -> str:
    return "".join(p.read_text() for p in (root / "logs").glob("worker-*.log"))


def completed(study):
    return {t.number: t for t in study.get_trials(deepcopy=False)
            if t.state == TrialState.COMPLETE}


def check_campaign(root, url, budget):
    """The invariants every campaign must end with: the budget of completed solves exactly,
    no design twice, every result stored and matching its checksums."""
    study = study_of(root, url)
    corrupt = study.user_attrs.get("chicane:corrupt", {})
    done = [t for t in completed(study).values() if str(t.number) not in corrupt]
    assert len(done) == budget, [(t.number, t.state) for t in study.trials]
    keys = [tuple(sorted(t.params.items())) for t in done]
    assert len(keys) == len(set(keys)), "a design was solved twice"
    folder = CampaignFolder.open(root)
    if url:
        folder.storage(url)
    for t in done:
        folder.verify_solve(folder.root / Path(t.user_attrs["artifact"]).with_suffix(""),
                            t.user_attrs["artifact_sha256"])
    assert budget_used(study) == budget
    return study


@pytest.fixture(params=["journal", "postgresql"])
def storage_url(request):
    return "" if request.param == "journal" else request.getfixturevalue("pg_url")


def _running_of(study, host):
    return [t for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
            if t.user_attrs.get(WORKER, "").startswith(host + ":")]


def test_worker_killed_mid_solve_is_reaped_when_its_lease_expires(tmp_path, storage_url):
    """SIGKILL one worker (supervisor and solver) during a solve on 'machine-a'; a worker on
    'machine-b' cannot see its processes, so only the expired lease tells it the trial is dead."""
    _, root = make_campaign(tmp_path, storage_url, solves=3, lease=6, warm=False)
    # the second solve hangs (test hook), so the SIGKILL lands mid-solve however loaded the
    # machine is: before, a solve that finished within the 1.5 s wait made this test flaky
    a = start_worker(root, storage_url, CHICANE_HOST="machine-a", CHICANE_FAULT="hang@2")
    try:
        victim = wait_for(lambda: completed(study_of(root, storage_url)) and _running_of(
            study_of(root, storage_url), "machine-a"), 600, "a solve to finish and another "
            "to start")[0]
        time.sleep(1.5)
        os.kill(a.pid, signal.SIGKILL)
    finally:
        a.wait(timeout=60)
    child = int(victim.user_attrs[WORKER].rpartition(":")[2])
    wait_for(lambda: not os.path.exists(f"/proc/{child}"), 10, "the solver process to die")
    killed_at = time.time()
    study = study_of(root, storage_url)
    before = {n: (t.params, t.value) for n, t in completed(study).items()}
    assert victim.number not in before
    b = start_worker(root, storage_url, CHICANE_HOST="machine-b")
    _, err = b.communicate(timeout=600)
    assert b.returncode == 0, err
    study = check_campaign(root, storage_url, 3)
    after = study.trials
    for n, (params, value) in before.items():  # nothing completed is lost or changed
        assert after[n].state == TrialState.COMPLETE
        assert (after[n].params, after[n].value) == (params, value)
    killed = after[victim.number]
    assert killed.state == TrialState.FAIL and killed.user_attrs["reaped"] is True
    assert "lease" in killed.user_attrs["fail_reason"]
    lease_end = killed.user_attrs[LEASE]
    assert killed.datetime_complete.timestamp() >= lease_end  # not reaped before expiry
    assert killed.datetime_complete.timestamp() >= killed_at
    redo = [t for t in after if t.user_attrs.get("retry_of") == victim.number]
    assert len(redo) == 1 and redo[0].state == TrialState.COMPLETE
    assert redo[0].params == victim.params


def test_killed_worker_on_this_host_is_reaped_at_once_on_resume(tmp_path):
    """Same host: the reaper sees that neither process is alive and does not wait."""
    spec_path, root = make_campaign(tmp_path, solves=3, lease=600, warm=False)
    a = start_worker(root, CHICANE_FAULT="hang@2")  # killed mid-solve, deterministically
    try:
        victim = wait_for(lambda: completed(study_of(root)) and [
            t for t in study_of(root).get_trials(deepcopy=False, states=(TrialState.RUNNING,))
            if t.user_attrs.get("chicane:supervisor") == a.pid], 600, "a second solve")[0]
        time.sleep(1.5)
        os.kill(a.pid, signal.SIGKILL)
    finally:
        a.wait(timeout=60)
    t0 = time.time()
    run_campaign(spec_path, root=root, workers=1, progress=False, refine=False)
    study = check_campaign(root, "", 3)
    killed = study.trials[victim.number]
    assert killed.state == TrialState.FAIL and "died during the solve" in killed.user_attrs[
        "fail_reason"]
    assert killed.datetime_complete.timestamp() - t0 < 120  # long before the 600 s lease


def test_four_workers_on_postgresql(tmp_path, pg_url):
    """Four workers on one PostgreSQL campaign: completed trials = solves performed, no two
    running trials share a design, the same best design read from any process."""
    spec_path, root = make_campaign(tmp_path, pg_url, name="four", solves=16, lease=30)
    proc = subprocess.Popen([sys.executable, "-m", "campaigns.cli", "campaign", "run",
                             str(spec_path), "--dir", str(root), "--workers", "4", "--storage",
                             pg_url, "--no-refine"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    samples = 0
    max_running = 0
    while proc.poll() is None:
        running = study_of(root, pg_url).get_trials(deepcopy=False, states=(TrialState.RUNNING,))
        keys = [tuple(sorted(t.params.items())) for t in running]
        assert len(keys) == len(set(keys)), "two running trials share a design"
        samples += 1
        max_running = max(max_running, len(running))
        time.sleep(0.5)
    assert proc.returncode == 0, proc.stderr.read()
    assert max_running >= 3 and samples > 10  # the workers did run side by side
    study = check_campaign(root, pg_url, 16)
    ledgers = list((root / "logs").glob("ledger-*.jsonl"))
    lines = [json.loads(x) for p in ledgers for x in p.read_text().splitlines()]
    assert len({p.name.rsplit("-", 1)[1] for p in ledgers}) >= 4  # four solver processes
    assert sum(x["outcome"] == "complete" for x in lines) == len(completed(study)) == 16
    assert len({x["trial"] for x in lines}) == len(lines)  # each trial solved once
    code = ("import json, optuna, sys; from campaigns.storage import open_storage; "
            "s = optuna.load_study(study_name='four', storage=open_storage(sys.argv[1])); "
            "b = s.best_trial; print(json.dumps([b.number, b.value, b.params]))")
    readers = [subprocess.Popen([sys.executable, "-c", code, pg_url], stdout=subprocess.PIPE,
                                text=True) for _ in range(4)]
    seen = {r.communicate(timeout=120)[0].strip() for r in readers}
    best = study.best_trial
    assert seen == {json.dumps([best.number, best.value, best.params])}


_GATE_CHILD = """
import sys, time
from campaigns.folder import CampaignFolder
from campaigns.worker import BudgetGate
folder = CampaignFolder.open(sys.argv[1])
folder.storage(sys.argv[2] or None)
gate = BudgetGate(folder, folder.spec.name)
print("waiting", flush=True)
gate.acquire()
print(repr(time.time()), flush=True)
if sys.argv[3] == "hold":
    time.sleep(3600)
gate.release()
"""


def _gate_child(root, url, mode):
    """The child process, with ``.next_line()``: its next output line, read by a thread, or a
    test failure after 120 s (a lock that is never released fails the test, never hangs it)."""
    import queue
    import threading

    proc = subprocess.Popen([sys.executable, "-c", _GATE_CHILD, str(root), url, mode],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stdout], daemon=True).start()

    def next_line(timeout: float = 120.0) -> str:
        try:
            return lines.get(timeout=timeout)
        except queue.Empty:
            proc.kill()
            pytest.fail(f"budget-lock child ({mode}): no output within {timeout:g} s")

    proc.next_line = next_line
    return proc


def test_budget_gate_excludes_other_processes_and_dies_with_its_holder(tmp_path, storage_url):
    """The budget lock (file lock beside the journal, advisory lock on PostgreSQL): while this
    process holds it, another process's acquire waits, and gets it only after the release;
    a holder that is SIGKILLed releases it (the kernel or the server drops it)."""
    from campaigns.worker import BudgetGate

    _, root = make_campaign(tmp_path, storage_url, name="gate")
    folder = CampaignFolder.open(root)
    folder.storage(storage_url or None)
    gate = BudgetGate(folder, folder.spec.name)
    gate.acquire()
    other = _gate_child(root, storage_url, "release")
    assert other.next_line().strip() == "waiting"
    time.sleep(2.0)  # long enough for the other process to have taken a free lock
    released_at = time.time()
    gate.release()
    got_at = float(other.next_line())
    assert other.wait(timeout=60) == 0, other.stderr.read()
    assert got_at >= released_at  # it waited for the release
    holder = _gate_child(root, storage_url, "hold")
    assert holder.next_line().strip() == "waiting"
    float(holder.next_line())  # holds it now
    holder.kill()
    holder.wait()
    waiter = _gate_child(root, storage_url, "release")
    assert waiter.next_line().strip() == "waiting"
    float(waiter.next_line())  # acquired after the holder died
    assert waiter.wait(timeout=60) == 0, waiter.stderr.read()
    gate.close()


def _exact_budget_run(tmp_path, url, run: int) -> None:
    """Four workers (two of them playing another machine) started together on a budget of 6,
    each with a second between its budget count and its ask (``CHICANE_CLAIM_DELAY_S``: the
    race window made wide, so that an unlocked count-then-ask overruns nearly every time):
    sampled every 0.2 s, completed + running never exceeds 6; at the end exactly 6 completed
    trials, each design once, nothing running or queued."""
    _, root = make_campaign(tmp_path, url, name=f"exact{run}", solves=6, lease=30, seed=run)
    workers = [start_worker(root, url, CHICANE_HOST=f"machine-{'ab'[i % 2]}",
                            CHICANE_CLAIM_DELAY_S="1.0") for i in range(4)]
    peak = 0
    while any(w.poll() is None for w in workers):
        study = study_of(root, url)
        live = [t for t in study.get_trials(deepcopy=False)
                if t.state in (TrialState.COMPLETE, TrialState.RUNNING)]
        peak = max(peak, len(live))
        assert len(live) <= 6, f"run {run}: {len(live)} trials completed or running, budget 6"
        time.sleep(0.2)
    for w in workers:
        assert w.returncode == 0, w.stderr.read()
    study = check_campaign(root, url, 6)  # exactly 6 completed, each design once, checksums
    assert [t.state for t in study.get_trials(deepcopy=False)] == [TrialState.COMPLETE] * 6
    assert peak == 6


@pytest.mark.parametrize("run", range(5))
def test_four_workers_spend_a_budget_of_six_exactly(tmp_path, run, request):
    """Each worker claims its solve against the budget under the budget lock (an advisory
    lock on PostgreSQL, a file lock beside the journal). Without it, four workers that count
    at the same moment all see room and overrun the budget by up to three (measured on the
    code before the lock, with the same one-second window: the budget overran).
    Five runs: the journal in runs 0, 2, 4, PostgreSQL in runs 1 and 3."""
    url = request.getfixturevalue("pg_url") if run % 2 else ""
    _exact_budget_run(tmp_path, url, run)


@pytest.mark.parametrize("sampler", ["gp", "tpe"])
def test_four_workers_with_optunas_samplers_never_solve_one_design_twice(tmp_path, sampler):
    """Optuna's GPSampler and TPE in a campaign of four workers (a second between budget count
    and ask, ``CHICANE_CLAIM_DELAY_S``, so that the workers sample side by side), 3 start-up
    designs, then model proposals on a 1-D box whose optimum is near its bound: every design
    is claimed under the budget gate (explore.claims), so the 10 completed solves are 10
    designs and each trial's claim equals its params. With the claims switched off the last
    assertion fails (no claim); in the runs tried the samplers did not happen to repeat a
    design here, so that a repeat is moved is shown on a sampler that always repeats
    (tests/test_claims.py)."""
    path = tmp_path / "c.toml"
    path.write_text(campaign_spec(
        f"claims-{sampler}", solves=10, design={"cpsr": [2.0, 5.0]}, seed=3, refine_top=0,
        sampler=sampler, n_startup=3,
        evaluator={"time_limit_s": 120, "lease_s": 30, "warm_start": True}))
    root = tmp_path / "c"
    CampaignFolder.create_or_open(load_spec(path), root, "")
    workers = [start_worker(root, "", CHICANE_CLAIM_DELAY_S="1.0") for _ in range(4)]
    for w in workers:
        assert w.wait(timeout=900) == 0, w.stderr.read()
    study = check_campaign(root, "", 10)  # 10 completed, each design once, checksums
    for t in completed(study).values():
        assert t.system_attrs["chicane:design"] == t.params


def test_database_restart_while_workers_run(tmp_path, pg_server, pg_url):
    spec_path, root = make_campaign(tmp_path, pg_url, name="restart", solves=8, lease=30,
                                    outage=180)
    proc = subprocess.Popen([sys.executable, "-m", "campaigns.cli", "campaign", "run",
                             str(spec_path), "--dir", str(root), "--workers", "2", "--storage",
                             pg_url, "--no-refine"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: len(completed(study_of(root, pg_url))) >= 2, 600, "two solves")
        before = {n: (t.params, t.value) for n, t in completed(study_of(root, pg_url)).items()}
        # down until a worker has met the outage (a fixed 8 s could fall inside solves that
        # touch no storage: seen in 1 of 4 runs), then up again
        pg_server.stop()
        try:
            wait_for(lambda: "storage unreachable" in worker_logs(root), 300,
                     "a worker to meet the outage")
        finally:
            pg_server.start()
        _, err = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    study = check_campaign(root, pg_url, 8)
    for n, (params, value) in before.items():
        assert (study.trials[n].params, study.trials[n].value) == (params, value)
    assert "storage unreachable" in worker_logs(root)  # the workers did meet the outage


def test_database_down_too_long_stops_the_worker_cleanly(tmp_path, pg_server, pg_url):
    _, root = make_campaign(tmp_path, pg_url, name="down", solves=6, lease=30, outage=6)
    w = start_worker(root, pg_url)
    try:
        wait_for(lambda: len(completed(study_of(root, pg_url))) >= 1, 600, "a solve")
        before = {n: (t.params, t.value) for n, t in completed(study_of(root, pg_url)).items()}
        pg_server.stop()
        _, err = w.communicate(timeout=300)
    finally:
        if w.poll() is None:
            w.kill()
        pg_server.start()
    assert w.returncode == 3, err
    assert "unreachable for" in err and "limit 6 s" in err and "\n" not in err.strip()
    # it rode the outage out for its whole budget, then stopped by itself (communicate's
    # timeout above is the "not forever"); no wall-clock bound on the test's own timing
    waited = float(err.split("unreachable for ")[1].split(" s")[0])
    assert waited >= 6.0
    study = study_of(root, pg_url)
    for n, (params, value) in before.items():  # nothing completed is lost
        assert (study.trials[n].params, study.trials[n].value) == (params, value)


def test_solver_process_abort_fails_the_trial_and_the_campaign_goes_on(tmp_path):
    _, root = make_campaign(tmp_path, solves=3)
    w = start_worker(root, CHICANE_FAULT="abort@2")
    _, err = w.communicate(timeout=600)
    assert w.returncode == 0, err
    study = check_campaign(root, "", 3)
    failed = [t for t in study.trials if t.state == TrialState.FAIL]
    assert len(failed) == 1
    assert "SIGABRT" in failed[0].user_attrs["fail_reason"]
    redo = [t for t in study.trials if t.user_attrs.get("retry_of") == failed[0].number]
    assert len(redo) == 1 and redo[0].state == TrialState.COMPLETE
    # an abort under a live supervisor may be the design's doing: it counts toward the
    # design's crash limit (a SIGKILL or a worker's death would not)
    assert redo[0].user_attrs["crashes"] == 1 and redo[0].user_attrs["redo"] == 1


def test_a_hung_solve_is_killed_at_its_time_limit_and_the_campaign_goes_on(tmp_path):
    _, root = make_campaign(tmp_path, solves=3, time_limit=30)  # a cold solve takes ~8 s
    w = start_worker(root, CHICANE_FAULT="hang@2")
    _, err = w.communicate(timeout=600)
    assert w.returncode == 0, err
    study = study_of(root)
    failed = [t for t in study.trials if t.state == TrialState.FAIL]
    assert len(failed) == 1
    reason = failed[0].user_attrs["fail_reason"]
    assert "exceeded its time limit" in reason and "limit 30 s + 10 s grace" in reason
    assert failed[0].user_attrs["requeued"] is False  # a design that hangs is not retried
    assert len(completed(study)) == 2 and budget_used(study) == 3


def test_ipopt_wall_time_limit_is_a_failed_trial_with_the_reason(tmp_path):
    _, root = make_campaign(tmp_path, solves=2, time_limit=0.3)
    w = start_worker(root)
    _, err = w.communicate(timeout=600)
    assert w.returncode == 0, err
    study = study_of(root)
    assert [t.state for t in study.trials] == [TrialState.FAIL] * 2
    for t in study.trials:
        # the first attempt ran into the limit (IPOPT's wall time or the watch's deadline,
        # whichever checks first), and the loop's retry was refused: the limit is the trial's
        reason = t.user_attrs["fail_reason"]
        assert "Maximum_WallTime_Exceeded" in reason or "deadline" in reason, reason
        assert "no retry" in reason and "of the trial's 0.3 s limit left" in reason, reason
        assert t.user_attrs["attempts"] == 2
        assert {r["layer"] for r in t.user_attrs["ipopt_attempts"]} == {0}
        # the limit is the trial's: its runs together stay within it, give or take the one
        # iteration (well under a second on this short track) at which the watch checks
        assert sum(r["seconds"] for r in t.user_attrs["ipopt_attempts"]) <= 0.3 + 5.0


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


@pytest.fixture
def small_disk(tmp_path):
    mnt = tmp_path / "disk"
    mnt.mkdir()
    ok = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=6m", "tmpfs", str(mnt)],
                        capture_output=True).returncode == 0
    if not ok:
        pytest.skip("cannot mount a small tmpfs here (needs root and CAP_SYS_ADMIN)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_full_disk_never_tears_the_journal(tmp_path, small_disk):
    """A journal append that meets a full disk is a one-line error and leaves the journal as
    it was: Optuna's own backend left part of the line behind, the next append was glued to
    it and the campaign could no longer be read (found by bench/soak.py)."""
    from campaigns.errors import CampaignError
    from campaigns.storage import open_storage

    study = optuna.create_study(study_name="j", storage=open_storage("", small_disk))
    study.optimize(lambda t: t.suggest_float("x", 0.0, 1.0), n_trials=3)
    filler = small_disk / "filler"
    with open(filler, "wb") as fh:  # leave 64 kB, less than the attribute below
        free = os.statvfs(small_disk).f_bavail * os.statvfs(small_disk).f_frsize
        fh.write(b"\0" * max(free - 64 * 1024, 0))
    size = (small_disk / "study.journal").stat().st_size
    with pytest.raises(CampaignError, match="the disk is full"):
        study.set_user_attr("big", "x" * 1_000_000)
    assert (small_disk / "study.journal").stat().st_size == size  # nothing half-written
    filler.unlink()
    study.set_user_attr("small", 1)  # the next append, after space was freed
    again = optuna.load_study(study_name="j", storage=open_storage("", small_disk))
    assert [t.value for t in again.trials] == [t.value for t in study.trials]
    assert again.user_attrs == {"small": 1}


def _fill(disk, leave_kb: int):
    """Fill ``disk`` but ``leave_kb`` kB (room for the start probe and journal lines, not for
    a solve's files); the filler's path."""
    filler = disk / "filler"
    with open(filler, "wb") as fh:
        free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
        fh.write(b"\0" * max(free - leave_kb * 1024, 0))
    return filler


def test_full_disk_and_read_only_folder(tmp_path, small_disk):
    """A read-only folder is a one-line error at start that changes nothing; a disk that stays
    full beyond the campaign's ``outage_s`` (8 s here) is a one-line error after the wait,
    with the completed trial and its stored solve intact, no partial file, the trial failed
    for the disk and re-queued; with space again the campaign finishes."""
    spec_path, root = make_campaign(tmp_path, solves=1, root=small_disk / "c", outage=8)
    w = start_worker(root)
    _, err = w.communicate(timeout=600)
    assert w.returncode == 0, err
    first = completed(study_of(root))
    assert len(first) == 1
    before = _tree(root)
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    try:
        w = start_worker(root)
        _, err = w.communicate(timeout=120)
    finally:
        subprocess.run(["mount", "-o", "remount,rw", str(small_disk)], check=True)
    assert w.returncode == 2 and "read-only" in err, err
    assert len(err.strip().splitlines()) == 1
    assert _tree(root) == before
    folder = CampaignFolder.open(root)
    folder.set_budget(study_of(root), solves=3)
    filler = _fill(small_disk, 24)
    w = start_worker(root)
    _, err = w.communicate(timeout=600)
    assert w.returncode == 2 and "the disk stayed full for" in err, err
    assert "(limit 8 s)" in err.strip().splitlines()[-1]
    filler.unlink()
    study = study_of(root)
    for n, t in first.items():
        assert study.trials[n].state == TrialState.COMPLETE and study.trials[n].value == t.value
    assert not list((root / "solves").glob("*.tmp"))
    hit = [t for t in study.trials if t.state == TrialState.FAIL]
    assert len(hit) == 1 and "the disk stayed full" in hit[0].user_attrs["fail_reason"]
    assert hit[0].user_attrs["requeued"] is True  # not the design's fault: solved again
    w = start_worker(root)  # space again: the campaign finishes
    _, err = w.communicate(timeout=600)
    assert w.returncode == 0, err
    check_campaign(root, "", 3)


def test_a_full_disk_is_waited_out_and_the_campaign_goes_on_by_itself(tmp_path, small_disk):
    """The disk fills while a worker runs (room for the journal, not for a solve's files): the
    worker logs that the disk is full and waits (within ``outage_s``, 300 s) instead of
    exiting; 10 s after its first warning the space returns, and the same process finishes
    the budget: exit 0, 3 solves, none failed, none twice, every solve stored and intact."""
    spec_path, root = make_campaign(tmp_path, solves=3, root=small_disk / "c", outage=300)
    filler = _fill(small_disk, 24)
    err_path = tmp_path / "worker.err"

    def logs() -> str:
        return "".join(p.read_text(errors="replace") for p in (root / "logs").glob("*.log"))

    with open(err_path, "w") as err_fh:
        w = subprocess.Popen([sys.executable, "-m", "campaigns.worker", str(root)],
                             stdout=subprocess.DEVNULL, stderr=err_fh, text=True)
        try:
            deadline = time.time() + 300
            while "the disk is full while" not in logs():
                assert w.poll() is None, err_path.read_text() + logs()
                assert time.time() < deadline, "the worker never met the full disk"
                time.sleep(0.5)
            time.sleep(10)
            assert w.poll() is None, err_path.read_text()  # still waiting, not exited
            filler.unlink()
            assert w.wait(timeout=600) == 0, err_path.read_text() + logs()
        finally:
            if w.poll() is None:
                w.kill()
    study = check_campaign(root, "", 3)
    assert not [t for t in study.trials if t.state == TrialState.FAIL]
    assert not list((root / "solves").glob("*.tmp"))


def test_corrupted_result_is_detected_reported_and_solved_again(tmp_path, storage_url):
    spec_path, root = make_campaign(tmp_path, storage_url, solves=3)
    run_campaign(spec_path, root=root, storage_url=storage_url or None, progress=False,
                 refine=False)
    study = check_campaign(root, storage_url, 3)
    victim = study.trials[1]
    pq = root / "solves" / "trial-000001.parquet"
    if storage_url:  # damage the database's copy; the local cache then does not help
        import sqlalchemy as sa

        from campaigns.storage import sqlalchemy_url

        eng = sa.create_engine(sqlalchemy_url(storage_url))
        with eng.begin() as conn:
            conn.execute(sa.text("UPDATE chicane_artifact SET data = substring(data from 1 "
                                 "for 1000) WHERE name = 'trial-000001.parquet'"))
        eng.dispose()
        pq.unlink()
    else:
        data = bytearray(pq.read_bytes())
        data[len(data) // 2] ^= 0xFF
        pq.write_bytes(bytes(data))
    cmd = [sys.executable, "-m", "campaigns.cli", "campaign", "verify", str(root)] + (
        ["--storage", storage_url] if storage_url else [])
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stderr
    assert "trial 1: CORRUPT" in out.stdout and "checksum" in out.stdout
    run_campaign(spec_path, root=root, storage_url=storage_url or None, progress=False,
                 refine=False)
    study = check_campaign(root, storage_url, 3)
    redo = [t for t in study.trials if t.user_attrs.get("resolve_of") == 1]
    assert len(redo) == 1 and redo[0].state == TrialState.COMPLETE
    assert redo[0].params == victim.params
    frame = trials_frame(study, load_spec(spec_path))
    assert frame.set_index("trial").loc[1, "outcome"] == "corrupt"
    assert 1 not in set(training_frame(frame, load_spec(spec_path))["trial"])

"""A campaign worker: a plain process that asks the study for designs and solves them.

Started by ``chicane campaign run`` (several per machine), ``chicane campaign worker`` (another
machine, a batch scheduler, systemd) or directly with ``python -m campaigns.worker DIR``. It
builds the NLP once and solves until the budget (solves or the deadline) is spent or it gets
SIGTERM, which it honours after the running solve. Before each ask it reaps trials left RUNNING
by dead workers (same host: the process is gone; any host: no heartbeat for longer than two
time limits plus five minutes), marks them FAIL with the reason and re-queues their design, so
an interrupted solve is redone and nothing completed is repeated.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
import time
from pathlib import Path

import numpy as np
import optuna
from optuna.trial import TrialState

__all__ = ["run_worker", "reap_dead_trials", "budget_used", "make_campaign_sampler",
           "distributions_of"]

WORKER = "chicane:worker"
STARTED = "chicane:started"
log = logging.getLogger("chicane.worker")


def distributions_of(spec) -> dict:
    from optuna.distributions import CategoricalDistribution, FloatDistribution

    out = {}
    for d in spec.design:
        out[d.name] = (CategoricalDistribution(list(d.choices)) if d.categorical else
                       FloatDistribution(d.low, d.high, log=d.scale == "log"))
    for k, vals in spec.grid.items():
        out[k] = CategoricalDistribution(list(vals))
    return out


def make_campaign_sampler(spec):
    """The campaign's sampler for this worker process.

    Workers of one campaign must not draw the same random numbers (a resumed or second worker
    seeded like the first would propose the first worker's designs again), so the random
    streams are seeded from the spec's seed and this process's id. The surrogate sampler's
    Sobol start-up design stays the spec seed's: it is indexed by trial number, one sequence
    shared by every worker.
    """
    from explore import make_sampler

    worker_seed = int(np.random.SeedSequence([spec.seed, os.getpid(),
                                              int(time.time() * 1e3) % 2**31]).generate_state(1)[0])
    if spec.sampler == "grid":  # the grid points are queued trials; nothing left to sample
        return optuna.samplers.RandomSampler(seed=worker_seed)
    dists = distributions_of(spec)
    if spec.sampler == "surrogate":
        sampler = make_sampler("surrogate", dists, spec.seed, n_startup_trials=spec.n_startup,
                               model_options=spec.surrogate or None)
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


def reap_dead_trials(study, stale_after_s: float) -> list[int]:
    """FAIL the RUNNING trials of dead workers and re-queue their designs; returns numbers."""
    host = socket.gethostname()
    reaped = []
    now = time.time()
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        who = t.user_attrs.get(WORKER)
        started = t.user_attrs.get(STARTED, now)
        dead = False
        if who:
            h, _, pid = who.rpartition(":")
            dead = (h == host and pid.isdigit() and not _alive(int(pid)))
        if not dead and now - started > stale_after_s:
            dead = True
        if not dead:
            continue
        try:
            study._storage.set_trial_user_attr(t._trial_id, "fail_reason",
                                               f"worker {who} died during the solve")
            study._storage.set_trial_user_attr(t._trial_id, "reaped", True)
            study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        except Exception:  # noqa: BLE001 - another worker reaped it first
            continue
        study.enqueue_trial(dict(t.params), user_attrs={"retry_of": t.number},
                            skip_if_exists=False)
        reaped.append(t.number)
    return reaped


def budget_used(study) -> int:
    """Solves that count against the budget: finished (not reaped), running, not refinements."""
    n = 0
    for t in study.get_trials(deepcopy=False):
        if t.system_attrs.get("chicane:proposal") == "refine" or t.user_attrs.get("refine"):
            continue
        if t.state == TrialState.COMPLETE or t.state == TrialState.RUNNING:
            n += 1
        elif t.state == TrialState.FAIL and not t.user_attrs.get("reaped"):
            n += 1
    return n


def run_worker(root, storage_url: str | None = None, *, max_solves: int | None = None) -> int:
    """Solve designs of the campaign in ``root`` until the budget is spent; returns solves."""
    import torch

    from explore import evaluate_trial

    from .evaluator import LapTimeEvaluator
    from .folder import CampaignFolder

    torch.set_num_threads(1)
    folder = CampaignFolder.open(root)
    spec = folder.spec
    logging.basicConfig(
        filename=str(folder.root / "logs" / f"worker-{socket.gethostname()}-{os.getpid()}.log"),
        level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    stop = {"flag": False}

    def on_term(signum, frame):  # noqa: ARG001
        stop["flag"] = True
        log.info("SIGTERM: stopping after the running solve")

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the parent, which asks us
    storage = folder.storage(storage_url)
    study = optuna.load_study(study_name=spec.name, storage=storage,
                              sampler=make_campaign_sampler(spec))
    dists = distributions_of(spec)
    evaluator = LapTimeEvaluator(spec, folder)
    me = f"{socket.gethostname()}:{os.getpid()}"
    stale = 2 * spec.time_limit_s + 300
    done = 0
    log.info("worker %s started on %s", me, folder.root)
    while not stop["flag"]:
        if max_solves is not None and done >= max_solves:
            break
        reaped = reap_dead_trials(study, stale)
        if reaped:
            log.info("reaped trials %s of dead workers; their designs are re-queued", reaped)
        if folder.deadline is not None and time.time() >= folder.deadline:
            break
        solves = folder.identity.get("solves", spec.solves)
        if solves is not None and budget_used(study) >= solves:
            waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
            if not waiting:
                break
        trial = study.ask(dists)
        trial.set_user_attr(WORKER, me)
        trial.set_user_attr(STARTED, time.time())
        stem = folder.solve_stem(trial.number)

        def objective(params, attempt=0, _trial=trial, _stem=stem):
            return evaluator.solve(params, attempt=attempt, stem=_stem, trial=_trial)

        t0 = time.perf_counter()
        try:
            outcome = evaluate_trial(study, trial, objective)
        except Exception:
            log.exception("trial %d raised", trial.number)
            raise
        done += 1
        log.info("trial %d: %s in %.1f s", trial.number, outcome, time.perf_counter() - t0)
    log.info("worker %s stops after %d solves", me, done)
    return done


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m campaigns.worker DIR [STORAGE_URL]", file=sys.stderr)
        return 2
    run_worker(Path(argv[0]), argv[1] if len(argv) > 1 else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())

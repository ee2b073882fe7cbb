"""A campaign worker: a supervisor process and the solver process it runs.

Started by ``chicane campaign run`` (several per machine), ``chicane campaign worker`` (another
machine, a batch scheduler, systemd) or directly with ``python -m campaigns.worker DIR``.

One module per job, each saying in its docstring what it owns and what it may touch:

* :mod:`.supervisor`: the small process that starts the solver process, renews the leases of
  its trials, kills it on a time-limit overrun, records a crashed solve and restarts it;
* :mod:`.solver`: the solver process, which builds the NLP once and claims, solves and
  reports designs until the budget is spent;
* :mod:`.budget`: what counts against the budget, and the lock that makes a claim atomic
  (completed + running never exceeds ``budget.solves``, with any number of workers on any
  number of machines);
* :mod:`.leases`: how a dead worker's trial is found, failed and re-queued (once);
* :mod:`.sampling`: the campaign's sampler in a worker process;
* :mod:`.common`: the trial attributes, exit statuses, host name and logging they share.

A worker killed as a whole (SIGKILL, a lost machine) leaves its trial RUNNING with a lease
that is no longer renewed; before each claim every solver process reaps such trials: on its own
host when neither process is alive (at once), on any host when the lease has expired and the
reaper itself has been connected to the storage for a whole lease (so an outage that stopped
renewals everywhere is not mistaken for death). A reaped trial is FAIL with the reason and its
design re-queued (at most three interruptions of one design in a row).

Storage calls of both processes are retried through outages (:func:`campaigns.storage.retrying`;
``[storage] outage_s`` in the spec, default 600 s); a longer outage stops the worker with a
one-line message. Every finished trial appends a line to ``logs/ledger-HOST-PID.jsonl``
(trial, outcome, time spent in storage, sampling and solving). ``CHICANE_HOST`` overrides the
host name a worker records (to play several machines on one).
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import CampaignError
from .budget import BudgetGate, budget_used
from .common import EXIT_INPUT, LEASE, STARTED, WORKER, host_name
from .leases import reap_dead_trials
from .sampling import distributions_of, make_campaign_sampler
from .supervisor import run_worker

__all__ = ["run_worker", "reap_dead_trials", "budget_used", "BudgetGate",
           "make_campaign_sampler", "distributions_of", "host_name", "main", "WORKER", "LEASE",
           "STARTED"]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        from .solver import child_main

        root, url = argv[1], argv[2] if len(argv) > 2 else ""
        max_solves = int(argv[3]) if len(argv) > 3 and argv[3] else None
        return child_main(Path(root), url or None, max_solves)
    if not argv:
        print("usage: python -m campaigns.worker DIR [STORAGE_URL]", file=sys.stderr)
        return 2
    try:
        return run_worker(Path(argv[0]), argv[1] if len(argv) > 1 else None)
    except CampaignError as exc:
        print(f"chicane worker: {exc}", file=sys.stderr)
        return EXIT_INPUT

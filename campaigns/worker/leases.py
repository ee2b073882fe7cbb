"""Leases and reaping: how a trial of a dead worker is found, failed and queued again.

Owns: the rule that judges a RUNNING trial dead (its processes are gone on this host, or its
lease expired while the judge itself could see the storage) and the FAIL-and-re-queue of such a
trial. May touch: the RUNNING trial's state and attributes, and the queue (one WAITING copy of
the design, ``retry_of`` = the dead trial's number). A design is queued again after at most
``MAX_REDO`` interruptions in a row, of which at most ``MAX_DESIGN_CRASHES`` may be crashes of
its solver process: a worker's death, an expired lease, a lost reply or a full disk says
nothing about the design, a solver that dies under its live supervisor (other than by SIGKILL,
which is the operator's or the kernel's) may. The supervisor renews leases; this module only
reads them.

The FAIL is the arbitration: of a worker's late ``tell`` and a reaper, whoever finishes the
trial first wins and the other backs off, so a design is re-queued only by the winner. The
FAIL and the re-queue happen under the budget gate (:mod:`.budget`), so no fresh design takes
the budget slot the re-queued one is owed; and a design is never queued twice for one trial
(a trial that already has its ``retry_of`` copy is not re-queued again).
"""

from __future__ import annotations

import time

import optuna
from optuna.trial import TrialState

from .common import LEASE, STARTED, SUPERVISOR, WORKER, alive, host_name

__all__ = ["fail_and_requeue", "reap_dead_trials", "may_requeue", "requeue_attrs", "MAX_REDO",
           "MAX_DESIGN_CRASHES"]

#: a design whose solve was interrupted (its worker died, its result could not be stored, its
#: solver process crashed) is queued again after at most this many interruptions in a row. A
#: kill says nothing about the design, so this only bounds the work lost to a design that
#: somehow takes its whole worker down every time (the 2-hour soak, at 3, charged one design
#: that random worker kills had interrupted 4 times in a row)
MAX_REDO = 10

#: of those interruptions, at most this many may be crashes of the solver process under a live
#: supervisor (a signal other than SIGKILL, or an exit status): a design that crashes the
#: solver every time must not be tried for ever
MAX_DESIGN_CRASHES = 3


def redo_depth(t) -> int:
    """How many interrupted solves of this design came before trial ``t``."""
    return int(t.user_attrs.get("redo", 1 if "retry_of" in t.user_attrs else 0))


def crash_depth(t) -> int:
    """How many of those were crashes of the solver process (see ``MAX_DESIGN_CRASHES``)."""
    return int(t.user_attrs.get("crashes", 0))


def may_requeue(t, *, crashed: bool = False) -> bool:
    """Whether trial ``t``'s design is queued again after this interruption (``crashed``: its
    solver process crashed while its supervisor lived)."""
    return (redo_depth(t) < MAX_REDO and crash_depth(t) + crashed <= MAX_DESIGN_CRASHES
            and len(t.params) > 0)


def requeue_attrs(t, *, crashed: bool = False) -> dict:
    """The user attributes of the queued copy of interrupted trial ``t``."""
    return {"retry_of": t.number, "redo": redo_depth(t) + 1,
            "crashes": crash_depth(t) + bool(crashed)}


def _has_retry(study, number: int) -> bool:
    return any(t.user_attrs.get("retry_of") == number for t in study.get_trials(deepcopy=False))


def fail_and_requeue(study, t, reason: str, *, requeue: bool = True, crashed: bool = False,
                     unsolved: bool = False, gate=None) -> bool:
    """FAIL running trial ``t`` with ``reason``; re-queue its design unless it was interrupted
    too often in a row (:func:`may_requeue`; ``crashed``: this interruption is a crash of its
    solver process). ``unsolved``: the caller knows nothing was solved for it (marked so, it
    never counts against the budget, whatever params Optuna stored before the failure). False
    when another process finished it first. ``gate``: the budget gate, held across both steps
    (acquired here unless the caller holds it)."""
    storage = study._storage
    again = requeue and may_requeue(t, crashed=crashed)
    # a queued design that was popped but never given (its ask's reply was lost): queued
    # again as it was, since nothing was solved
    popped = None if t.params else t.system_attrs.get("fixed_params")
    if gate is not None:
        gate.acquire()
    try:
        try:
            storage.set_trial_user_attr(t._trial_id, "fail_reason", reason)
            storage.set_trial_user_attr(t._trial_id, "reaped", True)
            storage.set_trial_user_attr(t._trial_id, "requeued", again or bool(popped))
            if unsolved:
                storage.set_trial_user_attr(t._trial_id, "unsolved", True)
            storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        except (RuntimeError, ValueError, optuna.exceptions.UpdateFinishedTrialError):
            return False  # finished meanwhile (told, or reaped by another worker)
        if again and not _has_retry(study, t.number):
            study.enqueue_trial(dict(t.params), user_attrs=requeue_attrs(t, crashed=crashed),
                                skip_if_exists=False)
        elif popped:
            keep = {k: t.user_attrs[k] for k in ("retry_of", "redo", "crashes", "resolve_of")
                    if k in t.user_attrs}
            study.enqueue_trial(dict(popped), user_attrs=keep, skip_if_exists=False)
        return True
    finally:
        if gate is not None:
            gate.release()


def reap_dead_trials(study, lease_s: float, *, judge_leases: bool = True, gate=None) -> list[int]:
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
            if h == host and pid.isdigit() and not alive(int(pid)) and not (
                    isinstance(sup, int) and alive(sup)):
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
        if fail_and_requeue(study, t, reason, gate=gate):
            reaped.append(t.number)
    return reaped



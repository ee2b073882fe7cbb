"""The solve budget: what counts against it, and the lock that makes a claim on it atomic.

Owns: :func:`budget_used` (the count) and :class:`BudgetGate` (the lock). May touch: the
study's trials (read only) and the lock itself, which is

* on PostgreSQL, a session advisory lock keyed by the study name, held on a connection of its
  own (released by the server when that connection or its process dies);
* on the journal and on SQLite, an exclusive ``flock`` on a file beside the storage file
  (``study.journal.budget-lock``; released by the kernel when the process dies). Like the
  journal's own lock it serves the processes of one machine, or of several machines whose
  shared file system honours locks.

Whoever changes the count holds the gate: a worker from its count to the moment Optuna has
created its trial (so completed + running never exceeds the budget, with any number of workers
on any number of machines), and whoever fails a trial and queues its design again, across both
steps (otherwise a fresh design could take the slot the queued one is owed). The count is
derived from the trials every time, never kept in a counter of its own, so a worker that dies
holding the gate leaves nothing to repair. Every sampler a campaign uses holds it, briefly, to check
and claim its proposal (``explore.claims.claim``, given as ``design_lock`` to SurrogateSampler
and ClaimingSampler): no two workers get
one design.
"""

from __future__ import annotations

import logging
import os
import zlib
from pathlib import Path

from optuna.trial import TrialState

from ..errors import CampaignError
from ..storage import is_journal, is_postgres, journal_path, sqlalchemy_url

__all__ = ["budget_used", "BudgetGate"]

log = logging.getLogger("chicane.worker")
_PG_CLASS = 0x63686963 - 2**31  # "chic", as a signed int4: the first key of the budget lock


def budget_used(study, corrupt: dict | None = None) -> int:
    """Solves that count against the budget: finished (not interrupted and redone, not asked
    and lost before a design was given), running, not refinements, not results found
    corrupted (those are solved again)."""
    from ..folder import corrupt_trials, was_redone

    corrupt = corrupt_trials(study.user_attrs) if corrupt is None else corrupt
    n = 0
    for t in study.get_trials(deepcopy=False):
        if t.system_attrs.get("chicane:proposal") == "refine" or t.user_attrs.get("refine"):
            continue
        if str(t.number) in corrupt:
            continue
        if t.state == TrialState.COMPLETE or t.state == TrialState.RUNNING:
            n += 1
        elif t.state == TrialState.FAIL and not was_redone(t) and t.params:
            n += 1  # (a trial asked but never given a design, its reply lost, solved nothing)
    return n


def lock_file_of(folder) -> Path:
    """The file the journal's and SQLite's budget lock is taken on: beside the storage file."""
    url = folder.storage_url
    if is_journal(url):
        path = journal_path(url, folder.root)
        return path.with_name(path.name + ".budget-lock")
    if url.startswith("sqlite:///"):
        return Path(url.removeprefix("sqlite:///") + ".budget-lock")
    return folder.root / "budget-lock"


class BudgetGate:
    """An exclusive, re-entrant lock on the budget of one campaign (see the module docstring).

    ``acquire`` blocks until the lock is held; ``release`` may be called any number of times
    (the lock is released once, by the outermost holder). A lost database connection loses
    the lock with it: ``acquire`` then raises the driver's error, which the caller retries
    through the outage like any storage call, on a new connection.
    """

    def __init__(self, folder, study_name: str):
        self.url = folder.storage_url
        self._depth = 0
        self._fd: int | None = None
        self._engine = None
        self._conn = None
        self._path = None if is_postgres(self.url) else lock_file_of(folder)
        self._key = {"a": _PG_CLASS, "b": zlib.crc32(study_name.encode()) - 2**31}

    # -- PostgreSQL ------------------------------------------------------------------------------
    def _pg_acquire(self) -> None:
        import sqlalchemy as sa

        if self._engine is None:
            self._engine = sa.create_engine(
                sqlalchemy_url(self.url), poolclass=sa.pool.NullPool,
                connect_args={"connect_timeout": 10, "application_name": "chicane-budget"})
        if self._conn is None:
            self._conn = self._engine.connect()
        try:
            self._conn.execute(sa.text("SELECT pg_advisory_lock(:a, :b)"), self._key)
            self._conn.commit()
        except Exception:
            self._drop_conn()
            raise

    def _pg_release(self) -> None:
        import sqlalchemy as sa

        if self._conn is None:
            return
        try:
            self._conn.execute(sa.text("SELECT pg_advisory_unlock(:a, :b)"), self._key)
            self._conn.commit()
        except Exception as exc:  # noqa: BLE001 - the connection is gone, and the lock with it
            log.info("budget lock: connection lost on release (%s)", type(exc).__name__)
            self._drop_conn()

    def _drop_conn(self) -> None:
        conn, self._conn = self._conn, None
        if conn is not None:
            try:
                conn.invalidate()
                conn.close()
            except Exception:  # noqa: BLE001 - already broken
                pass

    # -- a lock file -----------------------------------------------------------------------------
    def _file_acquire(self) -> None:
        import fcntl

        if self._fd is None:
            try:
                self._fd = os.open(self._path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise CampaignError(f"budget lock file {str(self._path)!r} cannot be opened: "
                                    f"{exc.strerror}") from None
        fcntl.flock(self._fd, fcntl.LOCK_EX)

    def _file_release(self) -> None:
        import fcntl

        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)

    # -- both ------------------------------------------------------------------------------------
    def acquire(self) -> None:
        if self._depth == 0:
            (self._pg_acquire if self._path is None else self._file_acquire)()
        self._depth += 1

    def release(self) -> None:
        if self._depth == 0:
            return
        self._depth -= 1
        if self._depth == 0:
            (self._pg_release if self._path is None else self._file_release)()

    def release_all(self) -> None:
        if self._depth:
            self._depth = 1
            self.release()

    def close(self) -> None:
        self.release_all()
        self._drop_conn()
        if self._engine is not None:
            self._engine.dispose()
            self._engine = None
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

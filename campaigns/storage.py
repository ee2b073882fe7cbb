"""Study storage: URLs, connection pools, creating the schema once, riding out outages.

Three kinds of storage, chosen by the URL:

* empty, ``journal:PATH`` or ``*.journal``: Optuna's journal file (file-locked appends). One
  machine, or several sharing a file system whose locks work; solve artifacts in the campaign
  folder.
* ``sqlite:///PATH``: one machine; artifacts in the folder.
* ``postgresql://user@host:port/db`` (or ``postgres://``, ``postgresql+psycopg://``): several
  machines. Optuna's RDBStorage through psycopg 3; solve artifacts are stored *in the
  database* (table ``chicane_artifact``) so that every worker and the report read them without
  a shared file system. Passwords belong in ``~/.pgpass`` or ``PGPASSWORD``, not in the URL
  (the URL is written to the campaign folder).

Schema: created once, by the process that creates the campaign (``chicane campaign create`` or
``run``), under a PostgreSQL advisory lock; workers open the storage with
``skip_table_creation`` and get a one-line error when no campaign was created there.

Connection pools: a worker process holds at most three connections (its main thread, its lease
thread and one overflow), so a server needs ``max_connections`` >= 3 x workers + a few for
``status``/``report``; PostgreSQL's default of 100 serves 30 workers.

Outages: :func:`retrying` repeats a storage operation after a connection error with
exponential backoff (0.5 s doubling to 30 s, with jitter) for at most ``budget_s`` seconds, then
raises :class:`StorageUnavailable` naming the URL, what was being done and for how long.
"""

from __future__ import annotations

import json
import logging
import math
import random
import time
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

from .errors import FULL, CampaignError, DiskFull, write_error

__all__ = ["open_storage", "retrying", "is_disk_full", "set_trial_attrs", "StorageUnavailable",
           "is_transient", "is_postgres", "is_rdb", "sqlalchemy_url", "redact", "engine_of",
           "OUTAGE_BUDGET_S"]

log = logging.getLogger("chicane.storage")
OUTAGE_BUDGET_S = 600.0
_LOCK_KEY = 0x63686963  # "chic": the advisory lock serialising schema creation
POOL = {"pool_size": 2, "max_overflow": 1, "pool_timeout": 30, "pool_recycle": 1800,
        "pool_pre_ping": True}


class StorageUnavailable(CampaignError):  # noqa: N818 - reads as the condition it names
    """The storage stayed unreachable for longer than the outage budget."""


def is_journal(url: str) -> bool:
    return not url or url.startswith("journal:") or url.endswith(".journal")


def journal_path(url: str, folder: Path | None = None) -> Path:
    """The journal file of a journal ``url`` (``journal:PATH``, ``journal://PATH`` or
    ``PATH.journal``); for an empty one, ``study.journal`` in ``folder``."""
    if not url:
        if folder is None:
            raise CampaignError("no storage URL and no campaign folder to put one in")
        return Path(folder) / "study.journal"
    return Path(url.removeprefix("journal:").removeprefix("//"))


def is_postgres(url: str) -> bool:
    return url.split(":", 1)[0].split("+", 1)[0] in ("postgresql", "postgres")


def is_rdb(url: str) -> bool:
    return not is_journal(url)


def sqlalchemy_url(url: str) -> str:
    """``postgresql://`` and ``postgres://`` -> ``postgresql+psycopg://`` (psycopg 3, the
    driver installed with chicane); other URLs unchanged."""
    scheme, sep, rest = url.partition("://")
    if sep and scheme in ("postgresql", "postgres"):
        return "postgresql+psycopg://" + rest
    return url


def redact(url: str) -> str:
    """The URL without its password, for messages and logs."""
    try:
        parts = urlsplit(url)
    except ValueError:
        return url
    if parts.password is None:
        return url
    netloc = parts.netloc.replace(f":{parts.password}@", ":***@")
    return urlunsplit(parts._replace(netloc=netloc))


def _first_line(exc: BaseException) -> str:
    """The first line of the innermost cause: the driver's own words ("connection refused"),
    not a wrapper's ("An exception is raised during the commit")."""
    seen = set()
    while id(exc) not in seen:
        seen.add(id(exc))
        inner = getattr(exc, "orig", None) or exc.__cause__ or (
            None if exc.__suppress_context__ else exc.__context__)
        if inner is None:
            break
        exc = inner
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _chain(exc: BaseException):
    """``exc`` and the exceptions it was raised from or during, innermost last."""
    seen = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        yield e
        e = e.__cause__ or e.__context__


def is_disk_full(exc: BaseException) -> bool:
    """A write that failed for want of space, here or on the database server (PostgreSQL's
    SQLSTATE 53100, ``psycopg.errors.DiskFull``)."""
    return any(isinstance(e, DiskFull) or (isinstance(e, OSError) and e.errno in FULL)
               or getattr(e, "sqlstate", None) == "53100" or type(e).__name__ == "DiskFull"
               for e in _chain(exc))


def is_transient(exc: BaseException) -> bool:
    """A lost or refused connection, or a full disk (worth retrying: space comes back when
    someone frees it), not a bad query or bad data."""
    import sqlalchemy.exc as sa_exc

    if is_disk_full(exc):
        return True
    for e in _chain(exc):
        if isinstance(e, (sa_exc.OperationalError, sa_exc.InterfaceError,
                          sa_exc.DisconnectionError, sa_exc.TimeoutError)):
            return True
        if isinstance(e, sa_exc.DBAPIError) and e.connection_invalidated:
            return True
        mod = type(e).__module__ or ""
        if mod.startswith("psycopg") and type(e).__name__ in ("OperationalError",
                                                               "InterfaceError"):
            return True
        if isinstance(e, (ConnectionError, TimeoutError)):
            return True
    return False


def retrying(fn, *, what: str, url: str = "", budget_s: float = OUTAGE_BUDGET_S,
             first_delay_s: float = 0.5, max_delay_s: float = 30.0, on_retry=None,
             log_every_s: float = 60.0):
    """``fn()``, repeated after transient errors (a lost connection, a full disk) with
    exponential backoff until it succeeds or ``budget_s`` seconds have passed (then
    :class:`StorageUnavailable`, or :class:`DiskFull` when the disk stayed full); a warning
    when the waiting starts and every ``log_every_s`` while it lasts."""
    t0 = time.monotonic()
    delay = first_delay_s
    logged = -math.inf
    while True:
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - classified below
            if not is_transient(exc):
                raise
            full = is_disk_full(exc)
            waited = time.monotonic() - t0
            if waited >= budget_s:
                if full:
                    raise DiskFull(f"the disk stayed full for {waited:.0f} s while {what} "
                                   f"(limit {budget_s:.0f} s): {_first_line(exc)}") from None
                raise StorageUnavailable(
                    f"storage {redact(url)!r} unreachable for {waited:.0f} s while {what} "
                    f"(limit {budget_s:.0f} s): {_first_line(exc)}") from None
            if time.monotonic() - logged >= log_every_s:
                logged = time.monotonic()
                log.warning("%s while %s (%s); waited %.0f s, retrying for up to %.0f s more",
                            "the disk is full" if full else "storage unreachable", what,
                            _first_line(exc), waited, budget_s - waited)
            if on_retry is not None:
                on_retry(exc)
            time.sleep(min(delay * (0.75 + 0.5 * random.random()), budget_s - waited + 0.1))
            delay = min(2 * delay, max_delay_s)


def engine_of(storage):
    """The SQLAlchemy engine of an RDB storage (None for a journal)."""
    inner = getattr(storage, "_backend", None) or storage
    return getattr(storage, "engine", None) or getattr(inner, "engine", None)


def _journal_backend(path: str):
    """Optuna's journal file backend, made safe against a full disk.

    Optuna appends a batch of log lines with buffered writes; when the disk fills in the
    middle, part of a line stays in the file, the next append is glued to it, and every later
    read of the journal fails to parse ("Expecting ':' delimiter"): the whole campaign is
    lost (``bench/soak.py`` injects such a full disk). Here an append
    is one ``write`` on an ``O_APPEND`` descriptor under Optuna's own lock; on any error the
    file is truncated back to its size before the append (nothing acknowledged is removed: the
    writer gets the error) and the error is a one-line :class:`CampaignError`. A journal whose
    last line is unterminated (left by an older version, or a machine that lost power) is
    trimmed to its last complete line when opened, under the same lock, with a warning.
    """
    import json
    import os
    from contextlib import contextmanager

    from optuna.storages.journal import JournalFileBackend, JournalFileSymlinkLock


    class SafeJournalFileBackend(JournalFileBackend):
        def __init__(self, file_path: str) -> None:
            # Optuna's default lock (a symlink beside the file), made here so that this class
            # holds it through the lock's public acquire/release
            self._path = file_path
            self._append_lock = JournalFileSymlinkLock(file_path)
            super().__init__(file_path, lock_obj=self._append_lock)
            self._trim_torn_tail()

        @contextmanager
        def _locked(self):
            self._append_lock.acquire()
            try:
                yield
            finally:
                self._append_lock.release()

        def _trim_torn_tail(self) -> None:
            with open(self._path, "rb") as fh:
                fh.seek(0, os.SEEK_END)
                size = fh.tell()
                if size == 0:
                    return
                fh.seek(size - 1)
                if fh.read(1) == b"\n":
                    return
            with self._locked(), open(self._path, "r+b") as fh:
                data = fh.read()
                keep = data.rfind(b"\n") + 1
                if keep == len(data):
                    return
                fh.truncate(keep)
            log.warning("journal %s: dropped an unterminated last line of %d bytes (a write "
                        "that never completed)", self._path, len(data) - keep)

        def append_logs(self, logs) -> None:
            data = ("\n".join(json.dumps(x, separators=(",", ":")) for x in logs)
                    + "\n").encode("utf-8")
            try:
                with self._locked():
                    fd = os.open(self._path, os.O_WRONLY | os.O_APPEND)
                    try:
                        size = os.fstat(fd).st_size
                        try:
                            view = memoryview(data)
                            while view:
                                view = view[os.write(fd, view):]
                            os.fsync(fd)
                        except OSError:
                            os.ftruncate(fd, size)
                            raise
                    finally:
                        os.close(fd)
            except OSError as exc:
                raise write_error(self._path, exc) from None

    return SafeJournalFileBackend(path)


def _create_chicane_tables(engine) -> None:
    """Our own tables; on PostgreSQL the caller holds the schema advisory lock."""
    from .artifacts import create_table

    with engine.begin() as conn:
        create_table(conn)


def open_storage(url: str, folder: Path | None = None, *, create: bool = False):
    """An Optuna storage for ``url`` (see the module docstring). ``create``: make the schema
    if it is missing (once, serialised); otherwise a storage without a campaign schema is an
    error. An unreachable storage is a one-line :class:`CampaignError`."""
    import optuna
    from optuna.storages import JournalStorage

    try:
        if not url:
            return JournalStorage(_journal_backend(str(journal_path(url, folder))))
        if is_journal(url):
            path = journal_path(url)
            if not path.parent.is_dir():
                raise CampaignError(f"storage {url!r}: folder {str(path.parent)!r} does not exist")
            return JournalStorage(_journal_backend(str(path)))
        sa_url = sqlalchemy_url(url)
        kwargs: dict = {"pool_pre_ping": True}
        if is_postgres(url):
            kwargs = dict(POOL, connect_args={"connect_timeout": 10,
                                              "application_name": "chicane"})
        if not create:
            import sqlalchemy as sa

            probe = sa.create_engine(sa_url, poolclass=sa.pool.NullPool,
                                     **{k: v for k, v in kwargs.items() if k == "connect_args"})
            try:
                has_schema = sa.inspect(probe).has_table("version_info")
            finally:
                probe.dispose()
            if not has_schema:
                raise CampaignError(
                    f"storage {redact(url)!r} holds no campaign (no study tables); create it "
                    "once with `chicane campaign create SPEC --storage URL`")
            return optuna.storages.RDBStorage(sa_url, engine_kwargs=kwargs,
                                              skip_table_creation=True,
                                              skip_compatibility_check=True)
        if is_postgres(url):
            import sqlalchemy as sa

            engine = sa.create_engine(sa_url, **kwargs)
            try:
                with engine.connect() as conn:  # one creator at a time, the rest wait
                    conn.execute(sa.text("SELECT pg_advisory_lock(:k)"), {"k": _LOCK_KEY})
                    try:
                        storage = optuna.storages.RDBStorage(sa_url, engine_kwargs=kwargs)
                        _create_chicane_tables(storage.engine)
                    finally:
                        conn.execute(sa.text("SELECT pg_advisory_unlock(:k)"),
                                     {"k": _LOCK_KEY})
                        conn.commit()
            finally:
                engine.dispose()
            return storage
        storage = optuna.storages.RDBStorage(sa_url, engine_kwargs=kwargs)
        _create_chicane_tables(storage.engine)
        return storage
    except CampaignError:
        raise
    except Exception as exc:  # noqa: BLE001 - any driver error: the storage is unreachable
        raise CampaignError(f"storage {redact(url)!r} cannot be reached: "
                            f"{_first_line(exc)}") from None


def set_trial_attrs(storage, trial_id: int, attrs: dict, system: dict | None = None) -> None:
    """Set several user (and system) attributes of a running trial. On PostgreSQL: one state
    check and one multi-row upsert per table in one transaction (a worker writes about ten
    attributes per trial; one by one they cost ~1.5 ms each through Optuna's ORM). Elsewhere
    one by one. Raises ``UpdateFinishedTrialError`` when the trial is already finished."""
    from optuna.storages import RDBStorage

    backend = getattr(storage, "_backend", storage)
    if isinstance(backend, RDBStorage) and backend.engine.dialect.name == "postgresql":
        from optuna.exceptions import UpdateFinishedTrialError
        from optuna.storages._rdb import models
        from optuna.storages._rdb.storage import _create_scoped_session
        from sqlalchemy.dialects.postgresql import insert

        with _create_scoped_session(backend.scoped_session) as session:
            state = session.query(models.TrialModel.state).filter(
                models.TrialModel.trial_id == trial_id).with_for_update().scalar()
            if state is None:
                raise KeyError(f"no trial with id {trial_id}")
            if state.is_finished():
                raise UpdateFinishedTrialError(f"trial {trial_id} is already finished")
            for model, values in ((models.TrialUserAttributeModel, attrs),
                                  (models.TrialSystemAttributeModel, system or {})):
                if not values:
                    continue
                stmt = insert(model).values([
                    {"trial_id": trial_id, "key": k, "value_json": json.dumps(v)}
                    for k, v in values.items()])
                session.execute(stmt.on_conflict_do_update(
                    index_elements=[model.trial_id, model.key],
                    set_={"value_json": stmt.excluded.value_json}))
        return
    for key, value in attrs.items():
        storage.set_trial_user_attr(trial_id, key, value)
    for key, value in (system or {}).items():
        storage.set_trial_system_attr(trial_id, key, value)

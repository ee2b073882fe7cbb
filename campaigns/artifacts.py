"""Where solve artifacts live: the campaign folder, or the campaign's database.

A solve is three files: ``NAME.parquet`` (trajectory), ``NAME.npz`` (primal-dual vectors, for
warm starts) and ``NAME.json`` (metadata with the sha256 of the other two). The JSON is written
last: a solve exists once its JSON does. The trial that reports the solve records the JSON's
own sha256, so a changed JSON is caught too.

* :class:`FolderArtifacts` (journal or no storage URL): files in ``DIR/solves``, each written to
  a temporary name and renamed (atomic on POSIX file systems).
* :class:`DatabaseArtifacts` (an RDB storage URL, PostgreSQL for several machines): rows of
  table ``chicane_artifact`` (study, name, sha256, nbytes, data, host, created_at); the three
  files of a solve go in one transaction. Every worker and the report read them through the
  same database; ``DIR/solves`` is then a local cache, checked against the checksums before use.
  Limits: a solve on the default circuit is 0.3-1 MB, so 10 000 solves are a few GB of table;
  values larger than 1 GB cannot be stored (PostgreSQL's bytea limit), far above any lap.
"""

from __future__ import annotations

import hashlib
import os
import socket
from pathlib import Path

__all__ = ["FolderArtifacts", "DatabaseArtifacts", "create_table", "sha256_bytes"]


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _table(metadata=None):
    import sqlalchemy as sa

    metadata = metadata or sa.MetaData()
    return sa.Table(
        "chicane_artifact", metadata,
        sa.Column("study", sa.String(512), primary_key=True),
        sa.Column("name", sa.String(512), primary_key=True),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("nbytes", sa.BigInteger, nullable=False),
        sa.Column("data", sa.LargeBinary, nullable=False),
        sa.Column("host", sa.String(255)),
        sa.Column("created_at", sa.DateTime, server_default=sa.func.now()),
    )


def create_table(conn) -> None:
    """Create ``chicane_artifact`` if missing (callers serialise this; see storage.py)."""
    _table().metadata.create_all(conn, checkfirst=True)


class FolderArtifacts:
    kind = "folder"

    def __init__(self, root: Path, *, fsync: bool = True):
        self.root = Path(root)
        self.fsync = fsync  # False for a cache of a database (the database is the copy)

    def put_many(self, items: list[tuple[str, bytes]]) -> None:
        try:
            for name, data in items:  # the last item (the JSON) makes the solve exist
                path = self.root / name
                tmp = path.with_name(path.name + ".tmp")
                with open(tmp, "wb") as fh:
                    fh.write(data)
                    if self.fsync:
                        fh.flush()
                        os.fsync(fh.fileno())
                tmp.replace(path)
        except BaseException:
            for name, _ in items:  # no partial files; without its JSON a solve does not exist
                (self.root / (name + ".tmp")).unlink(missing_ok=True)
            raise

    def get(self, name: str) -> bytes | None:
        try:
            return (self.root / name).read_bytes()
        except FileNotFoundError:
            return None

    def json_items(self) -> list[tuple[str, bytes]]:
        out = []
        for p in sorted(self.root.glob("*.json")):
            try:
                out.append((p.name, p.read_bytes()))
            except OSError:
                continue
        return out


class DatabaseArtifacts:
    kind = "database"

    def __init__(self, engine, study: str, cache: Path):
        self.engine = engine
        self.study = study
        self.cache = Path(cache)
        self.table = _table()

    def put_many(self, items: list[tuple[str, bytes]]) -> None:
        import sqlalchemy as sa

        t = self.table
        host = socket.gethostname()
        with self.engine.begin() as conn:
            names = [n for n, _ in items]
            conn.execute(sa.delete(t).where(t.c.study == self.study, t.c.name.in_(names)))
            conn.execute(sa.insert(t), [
                {"study": self.study, "name": n, "sha256": sha256_bytes(d), "nbytes": len(d),
                 "data": d, "host": host} for n, d in items])

    def get(self, name: str) -> bytes | None:
        import sqlalchemy as sa

        t = self.table
        with self.engine.connect() as conn:
            row = conn.execute(sa.select(t.c.data).where(t.c.study == self.study,
                                                         t.c.name == name)).first()
        return None if row is None else bytes(row[0])

    def json_items(self) -> list[tuple[str, bytes]]:
        import sqlalchemy as sa

        t = self.table
        with self.engine.connect() as conn:
            rows = conn.execute(sa.select(t.c.name, t.c.data).where(
                t.c.study == self.study, t.c.name.like("%.json")).order_by(t.c.name)).all()
        return [(r[0], bytes(r[1])) for r in rows]

"""Shared fixtures: the data files of ../shared (tests that need them skip when it is absent)."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

# compiled kernels (fullmodel.kernels) go to a throwaway cache, never the user's; the suite runs
# the virtual-machine kernels (the same formulation and derivatives) unless CHICANE_COMPILE is
# set, and tests/test_kernels.py exercises the compiled path and its cache explicitly
if "CHICANE_CACHE_DIR" not in os.environ:
    _cache = tempfile.mkdtemp(prefix="chicane-test-cache-")
    os.environ["CHICANE_CACHE_DIR"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)
os.environ.setdefault("CHICANE_COMPILE", "off")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
SHARED_TIRES = sorted((SHARED / "tires").glob("*.tir")) if (SHARED / "tires").is_dir() else []
PACKAGE_TIRES = sorted((REPO / "fullmodel" / "data" / "tires").glob("*.tir"))


def shared_tire(name: str) -> Path:
    path = SHARED / "tires" / name
    if not path.is_file():
        pytest.skip(f"{path} not available (../shared absent)")
    return path


@pytest.fixture(params=[p.name for p in SHARED_TIRES + PACKAGE_TIRES] or ["<none>"])
def tire_path(request) -> Path:
    """Every .tir file of ../shared/tires and of the package."""
    for p in SHARED_TIRES + PACKAGE_TIRES:
        if p.name == request.param:
            return p
    pytest.skip("no tire files available")


# -- PostgreSQL for the scale-out and fault tests -----------------------------------------------
# `.ci/run` starts a server and sets CHICANE_TEST_PG_URL, CHICANE_TEST_PGDATA (so tests can
# restart it) and CHICANE_REQUIRE_PG=1 (a missing server fails there instead of skipping).
# Without the variables the fixture starts a throwaway server itself when PostgreSQL's
# programs are installed, and skips with the reason when it cannot.

class PgServer:
    def __init__(self, url: str, datadir: str | None, own: bool):
        self.url, self.datadir, self.own = url, datadir, own

    def restart(self, down_s: float = 0.0) -> None:
        import pgserver

        if not self.datadir:
            pytest.skip("the PostgreSQL server's data folder is unknown (set CHICANE_TEST_PGDATA)")
        pgserver.restart(self.datadir, down_s=down_s)

    def stop(self) -> None:
        import pgserver

        pgserver.stop(self.datadir)

    def start(self) -> None:
        import pgserver

        pgserver.start(self.datadir, int((Path(self.datadir) / "chicane_port").read_text()))


def _pg_unavailable(msg: str):
    import os

    if os.environ.get("CHICANE_REQUIRE_PG") == "1":
        pytest.fail(f"PostgreSQL required (CHICANE_REQUIRE_PG=1) but {msg}")
    pytest.skip(f"no PostgreSQL server: {msg}")


@pytest.fixture(scope="session")
def pg_server():
    import os
    import shutil
    import socket
    import tempfile

    try:
        import psycopg
    except ImportError:
        _pg_unavailable("psycopg is not installed")
    url = os.environ.get("CHICANE_TEST_PG_URL")
    if url:
        try:
            psycopg.connect(url, connect_timeout=5).close()
        except Exception as exc:  # noqa: BLE001
            _pg_unavailable(f"CHICANE_TEST_PG_URL={url} cannot be reached: {exc}")
        yield PgServer(url, os.environ.get("CHICANE_TEST_PGDATA"), own=False)
        return
    import pgserver

    if pgserver.find_bin("pg_ctl") is None:
        _pg_unavailable("PostgreSQL's server programs are not installed "
                        "(Debian: apt-get install postgresql)")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    datadir = tempfile.mkdtemp(prefix="chicane-pg-")
    try:
        url = pgserver.start(datadir, port)
    except Exception as exc:  # noqa: BLE001
        shutil.rmtree(datadir, ignore_errors=True)
        _pg_unavailable(f"a throwaway server could not be started: {exc}")
    try:
        yield PgServer(url, datadir, own=True)
    finally:
        pgserver.stop(datadir, mode="immediate")
        shutil.rmtree(datadir, ignore_errors=True)


@pytest.fixture
def pg_url(pg_server):
    """A fresh, empty database on the test server; dropped afterwards."""
    import uuid

    import psycopg

    name = f"t_{uuid.uuid4().hex[:12]}"
    with psycopg.connect(pg_server.url, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    base = pg_server.url.rsplit("/", 1)[0]
    yield f"{base}/{name}"
    try:
        with psycopg.connect(pg_server.url, autocommit=True, connect_timeout=10) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
    except Exception:  # noqa: BLE001 - a server stopped by a test: the data folder goes anyway
        pass

"""A throwaway PostgreSQL server on loopback, for the tests (standard library only).

    python3 tests/pgserver.py start DATADIR PORT    # initdb if needed, start, print the URL
    python3 tests/pgserver.py stop DATADIR
    python3 tests/pgserver.py restart DATADIR

`.ci/run` starts one before the tests and exports ``CHICANE_TEST_PG_URL`` and
``CHICANE_TEST_PGDATA``; the fixture in ``tests/pg.py`` uses it, or starts its own when the
variables are unset and the server programs exist. PostgreSQL refuses to run as root: as root
the programs run as the ``postgres`` user (created by Debian's package) through ``runuser``.
Authentication is ``trust`` and the server listens on 127.0.0.1 only: a test server, nothing
else.
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["find_bin", "start", "stop", "restart", "url_for"]


def find_bin(name: str) -> str | None:
    """The PostgreSQL program ``name``: on PATH, else Debian's /usr/lib/postgresql/*/bin."""
    found = shutil.which(name)
    if found:
        return found
    for path in sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"), reverse=True):
        return path
    return None


def _as_owner(cmd: list[str]) -> list[str]:
    if os.geteuid() != 0:
        return cmd
    runuser = shutil.which("runuser")
    if runuser is None:
        raise RuntimeError("running as root and no runuser to start PostgreSQL as 'postgres'")
    return [runuser, "-u", "postgres", "--", *cmd]


def url_for(port: int) -> str:
    return f"postgresql://postgres@127.0.0.1:{port}/postgres"


def start(datadir, port: int, timeout_s: float = 60.0) -> str:
    datadir = Path(datadir).resolve()
    initdb, pg_ctl = find_bin("initdb"), find_bin("pg_ctl")
    if initdb is None or pg_ctl is None:
        raise RuntimeError("PostgreSQL server programs (initdb, pg_ctl) not found; "
                           "install Debian's 'postgresql' package")
    if not (datadir / "PG_VERSION").is_file():
        datadir.mkdir(parents=True, exist_ok=True)
        if os.geteuid() == 0:
            shutil.chown(datadir, "postgres", "postgres")
        subprocess.run(_as_owner([initdb, "-D", str(datadir), "-U", "postgres", "--auth=trust",
                                  "--encoding=UTF8", "--no-sync"]),
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    opts = (f"-p {int(port)} -k {datadir} -c listen_addresses=127.0.0.1 -c fsync=off "
            "-c max_connections=200")
    (datadir / "chicane_port").write_text(str(int(port)))
    if os.geteuid() == 0:
        shutil.chown(datadir / "chicane_port", "postgres", "postgres")
    subprocess.run(_as_owner([pg_ctl, "-D", str(datadir), "-o", opts, "-l",
                              str(datadir / "server.log"), "-w", "-t", str(int(timeout_s)),
                              "start"]),
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return url_for(port)


def stop(datadir, mode: str = "fast") -> None:
    pg_ctl = find_bin("pg_ctl")
    subprocess.run(_as_owner([pg_ctl, "-D", str(Path(datadir).resolve()), "-m", mode, "-w",
                              "stop"]), check=False, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)


def restart(datadir, down_s: float = 0.0) -> None:
    """Stop the server, stay down ``down_s`` seconds, start it again on the same port."""
    datadir = Path(datadir).resolve()
    port = int((datadir / "chicane_port").read_text())
    stop(datadir)
    time.sleep(down_s)
    start(datadir, port)


def main(argv: list[str]) -> int:
    if len(argv) >= 3 and argv[0] == "start":
        print(start(argv[1], int(argv[2])))
        return 0
    if len(argv) == 2 and argv[0] == "stop":
        stop(argv[1])
        return 0
    if len(argv) == 2 and argv[0] == "restart":
        restart(argv[1])
        return 0
    print(__doc__.strip().splitlines()[2:5], file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

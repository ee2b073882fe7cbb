"""Names and small helpers every part of a worker shares.

Owns: the trial attributes a worker writes (who runs a trial, its supervisor, when it started,
its lease), the solver process's exit statuses, the host name, process liveness and the log
set-up. Touches nothing but the process table and the campaign's ``logs/`` folder.
"""

from __future__ import annotations

import logging
import os
import socket
import sys
from pathlib import Path

import optuna

WORKER = "chicane:worker"
SUPERVISOR = "chicane:supervisor"
STARTED = "chicane:started"
LEASE = "chicane:lease_until"
EXIT_STORAGE = 3  # the solver process gave up on the storage: do not restart it
EXIT_INPUT = 2
MAX_CRASHES = 3


def host_name() -> str:
    return os.environ.get("CHICANE_HOST") or socket.gethostname()


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def setup_logging(root: Path, role: str) -> None:
    path = Path(root) / "logs" / f"worker-{host_name()}-{os.getpid()}.log"
    try:
        handler: logging.Handler = logging.FileHandler(path)
    except OSError:
        handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"%(asctime)s {role} %(levelname)s %(message)s"))
    root_log = logging.getLogger()
    root_log.handlers[:] = [handler]
    root_log.setLevel(logging.INFO)
    optuna.logging.set_verbosity(optuna.logging.WARNING)

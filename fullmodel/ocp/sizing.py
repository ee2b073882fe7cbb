"""What a lap-time problem of a given mesh will cost, known before anything is built.

Owns :func:`estimate` and :func:`check_fits`. A mesh spacing typed one decimal too fine
(``--spacing 0.01``) is a problem of 50,000 intervals on a 514 m track: its NLP graph and
IPOPT's factorisation would take tens of GB and the machine with them. The cost of the
transcription is linear in the number of intervals (one mapped SX function per interval, a
banded KKT matrix whose fill-in is banded too), so two constants describe it: the peak
resident memory of a process that built and solved the problem, and the time of one cold
solve, per interval. ``bench/mesh_memory.py`` measures them (the paper's car, Hermite-Simpson,
chicane-short at 10 / 5 / 2.5 / 1.25 m: 249 / 296 / 386 / 557 MB at 51 / 103 / 206 / 412
intervals, a line of 0.85 MB per interval above 208 MB; Norisring to 917 intervals, 210 MB +
0.86 MB); the constants below round them up.
The trapezoidal scheme has half the variables per interval; it gets the same (safe) figure.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .problem import ProblemError

BASE_MB = 220.0           # the process with casadi, torch and the model imported, and a tiny NLP
MB_PER_INTERVAL = 0.9     # graph, NLP, IPOPT and MUMPS per interval (measured 0.86)
SOLVE_S_PER_INTERVAL = 0.1  # one cold solve on one core of a busy machine (measured 0.09)


@dataclass(frozen=True)
class Size:
    """The estimated peak memory [MB] and cold-solve time [s] of a problem of ``intervals``."""

    intervals: int
    memory_mb: float
    solve_s: float


def estimate(intervals: int) -> Size:
    """Peak memory and cold-solve time of a problem with ``intervals`` mesh intervals."""
    return Size(intervals, BASE_MB + MB_PER_INTERVAL * intervals,
                SOLVE_S_PER_INTERVAL * intervals)


def available_mb() -> float:
    """Memory the machine can give a new process now: ``MemAvailable`` of /proc/meminfo
    (Linux), else the physical memory."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20


def _human_mb(mb: float) -> str:
    return f"{mb / 1024:.1f} GB" if mb >= 1024 else f"{mb:.0f} MB"


def _human_s(s: float) -> str:
    return f"{s / 3600:.1f} h" if s >= 3600 else f"{s / 60:.0f} min" if s >= 60 else f"{s:.0f} s"


def check_fits(intervals: int, *, track: str, length_m: float, spacing: float,
               available: float | None = None, workers: int = 1,
               override: str = "size_check=False or --no-size-check builds it anyway") -> Size:
    """The problem's :class:`Size`; :class:`ProblemError` (one line: the estimate, what the
    machine has, the finest spacing that fits and ``override``, how to build it anyway) when
    ``workers`` processes holding it need more memory than the machine has available."""
    size = estimate(intervals)
    have = (available_mb() if available is None else available) / workers
    if size.memory_mb > have:
        fits = max(int((have - BASE_MB) / MB_PER_INTERVAL), 1)
        exact = length_m / fits  # the finest spacing that fits, rounded up to 2 digits
        step = 10.0 ** (math.floor(math.log10(exact)) - 1)
        advised = math.ceil(exact / step * (1 - 1e-12)) * step
        raise ProblemError(
            f"spacing = {spacing:g} m on {track} ({length_m:.0f} m): {intervals} intervals need "
            f"about {_human_mb(size.memory_mb)} of memory and {_human_s(size.solve_s)} per solve"
            f"{f' in each of {workers} workers' if workers > 1 else ''}, this machine has "
            f"{_human_mb(have * workers)} available (expected a spacing of at least "
            f"{advised:.2g} m; {override})")
    return size

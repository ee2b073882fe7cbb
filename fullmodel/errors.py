"""Exceptions of the ``fullmodel`` package.

Every message names the thing (file, line, key, field or argument), the value received and what
was expected, so that a one-line report is enough to fix the input.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "ChicaneError",
    "TireFileError",
    "TireInputError",
    "VehicleError",
    "UnknownNameError",
    "close_matches_hint",
]


class ChicaneError(Exception):
    """Base class of every error raised on purpose by chicane."""


class TireFileError(ChicaneError, ValueError):
    """A ``.tir`` file is malformed, truncated, of an unknown version or misses a needed key."""


class TireInputError(ChicaneError, ValueError):
    """An operating point given to the tire model is outside its domain (Fz <= 0, NaN, ...)."""


class VehicleError(ChicaneError, ValueError):
    """A vehicle preset or parameter value is invalid."""


class UnknownNameError(ChicaneError, KeyError):
    """A name (design variable, preset, field) is not known; the message lists close matches."""

    def __str__(self) -> str:  # KeyError would quote the message; show it plainly.
        return str(self.args[0]) if self.args else ""


def close_matches_hint(name: str, choices: Iterable[str]) -> str:
    """Return ``"best matches are 'a', 'b'"`` (or the full list when nothing is close)."""
    choices = sorted(choices)
    close = difflib.get_close_matches(name, choices, n=3, cutoff=0.5)
    if close:
        return "best matches are " + ", ".join(repr(c) for c in close)
    return "known names are " + ", ".join(repr(c) for c in choices)

"""Reader of TNO / Adams ``.tir`` tire property files.

The format (see ``shared/tires/MF_NOTES.md`` section 2.9):

* ``[SECTION]`` headers; ``KEY = value $comment`` lines; whole-line comments start with ``$``,
  ``!`` or ``#``;
* string values in single (sometimes double) quotes, numbers possibly with three-digit exponents
  (``1.75e+005``);
* CRLF or LF line endings, tabs around ``=``;
* ``[SHAPE]`` holds a ``{radial width}`` header and bare number rows;
* a key may appear in several sections (``MASS`` is a unit in ``[UNITS]`` and a number in
  ``[INERTIA]``).

The reader keeps the section and line of every entry so that errors and diagnostics can name
them. It does not interpret the coefficients; :mod:`fullmodel.tire.parameters` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from fullmodel.errors import TireFileError

__all__ = ["TirEntry", "TirFile", "read_tir"]


@dataclass(frozen=True)
class TirEntry:
    """One ``KEY = value`` line: the value (float or str), its section and 1-based line number."""

    key: str
    value: float | str
    section: str
    line: int


@dataclass
class TirFile:
    """The parsed content of a ``.tir`` file."""

    path: str
    sections: dict[str, dict[str, TirEntry]] = field(default_factory=dict)
    shape: list[tuple[float, ...]] = field(default_factory=list)

    def entries(self, key: str) -> list[TirEntry]:
        """All entries named ``key`` (case-insensitive), in file order."""
        key = key.upper()
        return [sec[key] for sec in self.sections.values() if key in sec]

    def has(self, key: str) -> bool:
        return bool(self.entries(key))

    def number(self, key: str) -> float:
        """The numeric value of ``key``; a key that is only a string (``[UNITS] MASS``) is skipped.

        Raises :class:`TireFileError` when the key is absent or has no numeric entry.
        """
        found = [e for e in self.entries(key) if isinstance(e.value, float)]
        if not found:
            strings = self.entries(key)
            if strings:
                e = strings[0]
                raise TireFileError(
                    f"{self.path}:{e.line}: [{e.section}] {e.key} = {e.value!r} must be a number"
                )
            raise TireFileError(f"{self.path}: required key {key.upper()} is missing")
        return found[0].value  # type: ignore[return-value]

    def string(self, key: str) -> str | None:
        """The string value of ``key`` (quotes removed), or None when absent."""
        for e in self.entries(key):
            return str(e.value) if isinstance(e.value, str) else _format_number(e.value)
        return None

    def where(self, key: str) -> str:
        """``path:line [SECTION]`` of the first entry named ``key`` (for messages)."""
        e = self.entries(key)
        if not e:
            return self.path
        return f"{self.path}:{e[0].line} [{e[0].section}]"


def _format_number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else repr(value)


def _strip_comment(text: str) -> str:
    """Remove a trailing ``$`` or ``!`` comment that is not inside quotes."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in ("'", '"'):
            quote = ch
        elif ch in ("$", "!"):
            return text[:i]
    return text


def _parse_value(raw: str, *, path: str, line: int, section: str, key: str) -> float | str:
    raw = raw.strip()
    if not raw:
        raise TireFileError(
            f"{path}:{line}: [{section}] {key} has no value (file truncated or line broken?)"
        )
    if raw[0] in ("'", '"'):
        quote = raw[0]
        end = raw.find(quote, 1)
        if end < 0:
            raise TireFileError(
                f"{path}:{line}: [{section}] {key} = {raw!r}: unterminated quoted string"
            )
        return raw[1:end].strip()
    try:
        value = float(raw.replace("D", "e").replace("d", "e"))
    except ValueError:
        raise TireFileError(f"{path}:{line}: [{section}] {key} = {raw!r} is not a number") from None
    if not math.isfinite(value):
        raise TireFileError(f"{path}:{line}: [{section}] {key} = {raw!r} is not a finite number")
    return value


def read_tir(path: str | Path) -> TirFile:
    """Parse a ``.tir`` file; bad input raises :class:`TireFileError` naming file, line and key."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise TireFileError(f"{path}: tire file not found") from None
    except OSError as exc:
        raise TireFileError(f"{path}: cannot read tire file ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    name = str(path)
    tir = TirFile(path=name)
    section: str | None = None
    for number, rawline in enumerate(text.splitlines(), start=1):
        line = rawline.strip()
        if not line or line[0] in "$!#":
            continue
        if line.startswith("["):
            end = line.find("]")
            if end < 0:
                raise TireFileError(f"{name}:{number}: section header {line!r} lacks ']'")
            section = line[1:end].strip().upper()
            tir.sections.setdefault(section, {})
            continue
        if section == "SHAPE":
            body = _strip_comment(line).strip()
            if body.startswith("{"):
                continue
            try:
                tir.shape.append(tuple(float(v) for v in body.split()))
            except ValueError:
                raise TireFileError(
                    f"{name}:{number}: [SHAPE] row {body!r} is not a list of numbers"
                ) from None
            continue
        body = _strip_comment(line)
        if "=" not in body:
            raise TireFileError(f"{name}:{number}: expected 'KEY = value', got {line!r}")
        if section is None:
            raise TireFileError(f"{name}:{number}: entry {line!r} comes before any [SECTION]")
        key, _, raw = body.partition("=")
        key = key.strip().upper()
        if not key or not key.replace("_", "").isalnum():
            raise TireFileError(f"{name}:{number}: {key!r} is not a valid key name")
        value = _parse_value(raw, path=name, line=number, section=section, key=key)
        if key in tir.sections[section]:
            first = tir.sections[section][key].line
            raise TireFileError(
                f"{name}:{number}: [{section}] {key} is given twice (first on line {first})"
            )
        tir.sections[section][key] = TirEntry(key, value, section, number)
    if not tir.sections:
        raise TireFileError(f"{name}: no [SECTION] found; this is not a .tir file")
    return tir

"""``chicane campaign repair DIR``: a journal whose lines were glued together, made readable.

Optuna's journal is one JSON record per line, replayed in order. A write torn by a full disk
or a lost machine leaves part of a record in the file; an older chicane (or Optuna's own file
backend) then appended the next record straight after it, so that one physical line holds a
torn record glued to an intact one, and every read of the journal fails to parse. Today's
backend truncates a failed append (``campaigns.storage``), but a journal made before, or
copied from elsewhere, still needs repair.

The repair splits every line into the JSON records it holds (``json.JSONDecoder.raw_decode``
from each ``{"op_code"`` that starts a record), keeps every record that parses whole, and
drops the torn pieces, with one exception: a torn *trial creation*. The replay numbers trials
by the order of their creation records, and every later record names its trial by that number,
so dropping one would move every later result onto its neighbour. A torn creation is therefore
replaced by the creation of a FAIL trial (``chicane:repaired``), and the records of that trial
that survive are ignored by the replay (a finished trial is not updated). What was dropped is
reported line by line.

Safety: the repair holds the journal's own lock (no worker can append meanwhile), writes a
byte-for-byte backup beside the journal first and checks it, checks that the repaired records
replay (an in-memory Optuna journal), and only then replaces the journal atomically. A journal
that parses already is left untouched (no backup, nothing written).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from optuna.trial import TrialState

from .errors import CampaignError

__all__ = ["RepairReport", "repair_journal"]

_START = re.compile(rb'\{\s*"op_code"\s*:\s*(\d+)')
_CREATE_TRIAL = 4  # optuna.storages.journal.JournalOperation.CREATE_TRIAL
_STUDY_ID = re.compile(rb'"study_id"\s*:\s*(\d+)')


@dataclass
class RepairReport:
    """What :func:`repair_journal` did: records kept, pieces dropped (``(line, bytes, what)``),
    trial creations replaced by FAIL trials, the backup's path (None when nothing was written)."""

    journal: Path
    kept: int = 0
    dropped: list[tuple[int, int, str]] = field(default_factory=list)
    placeholders: list[int] = field(default_factory=list)
    backup: Path | None = None
    trials: int = 0

    def lines(self) -> list[str]:
        if self.backup is None:
            return [f"{self.journal}: every line parses ({self.kept} records, {self.trials} "
                    "trials); nothing to repair"]
        out = [f"{self.journal}: kept {self.kept} intact records ({self.trials} trials); "
               f"backup of the original at {self.backup}"]
        out += [f"  line {line}: dropped {size} bytes ({what})" for line, size, what in
                self.dropped]
        out += [f"  trial id {t}: its creation record was torn; kept as a FAIL trial so that "
                "later trials keep their numbers" for t in self.placeholders]
        return out


def _pieces(line: bytes) -> list[tuple]:
    """One physical line as its pieces in order: ``("record", dict)`` for a record that
    parses whole, ``("torn", bytes, op_code or None, study_id or None)`` for the rest."""
    decoder = json.JSONDecoder()
    out: list[tuple] = []
    starts = [m.start() for m in _START.finditer(line)]
    first = starts[0] if starts else len(line)
    if line[:first].strip():
        out.append(("torn", line[:first], None, None))
    i = 0
    while i < len(starts):
        begin = starts[i]
        text = line[begin:].decode("utf-8", errors="replace")
        try:
            obj, used = decoder.raw_decode(text)
        except json.JSONDecodeError:
            obj = None
        if isinstance(obj, dict) and "op_code" in obj:
            out.append(("record", obj))
            stop = begin + len(text[:used].encode("utf-8"))
            while i + 1 < len(starts) and starts[i + 1] < stop:
                i += 1  # a start inside the record just decoded (a string holding one)
            rest = line[stop:starts[i + 1] if i + 1 < len(starts) else len(line)]
            if rest.strip():
                out.append(("torn", rest, None, None))
        else:
            piece = line[begin:starts[i + 1] if i + 1 < len(starts) else len(line)]
            sid = _STUDY_ID.search(piece)
            out.append(("torn", piece, int(_START.match(piece).group(1)),
                        None if sid is None else int(sid.group(1))))
        i += 1
    return out


def _placeholder(study_id: int) -> dict:
    return {"op_code": _CREATE_TRIAL, "worker_id": "chicane-repair", "study_id": study_id,
            "datetime_start": None, "state": TrialState.FAIL.value,
            "system_attrs": {"chicane:repaired": "creation record torn"}}


def _scan(data: bytes, report: RepairReport) -> tuple[list[dict], bool]:
    """The records to keep, in order, and whether anything was wrong."""
    out, damaged, trials, last_study = [], False, 0, 0
    for number, line in enumerate(data.split(b"\n"), start=1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
            pieces = [("record", obj)] if isinstance(obj, dict) and "op_code" in obj else None
        except (json.JSONDecodeError, UnicodeDecodeError):
            pieces = None
        if pieces is None:
            pieces = _pieces(line)
            damaged = True
        for kind, *rest in pieces:
            if kind == "record":
                rec = rest[0]
                trials += rec.get("op_code") == _CREATE_TRIAL
                last_study = int(rec.get("study_id", last_study) or 0)
                out.append(rec)
            elif rest[1] == _CREATE_TRIAL:
                out.append(_placeholder(last_study if rest[2] is None else rest[2]))
                report.placeholders.append(trials)
                trials += 1
            else:
                what = ("bytes that are no record" if rest[1] is None
                        else f"torn record, op_code {rest[1]}")
                report.dropped.append((number, len(rest[0]), what))
    report.kept = len(out) - len(report.placeholders)
    report.trials = trials
    return out, damaged


def _replays(path: Path) -> int:
    """The number of trials the journal at ``path`` replays to."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(path)))
    return sum(len(optuna.load_study(study_name=s.study_name, storage=storage).trials)
               for s in storage.get_all_studies())


def repair_journal(root) -> RepairReport:
    """Repair ``root``/study.journal (module docstring); a :class:`RepairReport`."""
    from optuna.storages.journal import JournalFileSymlinkLock

    root = Path(root)
    journal = root / "study.journal"
    if not journal.is_file():
        raise CampaignError(f"{str(root)!r}: no study.journal to repair (a campaign on a "
                            "database storage, or not a campaign folder)")
    report = RepairReport(journal)
    lock = JournalFileSymlinkLock(str(journal))
    if not lock.acquire():
        raise CampaignError(f"{journal}: its lock is held; stop the campaign's workers first")
    try:
        data = journal.read_bytes()
        records, damaged = _scan(data, report)
        if not damaged:
            return report
        stamp = time.strftime("%Y%m%dT%H%M%S")
        backup = journal.with_name(f"{journal.name}.backup-{stamp}")
        shutil.copy2(journal, backup)
        if backup.read_bytes() != data:
            raise CampaignError(f"{backup}: the backup copy differs from the journal; nothing "
                                "was changed")
        report.backup = backup
        tmp = journal.with_name(f".{journal.name}.repaired")
        with open(tmp, "wb") as fh:  # the repaired journal, checked before it replaces the old
            fh.write("".join(json.dumps(r, separators=(",", ":")) + "\n"
                             for r in records).encode("utf-8"))
            fh.flush()
            os.fsync(fh.fileno())
        try:
            replayed = _replays(tmp)
        except Exception as exc:  # noqa: BLE001 - any replay failure stops the repair
            tmp.unlink(missing_ok=True)
            raise CampaignError(f"{journal}: the repaired records do not replay "
                                f"({type(exc).__name__}: {exc}); nothing was changed, the "
                                f"backup is at {backup}") from None
        if replayed != report.trials:
            tmp.unlink(missing_ok=True)
            raise CampaignError(f"{journal}: the repaired records replay to {replayed} trials, "
                                f"expected {report.trials}; nothing was changed")
        os.replace(tmp, journal)
        return report
    finally:
        lock.release()

"""``chicane campaign repair``: glued journal lines split, intact records kept, numbering kept.

A glued line is what a torn append followed by a whole one leaves: the first part of one
record with the next record straight after it, no newline between. The tests make such lines
from real journals (a small Optuna study through the campaign's own storage, and a real
one-worker campaign in the slow step) and check the repaired journal against the original
trial by trial: what was intact is unchanged, the trial whose creation was torn is a FAIL
trial at its old number, and the backup is the damaged file byte for byte.
"""

from __future__ import annotations

import json
from pathlib import Path

import optuna
import pytest

from campaigns.cli import main
from campaigns.errors import CampaignError
from campaigns.repair import repair_journal
from campaigns.storage import open_storage

CREATE_TRIAL, SET_STATE_VALUES, SET_USER_ATTR = 4, 6, 8


def _glue(path: Path, index: int, keep: float = 0.5) -> bytes:
    """Tear line ``index`` (keep its first ``keep`` fraction) and glue the next line to it."""
    lines = path.read_bytes().split(b"\n")
    torn = lines[index][: int(len(lines[index]) * keep)]
    lines[index: index + 2] = [torn + lines[index + 1]]
    data = b"\n".join(lines)
    path.write_bytes(data)
    return data


def _line_of(path: Path, op: int, trial_number: int | None = None, nth: int = 0) -> int:
    """Index of the ``nth`` whole line with ``op_code == op`` (for trial records, of that
    trial id); lines glued before are skipped."""
    found = []
    for i, line in enumerate(path.read_bytes().split(b"\n")):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if rec["op_code"] == op and (trial_number is None or rec.get("trial_id") ==
                                     trial_number):
            found.append(i)
    return found[nth]


def _trials(root: Path, name: str):
    return optuna.load_study(study_name=name, storage=open_storage("", root)).trials


def _study(root: Path, n: int = 5):
    root.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(study_name="r", storage=open_storage("", root))

    def objective(t):
        t.set_user_attr("note", f"trial {t.number}")
        return (t.suggest_float("x", 0.0, 1.0) - 0.3) ** 2

    study.optimize(objective, n_trials=n)
    return study.trials


def test_a_torn_creation_becomes_a_fail_trial_and_later_trials_keep_their_numbers(tmp_path):
    """Trial 2's creation torn and glued to its next record, and one of trial 3's user
    attributes torn and glued: trials 0, 1 and 4 equal the originals (value, params, attrs),
    trial 2 is FAIL at number 2, trial 3 has its value and params without the torn attribute,
    the backup is the damaged file, and the report names both pieces. Without the placeholder
    trial 2's records would number trial 3 as 2 and so on: later results on the wrong trial."""
    before = _study(tmp_path)
    journal = tmp_path / "study.journal"
    _glue(journal, _line_of(journal, SET_USER_ATTR, trial_number=3))
    damaged = _glue(journal, _line_of(journal, CREATE_TRIAL, nth=2))
    with pytest.raises(Exception):  # noqa: B017 - any parse error: the journal is unreadable
        optuna.load_study(study_name="r", storage=open_storage("", tmp_path))
    report = repair_journal(tmp_path)
    assert report.backup is not None and report.backup.read_bytes() == damaged
    # the scratch copy it checked became the journal: nothing else is left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.journal", report.backup.name]
    assert report.placeholders == [2] and report.trials == 5
    assert [w for _, _, w in report.dropped] == [f"torn record, op_code {SET_USER_ATTR}"]
    after = _trials(tmp_path, "r")
    assert [t.number for t in after] == [0, 1, 2, 3, 4]
    for i in (0, 1, 4):
        assert (after[i].state, after[i].value, after[i].params, after[i].user_attrs) == (
            before[i].state, before[i].value, before[i].params, before[i].user_attrs)
    assert after[2].state.name == "FAIL"
    assert after[2].system_attrs["chicane:repaired"] == "creation record torn"
    assert (after[3].value, after[3].params) == (before[3].value, before[3].params)
    assert "note" not in after[3].user_attrs
    # a second repair finds nothing to do and writes nothing
    text = journal.read_bytes()
    again = repair_journal(tmp_path)
    assert again.backup is None and journal.read_bytes() == text
    assert "nothing to repair" in again.lines()[0]


def test_repair_on_the_command_line_and_bad_folders(tmp_path, capsys):
    """The command prints what it kept and dropped; a folder without a journal is a one-line
    error naming it, and nothing is written there."""
    _study(tmp_path / "c", n=3)
    journal = tmp_path / "c" / "study.journal"
    _glue(journal, _line_of(journal, SET_STATE_VALUES, nth=1), keep=0.3)
    assert main(["campaign", "repair", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "kept" in out and f"torn record, op_code {SET_STATE_VALUES}" in out
    assert [t.state.name for t in _trials(tmp_path / "c", "r")] == ["COMPLETE", "RUNNING",
                                                                    "COMPLETE"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(CampaignError, match="'.*empty': no study.journal to repair"):
        repair_journal(tmp_path / "empty")
    assert list((tmp_path / "empty").iterdir()) == []


@pytest.mark.slow
def test_a_glued_journal_of_a_real_campaign_keeps_every_intact_trial(tmp_path):
    """A real one-worker campaign (3 full solves on the two-variable box), its journal glued
    twice: in the middle of trial 1's records and at trial 2's creation. After the repair the
    campaign opens, trials 0 and 1 have their lap times, params and attributes as before (one
    torn attribute of trial 1 aside), trial 2 is FAIL at number 2, and the campaign's status
    reads it."""
    from specs import TWO_VARIABLES, campaign_spec

    from campaigns.campaign import campaign_status, run_campaign

    spec = tmp_path / "g.toml"
    spec.write_text(campaign_spec("g", solves=3, design=TWO_VARIABLES, sampler="random",
                                  seed=0, refine_top=0, evaluator={"time_limit_s": 300}))
    root = tmp_path / "g"
    run_campaign(spec, root=root, workers=1, progress=False, refine=False)
    before = [t for t in _trials(root, "g")]
    assert [t.state.name for t in before] == ["COMPLETE"] * 3
    journal = root / "study.journal"
    torn_attr = _line_of(journal, SET_USER_ATTR, trial_number=1, nth=1)
    key = next(iter(json.loads(journal.read_bytes().split(b"\n")[torn_attr])["user_attr"]))
    _glue(journal, torn_attr)
    _glue(journal, _line_of(journal, CREATE_TRIAL, nth=2))
    report = repair_journal(root)
    assert report.placeholders == [2] and len(report.dropped) == 1
    after = _trials(root, "g")
    assert after[0].value == before[0].value and after[0].params == before[0].params
    assert after[0].user_attrs == before[0].user_attrs
    assert after[1].value == before[1].value and after[1].params == before[1].params
    assert {k: v for k, v in after[1].user_attrs.items()} == {
        k: v for k, v in before[1].user_attrs.items() if k != key}
    assert after[2].state.name == "FAIL" and after[2].number == 2
    assert "trial" in campaign_status(root)

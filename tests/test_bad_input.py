"""The table of bad inputs tried, each run through the command line: exit status 2, one line on
stderr that names the thing, the value and what was expected, and nothing left behind.

    python tests/test_bad_input.py      # prints the table (category, input, error) as Markdown

Cases needing a PostgreSQL server (a database without a campaign, an unknown campaign name)
are in ``test_bad_postgres_input``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from specs import TWO_VARIABLES, campaign_spec  # noqa: E402 - the one spec builder
from test_tire_file import MINIMAL_52 as TIRE  # noqa: E402 - the minimal valid MF 5.2 file

SPEC = campaign_spec("bad", solves=2, design=TWO_VARIABLES, evaluator={"lease_s": 60},
                     sampler="random")


def _circle(n=40, radius=50.0, width=5.0):
    rows = []
    for i in range(n):
        t = 2 * math.pi * i / n
        rows.append([radius * math.cos(t), radius * math.sin(t), width, width])
    return rows


def _csv(rows):
    return "# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(
        ",".join(str(v) for v in r) for r in rows) + "\n"


def _with(rows, i, row):
    rows = [list(r) for r in rows]
    rows[i] = row
    return rows


def spec_edit(old, new):
    assert old in SPEC, old
    return SPEC.replace(old, new)


# (category, input shown in the table, files to write {name: text}, argv, expected in the error)
CASES = [
    ("spec", "unknown top-level field `wokers = 2`",
     {"s.toml": "wokers = 2\n" + SPEC}, ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "top level: unknown field 'wokers'"),
    ("spec", "unknown evaluator field `spacng = 3`",
     {"s.toml": spec_edit("spacing = 20.0", "spacing = 20.0\nspacng = 3")},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"], "[evaluator]: unknown field 'spacng'"),
    ("spec", "bounds with low >= high `cpsr = [5.0, 2.0]`",
     {"s.toml": spec_edit("cpsr = [2.0, 5.0]", "cpsr = [5.0, 2.0]")},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "design.cpsr: `low < high` must hold, but got low=5, high=2"),
    ("spec", "unknown design variable `cspr`",
     {"s.toml": spec_edit("cpsr = [2.0, 5.0]", "cspr = [2.0, 5.0]")},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"], "design.cspr: unknown design variable"),
    ("spec", "bounds outside the physical range `gear_ratio = [2, 10]`",
     {"s.toml": spec_edit("gear_ratio = [6.0, 10.0]", "gear_ratio = [2.0, 10.0]")},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "lies outside the catalogue's physical range"),
    ("spec", "budget `solves = 0`", {"s.toml": spec_edit("solves = 2", "solves = 0")},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "budget.solves: expected a finite number >= 1, got 0"),
    ("spec", "lease `lease_s = 1`", {"s.toml": spec_edit("lease_s = 60", "lease_s = 1")},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "evaluator.lease_s: expected a finite number >= 2.0, got 1.0"),
    ("spec", "outage budget `outage_s = -5`", {"s.toml": SPEC + "[storage]\noutage_s = -5\n"},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "storage.outage_s: expected a finite number > 0"),
    ("spec", "`warm_start = \"yes\"`",
     {"s.toml": spec_edit("lease_s = 60", 'lease_s = 60\nwarm_start = "yes"')},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "evaluator.warm_start: expected true or false, got 'yes'"),
    ("spec", "unknown sampler `annealing`",
     {"s.toml": spec_edit('name = "random"', 'name = "annealing"')},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"], "sampler.name: expected one of"),
    ("spec", "track file that does not exist",
     {"s.toml": spec_edit('name = "chicane-short"', 'file = "nowhere.csv"')},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"], "track.file:"),
    ("spec", "not TOML", {"s.toml": "name = \n"},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"], "not valid TOML"),
    ("spec", "spec that is neither a file nor a preset", {},
     ["campaign", "run", "no-such-campaign", "--dir", "{out}"],
     "'no-such-campaign' is neither a file nor a preset"),
    ("tire", "line without `=` (`PKX1 30`)", {"t.tir": TIRE.replace("PKX1 = 30", "PKX1 30")},
     ["tire", "show", "{t.tir}", "--out", "{out}"], "expected 'KEY = value'"),
    ("tire", "unknown version `FITTYP = 99`",
     {"t.tir": TIRE.replace("FITTYP = 6", "FITTYP = 99")},
     ["tire", "show", "{t.tir}", "--out", "{out}"],
     "FITTYP = 99 is not a known Magic Formula version"),
    ("tire", "truncated file (no lateral section)", {"t.tir": TIRE[:TIRE.index("[LATERAL")]},
     ["tire", "show", "{t.tir}", "--out", "{out}"], "needs key(s) PCY1, PDY1, PKY1, PKY2"),
    ("tire", "coefficient `PDX1 = nan`", {"t.tir": TIRE.replace("PDX1 = 1.5", "PDX1 = nan")},
     ["tire", "show", "{t.tir}", "--out", "{out}"], "PDX1 = 'nan' is not a finite number"),
    ("tire", "`FNOMIN = -3000`", {"t.tir": TIRE.replace("FNOMIN = 3000", "FNOMIN = -3000")},
     ["tire", "show", "{t.tir}", "--out", "{out}"], "FNOMIN = -3000 must be > 0"),
    ("tire", "file that does not exist", {}, ["tire", "show", "{tmp}/none.tir"],
     "tire file not found"),
    ("track", "NaN coordinate on line 7",
     {"t.csv": _csv(_with(_circle(), 5, [float("nan"), 0.0, 5.0, 5.0]))},
     ["track", "show", "{t.csv}", "--out", "{out}"], "t.csv:7: x = nan is not a finite number"),
    ("track", "4 points", {"t.csv": _csv(_circle()[:4])},
     ["track", "show", "{t.csv}", "--out", "{out}"], "4 points; a track needs at least 6"),
    ("track", "a point repeated", {"t.csv": _csv(_circle()[:6] + [_circle()[5]] + _circle()[6:])},
     ["track", "show", "{t.csv}", "--out", "{out}"], "t.csv:8 repeats the point before it"),
    ("track", "zero width", {"t.csv": _csv(_with(_circle(), 3, _circle()[3][:2] + [0.0, 5.0]))},
     ["track", "show", "{t.csv}", "--out", "{out}"], "t.csv:5: right width = 0 m must be > 0"),
    ("track", "misspelt built-in `chicane-circiut`", {},
     ["track", "show", "chicane-circiut", "--out", "{out}"], "best matches are 'chicane-circuit'"),
    ("cli", "`--budget 0`", {"s.toml": SPEC},
     ["campaign", "run", "{s.toml}", "--dir", "{out}", "--budget", "0"],
     "--budget 0: expected a positive number of solves"),
    ("cli", "`whatif` on a folder that is no campaign", {},
     ["whatif", "{tmp}", "--set", "gear_ratio=8"], "is not a campaign folder (no campaign.json)"),
    ("cli", "`--set gear_ratio` without a value", {},
     ["solve", "--set", "gear_ratio", "--track", "chicane-short"],
     "--set 'gear_ratio': expected name=value"),
    ("cli", "`solve --spacing 0.0001` (a mesh no machine holds)", {},
     ["solve", "--track", "chicane-short", "--spacing", "0.0001"],
     "5143897 intervals need about"),
    ("cli", "a campaign on a mesh no machine holds", {"s.toml": campaign_spec(
        "fine", solves=2, design=TWO_VARIABLES, evaluator={"spacing": 1e-4}, sampler="random")},
     ["campaign", "run", "{s.toml}", "--dir", "{out}"],
     "intervals need about"),
    ("cli", "`--set` of an unknown design variable", {},
     ["solve", "--set", "gear_ration=8", "--track", "chicane-short"], "gear_ration"),
    ("cli", "`campaign worker` with neither DIR nor --study", {}, ["campaign", "worker"],
     "give a campaign folder DIR, or --storage URL --study NAME"),
    ("cli", "`campaign worker --study` without --storage", {},
     ["campaign", "worker", "--study", "x"], "--study needs --storage URL"),
    ("cli", "`campaign status` of a folder that is no campaign", {},
     ["campaign", "status", "{tmp}"], "is not a campaign folder (no campaign.json)"),
    ("storage", "SQLite file in a folder that does not exist", {"s.toml": SPEC},
     ["campaign", "run", "{s.toml}", "--dir", "{out}", "--storage",
      "sqlite:////no/such/dir/db.sqlite"], "cannot be reached: unable to open database file"),
    ("storage", "PostgreSQL where no server listens", {"s.toml": SPEC},
     ["campaign", "create", "{s.toml}", "--dir", "{out}", "--storage",
      "postgresql://chicane@127.0.0.1:1/none"], "cannot be reached: connection failed"),
    ("storage", "password shown in no message", {"s.toml": SPEC},
     ["campaign", "create", "{s.toml}", "--dir", "{out}", "--storage",
      "postgresql://chicane:s3cret@127.0.0.1:1/none"], "postgresql://chicane:***@127.0.0.1:1"),
    ("storage", "unknown URL scheme `nosuchdb://`", {"s.toml": SPEC},
     ["campaign", "create", "{s.toml}", "--dir", "{out}", "--storage", "nosuchdb://x/y"],
     "storage 'nosuchdb://x/y' cannot be reached: Can't load plugin"),
    ("storage", "journal in a folder that does not exist", {"s.toml": SPEC},
     ["campaign", "create", "{s.toml}", "--dir", "{out}", "--storage",
      "journal:/no/such/dir/x.journal"], "folder '/no/such/dir' does not exist"),
    ("storage", "worker joining from an unreachable server", {},
     ["campaign", "worker", "{out}", "--study", "x", "--storage",
      "postgresql://chicane@127.0.0.1:1/none"], "cannot be reached: connection failed"),
]


def run_case(tmp: Path, files: dict, argv: list):
    """Write the case's files into ``tmp``, fill the placeholders, run the command line."""
    from campaigns.cli import main

    subs = {"{tmp}": str(tmp), "{out}": str(tmp / "out")}
    for name, text in files.items():
        (tmp / name).write_text(text)
        subs["{" + name + "}"] = str(tmp / name)
    args = []
    for a in argv:
        for k, v in subs.items():
            a = a.replace(k, v)
        args.append(a)
    return main(args), args


@pytest.mark.parametrize("category, what, files, argv, expected", CASES,
                         ids=[f"{c[0]}: {c[1]}" for c in CASES])
def test_bad_input_gives_one_clear_line(tmp_path, capsys, category, what, files, argv,
                                        expected):
    code, _ = run_case(tmp_path, files, argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("chicane: error: ") and "\n" not in err, err
    assert expected in err, err
    assert "s3cret" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir()), \
        "a failed command left files behind"


def test_bad_postgres_input(tmp_path, capsys, pg_url):
    """A database without a campaign, and an unknown campaign name: one line, nothing made."""
    from campaigns.cli import main

    out = tmp_path / "w"
    assert main(["campaign", "worker", str(out), "--study", "x", "--storage", pg_url]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds no campaign (no study tables)" in err and "\n" not in err
    (tmp_path / "s.toml").write_text(SPEC)
    assert main(["campaign", "create", str(tmp_path / "s.toml"), "--dir", str(tmp_path / "c"),
                 "--storage", pg_url]) == 0
    capsys.readouterr()
    assert main(["campaign", "worker", str(out), "--study", "nope", "--storage", pg_url]) == 2
    err = capsys.readouterr().err.strip()
    assert "has no campaign named 'nope'; it has ['bad']" in err and "\n" not in err
    assert not out.exists()


def markdown_table() -> str:
    import contextlib
    import io
    import tempfile

    lines = ["| category | input | error (stderr, exit status 2) |", "|---|---|---|"]
    for category, what, files, argv, _ in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            buf = io.StringIO()
            with contextlib.redirect_stderr(buf), contextlib.redirect_stdout(io.StringIO()):
                code, _ = run_case(Path(tmp), files, argv)
            err = buf.getvalue().strip().replace(tmp, "TMP").replace("|", "\\|")
        lines.append(f"| {category} | {what} | `{err}` (exit {code}) |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown_table())

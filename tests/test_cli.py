"""The command line: outputs, exit status and one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from campaigns.cli import main

SLICK = (
    Path(__file__).resolve().parents[1] / "fullmodel" / "data" / "tires" / "chicane_f3_slick.tir"
)


def test_tire_show_prints_a_summary_and_writes_a_png(tmp_path, capsys):
    assert main(["tire", "show", str(SLICK), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "MF version     5.2" in out and "FNOMIN         2500.0 N" in out
    png = tmp_path / "chicane_f3_slick_curves.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_tire_file_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.tir"
    bad.write_text("[MODEL]\nFITTYP = 61\nLONGVL = abc\n")
    assert main(["tire", "show", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err.startswith("chicane: error: ") and "LONGVL = 'abc' is not a number" in err


@pytest.mark.slow
def test_demo_runs_on_defaults(tmp_path, capsys):
    """The demo is a real 16-solve campaign with two workers (minutes): slow step of CI.

    What a reader of its report must be able to trust: the lap is within 0.2% of the lap on a
    twice finer mesh (2.5 m, the mesh study's reference: bench/mesh_short.py); the report's
    surrogate is cross-validated at R2 >= 0.9 or the report's first lines say it is not
    usable; the report passes the browser check when Chromium is there."""
    import json

    import fullmodel as fm

    assert main(["demo", "--out", str(tmp_path)]) == 0
    page = tmp_path / "demo" / "report" / "index.html"
    assert page.is_file()
    out = capsys.readouterr().out
    assert "report" in out and "done in" in out
    from campaigns.campaign import load_study
    from campaigns.folder import CampaignFolder

    folder = CampaignFolder.open(tmp_path / "demo")
    best = load_study(folder).best_trial
    car = fm.apply_design(fm.load_vehicle(), {"mounting": "on-board"})
    fine = fm.LapTimeProblem(car, "chicane-short", design_variables=list(best.params),
                             spacing=2.5).solve(dict(best.params))
    assert fine.success, fine.status
    assert abs(best.value - fine.lap_time_s) < 0.002 * fine.lap_time_s, (best.value,
                                                                           fine.lap_time_s)
    cv = json.loads((tmp_path / "demo" / "surrogates" / "cv.json").read_text())
    text = page.read_text()
    if cv.get("r2", 0.0) < 0.9:
        assert "Surrogate not usable" in text[:2000]
    from campaigns.browser import find_chromium

    if find_chromium() is not None:
        assert "0 broken, 0 links outside" in out


def test_vehicle_show_and_design_list(capsys):
    import re

    from fullmodel.vehicle import load_vehicle

    assert main(["vehicle", "show"]) == 0
    out = capsys.readouterr().out
    # every parameter with the value the preset file gives it (Table I l_f = 1.595 m), and
    # every reason whole (wrapped, never cut mid-word)
    assert re.search(r"geometry\.cog_to_front_axle +1\.595 m +\[paper\]", out)
    car = load_vehicle("yu2018-f3-electric")
    rows = [line for line in out.splitlines() if line.startswith("  ") and
            line.split()[0] in car.sources]
    assert len(rows) == len(car.sources)
    assert all(len(line.split()) >= 4 for line in rows), rows  # key, value, unit, [source]
    flat = " ".join(out.split())
    for info in car.sources.values():
        assert " ".join((info.get("ref") or info.get("why")).split()) in flat
    assert main(["design", "list"]) == 0
    assert "spring_stiffness_rear" in capsys.readouterr().out


def test_simulate_writes_csv_and_png(tmp_path, capsys):
    assert main(["simulate", "step_steer", "--out", str(tmp_path), "--dt", "0.02"]) == 0
    csv = tmp_path / "step_steer.csv"
    header = csv.read_text().splitlines()[0].split(",")
    for col in ("t", "vx", "vy", "yaw_rate", "roll", "pitch", "fz_fr", "fz_fl", "fz_rr", "fz_rl"):
        assert col in header
    assert (tmp_path / "step_steer.png").read_bytes()[:4] == b"\x89PNG"


def test_simulate_bad_design_value_is_one_line(capsys):
    assert main(["simulate", "bump", "--set", "spring_stiffness_front=-5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "spring_stiffness_front" in err


def test_solve_prints_and_writes_the_json_keys(tmp_path, capsys):
    import json

    out = tmp_path / "r.json"
    code = main(
        [
            "solve",
            "--track",
            "skidpad:25",
            "--spacing",
            "10",
            "--set",
            "wheel_inertia=0.6",
            "--json",
            str(out),
            "--plot",
            str(tmp_path / "fig"),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "lap time" in text and "Solve_Succeeded" in text
    data = json.loads(out.read_text())
    for key in (
        "lap_time_s",
        "success",
        "status",
        "iterations",
        "solve_time_s",
        "build_time_s",
        "n_nodes",
        "design",
        "gradient",
    ):
        assert key in data
    assert data["design"] == {"wheel_inertia": 0.6} and "wheel_inertia" in data["gradient"]
    assert (tmp_path / "fig" / "racing_line.png").is_file()


def test_track_show_and_bad_track(tmp_path, capsys):
    assert main(["track", "show", "chicane-short", "--out", str(tmp_path)]) == 0
    assert "closed" in capsys.readouterr().out
    assert main(["track", "show", str(tmp_path / "missing.csv")]) == 2
    assert "track file not found" in capsys.readouterr().err


def _parsers(parser, path=()):
    """Every (sub)command parser with its command path."""
    import argparse

    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def test_every_argument_of_every_subcommand_has_help_and_shows_its_default():
    import argparse

    from campaigns.cli import _parser

    checked = 0
    for path, parser in _parsers(_parser()):
        text = "".join(parser.format_help().split())  # the formatter wraps (also at hyphens)
        for a in parser._actions:
            if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert a.help, f"chicane {' '.join(path)}: argument {a.dest!r} has no help"
            if a.default not in (None, False, argparse.SUPPRESS):
                assert f"(default:{a.default})".replace(" ", "") in text, (path, a.dest, a.default)
                checked += 1
    assert checked >= 10  # solve's spacing, scheme, time limit, ...; demo's workers, ...


def test_debug_is_accepted_after_the_subcommand(tmp_path):
    from fullmodel.errors import TireFileError

    bad = tmp_path / "bad.tir"
    bad.write_text("[MODEL]\nFITTYP = 61\nLONGVL = abc\n")
    with pytest.raises(TireFileError, match="LONGVL"):
        main(["tire", "show", str(bad), "--debug"])
    with pytest.raises(TireFileError, match="LONGVL"):
        main(["--debug", "tire", "show", str(bad)])


def test_design_values_are_checked_against_the_catalogue_range(capsys):
    """One validation for every entry point: the physical range is in the message."""
    assert main(["solve", "--track", "chicane-short", "--set", "gear_ratio=100"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("chicane: error: --set 'gear_ratio' = 100 lies outside the catalogue's "
                   "physical range [4, 12]")
    assert main(["simulate", "bump", "--set", "gear_ratio=abc"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "chicane: error: --set 'gear_ratio' = 'abc': expected a number in [4, 12]"
    import fullmodel as fm
    from fullmodel.errors import VehicleError

    car = fm.load_vehicle()
    with pytest.raises(VehicleError, match=r"'brake_balance' = 0.9 lies outside .*\[0.45, 0.75\]"):
        fm.apply_design(car, {"brake_balance": 0.9})
    model = fm.VehicleModel(car, ["gear_ratio"])
    with pytest.raises(VehicleError, match=r"'gear_ratio' = 3 lies outside"):
        model.params({"gear_ratio": 3.0})


def test_surrogate_errors_are_one_line_not_a_traceback(tmp_path, capsys):
    """A campaign folder from someone else with a pickle where the what-if model should be."""
    import pickle

    (tmp_path / "campaign.json").write_text("{}")  # what marks a campaign folder
    (tmp_path / "surrogates").mkdir()
    (tmp_path / "surrogates" / "lap_time.lite.npz").write_bytes(pickle.dumps({"a": 1}))
    assert main(["whatif", str(tmp_path), "--set", "gear_ratio=8"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "lap_time.lite.npz" in err and "pickle" in err


def test_a_preset_campaign_is_created_outside_the_package(tmp_path, monkeypatch, capsys):
    """The README's example names a preset by its path inside the package: the campaign
    folder goes to ./chicane-output/NAME, and the package's folder is left as it was."""
    from campaigns.spec import PRESET_DIR

    before = sorted(p.name for p in PRESET_DIR.iterdir())
    monkeypatch.chdir(tmp_path)
    assert main(["campaign", "create", str(PRESET_DIR / "demo.toml")]) == 0
    out = capsys.readouterr().out
    assert sorted(p.name for p in PRESET_DIR.iterdir()) == before
    made = [p for p in (tmp_path / "chicane-output").iterdir() if p.is_dir()]
    assert len(made) == 1 and f"campaign folder: {made[0]}" in out


PEERS = Path(__file__).resolve().parents[2] / "shared" / "peers" / "fastest-lap"


@pytest.mark.skipif(not (PEERS / "catalunya.xml").is_file(), reason=f"{PEERS} is absent")
def test_fastest_lap_files_on_the_command_line(tmp_path, capsys):
    """The peer's track and car files work where a track or vehicle is asked for; a broken one
    is a one-line error with exit 2."""
    assert main(["track", "show", str(PEERS / "catalunya.xml"), "--out", str(tmp_path)]) == 0
    assert "4634.2 m, 500 nodes" in capsys.readouterr().out
    car = str(PEERS / "limebeer-2014-f1.xml")
    assert main(["simulate", "step_steer", "--vehicle", car, "--out", str(tmp_path),
                 "--dt", "0.05"]) == 0
    bad = tmp_path / "car.xml"
    bad.write_text((PEERS / "limebeer-2014-f1.xml").read_text().replace("<cd> 0.9 </cd>", ""))
    assert main(["simulate", "step_steer", "--vehicle", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "<chassis/aerodynamics/cd> is missing" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("when", ["build", "solve"])
def test_ctrl_c_ends_a_solve_with_one_line_and_exit_130(tmp_path, when):
    """SIGINT while the problem is built, or while IPOPT runs (where CasADi would turn it
    into a solver status and the unfinished iterate would be printed as a lap): one line, no
    traceback, no lap reported, exit 130."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "campaigns.cli", "solve", "--track", "norisring",
           "--spacing", "2"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT,
                                                                        signal.SIG_DFL))
    marker = "building the problem" if when == "build" else "solving ..."
    for line in proc.stdout:  # wait until the step is under way
        if marker in line:
            break
    if when == "solve":
        time.sleep(1.5)  # inside IPOPT (a cold solve at 2 m takes 5 s or more)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "chicane: interrupted"
    assert "lap time" not in out

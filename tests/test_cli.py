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
    """The demo is a real 16-solve campaign with two workers (minutes): slow step of CI."""
    assert main(["demo", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "demo" / "report" / "index.html").is_file()
    out = capsys.readouterr().out
    assert "report" in out and "done in" in out


def test_vehicle_show_and_design_list(capsys):
    assert main(["vehicle", "show"]) == 0
    assert "geometry.cog_to_front_axle" in capsys.readouterr().out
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

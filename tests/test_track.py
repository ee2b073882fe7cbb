"""Tracks: geometry of built-ins, real circuits, file formats and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SHARED

from fullmodel import load_track
from fullmodel.errors import UnknownNameError
from fullmodel.track import TrackError, track_from_points


def test_skidpad_curvature_is_one_over_radius():
    track = load_track("skidpad:30")
    assert track.closed
    assert track.length == pytest.approx(2 * math.pi * 30, rel=1e-4)
    # an interpolating periodic spline through 94 points of a circle: curvature to 1e-3
    np.testing.assert_allclose(track.curvature, 1 / 30, rtol=1e-3)


def test_straight_is_open_with_zero_curvature():
    track = load_track("straight:800")
    assert not track.closed and track.length == pytest.approx(800.0, rel=1e-9)
    assert np.abs(track.curvature).max() < 1e-9


def test_builtin_circuits_have_the_designed_character():
    circuit = load_track("chicane-circuit")
    assert 3000 < circuit.length < 4000 and circuit.closed
    radii = 1 / np.maximum(np.abs(circuit.curvature), 1e-9)
    assert radii.min() < 25  # a hairpin
    assert ((radii > 40) & (radii < 90)).any()  # medium corners
    assert ((radii > 150) & (radii < 400)).any()  # a fast corner
    # total turning of a closed circuit is one full turn
    turning = np.sum(circuit.curvature) * circuit.length / len(circuit.s)
    assert turning == pytest.approx(2 * math.pi, rel=1e-2)
    short = load_track("chicane-short")
    assert 300 < short.length < 600


@pytest.mark.parametrize(
    "name, length_km",
    [("Catalunya", 4.65), ("Monza", 5.79), ("Norisring", 2.3), ("Nuerburgring", 5.1)],
)
def test_real_circuits_load(name, length_km):
    path = SHARED / "tracks" / f"{name}.csv"
    if not path.is_file():
        pytest.skip("../shared/tracks absent")
    track = load_track(path)
    assert track.closed  # TUMFTM circuits
    assert track.length / 1000 == pytest.approx(length_km, rel=0.03)
    assert (track.width_left > 2).all() and (track.width_right > 2).all()


def write(tmp_path, rows, header="# x_m,y_m,w_tr_right_m,w_tr_left_m"):
    path = tmp_path / "t.csv"
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def circle_rows(n=40, radius=50.0, width=5.0):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return [[radius * math.cos(t), radius * math.sin(t), width, width] for t in a]


def test_plain_xy_csv_open_and_closed(tmp_path):
    rows = [[x, 0.0] for x in np.linspace(0, 300, 31)]
    track = load_track(write(tmp_path, rows, header="x,y"))
    assert not track.closed and track.length == pytest.approx(300, rel=1e-6)
    closed = load_track(write(tmp_path, [r[:2] for r in circle_rows()], header="x,y"))
    assert closed.closed


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            lambda r: r.__setitem__(5, [float("nan"), 0.0, 5.0, 5.0]) or r,
            r"t\.csv:7: x = nan is not a finite number",
        ),
        (lambda r: r[:4], "4 points; a track needs at least 6"),
        (lambda r: r[:6] + [r[5]] + r[6:], r"t\.csv:8 repeats the point before it"),
        (
            lambda r: r.__setitem__(3, r[3][:2] + [0.0, 5.0]) or r,
            r"t\.csv:5: right width = 0 m must be > 0",
        ),
    ],
)
def test_bad_tracks_name_the_point(tmp_path, edit, message):
    with pytest.raises(TrackError, match=message):
        load_track(write(tmp_path, edit(circle_rows())))


def test_tight_hairpin_cuts_the_inner_width(tmp_path):
    """Real data (Norisring) have hairpins whose inside width exceeds the radius: the usable
    inner width is cut to 0.9 R so that 1 - n C stays positive."""
    track = load_track(write(tmp_path, [[x, y, 60.0, 60.0] for x, y, *_ in circle_rows()]))
    inner = track.width_left  # counter-clockwise circle: the inside is on the left
    assert np.all(inner * np.abs(track.curvature) <= 0.9 + 1e-12)
    assert np.all(track.width_right == pytest.approx(60.0))


def test_self_crossing_centre_line_is_refused():
    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    x, y = 100 * np.sin(t), 50 * np.sin(2 * t)  # a figure of eight
    w = np.full(len(t), 3.0)
    with pytest.raises(TrackError, match="crosses itself"):
        track_from_points(x, y, w, w, name="eight", closed=True)


def test_unknown_track_name_lists_the_builtins():
    with pytest.raises(UnknownNameError, match="best matches are 'chicane-circuit'"):
        load_track("chicane-circiut")
    with pytest.raises(TrackError, match="not a number"):
        load_track("skidpad:big")


def test_built_in_circuits_are_the_tumftm_files_unchanged():
    """The four shipped circuits are byte-identical to TUMFTM/racetrack-database (the SHA-256
    of the licence note) and load as closed tracks of the stated lengths (+-1%)."""
    import hashlib
    import re
    from importlib import resources
    from pathlib import Path

    from fullmodel.track import CIRCUIT_FILES

    folder = Path(str(resources.files("fullmodel") / "data" / "tracks"))
    note = (folder / "LICENSE_NOTE.txt").read_text()
    assert "LGPL-3.0" in note and "OpenStreetMap contributors" in note
    sums = dict((name, digest) for digest, name in re.findall(r"([0-9a-f]{64})\s+(\S+\.csv)", note))
    lengths = {"norisring": 2296.0, "catalunya": 4650.0, "monza": 5790.0, "nuerburgring": 5144.0}
    for name, file in CIRCUIT_FILES.items():
        assert hashlib.sha256((folder / file).read_bytes()).hexdigest() == sums[file]
        track = load_track(name)
        assert track.closed and track.name == name
        assert track.length == pytest.approx(lengths[name], rel=0.01)
        shared = SHARED / "tracks" / file
        if shared.is_file():
            assert shared.read_bytes() == (folder / file).read_bytes()

"""The .tir reader and version detection: real files, format quirks, and bad input."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import SHARED_TIRES, shared_tire

from fullmodel.errors import TireFileError, TireInputError
from fullmodel.tire import MagicFormula, detect_version, parameters_from_tir, read_tir

MINIMAL_52 = """[MODEL]
FITTYP = 6
LONGVL = 16.7
[DIMENSION]
UNLOADED_RADIUS = 0.3
[VERTICAL]
FNOMIN = 3000
[LONGITUDINAL_COEFFICIENTS]
PCX1 = 1.6
PDX1 = 1.5
PKX1 = 30
[LATERAL_COEFFICIENTS]
PCY1 = 1.4
PDY1 = 1.4
PKY1 = -25
PKY2 = 2
[ALIGNING_COEFFICIENTS]
QBZ1 = 10
QCZ1 = 1.2
QDZ1 = 0.1
"""


def write(tmp_path, text, name="t.tir", newline="\n"):
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


@pytest.mark.parametrize(
    "name, version",
    [
        ("MagicFormula52_Parameters.tir", "5.2"),  # FITTYP = 6, CRLF
        ("MagicFormula61_Parameters.tir", "6.1"),  # FITTYP = 61, CRLF, tabs
        ("PacejkaBook_Defaults.tir", "6.1"),
        ("mf_185_80R14.tir", "5.2"),  # no FITTYP: PROPERTY_FILE_FORMAT = 'PAC2002'
        ("suv_Pac02Tire.tir", "5.2"),  # no FITTYP, no [MDI_HEADER], LFZO != 1
    ],
)
def test_shared_files_parse_with_the_right_version(name, version):
    tir = read_tir(shared_tire(name))
    assert detect_version(tir) == version
    params = parameters_from_tir(tir)
    assert params.fnomin > 0 and params.unloaded_radius > 0


def test_reader_quirks_of_the_pac2002_file():
    tir = read_tir(shared_tire("mf_185_80R14.tir"))
    # [SHAPE] holds bare number rows, here 4 rows of (radial, width)
    assert tir.shape == [(1.0, 0.0), (1.0, 0.4), (1.0, 0.9), (0.9, 1.0)]
    # three-digit exponent
    assert tir.number("VERTICAL_STIFFNESS") == pytest.approx(1.75e5, rel=0, abs=0)
    assert tir.string("PROPERTY_FILE_FORMAT") == "PAC2002"


def test_repeated_key_in_two_sections_keeps_both():
    tir = read_tir(shared_tire("MagicFormula61_Parameters.tir"))
    entries = tir.entries("MASS")
    assert {e.section for e in entries} == {"UNITS", "INERTIA"}
    assert isinstance(tir.number("MASS"), float)  # the numeric one, not 'kg'


def test_crlf_lf_and_tabs_give_the_same_numbers(tmp_path):
    text = MINIMAL_52.replace("PDX1 = 1.5", "PDX1\t=\t1.5\t$ tabbed comment")
    a = parameters_from_tir(read_tir(write(tmp_path, text, "a.tir", "\n")))
    b = parameters_from_tir(read_tir(write(tmp_path, text, "b.tir", "\r\n")))
    assert dict(a.values) == dict(b.values)
    assert a["PDX1"] == 1.5


def test_missing_scaling_factors_default_to_one_and_are_listed(tmp_path):
    params = parameters_from_tir(read_tir(write(tmp_path, MINIMAL_52)))
    assert params["LMUY"] == 1.0 and params["LFZO"] == 1.0 and params["PDY2"] == 0.0
    assert "LMUY" in params.defaulted and "PDY2" in params.defaulted
    assert "PDY1" not in params.defaulted


@pytest.mark.parametrize(
    "edit, expected",
    [
        (
            lambda t: t.replace("PDX1 = 1.5", "PDX1 = 1.5x"),
            r"t\.tir:\d+: \[LONGITUDINAL_COEFFICIENTS\] PDX1 = '1\.5x' is not a number",
        ),
        (
            lambda t: t.replace("FITTYP = 6", "FITTYP = 99"),
            "FITTYP = 99 is not a known Magic Formula version",
        ),
        (lambda t: t.replace("FITTYP = 6", "FITTYP = 5"), "MF-Tyre 5.0 is not supported"),
        (
            lambda t: t.replace("FITTYP = 6", "PROPERTY_FILE_FORMAT = 'USER'"),
            "PROPERTY_FILE_FORMAT = 'USER' without FITTYP",
        ),
        (lambda t: t.replace("FITTYP = 6\n", ""), "neither FITTYP nor PROPERTY_FILE_FORMAT"),
        (lambda t: t.replace("PDY1 = 1.4\n", ""), "needs key\\(s\\) PDY1"),
        (
            lambda t: t[: t.index("[LATERAL")],
            "needs key\\(s\\) PCY1, PDY1, PKY1, PKY2",
        ),  # truncated
        (lambda t: t.replace("PKX1 = 30", "PKX1 ="), "PKX1 has no value"),
        (lambda t: t.replace("PKX1 = 30", "PKX1 = 30\nPKX1 = 31"), "PKX1 is given twice"),
        (lambda t: t.replace("PKX1 = 30", "PKX1 30"), "expected 'KEY = value'"),
        (lambda t: t.replace("FNOMIN = 3000", "FNOMIN = -3000"), "FNOMIN = -3000 must be > 0"),
        (lambda t: "[UNITS]\nFORCE = 'kN'\n" + t, "FORCE = 'kN' is not supported"),
        (lambda t: t.replace("PDX1 = 1.5", "PDX1 = nan"), "PDX1 = 'nan' is not a finite number"),
        (lambda t: "", "no \\[SECTION\\] found"),
    ],
)
def test_bad_files_give_one_line_errors_naming_the_problem(tmp_path, edit, expected):
    path = write(tmp_path, edit(MINIMAL_52))
    with pytest.raises(TireFileError, match=expected) as info:
        MagicFormula.from_tir(path)
    assert "\n" not in str(info.value)


def test_missing_file_is_a_tire_file_error(tmp_path):
    with pytest.raises(TireFileError, match="tire file not found"):
        read_tir(tmp_path / "nope.tir")


def test_truncated_real_file_names_a_missing_key(tmp_path):
    if not SHARED_TIRES:
        pytest.skip("../shared absent")
    text = shared_tire("MagicFormula61_Parameters.tir").read_text()
    cut = text[: text.index("[LATERAL_COEFFICIENTS]")]
    with pytest.raises(TireFileError, match="needs key"):
        MagicFormula.from_tir(write(tmp_path, cut))


@pytest.mark.parametrize(
    "inputs, expected",
    [
        (dict(fz=[3000.0, 0.0]), r"fz\[1\] = 0 N: the normal load must be > 0"),
        (dict(fz=-5.0), r"fz\[0\] = -5 N"),
        (dict(fz=3000.0, slip_angle=[0.0, float("nan")]), r"slip_angle\[1\] = nan"),
        (dict(fz=3000.0, vx=float("inf")), r"vx\[0\] = inf"),
        (dict(fz=[3000.0, 3100.0], slip_angle=[0.0, 0.1, 0.2]), "shapes that broadcast"),
        (dict(fz="heavy"), "must be numbers"),
    ],
)
def test_bad_operating_points_raise_input_errors(tmp_path, inputs, expected):
    tire = MagicFormula.from_tir(write(tmp_path, MINIMAL_52))
    with pytest.raises(TireInputError, match=expected):
        tire.evaluate(**inputs)


def test_a_file_cut_inside_a_coefficient_section_is_flagged(tmp_path):
    """The shipped slick cut after QDZ1 (9 of the 33 aligning coefficients left): flagged with
    the section; the complete file and every complete public file are not (they hold 79-100%
    of each section's keys)."""
    slick = Path(__file__).resolve().parents[1] / "fullmodel/data/tires/chicane_f3_slick.tir"
    text = slick.read_text()
    cut = write(tmp_path, text[:text.index("QDZ2")], "cut.tir")
    with pytest.warns(UserWarning, match=r"ends inside \[ALIGNING_COEFFICIENTS\] with 9 of its 33"):
        tire = MagicFormula.from_tir(cut)
    assert "a cut file?" in tire.summary()
    assert parameters_from_tir(read_tir(slick)).cut_note() == ""
    for path in SHARED_TIRES:  # empty when ../shared is absent
        assert parameters_from_tir(read_tir(path)).cut_note() == "", path.name

"""Vehicle presets with provenance, the design catalogue and apply_design."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fullmodel import CATALOGUE, apply_design, design_variable, load_vehicle
from fullmodel.errors import UnknownNameError, VehicleError
from fullmodel.tire import MagicFormula
from fullmodel.vehicle import PAPER_EQ70, design_values, preset_names
from fullmodel.vehicle.presets import DATA_DIR


@pytest.fixture(scope="module")
def car():
    return load_vehicle("yu2018-f3-electric")


def test_preset_holds_the_paper_values(car):
    # Table I
    assert car.geometry.cog_to_front_axle == 1.595
    assert car.geometry.cog_to_rear_axle == 1.135
    assert (car.geometry.track_front, car.geometry.track_rear) == (1.585, 1.535)
    assert car.powertrain.total_power_kw == 165.0
    assert car.aero.drag_height == 0.18
    c = car.powertrain.components
    assert (c.motor_mass_factor, c.gear_fill_factor, c.gearbox_mass_correction) == (
        0.2845,
        0.7,
        3.1136,
    )
    # Tables III-IV
    assert car.mass.unsprung_mass == (11.0, 11.0, 13.0, 13.0)
    assert car.mass.wheel_inertia == (0.5,) * 4
    # sprung mass with powertrain of Table I = body + on-board powertrain mass of Table II
    assert car.mass.body_mass + 46.55 == pytest.approx(490.0, abs=1e-9)
    assert car.powertrain.mounting == "on-board"


def test_every_value_states_its_source(car):
    sources = car.sources
    assert len(sources) >= 50
    for key, info in sources.items():
        assert info["source"] in ("paper", "derived", "assumed"), key
        assert info.get("why" if info["source"] == "assumed" else "ref"), key
    assert sources["geometry.cog_to_front_axle"]["source"] == "paper"
    assert sources["geometry.cog_height"]["source"] == "assumed"


def test_preset_tires_load(car):
    for path in (car.tires.front, car.tires.rear):
        assert MagicFormula.from_tir(path).version == "5.2"


def test_frozen_and_replaceable(car):
    with pytest.raises(dataclasses.FrozenInstanceError):
        car.geometry.cog_height = 0.3
    other = dataclasses.replace(car, geometry=dataclasses.replace(car.geometry, cog_height=0.3))
    assert other.geometry.cog_height == 0.3 and car.geometry.cog_height == 0.28


def test_kinematics_tables_mirror_conventions(car):
    k = car.kinematics_front
    j0 = k.camber.jounce.index(0.0)
    s0 = k.camber.steer.index(0.0)
    assert k.camber.values[j0][s0] == pytest.approx(-0.035)
    assert k.road_wheel_steer.values[j0][s0] == 0.0
    # steering left (positive input): the left (inner) wheel steers more than the mean angle
    d = k.road_wheel_steer.steer[-1]
    assert k.road_wheel_steer.values[j0][-1] > d / 10.0
    # camber gain: bump makes camber more negative
    assert k.camber.values[-1][s0] < k.camber.values[0][s0]
    # rear is not steered
    assert all(v == 0.0 for row in car.kinematics_rear.road_wheel_steer.values for v in row)


def test_catalogue_covers_eq70_tables_and_mounting(car):
    for name in PAPER_EQ70:
        assert name in CATALOGUE
    assert len(PAPER_EQ70) == 14
    for name in ("unsprung_mass_front", "unsprung_mass_rear", "wheel_inertia", "mounting"):
        assert name in CATALOGUE
    # the catalogue's defaults are the preset's values, for the variables of its powertrain
    # (the engine's are fastest-lap's limebeer-2014-f1: 735.499 kW)
    values = design_values(car)
    for name, var in CATALOGUE.items():
        if var.applies_to(car):
            assert values[name] == var.default, name
        else:
            assert var.powertrains == ("engine",) and name not in values, name
        if not var.categorical:
            assert var.low < var.high and var.scale in ("linear", "log")
            assert var.low <= var.default <= var.high, name
            if var.scale == "log":
                assert var.low > 0


def test_engine_variables_default_to_the_fastest_lap_car():
    assert CATALOGUE["engine_power_kw"].default == 735.499


def test_apply_design_changes_only_what_it_names(car):
    new = apply_design(car, {"gear_ratio_rear": 9.0, "antiroll_scale_front": 0.0})
    assert new.powertrain.rear.gear_ratio == 9.0 and new.powertrain.front.gear_ratio == 7.86
    assert new.antiroll_front.scale == 0.0
    assert car.powertrain.rear.gear_ratio == 7.86  # input unchanged
    assert new.geometry == car.geometry and new.mass == car.mass


def test_mass_centre_moves_at_fixed_wheelbase(car):
    new = apply_design(car, {"cog_to_front_axle": 1.344})
    assert new.geometry.wheelbase == pytest.approx(car.geometry.wheelbase, abs=1e-12)
    assert new.geometry.cog_to_rear_axle == pytest.approx(2.73 - 1.344, abs=1e-12)


def test_unsprung_mass_is_moved_from_the_sprung_mass_as_in_table_iii(car):
    """Table III: [15, 15, 17, 17] kg unsprung goes with 474 kg sprung (490 at [11, 11, 13, 13])."""
    new = apply_design(car, {"unsprung_mass_front": 15.0, "unsprung_mass_rear": 17.0})
    assert new.mass.unsprung_mass == (15.0, 15.0, 17.0, 17.0)
    assert new.mass.body_mass + 46.55 == pytest.approx(474.0, abs=1e-9)
    total = lambda v: v.mass.body_mass + sum(v.mass.unsprung_mass)  # noqa: E731
    assert total(new) == pytest.approx(total(car), abs=1e-9)


def test_uniform_motor_variables_set_both_axles(car):
    new = apply_design(car, {"base_speed_rpm": 7000.0, "cpsr": 3.0, "gear_ratio": 8.5})
    for axle in (new.powertrain.front, new.powertrain.rear):
        assert (axle.base_speed_rpm, axle.cpsr, axle.gear_ratio) == (7000.0, 3.0, 8.5)
    split = apply_design(car, {"cpsr_front": 2.5})
    with pytest.raises(VehicleError, match="front .* and rear .* motor pairs differ"):
        design_values(split, ["cpsr"])


def test_unknown_design_name_lists_close_matches(car):
    with pytest.raises(UnknownNameError, match="best matches are 'gear_ratio_front'"):
        apply_design(car, {"gear_ratio_frnt": 8.0})
    with pytest.raises(UnknownNameError, match="unknown design variable"):
        design_variable("nope")


@pytest.mark.parametrize(
    "design, message",
    [
        ({"power_rear_kw": 165.0},
         r"'power_rear_kw' = 165 kW lies outside the catalogue's physical range \[40, 140\] kW"),
        ({"spring_stiffness_front": -1.0}, r"= -1 N/m lies outside .* \[30000, 1.2e\+06\] N/m"),
        ({"mounting": "hub"}, "'mounting' = 'hub': expected one of 'on-board', 'in-wheel'"),
        ({"cpsr_rear": math.nan}, r"expected a finite number in \[1.5, 6\]"),
        ({"gear_ratio_front": "eight"}, r"'eight': expected a number in \[4, 12\]$"),
        ({"cpsr": 3.0, "cpsr_front": 3.0}, "gives both 'cpsr'"),
        ({"cpsr_front": 0.5}, r"'cpsr_front' = 0.5 lies outside .* \[1.5, 6\]"),
        ({"unsprung_mass_front": 300.0}, r"= 300 kg lies outside .* \[8, 30\] kg"),
    ],
)
def test_bad_design_values_name_the_variable(car, design, message):
    with pytest.raises(VehicleError, match=message):
        apply_design(car, design)


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("power_rear_kw", 165.0, "power_rear_kw = 165.0 kW: must lie strictly between 0 and"),
        ("spring_stiffness_front", -1.0, "spring_stiffness = -1.0: must be finite and > 0"),
        ("cpsr_front", 0.5, "constant-power speed ratio must be >= 1"),
        ("unsprung_mass_front", 300.0, "body_mass"),
    ],
)
def test_the_vehicle_itself_rejects_unphysical_values(car, name, value, message):
    """Behind the catalogue's range (checked first by apply_design) the vehicle's own
    consistency checks still hold, e.g. for a preset file or a hand-built vehicle."""
    with pytest.raises(VehicleError, match=message):
        CATALOGUE[name]._set(car, value)


def test_unknown_preset_and_bad_preset_files(tmp_path):
    with pytest.raises(UnknownNameError, match="best matches are 'yu2018-f3-electric'"):
        load_vehicle("yu2018-f3")
    assert "yu2018-f3-electric" in preset_names()
    text = (DATA_DIR / "vehicles" / "yu2018-f3-electric.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace(
            'cog_height = { value = 0.28, unit = "m", source = "assumed", why',
            'cog_height = { value = 0.28, unit = "m", source = "guess", why',
        )
    )
    with pytest.raises(VehicleError, match=r"\[geometry\] cog_height: source = 'guess'"):
        load_vehicle(bad)
    bad.write_text(text.replace("track_rear =", "track_reer ="))
    with pytest.raises(UnknownNameError, match="unknown key 'track_reer'"):
        load_vehicle(bad)
    bad.write_text(text.replace('ref = "Table I l_f"', 'ref = ""'))
    with pytest.raises(VehicleError, match="needs a 'ref'"):
        load_vehicle(bad)
    bad.write_text(text.replace("value = 1.585", "value = -1.585"))
    with pytest.raises(VehicleError, match="track_front = -1.585"):
        load_vehicle(bad)
    bad.write_text("name = [")
    with pytest.raises(VehicleError, match="not valid TOML"):
        load_vehicle(bad)

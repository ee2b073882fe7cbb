"""fastest-lap's files read as they are: the f1-3dof vehicle, the discrete circuit, the stored
lap; broken copies get one-line errors naming the element; the simple Pacejka tire; the
engine powertrain as a design-space citizen.

The peer files are read from ../shared/peers/fastest-lap (never copied into the repository);
the tests that need them skip when it is absent.
"""

from __future__ import annotations

import math
import random
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import fullmodel as fm
from fullmodel.errors import ChicaneError, VehicleError
from fullmodel.fastest_lap import FastestLapError, read_lap, read_track, read_vehicle
from fullmodel.tire import SimplePacejka, SimplePacejkaParameters
from fullmodel.vehicle import CATALOGUE, EnginePowertrain

PEERS = Path(__file__).resolve().parents[2] / "shared" / "peers" / "fastest-lap"
CAR, TRACK = PEERS / "limebeer-2014-f1.xml", PEERS / "catalunya.xml"
LAP = PEERS / "f1_optimal_laptime_catalunya_discrete.xml"
needs_peers = pytest.mark.skipif(not CAR.is_file(), reason=f"{PEERS} is absent")


def _copy(tmp_path, source: Path, edit, folder="copy") -> Path:
    """An edited copy of ``source`` under the same file name (names and sources then match)."""
    tree = ET.parse(source)
    edit(tree.getroot())
    out = tmp_path / folder / source.name
    out.parent.mkdir(exist_ok=True)
    tree.write(out)
    return out


def _whole_car(v):
    """Mass, mass-centre position (from the front axle, height) and yaw inertia of the whole
    car from chicane's sprung and unsprung parts (point unsprung masses at the wheel centres)."""
    m_s, m_u = v.mass.body_mass, v.mass.unsprung_mass
    m = m_s + sum(m_u)
    g = v.geometry
    r = v.tires.front.radius
    xs = [g.cog_to_front_axle, g.cog_to_front_axle, -g.cog_to_rear_axle, -g.cog_to_rear_axle]
    ys = [-g.track_front / 2, g.track_front / 2, -g.track_rear / 2, g.track_rear / 2]
    # positions relative to the sprung CoG
    x_c = (
        sum(
            mu * (x)
            for mu, x in zip(
                m_u, [g.cog_to_front_axle] * 2 + [-g.cog_to_rear_axle] * 2, strict=True
            )
        )
        / m
    )
    h = (m_s * g.cog_height + sum(m_u) * r) / m
    izz = (
        v.mass.body_inertia[2]
        + m_s * x_c**2
        + sum(mu * ((x - x_c) ** 2 + y**2) for mu, x, y in zip(m_u, xs, ys, strict=True))
    )
    return m, g.cog_to_front_axle - x_c, h, izz


# ---------------------------------------------------------------------- vehicle
@needs_peers
def test_vehicle_file_becomes_the_same_car():
    """The whole car has the file's mass (660 kg), mass centre (1.8 m behind the front axle,
    0.3 m high) and yaw inertia (450 kg m^2), to 1e-9 (exact arithmetic); the downforce splits
    where the pressure centre lies (1.5 / 3.4 to the front); the brakes give the peer's axle
    torques (2 x 5000 x 0.6 and 2 x 5000 x 0.4 N m at full pedal); the engine its 735.499 kW
    on the rear axle; the tire angles are in radians."""
    v = read_vehicle(CAR)
    m, lf, h, izz = _whole_car(v)
    assert m == pytest.approx(660.0, rel=1e-12)
    assert lf == pytest.approx(1.8, rel=1e-9)
    assert h == pytest.approx(0.3, rel=1e-9)
    assert izz == pytest.approx(450.0, rel=1e-9)
    a = v.aero
    assert a.lift_coefficient_front / (a.lift_coefficient_front + a.lift_coefficient_rear) == (
        pytest.approx(1.5 / 3.4, rel=1e-12)
    )
    assert a.reference_area * a.drag_coefficient == pytest.approx(1.35)
    assert (v.brakes.max_torque_front, v.brakes.max_torque_rear) == pytest.approx((6000, 4000))
    pt = v.powertrain
    assert isinstance(pt, EnginePowertrain) and pt.driven_axle == "rear"
    assert pt.power_kw == pytest.approx(735.499) and pt.differential_stiffness == 10.47
    assert v.tires.front.lambda_max_1 == pytest.approx(math.radians(9.0))
    assert fm.load_vehicle(CAR) == v  # load_vehicle reads .xml files


@needs_peers
def test_vehicle_elements_in_another_order_and_without_units_give_the_same_car(tmp_path):
    """Elements found by name (shuffled children everywhere) and a missing units attribute
    meaning the peer's own unit (kW for the engine power, degrees for lambda-max, SI for the
    rest) give the same car; a units attribute in another unit is converted."""
    base = read_vehicle(CAR)
    rng = random.Random(3)

    def shuffle(node):
        kids = list(node)
        for k in kids:
            node.remove(k)
            shuffle(k)
        rng.shuffle(kids)
        node.extend(kids)

    assert read_vehicle(_copy(tmp_path, CAR, shuffle, "shuffled")) == base

    def strip(node):
        node.attrib.pop("units", None)
        for k in node:
            strip(k)

    assert read_vehicle(_copy(tmp_path, CAR, strip, "plain")) == base

    def millimetres(root):
        el = root.find("front-axle/track")
        el.text, el.attrib["units"] = "1460.0", "mm"

    assert read_vehicle(_copy(tmp_path, CAR, millimetres, "mm")) == base


@needs_peers
@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda r: r.find("chassis").remove(r.find("chassis/mass")), "<chassis/mass> is missing"),
        (lambda r: r.find("rear-tire").remove(r.find("rear-tire/Qy")), "<rear-tire/Qy> is missing"),
        (lambda r: setattr(r.find("chassis/mass"), "text", "heavy"), "<chassis/mass> = 'heavy'"),
        (lambda r: r.find("chassis/mass").set("units", "stone"), "units 'stone'"),
        (lambda r: r.find("front-tire").set("model", "tire-pacejka"), "is not supported"),
        (lambda r: r.set("type", "kart-6dof"), "type='kart-6dof'"),
        (lambda r: setattr(r.find("chassis/brake_bias"), "text", "1.5"), "brake_bias> = 1.5"),
    ],
)
def test_broken_vehicle_files_get_one_line_errors(tmp_path, edit, match):
    path = _copy(tmp_path, CAR, edit)
    with pytest.raises(FastestLapError, match=match) as info:
        read_vehicle(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_malformed_or_missing_xml_gets_one_line_errors(tmp_path):
    bad = tmp_path / "car.xml"
    bad.write_text("<vehicle type='f1-3dof'><chassis></vehicle>")
    with pytest.raises(FastestLapError, match="not well-formed XML"):
        fm.load_vehicle(bad)
    with pytest.raises(FastestLapError, match="no such file"):
        fm.load_vehicle(tmp_path / "absent.xml")
    other = tmp_path / "track.xml"
    other.write_text("<vehicle type='f1-3dof'/>")
    with pytest.raises(FastestLapError, match="root element <vehicle>; expected <circuit>"):
        fm.load_track(other)


# ---------------------------------------------------------------------- track
@needs_peers
def test_track_is_the_file_mirrored_into_iso_axes():
    """The peer's frame has z down: chicane's centre line is the file's mirrored in y, so the
    file's left boundary (its own points, not used by the reader) lies at n = +n_l to the
    left (within 0.3 m: the file's own stated boundary fit error is 0.25 m); the curvature
    integrates to the heading change of one lap (+-2 pi) and the file's 500 points are the
    mesh nodes of its spacing."""
    track = read_track(TRACK)
    assert track.closed and len(track.s) == 500
    assert track.length == pytest.approx(4634.15, abs=0.01)
    root = ET.parse(TRACK).getroot()

    def arr(path):
        return np.array([float(v) for v in root.find(path).text.split(",")])

    lx, ly = arr("data/left_boundary/x"), -arr("data/left_boundary/y")
    gx, gy = track.to_global(track.s, track.width_left)
    assert np.max(np.hypot(gx - lx, gy - ly)) < 0.3
    rx, ry = arr("data/right_boundary/x"), -arr("data/right_boundary/y")
    gx, gy = track.to_global(track.s, -track.width_right)
    assert np.max(np.hypot(gx - rx, gy - ry)) < 0.3
    ds = np.diff(np.append(track.s, track.length))
    turning = float(np.sum(track.curvature * ds))
    assert abs(abs(turning) - 2 * math.pi) < 0.05
    mesh = track.mesh(track.length / 500)
    np.testing.assert_allclose(mesh[:-1], track.s, atol=1e-6)
    assert fm.load_track(TRACK).length == track.length


@needs_peers
@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda r: r.find("data").remove(r.find("data/nl")), "<data/nl> is missing"),
        (lambda r: r.set("type", "open"), "type='open'"),
        (
            lambda r: setattr(r.find("data/yaw_dot"), "text", "1, 2, 3"),
            "has 3 values; expected 500",
        ),
        (
            lambda r: setattr(
                r.find("data/nr"),
                "text",
                r.find("data/nr").text.replace(r.find("data/nr").text.split(",")[4], " nan", 1),
            ),
            "not finite",
        ),
    ],
)
def test_broken_track_files_get_one_line_errors(tmp_path, edit, match):
    path = _copy(tmp_path, TRACK, edit)
    with pytest.raises(FastestLapError, match=match) as info:
        read_track(path)
    assert "\n" not in str(info.value)


@needs_peers
def test_stored_lap_reads_in_chicane_conventions():
    lap = read_lap(LAP)
    assert lap.attrs["lap_time_s"] == pytest.approx(77.791438)
    assert len(lap) == 500 and lap.t.is_monotonic_increasing
    # lap time = the integral of ds / v along the stored lap, to the trapezoid's accuracy
    assert lap.t.iloc[-1] == pytest.approx(77.791438 - 9.2683 / lap.speed.iloc[-1], rel=2e-3)
    assert 23.0 < lap.speed.min() and lap.speed.max() < 96.0
    # left turns (positive curvature) are taken with positive yaw rate, in ISO axes (the
    # racing line's curvature is not the centre line's: measured correlation 0.83; a wrong
    # mirror would give -0.83)
    track = read_track(TRACK)
    assert np.corrcoef(track.curvature_at(lap.s) * lap.speed, lap.yaw_rate)[0, 1] > 0.7


# ---------------------------------------------------------------------- tire
def _tire(**overrides):
    values = dict(
        radius=0.33,
        reference_load_1=2000.0,
        reference_load_2=6000.0,
        mu_x_max_1=1.75,
        mu_x_max_2=1.40,
        mu_y_max_1=1.80,
        mu_y_max_2=1.45,
        kappa_max_1=0.11,
        kappa_max_2=0.10,
        lambda_max_1=math.radians(9.0),
        lambda_max_2=math.radians(8.0),
        shape_x=1.9,
        shape_y=1.9,
        vertical_stiffness=2e5,
    )
    values.update(overrides)
    return SimplePacejka(SimplePacejkaParameters(**values))


def test_simple_tire_peaks_where_and_as_high_as_its_parameters_say():
    """Pure slip: the largest |F_y| over slip angle is mu_y(F_z) F_z, reached at tan(alpha) =
    0.7532 lambda_max(F_z) (the peak of sin(Q atan(S rho)), Q = 1.9: rho = tan(pi / (2 Q)) / S),
    and likewise for F_x and kappa_max; mu and the peak slips are the straight lines through
    the two reference loads (to 1e-3: the slip grid's resolution)."""
    tire = _tire()
    for fz in (2000.0, 4000.0, 7000.0):
        mu_y = 1.80 + (fz - 2000.0) * (1.45 - 1.80) / 4000.0
        lam = math.radians(9.0 + (fz - 2000.0) * (8.0 - 9.0) / 4000.0)
        alpha = np.arctan(np.linspace(0.0, 3.0 * lam, 3001))
        fy = tire.evaluate(fz=np.full_like(alpha, fz), slip_angle=alpha, outputs=("Fy",))["Fy"]
        k = int(np.argmax(np.abs(fy)))
        s = math.pi / (2 * math.atan(1.9))
        rho = math.tan(math.pi / (2 * 1.9)) / s
        assert abs(fy[k]) == pytest.approx(mu_y * fz, rel=1e-6)
        assert math.tan(alpha[k]) == pytest.approx(rho * lam, rel=1e-3)
        assert fy[k] < 0  # ISO-W: positive slip angle, negative lateral force
        mu_x = 1.75 + (fz - 2000.0) * (1.40 - 1.75) / 4000.0
        kap = np.linspace(0.0, 0.4, 4001)
        fx = tire.evaluate(fz=np.full_like(kap, fz), slip_ratio=kap, outputs=("Fx",))["Fx"]
        assert fx.max() == pytest.approx(mu_x * fz, rel=1e-6)


def test_simple_tire_combined_slip_stays_inside_the_friction_ellipse():
    """Combined slip shares one normalised slip: (F_x / mu_x F_z)^2 + (F_y / mu_y F_z)^2 <= 1
    everywhere (= sin^2(...) <= 1), equal to 1 on the peak's circle rho = 0.7532."""
    tire = _tire()
    rng = np.random.default_rng(0)
    n = 2000
    fz = rng.uniform(500.0, 9000.0, n)
    out = tire.evaluate(
        fz=fz,
        slip_ratio=rng.uniform(-0.4, 0.4, n),
        slip_angle=rng.uniform(-0.4, 0.4, n),
        outputs=("Fx", "Fy", "mux", "muy"),
    )
    use = (out["Fx"] / (out["mux"] * fz)) ** 2 + (out["Fy"] / (out["muy"] * fz)) ** 2
    assert use.max() <= 1.0 + 1e-9
    assert np.all(out["mux"] >= 1.0 - 1e-9)  # the peer's floor mu_min = 1


def test_simple_tire_parameters_are_checked():
    with pytest.raises(ChicaneError, match="reference_load_1 < reference_load_2"):
        _tire(reference_load_1=7000.0)
    with pytest.raises(ChicaneError, match="shape_x = -1"):
        _tire(shape_x=-1.0)


# ---------------------------------------------------------------------- engine powertrain
def _engine(car):
    return replace(car, powertrain=EnginePowertrain(power_kw=300.0, max_torque=2500.0))


def test_design_variables_that_mean_nothing_for_the_powertrain_are_refused():
    electric = fm.load_vehicle()
    engine = _engine(electric)
    with pytest.raises(VehicleError, match="'base_speed_rpm_rear'.*powertrain is 'engine'"):
        fm.VehicleModel(engine, ["base_speed_rpm_rear"])
    with pytest.raises(VehicleError, match="'engine_power_kw'.*powertrain is 'electric'"):
        fm.apply_design(electric, {"engine_power_kw": 400.0})
    model = fm.VehicleModel(engine, ["engine_power_kw", "brake_balance", "cog_to_front_axle"])
    assert model.control_names == ("steer", "pedal")
    assert fm.apply_design(engine, {"engine_power_kw": 400.0}).powertrain.power_kw == 400.0
    assert CATALOGUE["engine_power_kw"].applies_to(engine)


def test_engine_torque_is_capped_by_power_and_split_by_the_differential():
    """Full throttle at 60 m/s straight (above the low-speed torque limit): the engine gives
    P_max at the rear axle's spin, the front wheels get no drive torque, and a locked speed
    difference moves torque k_d (omega_l - omega_r) to the slower wheel."""
    car = _engine(fm.load_vehicle())
    car = replace(car, powertrain=replace(car.powertrain, differential_stiffness=10.0))
    model = fm.VehicleModel(car)
    x = model.design_state(60.0)
    idx = {n: i for i, n in enumerate(fm.STATE_NAMES)}
    x[idx["omega_rl"]] += 2.0  # left rear 2 rad/s faster
    sig = np.asarray(model.signals(x, np.array([0.0, 1.0]), model.p0)).ravel()
    names = list(fm.SIGNAL_NAMES)
    torque, power = sig[names.index("engine_torque")], sig[names.index("engine_power")]
    # the envelope's smooth max(|omega|, P / T_max) over 1 rad/s costs 1e-5 of the power
    assert power == pytest.approx(300e3, rel=1e-4)
    rr, rl = sig[names.index("motor_torque_rr")], sig[names.index("motor_torque_rl")]
    assert rr + rl == pytest.approx(torque, rel=1e-12)
    assert rr - rl == pytest.approx(2 * 10.0 * 2.0, rel=1e-9)
    assert sig[names.index("motor_torque_fr")] == 0.0


def test_single_pedal_smooths_each_axle_brake_over_its_own_width():
    """At zero pedal each smooth part is half its width (sqrt(0 + eps^2) / 2): with the peer's
    energy-lap smoothing (throttle and rear brakes 0.1, front 3.2e-3) the rear wheels carry
    their share of the full demand times 0.05, the front ones times 1.6e-3; the identity
    pos(x) - neg(x) = x holds for the throttle and the rear brakes of equal width."""
    car = _engine(fm.load_vehicle())
    eps_f = 1e-5**0.5
    opts = fm.ModelOptions(
        pedal_smoothing=0.1, brake_pedal_smoothing=eps_f, rear_brake_pedal_smoothing=0.1
    )
    model = fm.VehicleModel(car, options=opts)
    x = model.design_state(30.0)
    sig = np.asarray(model.signals(x, np.array([0.0, 0.0]), model.p0)).ravel()
    names = list(fm.SIGNAL_NAMES)
    balance = car.brakes.balance
    full = model.full_brake_demand()
    front = sig[names.index("brake_torque_fr")]
    rear = sig[names.index("brake_torque_rr")]
    # the friction torque is -share x demand x tanh(omega / 0.1 rad/s): tanh = 1 to 1e-12 here
    assert front == pytest.approx(-0.5 * balance * full * eps_f / 2, rel=1e-9)
    assert rear == pytest.approx(-0.5 * (1 - balance) * full * 0.1 / 2, rel=1e-9)
    throttle, f, r = model.pedal_parts(np.array([-0.3, 0.0, 0.4]), np.sqrt)
    np.testing.assert_allclose(throttle - r, [-0.3, 0.0, 0.4], atol=1e-15)
    assert not np.allclose(throttle - f, [-0.3, 0.0, 0.4], atol=1e-4)
    with pytest.raises(VehicleError, match="rear_brake_pedal_smoothing = -1"):
        fm.ModelOptions(rear_brake_pedal_smoothing=-1.0)


# ---------------------------------------------------------------------- laps
def test_engine_car_lap_respects_its_envelope_and_gains_from_power():
    """An engine car's lap on the short built-in track: it solves, the pedal stays in [-1, 1],
    the engine never gives more than P_max and the wheels never more than the engine; 100 kW
    more makes the lap faster (and the parameter multiplier says so: negative gradient)."""
    car = _engine(fm.load_vehicle())
    problem = fm.LapTimeProblem(
        car, "chicane-short", spacing=10.0, design_variables=["engine_power_kw"]
    )
    slow = problem.solve()
    fast = problem.solve({"engine_power_kw": 400.0}, warm_start=slow)
    assert slow.success and fast.success
    traj = slow.trajectory
    assert traj.pedal.between(-1 - 1e-9, 1 + 1e-9).all()
    assert traj.engine_power.max() <= 300e3 * (1 + 1e-6)
    assert (traj.power_motor <= traj.engine_power + 1.0).all()
    assert fast.lap_time_s < slow.lap_time_s
    assert slow.gradient["engine_power_kw"] < 0


@needs_peers
@pytest.mark.slow
def test_fastest_lap_f1_lap_on_catalunya_is_reproduced():
    """Step 1 of bench/peer_fastest_lap.py: the rigid 14-DOF car with the peer's parameters,
    drag moment, mesh (trapezoidal, its 500 points) and regularisation: the lap within 0.5%
    of the peer's 77.791438 s and the speed trace within 2 km/h RMS of the peer's at its 500
    points (the issue's bounds; measured -0.03% and 0.49 km/h)."""
    track = read_track(TRACK)
    car = read_vehicle(CAR, suspension="rigid", drag_moment="fastest-lap")
    problem = fm.LapTimeProblem(
        car,
        track,
        spacing=track.length / 500,
        scheme="trapezoidal",
        half_width=0.73,
        control_rate_weight=0.0,
        arc_length_weights={"steer": 50.0, "pedal": 0.016},
    )
    result = problem.solve()
    assert result.success
    assert result.lap_time_s == pytest.approx(77.791438, rel=5e-3)
    lap = read_lap(LAP)
    traj = result.trajectory
    speed = np.hypot(traj.vx, traj.vy).to_numpy()
    assert np.allclose(traj.s, lap.s, atol=1e-6)  # the same nodes
    rms = 3.6 * np.sqrt(np.mean((speed - lap.speed.to_numpy()) ** 2))
    assert rms <= 2.0

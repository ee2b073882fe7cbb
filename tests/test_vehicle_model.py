"""The 14-DOF model: equilibrium, a second derivation, symmetry, linear range, energy, masses."""

from __future__ import annotations

import ne_reference
import numpy as np
import pytest

import fullmodel as fm
from fullmodel.errors import UnknownNameError, VehicleError
from fullmodel.model import STATE_NAMES
from fullmodel.simulation import bump, step_steer
from fullmodel.vehicle import KinematicTable

CORNERS = ("fr", "fl", "rr", "rl")


@pytest.fixture(scope="module")
def car():
    return fm.load_vehicle()


@pytest.fixture(scope="module")
def model(car):
    return fm.VehicleModel(car)


def test_static_loads_sum_to_weight_and_split_by_mass_centre(car, model):
    eq = fm.static_equilibrium(model)
    weight = eq.total_weight
    assert eq.fz.sum() == pytest.approx(weight, rel=1e-3)  # the bound
    assert eq.fz.sum() == pytest.approx(weight, rel=1e-9)  # actually reached: 1e-11 N residual
    m = model.mass_summary()
    L = car.geometry.wheelbase
    g = car.gravity
    front = (
        m["sprung"] * g * car.geometry.cog_to_rear_axle / L
        + (m["unsprung"][0] + m["unsprung"][1]) * g
    )
    # 1e-6: the static camber thrust (+-8 N, through the first-order roll/pitch kinematics)
    # leaves jounces of ~1e-9 m, i.e. ~1e-3 N of spring force
    assert eq.fz[0] + eq.fz[1] == pytest.approx(front, rel=1e-6)
    assert eq.fz[0] == pytest.approx(eq.fz[1], rel=1e-12)  # left-right symmetric car
    assert eq.ride_height == pytest.approx(car.geometry.cog_height, abs=1e-8)


def test_at_speed_the_loads_grow_by_the_downforce(model):
    rest = fm.static_equilibrium(model)
    fast = fm.static_equilibrium(model, speed=50.0)
    assert fast.downforce > 3000.0
    # residual: horizontal tire forces act through the small pitch angle (first-order kinematics)
    assert fast.fz.sum() - rest.fz.sum() == pytest.approx(fast.downforce, rel=1e-3)
    assert fast.ride_height < rest.ride_height


def test_lagrange_and_newton_euler_give_the_same_accelerations(model):
    rng = np.random.default_rng(11)
    props = {k: np.asarray(v) for k, v in model._mass_props(p=model.p0).items()}
    for _ in range(5):
        q = np.concatenate(
            [
                rng.normal(0, 10, 2),
                [0.28 + rng.normal(0, 0.01)],
                rng.normal(0, 0.03, 2),
                rng.uniform(-3, 3, 1),
                0.28 + rng.normal(0, 0.01, 4),
                rng.normal(0, 5, 4),
            ]
        )
        dq = np.concatenate(
            [
                rng.normal(0, 20, 3),
                rng.normal(0, 0.5, 3),
                rng.normal(0, 0.3, 4),
                rng.normal(60, 10, 4),
            ]
        )
        Q = rng.normal(0, 2000, 14)
        lagrange = np.asarray(model.eom(q, dq, Q, model.p0)).ravel()
        newton_euler = ne_reference.accelerations(q, dq, Q, props)
        np.testing.assert_allclose(
            lagrange, newton_euler, rtol=1e-9, atol=1e-9 * np.abs(newton_euler).max()
        )


def test_design_parameters_match_apply_design(car):
    names = [
        "cog_to_front_axle",
        "spring_stiffness_rear",
        "antiroll_scale_front",
        "gear_ratio",
        "unsprung_mass_front",
        "power_rear_kw",
    ]
    values = {
        "cog_to_front_axle": 1.40,
        "spring_stiffness_rear": 4e5,
        "antiroll_scale_front": 3.0,
        "gear_ratio": 9.1,
        "unsprung_mass_front": 17.0,
        "power_rear_kw": 110.0,
    }
    free = fm.VehicleModel(car, names)
    fixed = fm.VehicleModel(fm.apply_design(car, values))
    rng = np.random.default_rng(3)
    x = fixed.design_state(25.0)
    x[STATE_NAMES.index("vy")] = 0.6
    x[STATE_NAMES.index("yaw_rate")] = 0.3
    x[STATE_NAMES.index("roll")] = 0.01
    x[STATE_NAMES.index("omega_fr")] *= 1.03
    u = np.array([0.3, 200.0, 150.0, 300.0, 250.0]) + rng.normal(0, 1, 5)
    a = np.asarray(free.f(x, u, free.params(values))).ravel()
    b = np.asarray(fixed.f(x, u, fixed.p0)).ravel()
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)
    assert free.mass_summary(values)["total"] == pytest.approx(
        fixed.mass_summary()["total"], rel=1e-14
    )


def test_mirrored_steer_gives_mirrored_response(model):
    left = fm.simulate(model, "step_steer", steer=0.25, rtol=1e-8)
    right = fm.simulate(model, "step_steer", steer=-0.25, rtol=1e-8)
    for name in ("vy", "yaw_rate", "roll", "Y"):
        scale = np.abs(left[name]).max()
        np.testing.assert_allclose(left[name], -right[name], atol=1e-6 * scale, err_msg=name)
    for name in ("vx", "pitch", "Z"):
        np.testing.assert_allclose(
            left[name], right[name], atol=1e-6 * np.abs(left[name]).max(), err_msg=name
        )
    np.testing.assert_allclose(left["fz_fr"], right["fz_fl"], atol=1e-6 * left["fz_fr"].max())


def test_linear_range_yaw_gain_matches_single_track_model(car, model):
    """Steady yaw-rate gain r / delta = v / (L + K v^2), K = m (b/C_f - a/C_r) / L, with the axle
    cornering stiffnesses C of the same tire at the static loads and cambers."""
    speed, steer = 20.0, 0.02  # input angle; the road-wheel angle is steer / ratio
    df = fm.simulate(model, step_steer(speed=speed, steer=steer, duration=4.0))
    r_sim = df.yaw_rate.iloc[-1]
    eq = fm.static_equilibrium(model, speed=speed)
    sig = np.asarray(model.signals(eq.state, np.zeros(5), model.p0)).ravel()
    camber = [model.signal(sig, f"camber_{c}") for c in CORNERS]
    tires = model.tires
    k = [
        abs(
            float(tires[0 if i < 2 else 1].evaluate(fz=eq.fz[i], camber=camber[i], vx=speed)["Kya"])
        )
        for i in range(4)
    ]
    c_f, c_r = k[0] + k[1], k[2] + k[3]
    m = model.mass_summary()["total"]
    L = car.geometry.wheelbase
    f_front = eq.fz[0] + eq.fz[1]
    a = L * (1 - f_front / eq.fz.sum())  # CoG of the whole car from the front axle
    b = L - a
    K = m * (b / c_f - a / c_r) / L
    delta = steer / model.steering_ratio
    r_lin = speed * delta / (L + K * speed**2)
    assert r_sim == pytest.approx(r_lin, rel=0.05)


def test_energy_balance_over_a_manoeuvre(model):
    df = fm.simulate(model, "swept_sine", energy=True, duration=4.0, rtol=1e-8, atol=1e-8)
    energy = df.kinetic_energy + df.potential_energy
    work = df.work_torque + df.work_tire + df.work_aero + df.work_damper
    flows = np.abs(df.work_torque).max() + np.abs(df.work_tire).max() + np.abs(df.work_aero).max()
    residual = (energy - energy.iloc[0]) - work
    assert flows > 1e4  # J: the balance is tested on real energy flows
    assert np.abs(residual).max() < 1e-5 * flows  # CVODES tolerances 1e-8


def test_in_wheel_motors_same_mass_more_unsprung_motion(car):
    onboard = fm.VehicleModel(car)
    inwheel = fm.VehicleModel(fm.apply_design(car, {"mounting": "in-wheel"}))
    a, b = onboard.mass_summary(), inwheel.mass_summary()
    assert a["total"] == pytest.approx(b["total"], rel=1e-14)
    assert np.all(b["unsprung"] > a["unsprung"] + 10.0)
    da, db = fm.simulate(onboard, bump()), fm.simulate(inwheel, bump())
    assert db.fz_fr.min() > 0 and da.fz_fr.min() > 0  # the wheels stay on the road
    p2p = lambda d: d.z_fr.max() - d.z_fr.min()  # noqa: E731
    assert p2p(db) > 1.03 * p2p(da)


def test_powertrain_mass_reproduces_table_ii(car):
    assert fm.powertrain_mass(car) == pytest.approx(46.55, rel=5e-3)
    in_wheel = fm.apply_design(
        car, {"base_speed_rpm": 6208.0, "cpsr": 4.02, "gear_ratio": 8.60, "mounting": "in-wheel"}
    )
    assert fm.powertrain_mass(in_wheel) == pytest.approx(50.25, rel=5e-3)


def test_motor_envelope_is_constant_torque_then_constant_power():
    from fullmodel.powertrain import motor_peak_torque, motor_torque_limit

    # the corner at n_b is rounded over 50 rpm: away from it the error is (50^2/4)/|n - n_b| rpm,
    # 0.12 rpm (2e-5) at 1000 rpm and 0.1 rpm (8e-6) at 2 n_b
    tb = motor_peak_torque(41.25, 6195.0)
    assert tb == pytest.approx(9550 * 41.25 / 6195.0, rel=1e-4)  # eq. (11) with 9550 ~ 30000/pi
    assert float(motor_torque_limit(1000.0, 41.25, 6195.0)) == pytest.approx(tb, rel=1e-4)
    n = 2 * 6195.0
    power = float(motor_torque_limit(n, 41.25, 6195.0)) * n * 2 * np.pi / 60
    assert power == pytest.approx(41250.0, rel=1e-4)


def test_full_power_acceleration_uses_the_envelope(model):
    df = fm.simulate(model, "acceleration", duration=3.0)
    assert df.vx.iloc[-1] > df.vx.iloc[0] + 15.0
    late = df.iloc[-1]
    power = sum(late[f"torque_{c}"] * late[f"omega_{c}"] for c in CORNERS)
    assert power == pytest.approx(165e3, rel=0.02)  # above base speed: P_max at the wheels
    assert late["motor_speed_limit_rpm_fr"] == pytest.approx(6195.0 * 3.92, rel=1e-12)  # eq. 9
    assert late["motor_speed_rpm_fr"] < late["motor_speed_limit_rpm_fr"]


def test_bad_inputs_name_the_field(car, model):
    with pytest.raises(
        VehicleError, match="steering input 3 rad is outside the kinematic table range"
    ):
        fm.simulate(model, "step_steer", steer=3.0)
    with pytest.raises(VehicleError, match="body_mass"):
        fm.apply_design(car, {"unsprung_mass_rear": 400.0})
    with pytest.raises(VehicleError, match="jounce = .* must be strictly increasing"):
        KinematicTable(jounce=(0.0, -0.01), steer=(0.0,), values=((0.0,), (0.0,)))
    with pytest.raises(VehicleError, match="values must be 2 x 1"):
        KinematicTable(jounce=(0.0, 0.01), steer=(0.0,), values=((0.0,),))
    with pytest.raises(UnknownNameError, match="best matches"):
        fm.VehicleModel(car, ["gear_ratio_frnt"])
    with pytest.raises(VehicleError, match="structural"):
        fm.VehicleModel(car, ["mounting"])
    with pytest.raises(UnknownNameError, match="unknown manoeuvre 'step_stear'"):
        fm.simulate(model, "step_stear")

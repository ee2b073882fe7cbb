"""The 14-DOF model: equilibrium, a second derivation, symmetry, linear range, energy, masses."""

from __future__ import annotations

import ne_reference
import numpy as np
import pytest

import fullmodel as fm
from fullmodel.errors import UnknownNameError, VehicleError
from fullmodel.model import STATE_NAMES, ModelOptions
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


def _random_state(model, rng):
    x = model.design_state(30.0)
    x[:6] += rng.normal(0, [5.0, 1.0, 0.2, 0.5, 0.5, 0.5])
    x[6:10] += rng.normal(0, 0.3, 4)
    x[10:14] *= 1 + rng.normal(0, 0.05, 4)
    x[16] += rng.normal(0, 0.01)
    x[17:19] += rng.normal(0, 0.03, 2)
    x[19] = rng.uniform(-3, 3)
    x[20:24] += rng.normal(0, 0.01, 4)
    return x


def _newton_euler(model, x, u, loads, torque):
    """The accelerations of tests/ne_reference.py for the model's state and given loads."""
    car = model.vehicle
    sig = np.asarray(model.signals(x, u, model.p0)).ravel()

    def per_corner(name):
        return np.array([model.signal(sig, f"{name}_{c}") for c in CORNERS])

    signals = dict(
        delta=per_corner("steer_angle"),
        f_bs=per_corner("suspension_force"),
        f_arb=per_corner("antiroll_force"),
        drag=model.signal(sig, "drag"),
        down_front=model.signal(sig, "downforce_front"),
        down_rear=model.signal(sig, "downforce_rear"),
    )
    props = {k: np.asarray(v) for k, v in model._mass_props(p=model.p0).items()}
    geometry = dict(
        lf=car.geometry.cog_to_front_axle,
        lr=car.geometry.cog_to_rear_axle,
        cog_height=car.geometry.cog_height,
        drag_height=car.aero.drag_height,
    )
    return ne_reference.accelerations(x, loads, torque, signals, props, geometry, car.gravity)


def _random_loads(rng):
    """Tire loads of a car at the limit (Fz near the static loads, |Fx|, |Fy| up to ~1.5 Fz,
    moments of a few tens of N m) and wheel torques of +-500 N m."""
    loads = np.vstack(
        [
            rng.normal(0, 1500.0, (2, 4)),
            rng.normal(1600.0, 200.0, (1, 4)),
            rng.normal(0, 50.0, (3, 4)),
        ]
    )
    return loads, rng.normal(0, 500.0, 4)


@pytest.mark.parametrize("mounting", ["on-board", "in-wheel"])
def test_lagrange_agrees_with_newton_euler_from_free_body_diagrams(car, mounting):
    """The Lagrangian with the tire loads and wheel torques given agrees with a Newton-Euler
    derivation from free-body diagrams (tire force at the contact patch, joint forces between
    carrier and body: tests/ne_reference.py) at random states, steering inputs, loads and
    torques. 1e-9: both are exact linear solves of the same mechanics (measured ~4e-16)."""
    model = fm.VehicleModel(fm.apply_design(car, {"mounting": mounting}))
    rng = np.random.default_rng(11)
    for _ in range(5):
        x = _random_state(model, rng)
        u = np.concatenate([[rng.uniform(-1.5, 1.5)], rng.normal(0, 300, 4), [0.0]])
        loads, torque = _random_loads(rng)
        lagrange = np.asarray(model.eom_from_loads(x, u, model.p0, loads, torque)).ravel()
        newton_euler = _newton_euler(model, x, u, loads, torque)
        np.testing.assert_allclose(
            lagrange, newton_euler, rtol=1e-9, atol=1e-9 * np.abs(newton_euler).max()
        )


def test_newton_euler_detects_the_printed_eq35(car):
    """The paper's printed eq. (35) puts the tire forces on the body at ground level and adds
    the drive torque's reaction besides, so the tire's moment about the wheel centre is
    counted twice. The free-body check sees it: in steady braking (every tire at Fx = -1500 N,
    wheel torques Fx r so the wheels do not spin up) its body pitch acceleration exceeds the
    free-body one by exactly the twice-counted sum |Fx| r / J_yy (1e-4: the unsprung masses'
    share of the pitch inertia, measured 1e-5), and at random states the two disagree by 2-9e-3
    of the largest acceleration, 1e6 times the physical form's tolerance."""
    # the paper's model, as printed: no bump stops either (the random states below reach
    # 45 mm of jounce, where the stops' kilonewtons would set the scale of the comparison)
    model = fm.VehicleModel(
        car, options=ModelOptions(reaction_torque="paper-eq35", bump_stops=False)
    )
    eq = fm.static_equilibrium(model, 30.0)
    x, u = eq.state.copy(), np.zeros(6)
    radius = x[20:24]
    loads = np.zeros((6, 4))
    loads[0], loads[2] = -1500.0, eq.fz
    torque = -1500.0 * radius
    printed = np.asarray(model.eom_from_loads(x, u, model.p0, loads, torque)).ravel()
    free_body = _newton_euler(model, x, u, loads, torque)
    j_yy = float(model._mass_props(p=model.p0)["body_inertia"][1])
    twice_counted = float(np.sum(1500.0 * radius)) / j_yy
    assert printed[4] - free_body[4] == pytest.approx(twice_counted, rel=1e-4)
    assert printed[4] == pytest.approx(2 * free_body[4], rel=0.05)  # about double
    rng = np.random.default_rng(11)
    for _ in range(3):
        x = _random_state(model, rng)
        u = np.concatenate([[rng.uniform(-1.5, 1.5)], rng.normal(0, 300, 4), [0.0]])
        loads, torque = _random_loads(rng)
        printed = np.asarray(model.eom_from_loads(x, u, model.p0, loads, torque)).ravel()
        newton_euler = _newton_euler(model, x, u, loads, torque)
        assert np.abs(printed - newton_euler).max() > 1e-3 * np.abs(newton_euler).max()


def test_design_parameters_match_apply_design(car):
    names = [
        "cog_to_front_axle",
        "spring_stiffness_rear",
        "antiroll_scale_front",
        "gear_ratio",
        "unsprung_mass_front",
        "power_rear_kw",
        "brake_balance",
    ]
    values = {
        "cog_to_front_axle": 1.40,
        "spring_stiffness_rear": 4e5,
        "antiroll_scale_front": 3.0,
        "gear_ratio": 9.1,
        "unsprung_mass_front": 17.0,
        "power_rear_kw": 110.0,
        "brake_balance": 0.66,
    }
    free = fm.VehicleModel(car, names)
    fixed = fm.VehicleModel(fm.apply_design(car, values))
    rng = np.random.default_rng(3)
    x = fixed.design_state(25.0)
    x[STATE_NAMES.index("vy")] = 0.6
    x[STATE_NAMES.index("yaw_rate")] = 0.3
    x[STATE_NAMES.index("roll")] = 0.01
    x[STATE_NAMES.index("omega_fr")] *= 1.03
    u = np.array([0.3, 200.0, 150.0, 300.0, 250.0, 900.0]) + rng.normal(0, 1, 6)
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
    sig = np.asarray(model.signals(eq.state, np.zeros(6), model.p0)).ravel()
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
    work = df.work_motor + df.work_brake + df.work_tire + df.work_aero + df.work_damper
    flows = np.abs(df.work_motor).max() + np.abs(df.work_tire).max() + np.abs(df.work_aero).max()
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
    with pytest.raises(VehicleError, match=r"'unsprung_mass_rear' = 400 kg lies outside .*"
                                           r"\[8, 30\] kg"):
        fm.apply_design(car, {"unsprung_mass_rear": 400.0})
    with pytest.raises(VehicleError, match="body_mass"):  # the vehicle's own check behind it
        fm.CATALOGUE["unsprung_mass_rear"]._set(car, 400.0)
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


def test_bump_stops_hold_the_corner_inside_its_tables_and_store_what_they_push():
    """The stops engage at 75% of the kinematic tables' jounce range: below that the corner's
    force is the paper's spring and damper exactly; beyond, the stop's force is the slope of
    its stored energy (to 1e-9, symbolic), rises C2 from the engagement (force, rate and its
    derivative 0 there) to 5 kN at the tables' edge, and acts in rebound with the opposite
    sign; the model adds it to the corner's suspension force."""
    import casadi as ca

    from fullmodel.suspension import STOP_ENGAGE, bump_stop

    travel = 0.04
    d = ca.SX.sym("d")
    force, energy = bump_stop(d, travel)
    f = ca.Function("f", [d], [force, ca.gradient(energy, d), ca.jacobian(force, d),
                               ca.jacobian(ca.jacobian(force, d), d)])
    d0 = STOP_ENGAGE * travel
    for x in (0.0, 0.5 * d0, d0 - 1e-9, -d0 + 1e-9):
        assert all(float(v) == 0.0 for v in f(x))
    for x in (d0 + 1e-4, 0.035, travel, 0.05, -0.035, -travel):
        F, dV, _, _ = (float(v) for v in f(x))
        assert F == pytest.approx(dV, rel=1e-9)
    assert float(f(travel)[0]) == pytest.approx(5000.0, rel=1e-12)
    assert float(f(-travel)[0]) == pytest.approx(-5000.0, rel=1e-12)
    # C2 at the engagement: past it by x the rate is 3 k3 x^2 and its slope 6 k3 x, both
    # vanishing as x -> 0 (k3 = 5 kN / (10 mm)^3)
    k3 = 5000.0 / (travel - d0) ** 3
    for x in (1e-6, 1e-4):
        _, _, k, dk = (float(v) for v in f(d0 + x))
        assert k == pytest.approx(3 * k3 * x * x, rel=1e-6)
        assert dk == pytest.approx(6 * k3 * x, rel=1e-6)

    car = fm.load_vehicle()
    with_stops = fm.VehicleModel(car)
    without = fm.VehicleModel(car, options=ModelOptions(bump_stops=False))
    names = list(fm.SIGNAL_NAMES)
    u = np.zeros(len(with_stops.control_names))
    for lift, expected in ((0.020, 0.0), (0.038, float(f(0.038)[0]))):
        x = with_stops.design_state(20.0)
        x[STATE_NAMES.index("z_fr")] += lift
        a = np.asarray(with_stops.signals(x, u, with_stops.p0)).ravel()
        b = np.asarray(without.signals(x, u, without.p0)).ravel()
        assert a[names.index("jounce_fr")] == pytest.approx(lift, rel=1e-9)
        diff = a[names.index("suspension_force_fr")] - b[names.index("suspension_force_fr")]
        assert diff == pytest.approx(expected, rel=1e-9, abs=1e-9)
        assert a[names.index("suspension_force_fl")] == b[names.index("suspension_force_fl")]

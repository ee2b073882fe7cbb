"""Whole-vehicle balances of the 14-DOF model in steady manoeuvres.

These are checks a second derivation cannot share with the first: the moments about the CoG
of every external force and moment (tires at their contact patches, aerodynamic forces at
their points of action, gravity at the mass centres) against the rate of change of the
angular momentum of body, unsprung masses and spinning wheels as the model defines them; and
the load transfer a reader can check by hand, m a h / L and m a h / track.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import fullmodel as fm
from fullmodel.model import SIGNAL_NAMES, STATE_NAMES
from fullmodel.vehicle import EnginePowertrain

CORNERS = ("fr", "fl", "rr", "rl")
PEER_CAR = Path(__file__).resolve().parents[2] / "shared" / "peers" / "fastest-lap" / (
    "limebeer-2014-f1.xml"
)


def engine_car():
    """The paper's car with a 300 kW engine on the rear axle through a viscous differential
    (fastest-lap's stiffness) in place of its four motors."""
    return replace(
        fm.load_vehicle(),
        powertrain=EnginePowertrain(
            power_kw=300.0, max_torque=2500.0, driven_axle="rear", differential_stiffness=10.47
        ),
    )


def _car(kind):
    if kind == "electric":
        return fm.load_vehicle()
    if kind == "engine":
        return engine_car()
    if not PEER_CAR.is_file():
        pytest.skip(f"{PEER_CAR} is absent (../shared holds the peer files)")
    return fm.load_vehicle(PEER_CAR)


# the paper's electric car, an engine car with the Magic Formula tires, and fastest-lap's F1
# car (simple Pacejka tires, drag along the airflow) with the rigid suspension
@pytest.fixture(scope="module", params=["electric", "engine", "fastest-lap-f1"])
def car(request):
    return _car(request.param)


@pytest.fixture(scope="module")
def model(car):
    return fm.VehicleModel(car)


def _wheel_centre_acceleration(x, qdd, x_w, y_w, i):
    """Inertial acceleration of wheel centre i from its position r(q) (eq. 16 kinematics)."""
    q = ca.SX.sym("q", 14)
    dq = ca.SX.sym("dq", 14)
    X, Y, Z, roll, pitch, yaw = (q[k] for k in range(6))
    z_rel = q[6 + i] - (Z + y_w * roll - x_w * pitch)
    hx, hy = x_w + pitch * z_rel, y_w - roll * z_rel
    pos = ca.vertcat(
        X + ca.cos(yaw) * hx - ca.sin(yaw) * hy, Y + ca.sin(yaw) * hx + ca.cos(yaw) * hy, q[6 + i]
    )
    J = ca.jacobian(pos, q)
    f = ca.Function("k", [q, dq], [J, ca.mtimes(ca.jacobian(ca.mtimes(J, dq), q), dq)])
    q_num = np.concatenate([[0.0, 0.0, x[16], x[17], x[18], 0.0], x[20:24], np.zeros(4)])
    Jn, bias = f(q_num, x[:14])
    return np.asarray(Jn) @ qdd + np.asarray(bias).ravel()


def moment_balance(model, row):
    """(external moment, rate of angular momentum, CoG acceleration) about the sprung CoG, in the
    yaw frame, at one row of a simulation."""
    car = model.vehicle
    x = np.array([row[n] for n in STATE_NAMES])
    u = np.array([row[n] for n in model.control_names])
    p = model.p0
    xd = np.asarray(model.f(x, u, p)).ravel()
    qdd = np.concatenate([[xd[0] - x[5] * x[1], xd[1] + x[5] * x[0]], xd[2:14]])
    props = {k: np.asarray(v).ravel() for k, v in model._mass_props(p=p).items()}
    sig = np.asarray(model.signals(x, u, p)).ravel()

    def S(name):
        return sig[SIGNAL_NAMES.index(name)]

    Z, roll, pitch, zu = x[16], x[17], x[18], x[20:24]

    def body_offset(bx, by, bz):  # small roll and pitch (assumption 2)
        return np.array([bx + pitch * bz, by - roll * bz, bz + roll * by - pitch * bx])

    external = np.zeros(3)
    rate = props["body_inertia"] * qdd[3:6]
    for i, c in enumerate(CORNERS):
        x_w, y_w = props["x_w"][i], props["y_w"][i]
        wheel = body_offset(x_w, y_w, zu[i] - (Z + y_w * roll - x_w * pitch))
        patch = wheel - np.array([0.0, 0.0, zu[i]])
        d = S(f"steer_angle_{c}")
        cd, sd = np.cos(d), np.sin(d)
        fx, fy = S(f"fx_{c}"), S(f"fy_{c}")
        mx, my = S(f"mx_{c}"), S(f"my_{c}")
        external += np.cross(patch, [fx * cd - fy * sd, fx * sd + fy * cd, S(f"fz_{c}")])
        external += [mx * cd - my * sd, mx * sd + my * cd, S(f"mz_{c}")]
        m_u = props["unsprung_mass"][i]
        external += np.cross(wheel, [0.0, 0.0, -m_u * car.gravity])
        a_wheel = _wheel_centre_acceleration(x, qdd, x_w, y_w, i)
        rate += np.cross(wheel, m_u * (a_wheel - qdd[0:3]))  # about the moving CoG
        rate += props["spin_inertia"][i] * qdd[10 + i] * np.array([-sd, cd, 0.0])
    h = car.geometry.cog_height
    for offset, force in (
        ((0.0, 0.0, car.aero.drag_height - h), (-S("drag"), -S("aero_side_force"), 0.0)),
        ((props["x_w"][0], 0.0, 0.0), (0.0, 0.0, -S("downforce_front"))),
        ((props["x_w"][2], 0.0, 0.0), (0.0, 0.0, -S("downforce_rear"))),
    ):
        external += np.cross(body_offset(*offset), force)
    return external, rate, qdd[0:3]


@pytest.fixture(scope="module")
def steady(model):
    """Steady straight-line braking at 40 m/s, full power from 5 m/s, cornering at 20 m/s on
    R = 50 m; read where each is steady."""
    return {
        "braking": fm.simulate(model, "braking", speed=40.0).iloc[100],
        "acceleration": fm.simulate(model, "acceleration").iloc[100],
        "cornering": fm.simulate(model, "constant_radius", speed=20.0, radius=50.0).iloc[590],
    }


@pytest.mark.parametrize("case", ["braking", "acceleration", "cornering"])
def test_moments_about_the_cog_balance_the_angular_momentum(model, steady, case):
    """Pitch and roll: external moments = rate of angular momentum, to 1% of m |a| h (the
    model's kinematics are first order in roll and pitch, assumption 2: measured 0.3% in
    braking and acceleration, 0.2% in cornering)."""
    external, rate, acc = moment_balance(model, steady[case])
    m = model.mass_summary()["total"]
    scale = m * np.hypot(acc[0], acc[1]) * model.vehicle.geometry.cog_height
    assert np.hypot(acc[0], acc[1]) > 7.0  # m/s^2: a real manoeuvre
    np.testing.assert_array_less(np.abs(external - rate)[:2], 0.01 * scale)


def test_the_printed_eq35_breaks_the_pitch_balance():
    """The same balance fails for the paper's printed eq. (35) (tire moment about the wheel
    centre counted twice): the pitch residual is of the order of m a h itself (measured 94% in
    braking at 40 m/s)."""
    car = fm.load_vehicle()
    printed = fm.VehicleModel(car, options=fm.model.ModelOptions(reaction_torque="paper-eq35"))
    external, rate, acc = moment_balance(
        printed, fm.simulate(printed, "braking", speed=40.0).iloc[100]
    )
    m = printed.mass_summary()["total"]
    assert abs(external[1] - rate[1]) > 0.5 * m * abs(acc[0]) * car.geometry.cog_height


@pytest.mark.parametrize("case, low, high", [("braking", 0.9, 1.25), ("acceleration", 0.9, 1.25)])
def test_longitudinal_load_transfer_is_the_moment_balance(model, steady, case, low, high):
    """Front-axle load change (static equilibrium at the same speed subtracted, so the
    aerodynamic loads cancel) within 0.9-1.25 of -m a_x h / L: the rest is the wheels' spin
    inertia and the drag's height (measured 0.99 in braking, 1.10 under full power)."""
    row = steady[case]
    car = model.vehicle
    _, _, acc = moment_balance(model, row)
    eq = fm.static_equilibrium(model, speed=row.vx)
    change = row.fz_fr + row.fz_fl - eq.fz[0] - eq.fz[1]
    m = model.mass_summary()["total"]
    reference = -m * acc[0] * car.geometry.cog_height / car.geometry.wheelbase
    assert low <= change / reference <= high


def test_lateral_load_transfer_is_the_moment_balance(model, steady):
    """Outer-side (right, in a left turn) load change within 2% of m a_y h / track (mean
    track; the rest is the CoG's outward shift as the body rolls: measured 1.8%)."""
    row = steady["cornering"]
    car = model.vehicle
    _, _, acc = moment_balance(model, row)
    eq = fm.static_equilibrium(model, speed=row.vx)
    change = row.fz_fr + row.fz_rr - eq.fz[0] - eq.fz[2]
    m = model.mass_summary()["total"]
    track = 0.5 * (car.geometry.track_front + car.geometry.track_rear)
    assert change == pytest.approx(m * acc[1] * car.geometry.cog_height / track, rel=0.02)


def test_energy_balance_with_friction_brakes_and_regeneration():
    """Braking from 40 m/s with the friction brakes and the motors regenerating: the change of
    kinetic plus potential energy equals the work of motors, brakes, tires, aerodynamics and
    dampers to 1e-6 of the energy flows (CVODES at 1e-8: measured 6e-9); the friction brakes
    only dissipate; the energy regenerated is at most the braking work and at most the
    kinetic energy the car lost, and never more than the battery's charge power allows."""
    model = fm.VehicleModel(fm.load_vehicle())
    df = fm.simulate(
        model, "braking", speed=40.0, regen=1.0, duration=2.0, energy=True, rtol=1e-8, atol=1e-8
    )
    energy = df.kinetic_energy + df.potential_energy
    work = df.work_motor + df.work_brake + df.work_tire + df.work_aero + df.work_damper
    flows = sum(np.abs(df[c]).max() for c in ("work_motor", "work_brake", "work_tire", "work_aero"))
    assert flows > 1e5  # J: real energy flows
    residual = (energy - energy.iloc[0]) - work
    assert np.abs(residual).max() < 1e-6 * flows
    friction = -df.work_brake.iloc[-1]  # energy the friction brakes took out
    regen = df.work_regen.iloc[-1]
    assert friction > 0 and np.all(np.diff(df.work_brake) <= 1e-9)
    assert regen > 1e4  # J: the motors did regenerate
    assert regen < df.kinetic_energy.iloc[0] - df.kinetic_energy.iloc[-1]
    assert regen <= 1000 * model.vehicle.powertrain.charge_power_kw * df.t.iloc[-1] * (1 + 1e-9)
    assert df.vx.iloc[-1] < 20.0  # it did brake


@pytest.mark.parametrize("kind", ["engine", "fastest-lap-f1"])
def test_engine_car_energy_balance_braking_and_accelerating(kind):
    """An engine car braking from 40 m/s and then at full throttle from 5 m/s: kinetic plus
    potential energy change = the work of the drive torques, brakes, tires, aerodynamics and
    dampers to 1e-6 of the flows (as the electric car); the friction brakes only dissipate;
    the wheels never receive more than the engine gives (the differential dissipates
    k_d (omega_l - omega_r)^2) and the engine never more than its P_max."""
    model = fm.VehicleModel(_car(kind))
    p_max = 1000.0 * model.vehicle.powertrain.power_kw
    for name, options in (("braking", dict(speed=40.0, duration=2.0)),
                          ("acceleration", dict(duration=3.0))):
        df = fm.simulate(model, name, energy=True, rtol=1e-8, atol=1e-8, **options)
        energy = df.kinetic_energy + df.potential_energy
        work = df.work_motor + df.work_brake + df.work_tire + df.work_aero + df.work_damper
        flows = sum(np.abs(df[c]).max() for c in ("work_motor", "work_brake", "work_tire"))
        assert flows > 5e4  # J: real energy flows
        residual = (energy - energy.iloc[0]) - work
        assert np.abs(residual).max() < 1e-6 * flows
        assert np.all(np.diff(df.work_brake) <= 1e-9)
        assert np.all(df.power_motor <= df.engine_power + 1e-6 * p_max)
        assert np.all(df.engine_power <= p_max * (1 + 1e-9))
        assert df.work_regen.abs().max() == 0.0  # an engine does not regenerate
    assert df.vx.iloc[-1] > 15.0  # it did accelerate

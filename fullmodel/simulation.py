"""Static equilibrium and open-loop manoeuvres of the 14-DOF model (CasADi + CVODES).

Manoeuvres (paper section III-F, Fig. 7, and the usual vehicle-dynamics tests):

``step_steer``      steering step at constant speed (speed held by a proportional torque loop)
``swept_sine``      sinusoidal steering whose frequency sweeps linearly, constant speed
``acceleration``    straight line, full motor torque envelope on all four wheels
``braking``         straight line, a constant friction-brake demand split by the brake balance,
                    optionally with regeneration by the motors (``ideal`` brakes: the same
                    torques as wheel torques)
``constant_radius`` steady cornering on a circle: yaw-rate feedback steering, speed held

Each is a :class:`Maneuver`: control laws written as CasADi expressions of time and state, so
the closed loop is one ODE integrated by CVODES in a single call over the output grid.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
import pandas as pd

from fullmodel.brakes import axle_shares
from fullmodel.errors import UnknownNameError, VehicleError, close_matches_hint
from fullmodel.model import CONTROL_NAMES, CORNERS, N_X, SIGNAL_NAMES, STATE_NAMES, VehicleModel
from fullmodel.powertrain import RPM_TO_RAD_S

__all__ = [
    "Maneuver",
    "MANEUVERS",
    "StaticEquilibrium",
    "static_equilibrium",
    "simulate",
]

_IX = {n: i for i, n in enumerate(STATE_NAMES)}
# powers integrated as work quadratures (``energy=True``): columns work_motor, work_brake, ...
_WORK_SIGNALS = ("power_motor", "power_brake", "power_tire", "power_aero", "power_damper")


@dataclass(frozen=True)
class StaticEquilibrium:
    """Equilibrium of the vertical DOFs at a forward speed (no steer, no torque).

    fz: normal loads fr, fl, rr, rl [N]; ride_height: CoG height [m]; roll, pitch [rad];
    wheel_height: wheel-centre heights [m]; state: the full state vector; downforce [N].
    """

    speed: float
    fz: np.ndarray
    ride_height: float
    roll: float
    pitch: float
    wheel_height: np.ndarray
    state: np.ndarray
    downforce: float
    total_weight: float


# unknowns of the static equilibrium: the vertical DOFs and (free rolling) the wheel speeds;
# equations: their accelerations vanish
_STATIC_UNKNOWNS = [_IX[n] for n in ("Z", "roll", "pitch", "z_fr", "z_fl", "z_rr", "z_rl")] + [
    _IX[f"omega_{c}"] for c in CORNERS
]
_STATIC_EQUATIONS = [
    _IX[n] for n in ("vz", "roll_rate", "pitch_rate", "zdot_fr", "zdot_fl", "zdot_rr", "zdot_rl")
] + [_IX[f"omega_{c}"] for c in CORNERS]


def _static_solver(model: VehicleModel) -> ca.Function:
    """Newton solver of the static equilibrium, built once per model: (guess, [speed; p])."""
    y = ca.MX.sym("y", len(_STATIC_UNKNOWNS))
    par = ca.MX.sym("par", 1 + len(model.design_variables))
    parts = [ca.MX(0.0)] * N_X
    parts[_IX["vx"]] = par[0]
    for k, i in enumerate(_STATIC_UNKNOWNS):
        parts[i] = y[k]
    xdot = model.f(ca.vertcat(*parts), ca.DM.zeros(len(model.control_names)), par[1:])
    residual = ca.vertcat(*[xdot[i] for i in _STATIC_EQUATIONS])
    return ca.rootfinder(
        "static", "newton", ca.Function("r", [y, par], [residual]), {"abstol": 1e-10}
    )


def static_equilibrium(
    vehicle_or_model, speed: float = 0.0, *, design: dict | None = None
) -> StaticEquilibrium:
    """Solve for ride height, roll, pitch and wheel heights with zero vertical accelerations.

    At ``speed`` > 0 the car rolls freely (wheel speed = speed / rolling radius) and the
    downforce and the drag pitching moment act; the longitudinal balance is not imposed.
    """
    model = _as_model(vehicle_or_model)
    p = model.params(design)
    x0 = model.design_state(speed, design)
    solver = getattr(model, "_static_solver", None)
    if solver is None:
        solver = model._static_solver = _static_solver(model)
    try:
        sol = np.asarray(solver(x0[_STATIC_UNKNOWNS], np.append(speed, p))).ravel()
    except RuntimeError as exc:
        raise VehicleError(
            f"static equilibrium at {speed:g} m/s did not converge ({str(exc).splitlines()[0]})"
        ) from None
    vert = _STATIC_UNKNOWNS
    state = x0.copy()
    state[vert] = sol
    sig = np.asarray(model.signals(state, np.zeros(len(model.control_names)), p)).ravel()
    fz = np.array([model.signal(sig, f"fz_{c}") for c in CORNERS])
    total_weight = float(model.signal(sig, "total_mass")) * model.vehicle.gravity
    downforce = float(model.signal(sig, "downforce_front") + model.signal(sig, "downforce_rear"))
    return StaticEquilibrium(
        speed=speed,
        fz=fz,
        ride_height=float(sol[0]),
        roll=float(sol[1]),
        pitch=float(sol[2]),
        wheel_height=sol[3:7],
        state=state,
        downforce=downforce,
        total_weight=total_weight,
    )


@dataclass(frozen=True)
class Maneuver:
    """An open-loop or simply closed-loop manoeuvre.

    ``controls(t, x, model, p)`` returns the CasADi expressions of the 5 controls; ``speed`` is
    the initial speed [m/s]; ``duration`` [s].
    """

    name: str
    duration: float
    speed: float
    controls: callable
    description: str = ""
    options: dict = field(default_factory=dict)
    road: callable = None  # road(t, model) -> 8 expressions: heights under fr, fl, rr, rl, rates
    key: tuple = ()  # (factory, options): equal keys share a cached integrator


def _keyed(factory):
    """Give the manoeuvres a factory makes a key, so that their integrators can be reused."""

    @functools.wraps(factory)
    def make(**options):
        m = factory(**options)
        return replace(m, key=(factory.__name__, tuple(sorted(options.items()))))

    return make


def _speed_hold(model: VehicleModel, x, target: float, gain: float = 400.0):
    """Motor torques of a proportional speed loop (equal at the four wheels) and no brake.
    (An engine car takes them as one axle torque: :func:`_engine_form`.)"""
    err = target - x[_IX["vx"]]
    return [gain * err] * 4 + [0.0]


def _engine_form(model: VehicleModel, x, p, controls: list) -> list:
    """The electric-form controls of a manoeuvre [steer, four wheel torques, brake] as an
    engine car's [steer, throttle, brake]: the four torques' sum is asked of the engine
    (throttle = sum / envelope at the current speed, at most 1) when positive and of the
    friction brakes when negative."""
    sig = model.signals(x, ca.DM.zeros(len(model.control_names)), p)
    limit = sig[SIGNAL_NAMES.index("engine_torque_limit")]
    total = sum(controls[1:5])
    throttle = ca.fmin(ca.fmax(total, 0.0) / limit, 1.0)
    brake = controls[5] + ca.fmax(-total, 0.0)
    if len(model.control_names) == 2:  # one signed pedal
        return [controls[0], throttle - ca.fmin(brake / model.full_brake_demand(), 1.0)]
    return [controls[0], throttle, brake]


def _smooth_step(t, t0: float, rise: float):
    return 0.5 * (1 + ca.tanh((t - t0 - rise / 2) * 6.0 / rise))


@_keyed
def step_steer(
    *,
    speed: float = 20.0,
    steer: float = 0.3,
    t_step: float = 0.5,
    rise: float = 0.1,
    duration: float = 3.0,
) -> Maneuver:
    """Steering step to ``steer`` [rad of steering input] at ``t_step`` over ``rise`` s."""

    def controls(t, x, model, p):
        return [steer * _smooth_step(t, t_step, rise)] + _speed_hold(model, x, speed)

    return Maneuver(
        "step_steer", duration, speed, controls, "step steer at constant speed", dict(steer=steer)
    )


@_keyed
def swept_sine(
    *,
    speed: float = 20.0,
    amplitude: float = 0.2,
    f0: float = 0.2,
    f1: float = 2.0,
    duration: float = 10.0,
) -> Maneuver:
    """Steering amplitude * sin(2 pi (f0 t + (f1 - f0) t^2 / (2 duration)))."""

    def controls(t, x, model, p):
        phase = 2 * math.pi * (f0 * t + (f1 - f0) * t * t / (2 * duration))
        return [amplitude * ca.sin(phase)] + _speed_hold(model, x, speed)

    return Maneuver(
        "swept_sine",
        duration,
        speed,
        controls,
        "swept-sine steer at constant speed",
        dict(steer=amplitude),
    )


@_keyed
def acceleration(
    *, speed: float = 5.0, duration: float = 6.0, rise: float = 0.2, slip_target: float = 0.10
) -> Maneuver:
    """Full-power straight-line acceleration: every wheel at its motor envelope (eq. 11),
    with a traction control that backs the torque off smoothly above ``slip_target`` (as a
    driver or a controller would: past the tire's peak slip torque only spins the wheel)."""

    def controls(t, x, model, p):
        sig = model.signals(x, ca.DM.zeros(len(model.control_names)), p)
        ramp = _smooth_step(t, 0.0, rise) if rise > 0 else 1.0
        if model.control_names != CONTROL_NAMES:  # an engine: full throttle, the same control
            front = model.vehicle.powertrain.driven_axle == "front"
            driven = ("fr", "fl") if front else ("rr", "rl")
            slip = sum(sig[SIGNAL_NAMES.index(f"slip_ratio_{c}")] for c in driven) / 2
            throttle = ramp * 0.5 * (1 - ca.tanh((slip - slip_target) / 0.01))
            return [0.0, throttle] + [0.0] * (len(model.control_names) - 2)
        torques = []
        for i, c in enumerate(CORNERS):
            limit = sig[SIGNAL_NAMES.index(f"motor_torque_limit_{c}")]
            slip = sig[SIGNAL_NAMES.index(f"slip_ratio_{c}")]
            grip = 0.5 * (1 - ca.tanh((slip - slip_target) / 0.01))
            torques.append(limit * model.gear_ratio(i, p) * ramp * grip)
        return [0.0] + torques + [0.0]

    return Maneuver(
        "acceleration", duration, speed, controls, "full-power straight-line acceleration"
    )


@_keyed
def braking(
    *,
    speed: float = 50.0,
    brake_torque: float = 2300.0,
    regen: float = 0.0,
    duration: float = 2.5,
) -> Maneuver:
    """Straight-line braking: a friction-brake demand ``brake_torque`` [N m, all four wheels]
    ramped in over 0.1 s, split by the vehicle's brake balance; ``regen`` in [0, 1] adds that
    fraction of each motor's envelope as regenerative torque, scaled down (smoothly) so that the
    four motors never send more than the battery's charge power back. With ideal brakes
    (``ModelOptions(brakes="ideal")``) the same friction torques are given as wheel torques."""

    def controls(t, x, model, p):
        ramp = _smooth_step(t, 0.1, 0.1)
        shares = axle_shares(model.brake_balance(p))
        if model.options.brakes == "ideal":
            return [0.0] + [-share * brake_torque * ramp for share in shares] + [0.0]
        torques = [0.0] * 4
        if regen > 0 and model.control_names != CONTROL_NAMES:
            raise VehicleError("braking: regen > 0 needs electric motors; this car has an engine")
        if regen > 0:
            sig = model.signals(x, ca.DM.zeros(len(model.control_names)), p)
            want = []
            for i, c in enumerate(CORNERS):
                limit = sig[SIGNAL_NAMES.index(f"motor_torque_limit_{c}")]
                # regeneration fades out below ~1.5 m/s (5 rad/s of wheel speed), as blended
                # brake systems do: at standstill a motor torque would spin the wheel backwards
                fade = ca.tanh(x[_IX[f"omega_{c}"]] / 5.0)
                want.append(regen * limit * model.gear_ratio(i, p) * ramp * fade)
            power = sum(want[i] * x[_IX[f"omega_{c}"]] for i, c in enumerate(CORNERS))
            p_charge = 1000.0 * model.vehicle.powertrain.charge_power_kw
            # smooth min(1, P_charge / power) over 1% of the charge power
            d = power - p_charge
            capped = p_charge + 0.5 * (d + ca.sqrt(d * d + (0.01 * p_charge) ** 2))
            torques = [-w * p_charge / capped for w in want]
        return [0.0] + torques + [brake_torque * ramp]

    return Maneuver("braking", duration, speed, controls, "straight-line braking")


@_keyed
def constant_radius(
    *, speed: float = 15.0, radius: float = 50.0, duration: float = 6.0, gain: float = 2.0
) -> Maneuver:
    """Steady cornering: steering = kinematic feed-forward + yaw-rate feedback to speed/radius."""

    def controls(t, x, model, p):
        target = speed / radius * _smooth_step(t, 0.0, 1.0)
        ratio = model.steering_ratio
        ff = ratio * model.vehicle.geometry.wheelbase / radius * _smooth_step(t, 0.0, 1.0)
        fb = gain * ratio * (target - x[_IX["yaw_rate"]])
        return [ff + fb] + _speed_hold(model, x, speed)

    return Maneuver(
        "constant_radius",
        duration,
        speed,
        controls,
        "constant-radius cornering",
        dict(radius=radius),
    )


@_keyed
def bump(
    *,
    speed: float = 20.0,
    height: float = 0.005,
    length: float = 0.3,
    t_front: float = 0.3,
    duration: float = 1.5,
) -> Maneuver:
    """Straight run over a half-cosine bump across the road: ``height`` [m] over ``length`` [m],
    hit by the front wheels at ``t_front`` and by the rear wheels a wheelbase later."""

    def controls(t, x, model, p):
        return [0.0] + _speed_hold(model, x, speed)

    def road(t, model):
        t_rear = t_front + model.vehicle.geometry.wheelbase / speed
        out_h, out_r = [], []
        for t0 in (t_front, t_front, t_rear, t_rear):
            xi = (t - t0) * speed / length
            on = ca.logic_and(xi >= 0, xi <= 1)
            out_h.append(ca.if_else(on, 0.5 * height * (1 - ca.cos(2 * math.pi * xi)), 0.0))
            rate = 0.5 * height * 2 * math.pi * speed / length * ca.sin(2 * math.pi * xi)
            out_r.append(ca.if_else(on, rate, 0.0))
        return out_h + out_r

    return Maneuver("bump", duration, speed, controls, "straight run over a bump", road=road)


MANEUVERS = {
    "step_steer": step_steer,
    "swept_sine": swept_sine,
    "acceleration": acceleration,
    "braking": braking,
    "constant_radius": constant_radius,
    "bump": bump,
}


def _as_model(vehicle_or_model) -> VehicleModel:
    return (
        vehicle_or_model
        if isinstance(vehicle_or_model, VehicleModel)
        else VehicleModel(vehicle_or_model)
    )


def _regen_power(model, x, u, sig):
    """Power the motors send back to the battery [W] (>= 0): the negative part of each motor's
    power T_i (omega_i - Omega . e_a) (the same relative spin as the model's power_motor); 0
    for an engine."""
    total = 0.0
    if model.control_names != CONTROL_NAMES:
        return ca.SX(0.0)
    for i, c in enumerate(CORNERS):
        delta = sig[SIGNAL_NAMES.index(f"steer_angle_{c}")]
        rel = (
            x[_IX[f"omega_{c}"]]
            + ca.sin(delta) * x[_IX["roll_rate"]]
            - ca.cos(delta) * x[_IX["pitch_rate"]]
        )
        total += ca.fmax(-u[1 + i] * rel, 0.0)
    return total


def _build_integrator(model, maneuver, grid, *, rtol, atol, energy):
    """CVODES integrator of the closed-loop manoeuvre over ``grid`` with p as its parameter,
    and the Function that recomputes controls and signals on the grid."""
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", N_X)
    p = ca.SX.sym("p", len(model.design_variables))
    controls = maneuver.controls(t, x, model, p)
    if len(controls) != len(model.control_names):
        controls = _engine_form(model, x, p, controls)
    u = ca.vertcat(*controls)
    if maneuver.road is None:
        xdot = model.f(x, u, p)
        sig = model.signals(x, u, p)
    else:
        road = ca.vertcat(*maneuver.road(t, model))
        xdot = model.f_road(x, u, p, road)
        sig = model.signals_road(x, u, p, road)
    ode = {"x": ca.vertcat(x, t), "p": p, "ode": ca.vertcat(xdot, 1)}
    if energy:
        works = [sig[SIGNAL_NAMES.index(n)] for n in _WORK_SIGNALS]
        ode["quad"] = ca.vertcat(*works, _regen_power(model, x, u, sig))
    options = {"reltol": rtol, "abstol": atol, "max_num_steps": 200000}
    integ = ca.integrator("sim", "cvodes", ode, 0.0, grid, options)
    return integ, ca.Function("out", [x, t, p], [u, sig])


def simulate(
    vehicle_or_model,
    maneuver: str | Maneuver,
    *,
    design: dict | None = None,
    dt: float = 0.01,
    initial_state: np.ndarray | None = None,
    energy: bool = False,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    **maneuver_options,
) -> pd.DataFrame:
    """Integrate a manoeuvre with CVODES; return time histories as a DataFrame.

    Columns: ``t``, every state of :data:`~fullmodel.model.STATE_NAMES`, the controls, and every
    signal of :data:`~fullmodel.model.SIGNAL_NAMES` (tire forces and moments, normal loads,
    slips, motor speed and torque, energies and powers). With ``energy=True`` the work of the
    motors, the friction brakes, the tire forces, the aerodynamic forces and the dampers is
    integrated as quadratures (columns ``work_motor``, ``work_brake``, ``work_tire``,
    ``work_aero``, ``work_damper``) for energy-balance checks, and the regenerated energy
    (the motors' negative work) as ``work_regen``.
    """
    model = _as_model(vehicle_or_model)
    if isinstance(maneuver, str):
        if maneuver not in MANEUVERS:
            raise UnknownNameError(
                f"unknown manoeuvre {maneuver!r}; {close_matches_hint(maneuver, MANEUVERS)}"
            )
        maneuver = MANEUVERS[maneuver](**maneuver_options)
    elif maneuver_options:
        raise VehicleError("manoeuvre options are given with the manoeuvre name, not a Maneuver")
    if dt <= 0 or not math.isfinite(dt):
        raise VehicleError(f"simulate: dt = {dt!r} s must be > 0")
    p = model.params(design)
    if initial_state is None:
        x0 = static_equilibrium(model, maneuver.speed, design=design).state
    else:
        x0 = np.asarray(initial_state, dtype=float)
        if x0.shape != (N_X,):
            raise VehicleError(f"simulate: initial_state has shape {x0.shape}, expected ({N_X},)")
    steer_peak = maneuver.options.get("steer")
    if steer_peak is not None:
        model.check_steer([steer_peak, -steer_peak])

    grid = np.arange(0.0, maneuver.duration + 0.5 * dt, dt)
    cache = model.__dict__.setdefault("_simulation_cache", {})
    cache_key = (maneuver.key, dt, rtol, atol, energy) if maneuver.key else None
    if cache_key is None or cache_key not in cache:
        built = _build_integrator(model, maneuver, grid, rtol=rtol, atol=atol, energy=energy)
        if cache_key is not None:
            cache[cache_key] = built
    else:
        built = cache[cache_key]
    integ, out_fun = built
    try:
        res = integ(x0=np.append(x0, 0.0), p=p)
    except RuntimeError as exc:
        raise VehicleError(
            f"simulate {maneuver.name}: the integrator failed ({str(exc).splitlines()[0]})"
        ) from None
    X = np.asarray(res["xf"])[:N_X, :].T
    X = np.vstack([x0, X]) if X.shape[0] == len(grid) - 1 else X
    U, S = out_fun.map(X.shape[0])(X.T, grid[: X.shape[0]].reshape(1, -1), p)
    U, S = np.asarray(U).T, np.asarray(S).T
    data = {"t": grid[: X.shape[0]]}
    data.update({n: X[:, i] for i, n in enumerate(STATE_NAMES)})
    data.update({n: U[:, i] for i, n in enumerate(model.control_names)})
    data.update({n: S[:, i] for i, n in enumerate(SIGNAL_NAMES)})
    if energy:
        Qd = np.asarray(res["qf"]).T
        Qd = np.vstack([np.zeros(Qd.shape[1]), Qd]) if Qd.shape[0] == len(grid) - 1 else Qd
        for i, n in enumerate(_WORK_SIGNALS):
            data["work_" + n.removeprefix("power_")] = Qd[:, i]
        data["work_regen"] = Qd[:, len(_WORK_SIGNALS)]
    df = pd.DataFrame(data)
    df.attrs["maneuver"] = maneuver.name
    df.attrs["rpm_per_rad_s"] = 1.0 / RPM_TO_RAD_S
    return df

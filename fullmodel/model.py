"""The 14-DOF vehicle model f(x, u, p), written once in CasADi (paper section III).

State x (24), in this order (see :data:`STATE_NAMES`): the yaw-frame velocities of the CoG
``vx, vy`` and its vertical velocity ``vz``; ``roll_rate, pitch_rate, yaw_rate``; the vertical
velocities of the four wheel centres ``zdot_*``; the wheel spin rates ``omega_*``; then the
positions ``X, Y`` (global), ``Z``, ``roll, pitch, yaw`` and the wheel-centre heights ``z_*``.
The wheel spin angles of eq. (13) are cyclic (nothing depends on them) and are left out.

Control u: with the paper's electric powertrain (6, :data:`CONTROL_NAMES`): ``steer``, the
steering input (steering-wheel angle) [rad]; the four motor torques ``torque_*`` at the wheels
(after the gear) [N m], positive driving, negative regenerating (eq. 8); ``brake``, the
friction-brake demand [N m] >= 0, split by the brake balance (:mod:`fullmodel.brakes`). With an
engine (2, :data:`PEDAL_CONTROL_NAMES`): ``steer`` and one signed ``pedal`` in [-1, 1]:
throttle (the share of the engine's torque envelope at the driven axle's speed) = its smooth
positive part, brake demand = the full demand (:meth:`VehicleModel.full_brake_demand`) times its
smooth negative part, as fastest-lap's cars; or, with ``ModelOptions(pedal="separate")``, 3
(:data:`ENGINE_CONTROL_NAMES`): ``steer``, ``throttle`` in [0, 1] and ``brake`` as above (the
optimum may then brake with the throttle open, moving the effective brake balance onto the
driven axle).
:attr:`VehicleModel.control_names` names the model's own.

Parameters p: the design variables named when the model is built (any numeric entries of
:data:`fullmodel.vehicle.CATALOGUE`); every other quantity is a number from the vehicle. The
mounting is structural: one model per mounting.

The physics, one room each (the model only assembles them):

* :mod:`fullmodel.chassis`: kinematics, kinetic energy, Lagrange's equations (eqs. 13-38);
* :mod:`fullmodel.corner`: suspension kinematics tables, tire normal load, slips (eqs. 41-48);
* :mod:`fullmodel.tire`: the Magic Formula (eq. 49), or fastest-lap's simple Pacejka tire;
* :mod:`fullmodel.suspension`: springs, dampers, anti-roll bars (eqs. 39-44);
* :mod:`fullmodel.aero`: drag and downforce (eq. 33);
* :mod:`fullmodel.powertrain`: motor envelope, mass and rotor inertia (eqs. 9-11, 57-58), or
  an engine's power cap and a differential;
* :mod:`fullmodel.brakes`: friction brakes with a balance, regeneration;
* :mod:`fullmodel.forces`: where the tire forces and wheel torques act (eqs. 34-36), in the
  physical form (default) or the paper's printed eq. (35) (``reaction_torque="paper-eq35"``).

Modelling choices the paper leaves open (each documented where it is made): springs preloaded
to the design ride height (CoG height ``cog_height``, zero jounce at rest) for every design;
the on-board powertrain mass at the sprung CoG; the rotor spins with i_g times the wheel's
spin (eq. 27), its inertia lumped onto the wheel as i_g^2 J_d (eq. 28): the rotor's reaction on
the housing when it accelerates relative to the body (J_d i_g (i_g - 1) theta'', ~1% of the
longitudinal load transfer) is left out with it; the downforce acts at the axles, the drag at
``drag_height`` above the ground.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from fullmodel import aero, brakes, chassis, corner, forces, powertrain, suspension
from fullmodel.errors import UnknownNameError, VehicleError, close_matches_hint
from fullmodel.tire import Regularisation, load_tire
from fullmodel.vehicle import CATALOGUE, Vehicle, check_design_value

__all__ = [
    "STATE_NAMES",
    "CONTROL_NAMES",
    "ENGINE_CONTROL_NAMES",
    "PEDAL_CONTROL_NAMES",
    "PEDALS",
    "SIGNAL_NAMES",
    "VehicleModel",
    "ModelOptions",
]

CORNERS = ("fr", "fl", "rr", "rl")
AXLE = (0, 0, 1, 1)  # axle of each corner: 0 front, 1 rear
STATE_NAMES = (
    ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate")
    + tuple(f"zdot_{c}" for c in CORNERS)
    + tuple(f"omega_{c}" for c in CORNERS)
    + ("X", "Y", "Z", "roll", "pitch", "yaw")
    + tuple(f"z_{c}" for c in CORNERS)
)
CONTROL_NAMES = ("steer",) + tuple(f"torque_{c}" for c in CORNERS) + ("brake",)
ENGINE_CONTROL_NAMES = ("steer", "throttle", "brake")
# an engine car with one signed pedal (ModelOptions(pedal="single"))
PEDAL_CONTROL_NAMES = ("steer", "pedal")
PEDALS = ("single", "separate")
N_X = len(STATE_NAMES)
# tire loads of :meth:`VehicleModel.eom_from_loads`, per corner in this order (ISO-W axes)
LOAD_NAMES = ("fx", "fy", "fz", "mx", "my", "mz")

_PER_CORNER = (
    "fz",
    "fx",
    "fy",
    "mx",
    "my",
    "mz",
    "slip_ratio",
    "slip_angle",
    "camber",
    "steer_angle",
    "jounce",
    "suspension_force",
    "antiroll_force",
    "motor_speed_rpm",
    "motor_torque",
    "motor_torque_limit",
    "motor_speed_limit_rpm",
    "brake_torque",
    "wheel_vx",
)
SIGNAL_NAMES = tuple(f"{s}_{c}" for s in _PER_CORNER for c in CORNERS) + (
    "drag",
    "downforce_front",
    "downforce_rear",
    "kinetic_energy",
    "potential_energy",
    "power_motor",
    "power_brake",
    "power_tire",
    "power_aero",
    "power_damper",
    "total_mass",
    "engine_torque",
    "engine_torque_limit",
    "engine_power",
    "aero_side_force",
)


@dataclass(frozen=True)
class ModelOptions:
    """Modelling choices and regularisation constants of the model.

    slip_speed_floor [m/s]: v_min in the slip denominators (0.5 m/s: 0.03% at 20 m/s);
    fz_smoothing [N]: width of the smooth floor of the tire normal load at 0;
    tire_low_load_blend: the Magic Formula's C2 blend of TNO's low-load factors of Mx and My
    across FZMIN, as a share of FZMIN (:class:`fullmodel.tire.Regularisation`; 0 is MF-Tyre's
    kink, on which an optimiser's iterate can cycle); bump_stops: each corner's progressive
    bump and rebound stops past 75% of its kinematic tables' jounce range
    (:func:`fullmodel.suspension.bump_stop`; False: the paper's suspension, with no travel
    limit, where very soft springs leave the tables); drag_speed_smoothing
    [m/s]: drag ~ vx sqrt(vx^2 + eps^2); table_jounce_margin: the anti-roll table spans this many
    times the kinematic tables' jounce range; brake_speed_smoothing [rad/s]: friction torque
    ~ tanh(omega / eps); reaction_torque: ``"physical"`` or ``"paper-eq35"`` (where the tire
    forces act, :mod:`fullmodel.forces`); brakes: ``"physical"`` (balance, regeneration) or
    ``"ideal"`` (:mod:`fullmodel.brakes`); pedal (engine cars): one ``"single"`` signed pedal
    (default) or ``"separate"`` throttle and brake controls (module docstring; with two pedals
    the limebeer-2014-f1 lap on Catalunya brakes with the throttle open at 7-19 nodes, in
    node-to-node alternation that chicane's time-rate smoothing does not remove);
    pedal_smoothing: width of the single pedal's smooth positive and negative parts (1e-3: at
    1e-5 the limebeer-2014-f1 lap ran into IPOPT's 1500 iterations; 1e-3 took 128, 1e-2 took
    290 and cost 0.1 s of lap). fastest-lap's ``smooth_throttle_coeff`` is the square of this
    width (its smooth_pos(x, eps2) = (x + sqrt(x^2 + eps2)) / 2): its 1e-5 is 3.2e-3 here, the
    1e-2 of its energy-limited lap 0.1 (a car at zero pedal then draws 5% throttle);
    brake_pedal_smoothing: the brake part's own width (default: ``pedal_smoothing``);
    rear_brake_pedal_smoothing: the rear axle's brake part width (default:
    ``brake_pedal_smoothing``). The peer's energy-limited lap widens only its rear axle's
    smoothing (throttle and rear brakes; the front brakes keep 1e-5): ``pedal_smoothing`` 0.1,
    ``brake_pedal_smoothing`` 3.2e-3, ``rear_brake_pedal_smoothing`` 0.1 is that car, whose
    coasting car drags its rear brakes against 5% throttle but not its front ones.
    """

    slip_speed_floor: float = 0.5
    fz_smoothing: float = 1.0
    tire_low_load_blend: float = 0.1
    bump_stops: bool = True
    drag_speed_smoothing: float = 0.1
    table_jounce_margin: float = 2.0
    brake_speed_smoothing: float = 0.1
    reaction_torque: str = "physical"
    brakes: str = "physical"
    pedal: str = "single"
    pedal_smoothing: float = 1e-3
    brake_pedal_smoothing: float | None = None
    rear_brake_pedal_smoothing: float | None = None

    def __post_init__(self):
        for name in ("pedal_smoothing", "brake_pedal_smoothing", "rear_brake_pedal_smoothing"):
            value = getattr(self, name)
            if name != "pedal_smoothing" and value is None:
                continue
            if not (math.isfinite(value) and value > 0):
                raise VehicleError(f"ModelOptions.{name} = {value!r}: must be > 0")
        blend = self.tire_low_load_blend
        if not (math.isfinite(blend) and 0.0 <= blend < 1.0):
            raise VehicleError(
                f"ModelOptions.tire_low_load_blend = {blend!r}: must be in [0, 1) (a share of "
                "the tire file's FZMIN)"
            )
        for name, choices in (
            ("reaction_torque", forces.REACTION_TORQUE),
            ("brakes", brakes.BRAKE_MODELS),
            ("pedal", PEDALS),
        ):
            value = getattr(self, name)
            if value not in choices:
                raise VehicleError(
                    f"ModelOptions.{name} = {value!r}: expected one of "
                    f"{', '.join(repr(c) for c in choices)}"
                )


def _quantities(vehicle: Vehicle, p: dict) -> dict:
    """Flat physical quantities of ``vehicle``, with the design variables in ``p`` (numbers or
    symbols) applied with the same rules as :func:`fullmodel.vehicle.apply_design`."""
    v = vehicle
    pt = v.powertrain
    q = dict(
        body_mass=v.mass.body_mass,
        body_inertia=v.mass.body_inertia,
        unsprung_mass=list(v.mass.unsprung_mass),
        wheel_inertia=list(v.mass.wheel_inertia),
        lf=v.geometry.cog_to_front_axle,
        lr=v.geometry.cog_to_rear_axle,
        track_front=v.geometry.track_front,
        track_rear=v.geometry.track_rear,
        cog_height=v.geometry.cog_height,
        spring=[v.suspension_front.spring_stiffness, v.suspension_rear.spring_stiffness],
        damping=[v.suspension_front.damping, v.suspension_rear.damping],
        damping_scale=[v.suspension_front.damping_scale, v.suspension_rear.damping_scale],
        motion_ratio=[v.suspension_front.motion_ratio, v.suspension_rear.motion_ratio],
        arb_stiffness=[v.antiroll_front.stiffness, v.antiroll_rear.stiffness],
        arb_scale=[v.antiroll_front.scale, v.antiroll_rear.scale],
        brake_balance=v.brakes.balance,
    )
    if v.powertrain_kind == "engine":
        q.update(engine_power_kw=pt.power_kw, gear_ratio=[1.0, 1.0])
    else:
        q.update(
            power_total_kw=pt.total_power_kw,
            power_rear_kw=pt.power_rear_kw,
            base_speed_rpm=[pt.front.base_speed_rpm, pt.rear.base_speed_rpm],
            cpsr=[pt.front.cpsr, pt.rear.cpsr],
            gear_ratio=[pt.front.gear_ratio, pt.rear.gear_ratio],
        )
    axle = {"front": 0, "rear": 1}
    for name, value in p.items():
        base, _, side = name.rpartition("_")
        if name in ("base_speed_rpm", "cpsr", "gear_ratio"):
            q[name] = [value, value]
        elif base in ("base_speed_rpm", "cpsr", "gear_ratio") and side in axle:
            q[base][axle[side]] = value
        elif name in ("power_rear_kw", "brake_balance", "engine_power_kw"):
            q[name] = value
        elif name == "cog_to_front_axle":
            wheelbase = q["lf"] + q["lr"]
            q["lf"], q["lr"] = value, wheelbase - value
        elif base == "spring_stiffness":
            q["spring"][axle[side]] = value
        elif base == "damping_scale":
            q["damping_scale"][axle[side]] = value
        elif base == "antiroll_scale":
            q["arb_scale"][axle[side]] = value
        elif base == "unsprung_mass":
            idx = (0, 1) if side == "front" else (2, 3)
            for i in idx:  # Table III: moved from the sprung mass, total unchanged
                q["body_mass"] = q["body_mass"] - (value - q["unsprung_mass"][i])
                q["unsprung_mass"][i] = value
        elif name == "wheel_inertia":
            q["wheel_inertia"] = [value] * 4
        else:  # pragma: no cover - guarded by VehicleModel
            raise UnknownNameError(f"design variable {name!r} cannot be a model parameter")
    return q


@dataclass(frozen=True)
class _Masses:
    """Masses and inertias of one design (eqs. 27-28, 57-58); expressions of p."""

    motor_power_kw: list  # P_max of each corner's motor
    powertrain: list  # motor + gearbox mass of each corner [kg]
    rotor_inertia: list  # J_d of each corner's rotor [kg m^2]
    sprung: object
    unsprung: list
    spin: list  # J_u + i_g^2 J_d of each wheel
    total: object


def _masses(vehicle: Vehicle, q: dict) -> _Masses:
    """Powertrain masses (eq. 58) and rotor inertias, and where they sit: in the sprung mass
    (on-board) or in the unsprung masses (in-wheel). An engine and its gearbox are part of the
    body mass (no motor masses, no rotor inertia on the wheels)."""
    if vehicle.powertrain_kind == "engine":
        m_u, m_s = list(q["unsprung_mass"]), q["body_mass"]
        zeros = [0.0] * 4
        return _Masses(zeros, zeros, zeros, m_s, m_u, list(q["wheel_inertia"]), m_s + sum(m_u))
    comps = vehicle.powertrain.components
    power_axle = [q["power_total_kw"] - q["power_rear_kw"], q["power_rear_kw"]]
    motor_power = [power_axle[a] / 2 for a in AXLE]
    speed = [q["base_speed_rpm"][a] for a in AXLE]
    gear = [q["gear_ratio"][a] for a in AXLE]
    m_pt = [
        powertrain.corner_powertrain_mass(motor_power[i], speed[i], gear[i], comps)
        for i in range(4)
    ]
    j_rotor = [powertrain.rotor_inertia(motor_power[i], speed[i], comps) for i in range(4)]
    in_wheel = vehicle.powertrain.mounting == "in-wheel"
    m_u = [q["unsprung_mass"][i] + (m_pt[i] if in_wheel else 0.0) for i in range(4)]
    m_s = q["body_mass"] + (0.0 if in_wheel else sum(m_pt))
    spin = [q["wheel_inertia"][i] + gear[i] ** 2 * j_rotor[i] for i in range(4)]
    return _Masses(motor_power, m_pt, j_rotor, m_s, m_u, spin, m_s + sum(m_u))


@dataclass(frozen=True)
class _Symbols:
    """The symbols the model is built from and the quantities derived from the parameters."""

    p: ca.SX
    x: ca.SX
    u: ca.SX
    road: ca.SX
    q: dict
    mass: _Masses
    chassis: chassis.ChassisSymbols
    conf: chassis.Configuration


def _flat_road(road):
    """Substitute a flat road (zero heights and rates) into an expression."""
    return lambda expr: ca.substitute(expr, road, ca.DM.zeros(road.numel()))


@dataclass
class _Context:
    """Everything of one state that the generalised forces need besides the tire loads and
    the wheel torques (so that :meth:`VehicleModel.eom_from_loads` can take those as inputs)."""

    conf: chassis.Configuration
    x_w: list
    y_w: list
    delta: list  # road-wheel angles
    inclination: list  # ISO-W camber of each wheel
    radius: list  # wheel-centre heights above the road
    Q_other: object  # suspension, anti-roll bars, gravity, aerodynamics
    powers: dict  # of the forces in Q_other


class VehicleModel:
    """The 14-DOF model of ``vehicle`` with ``design_variables`` as CasADi parameters.

    Attributes: ``f`` (``casadi.Function`` x, u, p -> xdot), ``signals`` (x, u, p -> the
    named derived signals of :data:`SIGNAL_NAMES`), ``p0`` (the vehicle's values of the
    design variables), ``eom`` (q, dq, Q, p -> q'': Lagrange's equations with a given
    generalised force), ``eom_from_loads`` (x, u, p, loads, wheel_torque -> q'': the model
    with given tire loads and wheel torques, for checks against a second derivation).
    """

    def __init__(
        self,
        vehicle: Vehicle,
        design_variables: Sequence[str] = (),
        *,
        options: ModelOptions = ModelOptions(),
    ):
        names = tuple(design_variables)
        for name in names:
            if name not in CATALOGUE:
                raise UnknownNameError(
                    f"unknown design variable {name!r}; {close_matches_hint(name, CATALOGUE)}"
                )
            if CATALOGUE[name].categorical:
                raise VehicleError(
                    f"design variable {name!r} is structural; build one model per value"
                )
            CATALOGUE[name].check_applies(vehicle)
        for uniform in ("base_speed_rpm", "cpsr", "gear_ratio"):
            if uniform in names and any(
                n in names for n in (f"{uniform}_front", f"{uniform}_rear")
            ):
                raise VehicleError(f"design variables {uniform!r} and its per-axle forms overlap")
        self.vehicle = vehicle
        self.design_variables = names
        self.options = options
        self.p0 = np.array([CATALOGUE[n].get(vehicle) for n in names], dtype=float)
        guards = Regularisation(low_load_blend=options.tire_low_load_blend)
        self.tires = (load_tire(vehicle.tires.front, guards), load_tire(vehicle.tires.rear, guards))
        if vehicle.powertrain_kind != "engine":
            self.control_names = CONTROL_NAMES
        elif options.pedal == "single":
            self.control_names = PEDAL_CONTROL_NAMES
        else:
            self.control_names = ENGINE_CONTROL_NAMES
        self._build()

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        """Assemble the model from its rooms (module docstring), one step per method."""
        b = self._symbols()
        self._geometry_and_tables(b)
        eom, mass_terms = self._chassis_equations(b)
        ctx, sig, pe_elastic = self._context(b)
        loads, slip_signals = self._tire_loads(b, ctx)
        motor, friction, drive_signals = self._wheel_torques(b, ctx)
        Q, powers = self._generalized_forces(ctx, loads, motor, friction)
        sig.update(slip_signals)
        sig.update(drive_signals)
        for key in LOAD_NAMES:
            sig[key] = [getattr(load, key) for load in loads]
        self._state_functions(b, eom, mass_terms, Q)
        self._load_functions(b, eom, ctx)
        self._signal_functions(b, sig, powers | ctx.powers, pe_elastic)
        self._design_functions(b)

    def _symbols(self) -> _Symbols:
        """State, control, parameter and road symbols; the vehicle's quantities as functions of
        the parameters (design variables applied) and the masses they give."""
        p = ca.SX.sym("p", len(self.design_variables))
        q = _quantities(self.vehicle, {n: p[i] for i, n in enumerate(self.design_variables)})
        x = ca.SX.sym("x", N_X)
        chassis_symbols = chassis.ChassisSymbols.create()
        # generalised coordinates at yaw = 0 (rotation invariance): X = Y = 0, dX = vx, dY = vy
        q_state = ca.vertcat(0, 0, x[16], x[17], x[18], 0, x[20:24], ca.SX.zeros(4))
        return _Symbols(
            p=p,
            x=x,
            u=ca.SX.sym("u", len(self.control_names)),
            road=ca.SX.sym("road", 8),  # road height under each wheel [m] and its rate [m/s]
            q=q,
            mass=_masses(self.vehicle, q),
            chassis=chassis_symbols,
            conf=chassis.Configuration(chassis_symbols, q_state, x[0:14]),
        )

    def _geometry_and_tables(self, b: _Symbols) -> None:
        """Corner positions (eq. 15), tire vertical data, design ride height, kinematic tables
        (eqs. 45-48) and anti-roll tables (eq. 44)."""
        v, q = self.vehicle, b.q
        x_w, y_w = chassis.corner_positions(q["lf"], q["lr"], q["track_front"], q["track_rear"])
        self._x_w = [x_w[i] for i in range(4)]
        self._y_w = [y_w[i] for i in range(4)]
        tire_of = (self.tires[0], self.tires[0], self.tires[1], self.tires[1])
        self._vertical = [corner.TireVertical.of(t) for t in tire_of]
        self._ride_height(q, b.mass)
        self._tables = (
            corner.AxleTables.of(v.kinematics_front),
            corner.AxleTables.of(v.kinematics_rear),
        )
        self.steer_range = self._tables[0].steer_range
        # the jounce the kinematic tables span, front and rear: the stops engage inside the
        # nearer edge; the anti-roll tables span a margin beyond the farther one
        edges = [
            (abs(k.camber.jounce[0]), abs(k.camber.jounce[-1]))
            for k in (v.kinematics_front, v.kinematics_rear)
        ]
        self._travel = [min(e) for e in edges]
        margin = self.options.table_jounce_margin
        self._arb = [
            suspension.antiroll_table(bar.stiffness, margin * max(e))
            for bar, e in zip((v.antiroll_front, v.antiroll_rear), edges, strict=True)
        ]

    def _chassis_equations(self, b: _Symbols):
        """Lagrange's equations M(q) q'' + C(q, dq) = Q of the kinetic energy (eqs. 19-38)."""
        s, q, mass = b.chassis, b.q, b.mass
        T = chassis.kinetic_energy(
            s,
            body_mass=mass.sprung,
            body_inertia=q["body_inertia"],
            unsprung_mass=mass.unsprung,
            spin_inertia=mass.spin,
            x_w=self._x_w,
            y_w=self._y_w,
        )
        M, C = chassis.lagrange_terms(s, T)
        Q_in = ca.SX.sym("Q", chassis.N_Q)
        self.eom = ca.Function(
            "eom", [s.q, s.dq, Q_in, b.p], [ca.solve(M, Q_in - C)], ["q", "dq", "Q", "p"], ["qdd"]
        )
        self._kinetic = ca.Function("kinetic", [s.q, s.dq, b.p], [T])
        return self.eom, ca.Function("mass_terms", [s.q, s.dq, b.p], [M, C])

    def _state_functions(self, b: _Symbols, eom, mass_terms, Q) -> None:
        """f (explicit), f_road (with a road profile) and f_implicit (for the NLP)."""
        x, u, p, road, conf = b.x, b.u, b.p, b.road, b.conf
        wy, vx, vy, yaw = x[5], x[0], x[1], x[19]
        positions_dot = ca.vertcat(
            vx * ca.cos(yaw) - vy * ca.sin(yaw),
            vx * ca.sin(yaw) + vy * ca.cos(yaw),
            x[2:6],
            x[6:10],
        )
        qdd = eom(conf.q, conf.dq, Q, p)
        # d/dt of the yaw-frame velocities: X'' and Y'' less the frame's rotation
        xdot = ca.vertcat(qdd[0] + wy * vy, qdd[1] - wy * vx, qdd[2:14], positions_dot)
        flat = _flat_road(road)
        self.f_road = ca.Function(
            "f_road", [x, u, p, road], [xdot], ["x", "u", "p", "road"], ["xdot"]
        )
        self.f = ca.Function("f", [x, u, p], [flat(xdot)], ["x", "u", "p"], ["xdot"])
        # implicit form for the NLP: the generalised accelerations a are given and Lagrange's
        # equations M(q) a + C(q, dq) - Q = 0 are returned as a residual (no symbolic solve)
        acc = ca.SX.sym("a", chassis.N_Q)
        M_v, C_v = mass_terms(conf.q, conf.dq, p)
        residual = ca.mtimes(M_v, acc) + C_v - flat(Q)
        xdot_implicit = ca.vertcat(acc[0] + wy * vy, acc[1] - wy * vx, acc[2:14], positions_dot)
        self.f_implicit = ca.Function(
            "f_implicit",
            [x, u, p, acc],
            [flat(xdot_implicit), residual],
            ["x", "u", "p", "a"],
            ["xdot", "residual"],
        )

    def _load_functions(self, b: _Symbols, eom, ctx: _Context) -> None:
        """``eom_from_loads``: the same chassis with the tire loads (6 x 4, :data:`LOAD_NAMES`)
        and the wheel torques (4) given, for checks against a second derivation."""
        loads = ca.SX.sym("loads", len(LOAD_NAMES), 4)
        torque = ca.SX.sym("wheel_torque", 4)
        given = [forces.TireLoad(*[loads[k, i] for k in range(len(LOAD_NAMES))]) for i in range(4)]
        Q, _ = self._generalized_forces(ctx, given, [torque[i] for i in range(4)], [0.0] * 4)
        self.eom_from_loads = ca.Function(
            "eom_from_loads",
            [b.x, b.u, b.p, loads, torque],
            [_flat_road(b.road)(eom(b.conf.q, b.conf.dq, Q, b.p))],
            ["x", "u", "p", "loads", "wheel_torque"],
            ["qdd"],
        )

    def _signal_functions(self, b: _Symbols, sig: dict, powers: dict, pe_elastic) -> None:
        """``signals`` and ``signals_road``: the named outputs of :data:`SIGNAL_NAMES`."""
        x, g, mass = b.x, self.vehicle.gravity, b.mass
        pe = mass.sprung * g * x[16] + sum(mass.unsprung[i] * g * x[20 + i] for i in range(4))
        engine = sig.pop("_engine")
        side = sig.pop("_side")
        scalars = [
            *sig.pop("_aero"),
            self._kinetic(b.conf.q, b.conf.dq, b.p),
            pe + pe_elastic,
            powers["motor"],
            powers["brake"],
            powers["tire"],
            powers["aero"],
            powers["damper"],
            mass.total,
            *engine,
            side,
        ]
        flat = ca.vertcat(*[ca.vertcat(*sig[k]) for k in _PER_CORNER], *scalars)
        self.signals_road = ca.Function(
            "signals_road", [x, b.u, b.p, b.road], [flat], ["x", "u", "p", "road"], ["signals"]
        )
        self.signals = ca.Function(
            "signals", [x, b.u, b.p], [_flat_road(b.road)(flat)], ["x", "u", "p"], ["signals"]
        )
        self._signal_index = {n: i for i, n in enumerate(SIGNAL_NAMES)}

    def _design_functions(self, b: _Symbols) -> None:
        """Functions of the parameters alone: masses and inertias, static loads, gear ratios,
        brake balance; and the steering ratio of the kinematic table."""
        p, q, mass = b.p, b.q, b.mass
        self._mass_props = ca.Function(
            "mass_props",
            [p],
            [
                mass.sprung,
                ca.vertcat(*q["body_inertia"]),
                ca.vertcat(*mass.unsprung),
                ca.vertcat(*mass.spin),
                ca.vertcat(*self._x_w),
                ca.vertcat(*self._y_w),
                ca.vertcat(*mass.rotor_inertia),
            ],
            ["p"],
            [
                "sprung_mass",
                "body_inertia",
                "unsprung_mass",
                "spin_inertia",
                "x_w",
                "y_w",
                "rotor_inertia",
            ],
        )
        fz_static, z_static = self._static_loads
        self._static = ca.Function(
            "static",
            [p],
            [
                ca.vertcat(*fz_static),
                ca.vertcat(*z_static),
                q["cog_height"],
                mass.total,
                mass.sprung,
                ca.vertcat(*mass.unsprung),
                sum(mass.powertrain),
            ],
        )
        self._gear = ca.Function("gear", [p], [ca.vertcat(*[q["gear_ratio"][a] for a in AXLE])])
        # each corner's motor rating, P_max [kW] and base speed [rpm] (the loss model's size);
        # zeros for an engine car
        speeds = (
            [0.0] * 4
            if self.vehicle.powertrain_kind == "engine"
            else [q["base_speed_rpm"][a] for a in AXLE]
        )
        self._motor_rating = ca.Function(
            "motor_rating", [p], [ca.vertcat(*mass.motor_power_kw), ca.vertcat(*speeds)]
        )
        self._balance = ca.Function("balance", [p], [q["brake_balance"]])
        # steering ratio at the straight-ahead position: input angle per mean road-wheel angle
        k = self.vehicle.kinematics_front.road_wheel_steer
        j0 = int(np.argmin(np.abs(np.asarray(k.jounce))))
        steer = np.asarray(k.steer)
        slope = np.gradient(np.asarray(k.values[j0]), steer)[int(np.argmin(np.abs(steer)))]
        self.steering_ratio = float(1.0 / slope) if slope else float("inf")

    def _ride_height(self, q: dict, mass: _Masses) -> None:
        """Design ride height: zero jounce at rest (the springs are preloaded for it)."""
        g = self.vehicle.gravity
        lf, lr = q["lf"], q["lr"]
        wheelbase = lf + lr
        share = [mass.sprung * g * lr / (2 * wheelbase)] * 2
        share += [mass.sprung * g * lf / (2 * wheelbase)] * 2
        fz_static = [share[i] + mass.unsprung[i] * g for i in range(4)]
        z_static = [
            self._vertical[i].unloaded_radius - fz_static[i] / self._vertical[i].stiffness
            for i in range(4)
        ]
        self._preload = share
        self._z_w0 = [z_static[i] - q["cog_height"] for i in range(4)]
        self._static_loads = (fz_static, z_static)

    def _context(self, b: _Symbols):
        """Corner kinematics (eqs. 16-17, 41, 45-48), suspension and anti-roll forces (eqs.
        39-44), gravity and aerodynamics (eq. 33) at the state: everything but the tire loads
        and the wheel torques."""
        conf, x, u, road, q, mass = b.conf, b.x, b.u, b.road, b.q, b.mass
        s = conf.symbols
        v = self.vehicle
        opt = self.options
        Z, roll, pitch = x[16], x[17], x[18]
        vz, wr, wp = x[2], x[3], x[4]
        zu, zdot = x[20:24], x[6:10]
        sig: dict[str, list] = {k: [None] * 4 for k in _PER_CORNER}
        Q = ca.SX.zeros(chassis.N_Q)
        powers = {"damper": 0.0, "aero": 0.0}
        pe = 0.0
        jounce, deltas, inclination, radius = [], [], [], []
        for i in range(4):
            a = AXLE[i]
            z_w = zu[i] - (Z + self._y_w[i] * roll - self._x_w[i] * pitch)  # eq. (16)
            D = z_w - self._z_w0[i]
            D_rate = zdot[i] - (vz + self._y_w[i] * wr - self._x_w[i] * wp)  # eq. (17)
            jounce.append(D)
            delta, gamma = corner.wheel_angles(self._tables[a], D, u[0], roll, left=i in (1, 3))
            deltas.append(delta)
            inclination.append(gamma)
            radius.append(zu[i] - road[i])
            sd = suspension.spring_damper(
                self._preload[i],
                q["motion_ratio"][a],
                q["spring"][a],
                q["damping"][a] * q["damping_scale"][a],
                D,
                D_rate,
                self._travel[a] if opt.bump_stops else None,
            )
            pe += sd.energy
            powers["damper"] += -sd.damper * D_rate
            body_pt = chassis.body_point(s, self._x_w[i], self._y_w[i], 0.0)
            wheel_pt = chassis.unsprung_point(s, i, self._x_w[i], self._y_w[i])
            Q += conf.force(body_pt, ca.vertcat(0, 0, sd.force))
            Q += conf.force(wheel_pt, ca.vertcat(0, 0, -sd.force))
            sig["camber"][i] = gamma
            sig["steer_angle"][i] = delta
            sig["jounce"][i] = D
            sig["suspension_force"][i] = sd.force
        # anti-roll bars (eq. 44): F on the right wheel, -F on the left, reactions on the body
        for a, (ri, li) in enumerate(((0, 1), (2, 3))):
            stiffness = (v.antiroll_front, v.antiroll_rear)[a].stiffness
            f_arb, energy = suspension.antiroll_force(
                self._arb[a], q["arb_scale"][a], stiffness, jounce[ri], jounce[li]
            )
            pe += energy
            for i, f_c in ((ri, f_arb), (li, -f_arb)):
                body_pt = chassis.body_point(s, self._x_w[i], self._y_w[i], 0.0)
                wheel_pt = chassis.unsprung_point(s, i, self._x_w[i], self._y_w[i])
                Q += conf.force(wheel_pt, ca.vertcat(0, 0, f_c))
                Q += conf.force(body_pt, ca.vertcat(0, 0, -f_c))
                sig["antiroll_force"][i] = f_c
        # gravity (its work is in the potential energy)
        Q[2] += -mass.sprung * v.gravity
        for i in range(4):
            Q[6 + i] += -mass.unsprung[i] * v.gravity
        Q_aero = self._aero_forces(conf, x, q, sig)
        powers["aero"] = ca.dot(Q_aero, conf.dq)
        ctx = _Context(conf, self._x_w, self._y_w, deltas, inclination, radius, Q + Q_aero, powers)
        return ctx, sig, pe

    def _aero_forces(self, conf, x, q, sig: dict):
        """The generalised forces of drag, side force and the axles' downforce (eq. 33); their
        values go into ``sig``."""
        v, s = self.vehicle, conf.symbols
        drag, down_f, down_r, side = aero.aero_forces(
            v.aero, x[0], self.options.drag_speed_smoothing, vy=x[1]
        )
        Q_aero = ca.SX.zeros(chassis.N_Q)
        for point, force in (
            (
                chassis.body_point(s, 0.0, 0.0, v.aero.drag_height - q["cog_height"]),
                ca.vertcat(-drag, -side if isinstance(side, ca.SX) else 0, 0),
            ),
            (chassis.body_point(s, q["lf"], 0.0, 0.0), ca.vertcat(0, 0, -down_f)),
            (chassis.body_point(s, -q["lr"], 0.0, 0.0), ca.vertcat(0, 0, -down_r)),
        ):
            Q_aero += conf.force(point, force)
        sig["_aero"] = [drag, down_f, down_r]
        sig["_side"] = side if isinstance(side, ca.SX) else ca.SX(0.0)
        return Q_aero

    def _tire_loads(self, b: _Symbols, ctx: _Context):
        """Normal loads, slips and Magic Formula forces of the four tires (eqs. 41-49)."""
        conf, x, road = b.conf, b.x, b.road
        opt = self.options
        s = conf.symbols
        zu, zdot, omega = x[20:24], x[6:10], x[10:14]
        tire_of = (self.tires[0], self.tires[0], self.tires[1], self.tires[1])
        sig = {k: [None] * 4 for k in ("slip_ratio", "slip_angle", "wheel_vx")}
        loads = []
        for i in range(4):
            tv = self._vertical[i]
            fz = corner.normal_load(tv, zu[i], zdot[i], road[i], road[4 + i], opt.fz_smoothing)
            v_wc = conf.velocity(chassis.unsprung_point(s, i, ctx.x_w[i], ctx.y_w[i]))
            r_eff = corner.rolling_radius(tv, fz, ctx.radius[i])
            kappa, alpha, vxw = corner.slips(
                v_wc[0], v_wc[1], ctx.delta[i], omega[i], r_eff, opt.slip_speed_floor
            )
            out = tire_of[i].function(
                fz=fz, slip_ratio=kappa, slip_angle=alpha, camber=ctx.inclination[i], vx=vxw
            )
            loads.append(forces.TireLoad(out["Fx"], out["Fy"], fz, out["Mx"], out["My"], out["Mz"]))
            sig["slip_ratio"][i] = kappa
            sig["slip_angle"][i] = alpha
            sig["wheel_vx"][i] = vxw
        return loads, sig

    def _wheel_torques(self, b: _Symbols, ctx: _Context):
        """Drive torques (the motors', regeneration included, or the engine's through its
        differential) and friction-brake torques of the four wheels (:mod:`fullmodel.brakes`);
        their sum drives each wheel."""
        x, q = b.x, b.q
        omega = x[10:14]
        shares = brakes.axle_shares(q["brake_balance"])
        demand = self.brake_demand(b.u, q["brake_balance"])
        physical = self.options.brakes == "physical"
        sig = {
            k: [None] * 4
            for k in (
                "motor_speed_rpm",
                "motor_torque",
                "motor_torque_limit",
                "motor_speed_limit_rpm",
                "brake_torque",
            )
        }
        friction_all = []
        for i in range(4):
            friction = (
                brakes.friction_torque(
                    shares[i], demand[AXLE[i]], omega[i], self.options.brake_speed_smoothing
                )
                if physical
                else 0.0
            )
            friction_all.append(friction)
            sig["brake_torque"][i] = friction
        if self.vehicle.powertrain_kind == "engine":
            motor = self._engine_torques(b, ctx, sig)
        else:
            motor = self._motor_torques(b, sig)
        return motor, friction_all, sig

    def _motor_torques(self, b: _Symbols, sig: dict) -> list:
        """The four motor torques (controls 1-4) and their signals (eqs. 9-11)."""
        x, u, q, mass = b.x, b.u, b.q, b.mass
        omega = x[10:14]
        for i in range(4):
            a = AXLE[i]
            ig = q["gear_ratio"][a]
            n_motor = omega[i] * ig / powertrain.RPM_TO_RAD_S
            sig["motor_speed_rpm"][i] = n_motor
            sig["motor_torque"][i] = u[1 + i] / ig
            sig["motor_torque_limit"][i] = powertrain.motor_torque_limit(
                n_motor, mass.motor_power_kw[i], q["base_speed_rpm"][a]
            )
            sig["motor_speed_limit_rpm"][i] = powertrain.motor_speed_limit(
                q["base_speed_rpm"][a], q["cpsr"][a]
            )
        zero = ca.SX(0.0)
        sig["_engine"] = [zero, zero, zero]
        return [u[1 + i] for i in range(4)]

    def _engine_torques(self, b: _Symbols, ctx: _Context, sig: dict) -> list:
        """The engine's torque at the driven axle, throttle x its envelope at the axle's spin
        relative to the body (:func:`fullmodel.powertrain.engine_torque_limit`), split by the
        differential; the other axle is not driven. The per-corner motor signals hold the
        wheels' drive torque and spin speed [rpm]; there are no motor limits (0)."""
        x, u, q = b.x, b.u, b.q
        pt = self.vehicle.powertrain
        omega, wr, wp = x[10:14], x[3], x[4]
        # spin relative to the body (the speed a torque between wheel and body works at)
        rel = [omega[i] + ca.sin(ctx.delta[i]) * wr - ca.cos(ctx.delta[i]) * wp for i in range(4)]
        right, left = (0, 1) if pt.driven_axle == "front" else (2, 3)
        axle_speed = 0.5 * (rel[right] + rel[left])
        limit = powertrain.engine_torque_limit(axle_speed, q["engine_power_kw"], pt.max_torque)
        torque = self.throttle(u) * limit
        t_left, t_right = powertrain.differential_torques(
            torque, omega[left], omega[right], pt.differential_stiffness
        )
        motor = [ca.SX(0.0)] * 4
        motor[left], motor[right] = t_left, t_right
        for i in range(4):
            sig["motor_speed_rpm"][i] = omega[i] / powertrain.RPM_TO_RAD_S
            sig["motor_torque"][i] = motor[i]
            sig["motor_torque_limit"][i] = ca.SX(0.0)
            sig["motor_speed_limit_rpm"][i] = ca.SX(0.0)
        sig["_engine"] = [torque, limit, torque * axle_speed]
        return motor

    def _generalized_forces(self, ctx: _Context, loads, motor, friction):
        """Q of the tire loads and of the motor and friction torques (where they act:
        :mod:`fullmodel.forces`) added to the rest, and the power of each group of forces
        (power = Q . dq, so the energy balance holds by construction of the same Q)."""
        mode = self.options.reaction_torque
        dq = ctx.conf.dq
        Q = {name: ca.SX.zeros(chassis.N_Q) for name in ("tire", "motor", "brake")}
        for i in range(4):
            Q["tire"] += forces.tire_generalized_force(
                ctx.conf, i, ctx.x_w[i], ctx.y_w[i], ctx.delta[i], ctx.radius[i], loads[i], mode
            )
            Q["motor"] += forces.wheel_torque_generalized_force(i, ctx.delta[i], motor[i])
            Q["brake"] += forces.wheel_torque_generalized_force(i, ctx.delta[i], friction[i])
        powers = {name: ca.dot(value, dq) for name, value in Q.items()}
        return ctx.Q_other + Q["tire"] + Q["motor"] + Q["brake"], powers

    def full_brake_demand(self, balance=None):
        """The brake demand [N m] that takes one axle to its maximum friction torque with the
        front share ``balance`` (a number or an expression; default the vehicle's): the single
        pedal's full travel, so that no axle is ever asked for more than its maximum."""
        b = self.vehicle.brakes
        balance = b.balance if balance is None else balance
        if isinstance(balance, (int, float)):
            return min(b.max_torque_front / balance, b.max_torque_rear / (1.0 - balance))
        return ca.fmin(b.max_torque_front / balance, b.max_torque_rear / (1.0 - balance))

    def pedal_parts(self, pedal, sqrt=ca.sqrt):
        """The single pedal's smooth parts (throttle, front brake, rear brake) in [0, 1] for
        ``pedal`` (an expression, or numbers with ``sqrt=np.sqrt``): each part's width is its
        :class:`ModelOptions` smoothing."""
        o = self.options
        eps = o.pedal_smoothing
        eps_f = o.brake_pedal_smoothing or eps
        eps_r = o.rear_brake_pedal_smoothing or eps_f
        square = pedal * pedal
        throttle = 0.5 * (pedal + sqrt(square + eps * eps))
        front = 0.5 * (sqrt(square + eps_f * eps_f) - pedal)
        rear = front if eps_r == eps_f else 0.5 * (sqrt(square + eps_r * eps_r) - pedal)
        return throttle, front, rear

    def throttle(self, u):
        """The engine throttle in [0, 1] of the control vector ``u`` (engine cars)."""
        if self.control_names == PEDAL_CONTROL_NAMES:
            return self.pedal_parts(u[1])[0]
        return u[1]

    def brake_demand(self, u, balance=None):
        """The friction-brake demand [N m] of the control vector ``u`` as (front axle, rear
        axle) parts of one demand split by the balance (:mod:`fullmodel.brakes`); the two are
        equal unless a single pedal smooths its axles' brake parts over different widths
        (with the brake balance ``balance``: :meth:`full_brake_demand`)."""
        if self.control_names == PEDAL_CONTROL_NAMES:
            full = self.full_brake_demand(balance)
            _, front, rear = self.pedal_parts(u[1])
            return full * front, full * rear
        return u[-1], u[-1]

    def brake_balance(self, p):
        """Front share of the friction brake torque for the parameter vector ``p``."""
        return self._balance(p)

    def motor_rating(self, p):
        """(P_max [kW], base speed [rpm]) of the four corners' motors for the parameter vector
        ``p`` (zeros for an engine car): the size the motor loss model scales with."""
        return self._motor_rating(p)

    def gear_ratio(self, corner: int, p):
        """Gear ratio i_g of ``corner`` (0..3) for the parameter vector ``p``."""
        return self._gear(p)[corner]

    # ------------------------------------------------------------------ helpers
    def params(self, design: dict | None = None) -> np.ndarray:
        """The parameter vector for ``design`` (missing names take the vehicle's values)."""
        p = self.p0.copy()
        for name, value in (design or {}).items():
            if name not in self.design_variables:
                raise UnknownNameError(
                    f"{name!r} is not a parameter of this model; its parameters are "
                    f"{', '.join(self.design_variables) or '(none)'}"
                )
            p[self.design_variables.index(name)] = check_design_value(name, value)
        return p

    def design_state(self, speed: float = 0.0, design: dict | None = None) -> np.ndarray:
        """The state at design ride height and zero jounce, moving straight at ``speed``."""
        p = self.params(design)
        fz, z_static, cog_h, *_ = self._static(p)
        x = np.zeros(N_X)
        x[STATE_NAMES.index("vx")] = speed
        x[STATE_NAMES.index("Z")] = float(cog_h)
        for i, c in enumerate(CORNERS):
            x[STATE_NAMES.index(f"z_{c}")] = float(z_static[i])
            x[STATE_NAMES.index(f"omega_{c}")] = speed / float(z_static[i])
        return x

    def signal(self, values: np.ndarray, name: str) -> np.ndarray:
        """Pick a named signal from the flat output of :attr:`signals`."""
        return np.asarray(values)[..., self._signal_index[name]]

    def mass_summary(self, design: dict | None = None) -> dict:
        """Total, sprung, unsprung and powertrain masses [kg] for ``design``."""
        _, _, _, total, sprung, unsprung, m_pt = self._static(self.params(design))
        return dict(
            total=float(total),
            sprung=float(sprung),
            unsprung=np.asarray(unsprung).ravel(),
            powertrain=float(m_pt),
        )

    def check_steer(self, steer) -> None:
        """Raise VehicleError when a steering input leaves the kinematic table's range."""
        lo, hi = self.steer_range
        steer = np.asarray(steer, dtype=float)
        bad = (steer < lo) | (steer > hi)
        if bad.any():
            value = float(steer[bad][0])
            raise VehicleError(
                f"steering input {value:.4g} rad is outside the kinematic table range "
                f"[{lo:g}, {hi:g}] rad of kinematics_front.road_wheel_steer"
            )

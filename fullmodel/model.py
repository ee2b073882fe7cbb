"""The 14-DOF vehicle model f(x, u, p), written once in CasADi (paper section III).

State x (24), in this order (see :data:`STATE_NAMES`): the yaw-frame velocities of the CoG
``vx, vy`` and its vertical velocity ``vz``; ``roll_rate, pitch_rate, yaw_rate``; the vertical
velocities of the four wheel centres ``zdot_*``; the wheel spin rates ``omega_*``; then the
positions ``X, Y`` (global), ``Z``, ``roll, pitch, yaw`` and the wheel-centre heights ``z_*``.
The wheel spin angles of eq. (13) are cyclic (nothing depends on them) and are left out.

Control u (5): ``steer``, the steering input (steering-wheel angle) [rad], and the four wheel
torques ``torque_*`` [N m] (eq. 8), positive driving.

Parameters p: the design variables named when the model is built (any numeric entries of
:data:`fullmodel.vehicle.CATALOGUE`); every other quantity is a number from the vehicle. The
mounting is structural: one model per mounting.

Physics (sections III-A..E): :mod:`fullmodel.chassis` (kinematics, Lagrange), the Magic Formula
tires (:mod:`fullmodel.tire`), suspension springs, dampers and anti-roll bars through motion
ratios (eqs. 39-44), kinematic tables (eqs. 45-48) as cubic B-spline interpolants, aerodynamic
drag and downforce (eq. 33), the motor envelope and mass model (:mod:`fullmodel.powertrain`).

Modelling choices the paper leaves open (each documented where it is made):

* springs are preloaded so that the car sits at its design ride height (CoG height ``cog_height``,
  zero jounce) at rest, for every design; the on-board powertrain mass sits at the sprung CoG;
* the tire's normal load is k_t (R0 - z) - c_t dz/dt (VERTICAL_STIFFNESS and VERTICAL_DAMPING of
  the ``.tir`` file), floored smoothly at 0 over ``fz_smoothing`` N;
* slip ratio and slip angle use the wheel-centre velocity in the wheel plane and the effective
  rolling radius of the ``.tir`` file (BREFF, DREFF, FREFF); the speed in their denominators is
  sqrt(v^2 + v_min^2) with v_min = ``slip_speed_floor`` (0.5 m/s: 0.03% at 20 m/s);
* inclination (ISO-W camber) = the table's camber (negative = top inboard), sign-flipped on the
  left wheels, plus the body roll;
* the downforce acts downward at the axles; the drag at ``drag_height`` above ground.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from fullmodel import chassis, powertrain
from fullmodel.errors import UnknownNameError, VehicleError, close_matches_hint
from fullmodel.tire import MagicFormula
from fullmodel.vehicle import CATALOGUE, Vehicle

__all__ = [
    "STATE_NAMES",
    "CONTROL_NAMES",
    "SIGNAL_NAMES",
    "VehicleModel",
    "ModelOptions",
]

CORNERS = ("fr", "fl", "rr", "rl")
STATE_NAMES = (
    ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate")
    + tuple(f"zdot_{c}" for c in CORNERS)
    + tuple(f"omega_{c}" for c in CORNERS)
    + ("X", "Y", "Z", "roll", "pitch", "yaw")
    + tuple(f"z_{c}" for c in CORNERS)
)
CONTROL_NAMES = ("steer",) + tuple(f"torque_{c}" for c in CORNERS)
N_X, N_U = len(STATE_NAMES), len(CONTROL_NAMES)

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
    "wheel_vx",
)
SIGNAL_NAMES = tuple(f"{s}_{c}" for s in _PER_CORNER for c in CORNERS) + (
    "drag",
    "downforce_front",
    "downforce_rear",
    "kinetic_energy",
    "potential_energy",
    "power_torque",
    "power_tire",
    "power_aero",
    "power_damper",
    "total_mass",
)


@dataclass(frozen=True)
class ModelOptions:
    """Regularisation constants of the model (each documented in the module docstring)."""

    slip_speed_floor: float = 0.5  # m/s, in the slip denominators
    fz_smoothing: float = 1.0  # N, smooth floor of the tire normal load at 0
    drag_speed_smoothing: float = 0.1  # m/s, drag ~ vx sqrt(vx^2 + eps^2)
    table_jounce_margin: float = 2.0  # anti-roll table spans this many times the jounce range


def _smooth_pos(x, eps):
    """0.5 (x + sqrt(x^2 + eps^2)): a smooth max(x, 0) within eps."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def _table_function(name: str, table, mirror: bool = False) -> ca.Function:
    """Cubic B-spline interpolant of a KinematicTable (2-D, or 1-D with one steer column)."""
    jounce = np.asarray(table.jounce, dtype=float)
    values = np.asarray(table.values, dtype=float)
    if len(table.steer) == 1:
        return ca.interpolant(name, "bspline", [jounce], values[:, 0])
    steer = np.asarray(table.steer, dtype=float)
    return ca.interpolant(name, "bspline", [jounce, steer], values.ravel(order="F"))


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
        power_total_kw=pt.total_power_kw,
        power_rear_kw=pt.power_rear_kw,
        base_speed_rpm=[pt.front.base_speed_rpm, pt.rear.base_speed_rpm],
        cpsr=[pt.front.cpsr, pt.rear.cpsr],
        gear_ratio=[pt.front.gear_ratio, pt.rear.gear_ratio],
        motor_inertia=[pt.front.motor_inertia, pt.rear.motor_inertia],
    )
    axle = {"front": 0, "rear": 1}
    for name, value in p.items():
        base, _, side = name.rpartition("_")
        if name in ("base_speed_rpm", "cpsr", "gear_ratio"):
            q[name] = [value, value]
        elif base in ("base_speed_rpm", "cpsr", "gear_ratio") and side in axle:
            q[base][axle[side]] = value
        elif name == "power_rear_kw":
            q["power_rear_kw"] = value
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


class VehicleModel:
    """The 14-DOF model of ``vehicle`` with ``design_variables`` as CasADi parameters.

    Attributes: ``f`` (``casadi.Function`` x, u, p -> xdot), ``signals`` (x, u, p -> the
    named derived signals of :data:`SIGNAL_NAMES`), ``p0`` (the vehicle's values of the
    design variables), ``eom`` (q, dq, Q, p -> q'': Lagrange's equations with a given
    generalised force, used to cross-check the derivation).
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
        for uniform in ("base_speed_rpm", "cpsr", "gear_ratio"):
            if uniform in names and any(
                n in names for n in (f"{uniform}_front", f"{uniform}_rear")
            ):
                raise VehicleError(f"design variables {uniform!r} and its per-axle forms overlap")
        self.vehicle = vehicle
        self.design_variables = names
        self.options = options
        self.p0 = np.array([CATALOGUE[n].get(vehicle) for n in names], dtype=float)
        self.tires = (
            MagicFormula.from_tir(vehicle.tires.front),
            MagicFormula.from_tir(vehicle.tires.rear),
        )
        self._build()

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        opt = self.options
        v = self.vehicle
        g = v.gravity
        p_sym = ca.SX.sym("p", len(self.design_variables))
        q = _quantities(v, {n: p_sym[i] for i, n in enumerate(self.design_variables)})

        # powertrain masses and where they sit (eqs. 57-58)
        comps = v.powertrain.components
        power_axle = [q["power_total_kw"] - q["power_rear_kw"], q["power_rear_kw"]]
        motor_power = [power_axle[0] / 2, power_axle[0] / 2, power_axle[1] / 2, power_axle[1] / 2]
        ax = (0, 0, 1, 1)
        m_pt = [
            powertrain.corner_powertrain_mass(
                motor_power[i], q["base_speed_rpm"][ax[i]], q["gear_ratio"][ax[i]], comps
            )
            for i in range(4)
        ]
        in_wheel = v.powertrain.mounting == "in-wheel"
        m_u = [q["unsprung_mass"][i] + (m_pt[i] if in_wheel else 0.0) for i in range(4)]
        m_s = q["body_mass"] + (0.0 if in_wheel else sum(m_pt))
        spin = [
            q["wheel_inertia"][i] + q["gear_ratio"][ax[i]] ** 2 * q["motor_inertia"][ax[i]]
            for i in range(4)
        ]
        total_mass = m_s + sum(m_u)

        lf, lr = q["lf"], q["lr"]
        wheelbase = lf + lr
        x_w, y_w = chassis.corner_positions(lf, lr, q["track_front"], q["track_rear"])

        # tires: vertical and rolling-radius data of the .tir files
        tire_of = (self.tires[0], self.tires[0], self.tires[1], self.tires[1])
        tir_vals = []
        for t in tire_of:
            c = t.parameters.values
            vert = t.parameters.vertical
            kt = vert.get("VERTICAL_STIFFNESS")
            if kt is None or kt <= 0:
                raise VehicleError(
                    f"{t.parameters.source}: VERTICAL_STIFFNESS is needed by the 14-DOF model"
                )
            ct = vert.get("VERTICAL_DAMPING", 0.0)
            reff = tuple(vert.get(k) for k in ("BREFF", "DREFF", "FREFF"))
            tir_vals.append(dict(kt=kt, ct=ct, R0=c["UNLOADED_RADIUS"], Fz0=c["FNOMIN"], reff=reff))

        # design ride height: zero jounce at rest (preloaded springs)
        sprung_share = [m_s * g * lr / (2 * wheelbase)] * 2 + [m_s * g * lf / (2 * wheelbase)] * 2
        fz_static = [sprung_share[i] + m_u[i] * g for i in range(4)]
        z_static = [tir_vals[i]["R0"] - fz_static[i] / tir_vals[i]["kt"] for i in range(4)]
        z_w0 = [z_static[i] - q["cog_height"] for i in range(4)]

        # kinematic tables (left wheel; right mirrored) and anti-roll tables
        tables = []
        for k in (v.kinematics_front, v.kinematics_rear):
            tables.append(
                dict(
                    camber=_table_function("camber", k.camber),
                    toe=_table_function("toe", k.toe),
                    steer=_table_function("road_wheel_steer", k.road_wheel_steer),
                    steer_range=(k.road_wheel_steer.steer[0], k.road_wheel_steer.steer[-1]),
                    jounce_range=(k.camber.jounce[0], k.camber.jounce[-1]),
                )
            )
        self.steer_range = tables[0]["steer_range"]
        arb_tables = []
        for k, stiff in zip(
            (v.kinematics_front, v.kinematics_rear),
            (v.antiroll_front, v.antiroll_rear),
            strict=True,
        ):
            span = opt.table_jounce_margin * max(abs(k.camber.jounce[0]), abs(k.camber.jounce[-1]))
            mean = np.linspace(-span, span, 9)
            delta = np.linspace(-2 * span, 2 * span, 9)
            values = -stiff.stiffness * np.tile(delta, (len(mean), 1))  # F(mean, delta) = -k dD
            arb_tables.append(
                ca.interpolant("antiroll", "bspline", [mean, delta], values.ravel(order="F"))
            )

        # ---- Lagrange: M(q) q'' + C(q, dq) = Q ------------------------------------------
        s = chassis.ChassisSymbols.create()
        T = chassis.kinetic_energy(
            s,
            body_mass=m_s,
            body_inertia=q["body_inertia"],
            unsprung_mass=m_u,
            spin_inertia=spin,
            x_w=[x_w[i] for i in range(4)],
            y_w=[y_w[i] for i in range(4)],
        )
        M, C = chassis.lagrange_terms(s, T)
        Q_in = ca.SX.sym("Q", chassis.N_Q)
        qdd = ca.solve(M, Q_in - C)
        eom = ca.Function("eom", [s.q, s.dq, Q_in, p_sym], [qdd], ["q", "dq", "Q", "p"], ["qdd"])
        self._kinetic = ca.Function("kinetic", [s.q, s.dq, p_sym], [T])

        # ---- forces at the current configuration ------------------------------------------
        x = ca.SX.sym("x", N_X)
        u = ca.SX.sym("u", N_U)
        road = ca.SX.sym("road", 8)  # road height under each wheel [m] and its rate [m/s]
        vx, vy, vz, wr, wp, wy = (x[i] for i in range(6))
        zdot = x[6:10]
        omega = x[10:14]
        Z, roll, pitch, yaw = x[16], x[17], x[18], x[19]
        zu = x[20:24]
        steer_in = u[0]
        torque = u[1:5]
        # generalised coordinates at yaw = 0 (rotation invariance): X = Y = 0, dX = vx, dY = vy
        qv = ca.vertcat(0, 0, Z, roll, pitch, 0, zu, ca.SX.zeros(4))
        dqv = ca.vertcat(vx, vy, vz, wr, wp, wy, zdot, omega)
        sub = lambda expr: ca.substitute(expr, ca.vertcat(s.q, s.dq), ca.vertcat(qv, dqv))  # noqa: E731

        Q = ca.SX.zeros(chassis.N_Q)
        sig: dict[str, list] = {k: [None] * 4 for k in _PER_CORNER}
        p_tire = 0.0
        p_torque = 0.0
        p_damper = 0.0
        pe_springs = 0.0
        jounce, jounce_rate = [], []
        for i in range(4):
            z_w = zu[i] - (Z + y_w[i] * roll - x_w[i] * pitch)
            jounce.append(z_w - z_w0[i])
            jounce_rate.append(zdot[i] - (vz + y_w[i] * wr - x_w[i] * wp))
        for i in range(4):
            a = ax[i]
            left = i in (1, 3)
            tab = tables[a]
            D, Dd = jounce[i], jounce_rate[i]
            # kinematics (eqs. 45-48): left wheel tables, right wheel mirrored in steer
            sgn = 1.0 if left else -1.0
            d_in = steer_in if left else -steer_in
            cam = tab["camber"](ca.vertcat(D, d_in))
            toe = tab["toe"](D)
            delta_d = sgn * tab["steer"](ca.vertcat(D, d_in))
            delta = delta_d + (-toe if left else toe)
            gamma = (-cam if left else cam) + roll
            # suspension force (eqs. 39-43): preload + lambda (k lambda D + c lambda D')
            lam = q["motion_ratio"][a]
            c_d = q["damping"][a] * q["damping_scale"][a]
            f_spring = sprung_share[i] + lam * lam * q["spring"][a] * D
            f_damp = lam * lam * c_d * Dd
            f_bs = f_spring + f_damp
            pe_springs += sprung_share[i] * D + 0.5 * lam * lam * q["spring"][a] * D * D
            p_damper += -f_damp * Dd
            body_pt = chassis.body_point(s, x_w[i], y_w[i], 0.0)
            wheel_pt = chassis.unsprung_point(s, i, x_w[i], y_w[i])
            Q += sub(chassis.generalized_force(s, body_pt, ca.vertcat(0, 0, f_bs)))
            Q += sub(chassis.generalized_force(s, wheel_pt, ca.vertcat(0, 0, -f_bs)))
            # tire normal load from deflection
            tv = tir_vals[i]
            deflection = tv["R0"] - (zu[i] - road[i])
            fz = _smooth_pos(
                tv["kt"] * deflection - tv["ct"] * (zdot[i] - road[4 + i]), opt.fz_smoothing
            )
            Q[6 + i] += fz
            p_tire += fz * (
                zdot[i] - road[4 + i]
            )  # work on the car; the road's own motion is external
            # wheel-centre velocity in the wheel plane (eq. 22) and slips
            v_wc = sub(ca.jtimes(wheel_pt, s.q, s.dq))
            vxw = v_wc[0] * ca.cos(delta) + v_wc[1] * ca.sin(delta)
            vyw = -v_wc[0] * ca.sin(delta) + v_wc[1] * ca.cos(delta)
            bref, dref, fref = tv["reff"]
            if None in (bref, dref, fref):
                r_eff = zu[i]
            else:
                fzn = fz / tv["Fz0"]
                r_eff = tv["R0"] - tv["Fz0"] / tv["kt"] * (dref * ca.atan(bref * fzn) + fref * fzn)
            v_den = ca.sqrt(vxw * vxw + opt.slip_speed_floor**2)
            kappa = (omega[i] * r_eff - vxw) / v_den
            alpha = ca.atan(vyw / v_den)
            tire = tire_of[i].function(
                fz=fz, slip_ratio=kappa, slip_angle=alpha, camber=gamma, vx=vxw
            )
            fx, fy, my, mz = tire["Fx"], tire["Fy"], tire["My"], tire["Mz"]
            f_h = ca.vertcat(
                fx * ca.cos(delta) - fy * ca.sin(delta), fx * ca.sin(delta) + fy * ca.cos(delta), 0
            )
            cp = chassis.contact_point(s, x_w[i], y_w[i])
            Q += sub(chassis.generalized_force(s, cp, f_h))
            v_cp = sub(ca.jtimes(cp, s.q, s.dq))
            Q[10 + i] += torque[i] + my - fx * zu[i]
            Q[5] += mz
            p_tire += ca.dot(f_h, v_cp) + (my - fx * zu[i]) * omega[i] + mz * wy
            # drive/brake torque between wheel and body (eq. 35 rows 4-5)
            Q[3] += torque[i] * ca.sin(delta)
            Q[4] += -torque[i] * ca.cos(delta)
            p_torque += torque[i] * (omega[i] - (-ca.sin(delta) * wr + ca.cos(delta) * wp))
            # motor (eqs. 9-11)
            ig = q["gear_ratio"][a]
            n_motor = omega[i] * ig / powertrain.RPM_TO_RAD_S
            sig["motor_speed_rpm"][i] = n_motor
            sig["motor_torque"][i] = torque[i] / ig
            sig["motor_torque_limit"][i] = powertrain.motor_torque_limit(
                n_motor, motor_power[i], q["base_speed_rpm"][a]
            )
            sig["motor_speed_limit_rpm"][i] = powertrain.motor_speed_limit(
                q["base_speed_rpm"][a], q["cpsr"][a]
            )
            for key, val in (
                ("fz", fz),
                ("fx", fx),
                ("fy", fy),
                ("mx", tire["Mx"]),
                ("my", my),
                ("mz", mz),
                ("slip_ratio", kappa),
                ("slip_angle", alpha),
                ("camber", gamma),
                ("steer_angle", delta),
                ("jounce", D),
                ("suspension_force", f_bs),
                ("wheel_vx", vxw),
            ):
                sig[key][i] = val
        # anti-roll bars (eq. 44): F on the right wheel, -F on the left, reactions on the body
        pe_arb = 0.0
        for a, (ri, li) in enumerate(((0, 1), (2, 3))):
            mean = 0.5 * (jounce[ri] + jounce[li])
            delta_j = jounce[ri] - jounce[li]
            f_arb = q["arb_scale"][a] * arb_tables[a](ca.vertcat(mean, delta_j))
            stiffness = getattr(v, "antiroll_front" if a == 0 else "antiroll_rear").stiffness
            pe_arb += 0.5 * q["arb_scale"][a] * stiffness * delta_j**2
            for i, f_c in ((ri, f_arb), (li, -f_arb)):
                body_pt = chassis.body_point(s, x_w[i], y_w[i], 0.0)
                wheel_pt = chassis.unsprung_point(s, i, x_w[i], y_w[i])
                Q += sub(chassis.generalized_force(s, wheel_pt, ca.vertcat(0, 0, f_c)))
                Q += sub(chassis.generalized_force(s, body_pt, ca.vertcat(0, 0, -f_c)))
                sig["antiroll_force"][i] = f_c
        # gravity
        Q[2] += -m_s * g
        for i in range(4):
            Q[6 + i] += -m_u[i] * g
        # aerodynamics (eq. 33)
        aero = v.aero
        qdyn = 0.5 * aero.air_density * aero.reference_area
        drag = qdyn * aero.drag_coefficient * vx * ca.sqrt(vx * vx + opt.drag_speed_smoothing**2)
        down_f = qdyn * aero.lift_coefficient_front * vx * vx
        down_r = qdyn * aero.lift_coefficient_rear * vx * vx
        drag_pt = chassis.body_point(s, 0.0, 0.0, aero.drag_height - q["cog_height"])
        front_pt = chassis.body_point(s, lf, 0.0, 0.0)
        rear_pt = chassis.body_point(s, -lr, 0.0, 0.0)
        p_aero = 0.0
        for pt_, force in (
            (drag_pt, ca.vertcat(-drag, 0, 0)),
            (front_pt, ca.vertcat(0, 0, -down_f)),
            (rear_pt, ca.vertcat(0, 0, -down_r)),
        ):
            Q += sub(chassis.generalized_force(s, pt_, force))
            p_aero += ca.dot(force, sub(ca.jtimes(pt_, s.q, s.dq)))

        # ---- accelerations and the state derivative -----------------------------------------
        qdd = eom(qv, dqv, Q, p_sym)
        xdot = ca.vertcat(
            qdd[0] + wy * vy,  # d/dt vx in the rotating yaw frame
            qdd[1] - wy * vx,
            qdd[2],
            qdd[3],
            qdd[4],
            qdd[5],
            qdd[6:10],
            qdd[10:14],
            vx * ca.cos(yaw) - vy * ca.sin(yaw),
            vx * ca.sin(yaw) + vy * ca.cos(yaw),
            vz,
            wr,
            wp,
            wy,
            zdot,
        )
        # implicit form for the NLP: the generalised accelerations a are given and Lagrange's
        # equations M(q) a + C(q, dq) - Q = 0 are returned as a residual (no symbolic solve)
        acc = ca.SX.sym("a", chassis.N_Q)
        mass_terms = ca.Function("mass_terms", [s.q, s.dq, p_sym], [M, C])
        M_v, C_v = mass_terms(qv, dqv, p_sym)
        residual = ca.mtimes(M_v, acc) + C_v - ca.substitute(Q, road, ca.DM.zeros(8))
        xdot_implicit = ca.vertcat(
            acc[0] + wy * vy,
            acc[1] - wy * vx,
            acc[2:14],
            xdot[14:],
        )
        self.f_implicit = ca.Function(
            "f_implicit",
            [x, u, p_sym, acc],
            [ca.substitute(xdot_implicit, road, ca.DM.zeros(8)), residual],
            ["x", "u", "p", "a"],
            ["xdot", "residual"],
        )
        self.f_road = ca.Function(
            "f_road", [x, u, p_sym, road], [xdot], ["x", "u", "p", "road"], ["xdot"]
        )
        f = ca.Function(
            "f",
            [x, u, p_sym],
            [ca.substitute(xdot, road, ca.DM.zeros(8))],
            ["x", "u", "p"],
            ["xdot"],
        )
        pe = m_s * g * Z + sum(m_u[i] * g * zu[i] for i in range(4)) + pe_springs + pe_arb
        scalars = [
            drag,
            down_f,
            down_r,
            self._kinetic(qv, dqv, p_sym),
            pe,
            p_torque,
            p_tire,
            p_aero,
            p_damper,
            total_mass,
        ]
        flat = ca.vertcat(*[ca.vertcat(*sig[k]) for k in _PER_CORNER], *scalars)
        self.f = f
        self.signals_road = ca.Function(
            "signals_road", [x, u, p_sym, road], [flat], ["x", "u", "p", "road"], ["signals"]
        )
        self.signals = ca.Function(
            "signals",
            [x, u, p_sym],
            [ca.substitute(flat, road, ca.DM.zeros(8))],
            ["x", "u", "p"],
            ["signals"],
        )
        self._mass_props = ca.Function(
            "mass_props",
            [p_sym],
            [m_s, ca.vertcat(*q["body_inertia"]), ca.vertcat(*m_u), ca.vertcat(*spin), x_w, y_w],
            ["p"],
            ["sprung_mass", "body_inertia", "unsprung_mass", "spin_inertia", "x_w", "y_w"],
        )
        self.eom = eom
        # quantities needed by static equilibrium and tests (functions of p)
        self._static = ca.Function(
            "static",
            [p_sym],
            [
                ca.vertcat(*fz_static),
                ca.vertcat(*z_static),
                q["cog_height"],
                total_mass,
                m_s,
                ca.vertcat(*m_u),
                sum(m_pt),
            ],
        )
        self._signal_index = {n: i for i, n in enumerate(SIGNAL_NAMES)}
        self._gear = ca.Function("gear", [p_sym], [ca.vertcat(*[q["gear_ratio"][a] for a in ax])])
        # steering ratio at the straight-ahead position: input angle per mean road-wheel angle
        k = v.kinematics_front.road_wheel_steer
        j0 = int(np.argmin(np.abs(np.asarray(k.jounce))))
        steer = np.asarray(k.steer)
        slope = np.gradient(np.asarray(k.values[j0]), steer)[int(np.argmin(np.abs(steer)))]
        self.steering_ratio = float(1.0 / slope) if slope else float("inf")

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
            p[self.design_variables.index(name)] = float(value)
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

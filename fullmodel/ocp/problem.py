"""The optimal-control problem without a mesh: states, controls, their scales and bounds, the
path constraints and the node functions that every transcription evaluates at its points.

Owns: the choice of states (the model's dynamic states with X, Y, yaw replaced by the
curvilinear n and chi), the references and scales of every variable, the node function (scaled
dx/ds, dt/ds, the energy rate when energy-limited, path constraints and the implicit model's
residual), the box bounds of a state at an arc length and of the controls, the start state of
an open track, the smoothing weights. It touches the vehicle model and the track's geometry
(widths, curvature) and nothing of the NLP: no mesh, no IPOPT.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from fullmodel.energy import LossModel, battery_power
from fullmodel.errors import ChicaneError, UnknownNameError, close_matches_hint
from fullmodel.model import SIGNAL_NAMES, STATE_NAMES, ModelOptions, VehicleModel
from fullmodel.simulation import static_equilibrium
from fullmodel.track import Track
from fullmodel.vehicle import CATALOGUE, Vehicle

CORNERS = ("fr", "fl", "rr", "rl")


class ProblemError(ChicaneError, ValueError):
    """Bad arguments to the lap-time problem."""


# dynamic states kept from the model (X, Y, yaw dropped) and the curvilinear ones
DYN = [i for i, n in enumerate(STATE_NAMES) if n not in ("X", "Y", "yaw")]
OCP_STATES = tuple(STATE_NAMES[i] for i in DYN) + ("n", "chi")
STATE_SCALE = (
    dict(
        vx=40.0,
        vy=2.0,
        vz=0.2,
        roll_rate=0.5,
        pitch_rate=0.5,
        yaw_rate=1.0,
        Z=0.02,
        roll=0.02,
        pitch=0.02,
        n=4.0,
        chi=0.2,
    )
    | {f"zdot_{c}": 0.3 for c in CORNERS}
    | {f"omega_{c}": 150.0 for c in CORNERS}
    | {f"z_{c}": 0.01 for c in CORNERS}
)
CONTROL_SCALE = dict(steer=0.5, brake=2000.0, throttle=1.0, pedal=1.0) | {
    f"torque_{c}": 800.0 for c in CORNERS
}
# generalised accelerations [X'', Y'', Z'', roll'', pitch'', yaw'', z_i'', omega_i'] and the
# generalised forces that scale their residuals
ACCEL_SCALE = np.array([10.0, 10.0, 2.0, 5.0, 5.0, 2.0] + [20.0] * 4 + [100.0] * 4)
RESIDUAL_SCALE = np.array(
    [5000.0, 5000.0, 1000.0, 500.0, 1000.0, 1000.0] + [500.0] * 4 + [300.0] * 4
)

# reference rates of the controls for the smoothing penalty [unit/s]: a quick steering input
# (2 rad/s at the wheel: 115 deg/s), and the actuators' own speed for the torques (a motor
# reaches 500 N m at the wheel in ~20 ms, hydraulic brakes their full torque in ~0.1 s), so
# that the penalty smooths the steering and only the torques' node-to-node jumps
# (an engine's throttle: closed to open in 0.1 s)
CONTROL_RATE_REF = dict(steer=2.0, brake=50000.0, throttle=10.0, pedal=10.0) | {
    f"torque_{c}": 25000.0 for c in CORNERS
}
# the smoothing weight (fullmodel.laptime's docstring: what it costs and what it buys)
CONTROL_RATE_WEIGHT = 5e-3
# the unit of the energy state of an energy-limited lap [J] (a lap's energy is 1-30 MJ)
ENERGY_UNIT_J = 1e5


def check_budget(value) -> float:
    """An energy budget per lap [MJ]: a finite number > 0."""
    try:
        budget = float(value)
    except (TypeError, ValueError):
        budget = float("nan")
    if not (np.isfinite(budget) and budget > 0):
        raise ProblemError(f"energy_per_lap_mj = {value!r}; expected a number of MJ > 0")
    return budget


class LapOcp:
    """The lap-time OCP of ``vehicle`` on ``track`` for the NLP parameters
    ``design_variables``: the arguments of :class:`~fullmodel.laptime.LapTimeProblem` that
    define the problem rather than its mesh or its solver."""

    def __init__(
        self,
        vehicle: Vehicle,
        track: Track,
        design_variables: tuple,
        *,
        model_options: ModelOptions | None,
        limits: dict,
        start_state: dict | None,
        half_width: float | None,
        control_rate_weight: float,
        control_rate_ref: dict | None,
        arc_length_weights: dict | None,
        energy_per_lap_mj: float | None,
        losses: LossModel | None,
    ):
        for name in design_variables:
            if name not in CATALOGUE:
                raise UnknownNameError(
                    f"unknown design variable {name!r}; {close_matches_hint(name, CATALOGUE)}"
                )
        if half_width is not None and not (np.isfinite(half_width) and half_width > 0):
            raise ProblemError(f"half_width = {half_width!r} m: must be finite and > 0")
        self.vehicle, self.track = vehicle, track
        self.design_variables = tuple(design_variables)
        self.model = VehicleModel(
            vehicle, self.design_variables, options=model_options or ModelOptions()
        )
        self.control_names = self.model.control_names
        self.engine = vehicle.powertrain_kind == "engine"
        if self.engine and self.model.options.brakes != "physical":
            raise ProblemError(
                "model_options.brakes = 'ideal' needs the electric motors (their torques are the "
                "brakes); an engine car has friction brakes: use brakes='physical'"
            )
        self.limits = dict(limits)
        self.start_state = start_state
        self._half_width_given = half_width
        self.losses = losses or LossModel()
        self.energy_limited = energy_per_lap_mj is not None
        self.energy_budget = (
            check_budget(energy_per_lap_mj) if self.energy_limited else float("nan")
        )
        self.control_rate_weight = float(control_rate_weight)
        self.control_rate_ref = dict(CONTROL_RATE_REF) | dict(control_rate_ref or {})
        self.arc_length_weights = self._check_arc_length_weights(arc_length_weights)
        eq = static_equilibrium(self.model, 30.0)
        self.ref = np.array([eq.state[i] for i in DYN] + [0.0, 0.0])
        self.x_rolling = self.ref.copy()  # the car rolling at 30 m/s (kernel self-check)
        for name in (
            ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate")
            + tuple(f"zdot_{c}" for c in CORNERS)
            + tuple(f"omega_{c}" for c in CORNERS)
        ):
            self.ref[OCP_STATES.index(name)] = 0.0
        self.xs = np.array([STATE_SCALE[n] for n in OCP_STATES])
        self.us = np.array([CONTROL_SCALE[n] for n in self.control_names])
        self._build_node_function()
        self._kernels = None

    @property
    def smoothed(self) -> bool:
        """Whether the objective has a smoothing term besides the lap time."""
        return self.control_rate_weight > 0 or bool(self.arc_length_weights)

    # ------------------------------------------------------------------ node function
    def _build_node_function(self) -> None:
        m = self.model
        nx, nu = len(OCP_STATES), len(self.control_names)
        xi = ca.SX.sym("xi", nx)
        ui = ca.SX.sym("ui", nu)
        ai = ca.SX.sym("ai", len(ACCEL_SCALE))  # scaled generalised accelerations (implicit)
        p = ca.SX.sym("p", len(self.design_variables))
        kappa = ca.SX.sym("kappa")
        x = self.ref + self.xs * xi
        u = self.us * ui
        full = ca.SX.zeros(len(STATE_NAMES))
        for k, i in enumerate(DYN):
            full[i] = x[k]
        xdot_full, residual = m.f_implicit(full, u, p, ACCEL_SCALE * ai)
        residual = residual / RESIDUAL_SCALE
        sig = m.signals(full, u, p)
        n, chi = x[nx - 2], x[nx - 1]
        vx, vy, wz = full[0], full[1], full[5]
        sdot = (vx * ca.cos(chi) - vy * ca.sin(chi)) / (1 - n * kappa)
        xdot = ca.vertcat(
            *[xdot_full[i] for i in DYN], vx * ca.sin(chi) + vy * ca.cos(chi), wz - kappa * sdot
        )
        dxds = xdot / sdot / self.xs  # scaled derivative w.r.t. s
        dtds = 1.0 / sdot

        def s_(name):
            return sig[SIGNAL_NAMES.index(name)]

        g, lo, hi = self._path_constraints(u, p, s_)
        power = self._energy_power(s_, p)
        outputs, names = [dxds, dtds], ["dxds", "dtds"]
        if self.energy_limited:  # the energy state's rate, in ENERGY_UNIT_J per metre
            outputs.append(power[0] * dtds / ENERGY_UNIT_J)
            names.append("deds")
        self.node = ca.Function(
            "node",
            [xi, ui, ai, p, kappa],
            outputs + [ca.vertcat(*g, residual)],
            ["xi", "ui", "ai", "p", "kappa"],
            names + ["g"],
            {"cse": True},
        )
        self.node_energy = ca.Function("node_energy", [xi, ui, p], [ca.vertcat(*power)])
        self.g_bounds = (lo + [0.0] * len(ACCEL_SCALE), hi + [0.0] * len(ACCEL_SCALE))
        self.node_signals = ca.Function("node_signals", [xi, ui, p], [ca.vertcat(x, u, sig)])
        # accelerations of a state (for guesses): a from the explicit model
        self.accel = ca.Function(
            "accel", [xi, ui, p], [self._accelerations(m, full, u, p) / ACCEL_SCALE]
        )

    def _path_constraints(self, u, p, s_):
        """The path constraints of a point (eq. 12, loads, motors, brakes) with their bounds."""
        m, lim = self.model, self.limits
        physical = m.options.brakes == "physical"
        g, lo, hi = [], [], []

        def bound(expr, low, high=ca.inf):
            g.append(expr)
            lo.append(low)
            hi.append(high)

        for c in CORNERS:  # eq. 12; never active at the optimum (OCP_NOTES)
            bound(s_(f"slip_ratio_{c}") / lim["slip_ratio_max"], -1.0, 1.0)
            bound(s_(f"slip_angle_{c}") / lim["slip_angle_max"], -1.0, 1.0)
        for c in CORNERS:
            bound((s_(f"fz_{c}") - lim["fz_min"]) / 1000.0, 0.0)
        if not self.engine:  # an engine's envelope is the throttle's bound (throttle <= 1)
            self._motor_constraints(m, u, p, s_, bound, physical)
        if physical and "brake" in self.control_names:  # (a single pedal stays within them)
            balance = m.brake_balance(p)
            brake = self.vehicle.brakes
            bound((brake.max_torque_front - balance * u[-1]) / 1000.0, 0.0)
            bound((brake.max_torque_rear - (1.0 - balance) * u[-1]) / 1000.0, 0.0)
        return g, lo, hi

    def _energy_power(self, s_, p):
        """(net, mechanical, losses) [W] of the energy source: the battery of the electric car,
        the engine of an engine car (:mod:`fullmodel.energy`)."""
        if self.engine:
            shaft = s_("engine_power")
            return shaft, shaft, ca.SX(0.0)
        ratings, speeds = self.model.motor_rating(p)
        mechanical = s_("power_motor")
        net, losses = battery_power(
            mechanical,
            [s_(f"motor_torque_{c}") for c in CORNERS],
            [s_(f"motor_speed_rpm_{c}") for c in CORNERS],
            [ratings[i] for i in range(4)],
            [speeds[i] for i in range(4)],
            self.losses,
        )
        return net, mechanical, losses

    def _motor_constraints(self, m, u, p, s_, bound, physical) -> None:
        """The electric powertrain's path constraints: each motor's torque envelope (eq. 11)
        on both sides, its speed limit (eqs. 9-10) and the battery's power."""
        for i, c in enumerate(CORNERS):
            envelope = s_(f"motor_torque_limit_{c}") * m.gear_ratio(i, p)  # eq. 11, at the wheel
            bound((envelope - u[1 + i]) / 800.0, 0.0)
            if physical:  # regeneration: the same envelope on the other side
                bound((envelope + u[1 + i]) / 800.0, 0.0)
            bound((s_(f"motor_speed_limit_rpm_{c}") - s_(f"motor_speed_rpm_{c}")) / 1000.0, 0.0)
        power = s_("power_motor")
        pt = self.vehicle.powertrain
        p_max = 1000.0 * pt.total_power_kw
        bound((p_max - power) / p_max, 0.0)  # the battery's discharge power
        if physical:
            bound((power + 1000.0 * pt.charge_power_kw) / p_max, 0.0)  # ... and charge power

    @staticmethod
    def _accelerations(m, full, u, p):
        xd = m.f(full, u, p)
        return ca.vertcat(xd[0] - full[5] * full[1], xd[1] + full[5] * full[0], xd[2:14])

    def node_kernels(self, compile_mode):
        """The node function's value, Jacobian and Hessian kernels (:mod:`fullmodel.kernels`),
        built once, checked at the static equilibrium at 30 m/s and the vehicle's design."""
        if self._kernels is None:
            from fullmodel.kernels import NodeKernels

            z = np.concatenate(
                [
                    (self.x_rolling - self.ref) / self.xs,
                    np.zeros(len(self.control_names) + len(ACCEL_SCALE)),
                    self.model.params({}),
                ]
            )
            self._kernels = NodeKernels(self.node, point=(z, 1e-3))
            self._kernels.use_compiled(compile_mode)
        return self._kernels

    # ------------------------------------------------------------------ bounds and states
    def half_width(self) -> float:
        """Half the car's width [m]: ``half_width`` when given, else half the wider track plus
        half a tire (0.15 m)."""
        if self._half_width_given is not None:
            return float(self._half_width_given)
        g = self.vehicle.geometry
        return 0.5 * max(g.track_front, g.track_rear) + 0.15

    def state_bounds(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Scaled box bounds (nx x len(s)) of the states at arc lengths ``s``: the track
        limits on n with the car's half width, vx >= 0.5 m/s, |chi| <= 1 rad."""
        wl, wr = self.track.width_at(s)
        half = self.half_width()
        nx = len(OCP_STATES)
        lo = np.full((nx, len(s)), -np.inf)
        hi = np.full((nx, len(s)), np.inf)
        i_n, i_vx, i_chi = (OCP_STATES.index(k) for k in ("n", "vx", "chi"))
        lo[i_n] = (-(wr - half)) / self.xs[i_n]
        hi[i_n] = (wl - half) / self.xs[i_n]
        lo[i_vx] = (0.5 - self.ref[i_vx]) / self.xs[i_vx]
        lo[i_chi], hi[i_chi] = -1.0 / self.xs[i_chi], 1.0 / self.xs[i_chi]
        return lo, hi

    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Scaled bounds of the controls (motor and brake envelopes are path constraints)."""
        lo_steer, hi_steer = self.model.steer_range
        if self.engine and "pedal" in self.control_names:  # one signed pedal
            u_lo, u_hi = [lo_steer, -1.0], [hi_steer, 1.0]
        elif self.engine:  # throttle in [0, 1], brake demand >= 0
            u_lo, u_hi = [lo_steer, 0.0, 0.0], [hi_steer, 1.0, np.inf]
        elif self.model.options.brakes == "physical":
            # motor torques: the envelope on both sides (path constraints); brake demand >= 0
            u_lo, u_hi = [lo_steer] + [-np.inf] * 4 + [0.0], [hi_steer] + [np.inf] * 5
        else:  # ideal brakes: wheel torques down to -brake_torque_max, no brake demand
            u_lo = [lo_steer] + [-self.limits["brake_torque_max"]] * 4 + [0.0]
            u_hi = [hi_steer] + [np.inf] * 4 + [0.0]
        return np.array(u_lo) / self.us, np.array(u_hi) / self.us

    def start_vector(self) -> np.ndarray:
        """The given start state; unspecified entries from the static equilibrium at the start
        speed (free-rolling wheels), default a standing start at 0.5 m/s."""
        start = dict(self.start_state or {})
        speed = max(float(start.get("vx", 0.5)), 0.5)
        eq = static_equilibrium(self.model, speed)
        x = np.array([eq.state[i] for i in DYN] + [0.0, 0.0])
        for name, value in start.items():
            if name not in OCP_STATES:
                raise UnknownNameError(
                    f"start_state: unknown state {name!r}; {close_matches_hint(name, OCP_STATES)}"
                )
            x[OCP_STATES.index(name)] = value
        x[OCP_STATES.index("vx")] = max(x[OCP_STATES.index("vx")], 0.5)
        return x

    def energy_cap(self, budget: float) -> float:
        """The energy state's upper bound at the end of the lap for ``budget`` [MJ]."""
        return 1e6 * budget / ENERGY_UNIT_J

    def sdot(self, X, s) -> np.ndarray:
        """ds/dt [m/s] of scaled states ``X`` at arc lengths ``s`` (the node function's own
        expression, in numpy)."""
        x = self.ref[:, None] + self.xs[:, None] * X
        i = {k: OCP_STATES.index(k) for k in ("vx", "vy", "n", "chi")}
        return (x[i["vx"]] * np.cos(x[i["chi"]]) - x[i["vy"]] * np.sin(x[i["chi"]])) / (
            1.0 - x[i["n"]] * self.track.curvature_at(s)
        )

    def energy_rate(self, X, U, p, s) -> np.ndarray:
        """dE/ds [J/m] of the energy source at scaled states ``X`` and controls ``U`` (columns
        at arc lengths ``s``): its power over the speed along the centre line."""
        net = np.asarray(self.node_energy.map(X.shape[1])(X, U, p))[0]
        return net / np.maximum(self.sdot(X, s), 0.5)

    def distance(self, p, design: dict) -> float:
        """The largest change from ``design`` to the parameters ``p`` as a share of each
        variable's catalogue range (0 without design variables)."""
        old = self.model.params({k: v for k, v in design.items() if k in self.design_variables})
        spans = np.array([CATALOGUE[n].high - CATALOGUE[n].low for n in self.design_variables])
        return float(np.max(np.abs(p - old) / spans)) if len(spans) else 0.0

    def _check_arc_length_weights(self, weights) -> dict:
        """Validate ``arc_length_weights``: names of this car's controls, or ``pedal`` for an
        engine car; finite weights >= 0."""
        allowed = tuple(dict.fromkeys(self.control_names + (("pedal",) if self.engine else ())))
        out = {}
        for name, value in dict(weights or {}).items():
            if name not in allowed:
                raise UnknownNameError(
                    f"arc_length_weights: unknown control {name!r}; "
                    f"{close_matches_hint(name, allowed)}"
                )
            if not (np.isfinite(value) and value >= 0):
                raise ProblemError(f"arc_length_weights[{name!r}] = {value!r}: must be >= 0")
            if value > 0:
                out[name] = float(value)
        return out

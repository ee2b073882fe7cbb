"""The 14-DOF minimum-lap-time problem: direct transcription, IPOPT, result objects.

Formulation (sections II and IV of the paper, with the choices of OCP_NOTES):

* independent variable: arc length s along the centre line (not time as in the paper): the
  track is then a fixed mesh, lap time is the integral of dt/ds = (1 - n C) / (vx cos chi - vy
  sin chi) (eqs. 52-56), and design changes never move the mesh;
* states: the 21 dynamic states of :class:`~fullmodel.model.VehicleModel` (global X, Y, yaw are
  replaced by) the lateral offset n and heading error chi of the curvilinear frame (eq. 7);
* controls: steering input, four motor torques at the wheels (eq. 8) and the friction-brake
  demand (:mod:`fullmodel.brakes`); an engine car's throttle and brake demand, or its one
  signed pedal (:data:`fullmodel.model.ENGINE_CONTROL_NAMES`, ``PEDAL_CONTROL_NAMES``);
* path constraints: the motor torque envelope (eq. 11) on both sides (driving and
  regenerating), motor speed <= N_max (eq. 9-10), the motors' total power between minus the
  battery's charge power and P_max, each axle's friction brake torque within its maximum,
  normal loads >= ``fz_min`` and slip ratio and slip angle within +-0.2 and +-0.25 (eq. 12;
  never active at the optimum, but they keep IPOPT off the far side of the tire peak:
  OCP_NOTES), track limits with the car's half width. With ``ModelOptions(brakes="ideal")``
  the torques are whole wheel torques bounded below by ``brake_torque_max`` (the earlier
  model, for comparison);
* controls a driver could apply: the objective adds ``control_rate_weight`` (default
  :data:`CONTROL_RATE_WEIGHT` = 5e-3) times the integral over time of the squared control
  rates, each divided by its reference rate (:data:`CONTROL_RATE_REF`: steering input 2 rad/s,
  motor torque 25 kN m/s and brake demand 50 kN m/s, the actuators' own speed), so that a
  control moving at its reference rate for a whole lap would cost that fraction of the lap.
  Without it the optimal steering zig-zags between nodes and midpoints where a turn-in is
  faster than the mesh resolves (steering total variation on Norisring / Catalunya / Monza /
  Nuerburgring 1.34 / 2.1 / 2.4 / 2.1x that of the racing line's kinematic steering); with it
  0.87 / 1.34 / 1.33 / 1.29x for 0.009-0.013% of lap time (HS 20 m). The reported
  ``lap_time_s`` excludes the penalty, ``objective`` includes it, and the gradient is the lap
  time's (the multipliers give the objective's; :meth:`LapTimeProblem._lap_gradient` takes
  the penalty's share out through the KKT sensitivity);
* initial guess: the QSS speed profile with the static ride height, the kinematic steering and
  the torque of the QSS acceleration, and generalised accelerations that agree with the
  guess's own motion (central differences in time), so that the force imbalance of a static
  ride height in a corner sits in each node's algebraic residual and not in the defects
  (initial infeasibility on Monza 115 -> 7 scaled units; Monza solved cold in 70 iterations
  where the explicit model's accelerations left IPOPT crawling at the wall-time limit);
* energy (:mod:`fullmodel.energy`): every solve reports its energy per lap by the scheme's own
  quadrature; an energy-limited lap (``energy_per_lap_mj``) adds the energy drawn since the
  start as one more state, E_0 = 0 and E_N <= budget (closed tracks too: it is not periodic),
  its defects the lap time's quadrature of the energy rate. The coupling is banded, not one
  constraint over every node, and the bound's sensitivity is dT/dE; a free problem has no
  energy state at all, so its NLP is the one it always was;
* closed tracks: periodic states; open tracks: a given start state;
* scaling: every variable as x = x_ref + scale * xi with nominal references and scales, every
  defect by its state's scale, path constraints normalised;
* schemes: ``"trapezoidal"`` (the paper's eqs. 60-64) and ``"hermite-simpson"`` (separated
  form, midpoint states and controls), one SX Function per interval ``map``-ped in an MX graph.

Design variables are NLP parameters: a new design is a new parameter vector (``solve``); their
multipliers give the lap-time gradient (envelope theorem); ``refine`` frees them as bounded
decision variables (the paper's simultaneous design and control, y of eq. 59).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd

from fullmodel.energy import LossModel, battery_power
from fullmodel.errors import ChicaneError, UnknownNameError, close_matches_hint
from fullmodel.model import SIGNAL_NAMES, STATE_NAMES, ModelOptions, VehicleModel
from fullmodel.qss import envelope, qss_lap
from fullmodel.simulation import static_equilibrium
from fullmodel.track import Track, load_track
from fullmodel.vehicle import CATALOGUE, Vehicle
from fullmodel.watch import AttemptWatch, stall_cap

__all__ = [
    "LapTimeProblem",
    "LapTimeResult",
    "SCHEMES",
    "CONTROL_RATE_REF",
    "CONTROL_RATE_WEIGHT",
    "ProblemError",
]

SCHEMES = ("hermite-simpson", "trapezoidal")
CORNERS = ("fr", "fl", "rr", "rl")


class ProblemError(ChicaneError, ValueError):
    """Bad arguments to the lap-time problem."""


# dynamic states kept from the model (X, Y, yaw dropped) and the curvilinear ones
_DYN = [i for i, n in enumerate(STATE_NAMES) if n not in ("X", "Y", "yaw")]
OCP_STATES = tuple(STATE_NAMES[i] for i in _DYN) + ("n", "chi")
_SCALE = (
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
_USCALE = dict(steer=0.5, brake=2000.0, throttle=1.0, pedal=1.0) | {
    f"torque_{c}": 800.0 for c in CORNERS
}
# generalised accelerations [X'', Y'', Z'', roll'', pitch'', yaw'', z_i'', omega_i'] and the
# generalised forces that scale their residuals
_ASCALE = np.array([10.0, 10.0, 2.0, 5.0, 5.0, 2.0] + [20.0] * 4 + [100.0] * 4)
_RSCALE = np.array([5000.0, 5000.0, 1000.0, 500.0, 1000.0, 1000.0] + [500.0] * 4 + [300.0] * 4)


# reference rates of the controls for the smoothing penalty [unit/s]: a quick steering input
# (2 rad/s at the wheel: 115 deg/s), and the actuators' own speed for the torques (a motor
# reaches 500 N m at the wheel in ~20 ms, hydraulic brakes their full torque in ~0.1 s), so
# that the penalty smooths the steering and only the torques' node-to-node jumps
# (an engine's throttle: closed to open in 0.1 s)
CONTROL_RATE_REF = dict(steer=2.0, brake=50000.0, throttle=10.0, pedal=10.0) | {
    f"torque_{c}": 25000.0 for c in CORNERS
}
# the smoothing weight (module docstring: what it costs and what it buys)
CONTROL_RATE_WEIGHT = 5e-3
# the unit of the energy state of an energy-limited lap [J] (a lap's energy is 1-30 MJ)
ENERGY_UNIT_J = 1e5


def _check_budget(value) -> float:
    """An energy budget per lap [MJ]: a finite number > 0."""
    try:
        budget = float(value)
    except (TypeError, ValueError):
        budget = float("nan")
    if not (np.isfinite(budget) and budget > 0):
        raise ProblemError(f"energy_per_lap_mj = {value!r}; expected a number of MJ > 0")
    return budget


@dataclass
class LapTimeResult:
    """One solve. ``trajectory`` holds s, t, states, controls and derived signals on the mesh;
    ``lap_time_s`` is the lap, ``objective`` the lap plus the control-smoothing term.
    ``attempts`` records every IPOPT run of the solve (barrier strategy, warm or cold start,
    what it started from: ``start`` = "warm" (the neighbour's primal-dual solution),
    "neighbour" (its trajectory) or "qss"; ``distance``, the neighbour's largest design change
    as a share of the catalogue range; status, iterations, seconds; ``stopped``, why the
    watch ended the run early, else None: :mod:`fullmodel.watch`). The start ladder: a warm
    start that fails is followed by a cold one from the QSS guess, a cold one that fails by
    the neighbour's trajectory (at any distance), and with ``mu_strategy="adaptive"`` a failed
    run by the monotone update; one time limit (``solve(time_limit_s=...)``) bounds them all,
    and ``iterations`` / ``solve_time_s`` are the totals over all runs, so a long failing
    first attempt is visible."""

    success: bool
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    lap_time_s: float
    gradient: dict
    design: dict
    trajectory: pd.DataFrame
    n_nodes: int
    scheme: str
    track: str
    free: tuple = ()
    objective: float = float("nan")
    attempts: tuple = ()
    energy: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def energy_per_lap_mj(self) -> float:
        """The energy the car's source gave over the lap [MJ] (battery net of regeneration, or
        the engine's shaft work); NaN for a result saved before energy was reported."""
        return float(self.energy.get("energy_per_lap_mj", float("nan")))

    def to_dict(self) -> dict:
        return dict(
            lap_time_s=self.lap_time_s,
            success=self.success,
            status=self.status,
            iterations=self.iterations,
            solve_time_s=self.solve_time_s,
            build_time_s=self.build_time_s,
            n_nodes=self.n_nodes,
            design=self.design,
            gradient=self.gradient,
            scheme=self.scheme,
            track=self.track,
            free=list(self.free),
            objective=self.objective,
            attempts=[dict(a) for a in self.attempts],
            energy=dict(self.energy),
        )

    def save(self, stem: str | Path) -> tuple[Path, Path]:
        """Write ``stem.parquet`` (trajectory) and ``stem.json`` (everything else)."""
        stem = Path(stem)
        pq, js = stem.with_suffix(".parquet"), stem.with_suffix(".json")
        stem.parent.mkdir(parents=True, exist_ok=True)
        self.trajectory.to_parquet(pq, index=False)
        js.write_text(json.dumps(self.to_dict(), indent=2))
        return pq, js

    @classmethod
    def load(cls, stem: str | Path) -> LapTimeResult:
        stem = Path(stem)
        meta = json.loads(stem.with_suffix(".json").read_text())
        traj = pd.read_parquet(stem.with_suffix(".parquet"))
        return cls(
            success=meta["success"],
            status=meta["status"],
            iterations=meta["iterations"],
            solve_time_s=meta["solve_time_s"],
            build_time_s=meta["build_time_s"],
            lap_time_s=meta["lap_time_s"],
            gradient=meta["gradient"],
            design=meta["design"],
            trajectory=traj,
            n_nodes=meta["n_nodes"],
            scheme=meta["scheme"],
            track=meta["track"],
            free=tuple(meta.get("free", ())),
            objective=meta.get("objective", float("nan")),
            attempts=tuple(meta.get("attempts", ())),
            energy=dict(meta.get("energy", {})),
        )


class LapTimeProblem:
    """Minimum-lap-time problem of ``vehicle`` on ``track``, built once, solved many times.

    Parameters: ``design_variables`` (catalogue names that become NLP parameters), ``spacing``
    [m] (mesh), ``scheme`` (one of :data:`SCHEMES`), ``start_state`` (open tracks: a dict of
    state values, default a standing start), ``hessian`` ("exact" or "limited-memory"),
    ``jacobian`` ("exact" or "finite-difference": the paper's method), ``tol`` (IPOPT),
    ``max_iter``, ``max_wall_time`` [s], ``mu_strategy`` (IPOPT's barrier update:
    "monotone" by default; "adaptive" took 15-35% fewer iterations on closed circuits but
    converged to a 2% slower local optimum on a standing-start straight, and is retried with
    "monotone" when it fails), ``mu_init`` (1e-2: from IPOPT's 0.1 the first barrier problem,
    with its ~16,000 inequality terms, outweighs a 100 s lap and walks a nearly feasible
    start towards the analytic centre: Catalunya stuck at 162 s), ``model_options``
    (:class:`~fullmodel.model.ModelOptions`: force points, brake model),
    ``control_rate_weight`` and ``control_rate_ref`` (the smoothing term, module docstring),
    ``ipopt_options`` (extra IPOPT options, without the ``ipopt.`` prefix), ``half_width`` [m]
    (the car's half width for the track limits; default half the wider track + 0.15 m),
    ``arc_length_weights`` (fastest-lap's control regularisation, weight per control of the
    integral of (du/ds)^2 ds: :meth:`_arc_length_penalty`; ``{"steer": 50, "pedal": 0.016}``
    are the peer's for its F1 lap; it adds to ``control_rate_weight``'s term and is part of
    ``objective``, not of ``lap_time_s``), ``energy_per_lap_mj`` (a bound on the energy per lap
    [MJ]: the energy state, module docstring; each solve may move it), ``losses``
    (:class:`~fullmodel.energy.LossModel`, the motor and inverter losses of the battery's
    energy).

    An engine car (:class:`~fullmodel.vehicle.EnginePowertrain`) has the model's engine
    controls (:attr:`~fullmodel.model.VehicleModel.control_names`): the throttle in [0, 1] (its
    envelope is the engine's, so no motor or battery constraints) and the brake demand, or one
    signed pedal in [-1, 1] with ``ModelOptions(pedal="single")``.

    Cold starts set the equality multipliers to zero (``constr_mult_init_max`` 0) and the
    bound multipliers to mu/slack (``bound_mult_init_method`` "mu-based"). IPOPT's default
    least-squares multiplier estimate at a guess that is far from feasible (scaled defects
    near 9) gives large multipliers whose constraint curvature makes the Hessian indefinite:
    about 30 iterations of Hessian regularisation and short steps. Measured at HS 20 m
    (defaults -> these): Catalunya 55 -> 31 iterations, Norisring 61 -> 36, Monza 60 -> 40,
    Nuerburgring 39 -> 31, each to the same lap (1e-6 s). Either can be overridden through
    ``ipopt_options``.

    Speed: ``derivatives="kernels"`` (default) assembles the NLP's Jacobian and Hessian from
    per-point node kernels (:meth:`_structured`, :mod:`fullmodel.kernels`); ``compile``
    ("auto" by default through ``CHICANE_COMPILE``; "on", "off") runs them as C compiled once
    per model structure into the user's cache; ``threads`` evaluates them on several threads
    (one solve alone; campaign workers keep one core each); ``derivatives="casadi"`` is
    CasADi's own AD of the mapped graph (the earlier path, 3-4x slower, the same iterates).
    Warm starts (a neighbour's primal-dual solution on the same mesh) restart the barrier at
    ``warm_mu_init`` when no design variable moved by more than 5% of its catalogue range, at
    1e-4 up to 25%, and farther neighbours get a cold start from the QSS guess (a near
    design on another mesh starts from its trajectory; ``warm_mu_init`` = 1e-8: a 2%
    design change then takes 4 iterations on Catalunya where
    1e-4 took 19 and 1e-6 took 8; a first-order prediction of the new solution from the
    KKT sensitivities saved no iteration at either size, so it is not used) and give up after
    ``warm_max_iter`` iterations (fewer once cold solves have been seen: :meth:`_warm_cap`)
    for a cold start from the QSS guess; every attempt is in
    :attr:`LapTimeResult.attempts`.
    """

    # warm-start policy (_run): a neighbour within WARM_NEAR of a range restarts the barrier at
    # warm_mu_init, within WARM_FAR at 1e-4; farther ones start cold
    WARM_NEAR = 0.05
    WARM_FAR = 0.25

    def __init__(
        self,
        vehicle: Vehicle,
        track: Track | str,
        *,
        design_variables=(),
        spacing: float = 10.0,
        scheme: str = "hermite-simpson",
        start_state: dict | None = None,
        hessian: str = "exact",
        jacobian: str = "exact",
        tol: float = 1e-6,
        max_iter: int = 1500,
        max_wall_time: float = 600.0,
        fz_min: float = 50.0,
        slip_ratio_max: float = 0.2,
        slip_angle_max: float = 0.25,
        brake_torque_max: float = 2000.0,
        print_level: int = 0,
        mu_strategy: str = "monotone",
        model_options: ModelOptions | None = None,
        control_rate_weight: float = CONTROL_RATE_WEIGHT,
        control_rate_ref: dict | None = None,
        mu_init: float = 1e-2,
        ipopt_options: dict | None = None,
        derivatives: str = "kernels",
        compile: str | None = None,
        threads: int = 1,
        warm_mu_init: float = 1e-8,
        warm_max_iter: int = 40,
        half_width: float | None = None,
        arc_length_weights: dict | None = None,
        energy_per_lap_mj: float | None = None,
        losses: LossModel | None = None,
    ):
        if scheme not in SCHEMES:
            raise ProblemError(f"scheme = {scheme!r}; expected one of {', '.join(SCHEMES)}")
        if hessian not in ("exact", "limited-memory"):
            raise ProblemError(f"hessian = {hessian!r}; expected 'exact' or 'limited-memory'")
        if jacobian not in ("exact", "finite-difference"):
            raise ProblemError(f"jacobian = {jacobian!r}; expected 'exact' or 'finite-difference'")
        if derivatives not in ("kernels", "casadi"):
            raise ProblemError(f"derivatives = {derivatives!r}; expected 'kernels' or 'casadi'")
        if compile not in (None, "auto", "on", "off"):
            raise ProblemError(f"compile = {compile!r}; expected 'auto', 'on', 'off' or None")
        if not int(threads) >= 1:
            raise ProblemError(f"threads = {threads!r}; expected an integer >= 1")
        if not spacing > 0:
            raise ProblemError(f"spacing = {spacing!r} m: must be > 0")
        if half_width is not None and not (np.isfinite(half_width) and half_width > 0):
            raise ProblemError(f"half_width = {half_width!r} m: must be finite and > 0")
        for name in design_variables:
            if name not in CATALOGUE:
                raise UnknownNameError(
                    f"unknown design variable {name!r}; {close_matches_hint(name, CATALOGUE)}"
                )
        t0 = time.perf_counter()
        self.vehicle = vehicle
        self.track = track if isinstance(track, Track) else load_track(track)
        self.scheme = scheme
        self.spacing = spacing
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
        self.options = dict(
            hessian=hessian,
            jacobian=jacobian,
            tol=tol,
            max_iter=max_iter,
            max_wall_time=max_wall_time,
            print_level=print_level,
            mu_strategy=mu_strategy,
            control_rate_weight=float(control_rate_weight),
            mu_init=float(mu_init),
            ipopt_options=dict(ipopt_options or {}),
            derivatives=derivatives,
            compile=compile,
            threads=int(threads),
            warm_mu_init=float(warm_mu_init),
            warm_max_iter=int(warm_max_iter),
        )
        self._cold_iterations: list[int] = []  # successful cold solves (_warm_cap)
        self.losses = losses or LossModel()
        self.energy_limited = energy_per_lap_mj is not None
        self.energy_budget = (
            _check_budget(energy_per_lap_mj) if self.energy_limited else float("nan")
        )
        self._half_width_given = half_width
        self.arc_length_weights = self._check_arc_length_weights(arc_length_weights)
        self.control_rate_ref = dict(CONTROL_RATE_REF) | dict(control_rate_ref or {})
        self.limits = dict(
            fz_min=fz_min,
            slip_ratio_max=slip_ratio_max,
            slip_angle_max=slip_angle_max,
            brake_torque_max=brake_torque_max,
        )
        self.start_state = start_state
        standing = not self.track.closed and float((start_state or {}).get("vx", 0.5)) < 5.0
        self.s = self.track.mesh(spacing, grade_start=standing)
        half = self._half_width()
        wl, wr = self.track.width_at(self.s)
        narrow = wl + wr <= 2 * half
        if narrow.any():
            k = int(np.flatnonzero(narrow)[0])
            raise ProblemError(
                f"track {self.track.name!r} at s = {self.s[k]:.1f} m is {wl[k] + wr[k]:.2f} m "
                f"wide, narrower than the car ({2 * half:.2f} m with wheels)"
            )
        self.n_intervals = len(self.s) - 1
        eq = static_equilibrium(self.model, 30.0)
        self._ref = np.array([eq.state[i] for i in _DYN] + [0.0, 0.0])
        self._x_rolling = self._ref.copy()  # the car rolling at 30 m/s (kernel self-check)
        for name in (
            ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate")
            + tuple(f"zdot_{c}" for c in CORNERS)
            + tuple(f"omega_{c}" for c in CORNERS)
        ):
            self._ref[OCP_STATES.index(name)] = 0.0
        self._xs = np.array([_SCALE[n] for n in OCP_STATES])
        self._us = np.array([_USCALE[n] for n in self.control_names])
        self._build_node_function()
        self._solvers: dict[tuple, tuple] = {}
        self._nlps: dict[tuple, tuple | None] = {}
        self._solver_for(())  # the solve() NLP, built once
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ node function
    def _build_node_function(self) -> None:
        m = self.model
        nx, nu = len(OCP_STATES), len(self.control_names)
        xi = ca.SX.sym("xi", nx)
        ui = ca.SX.sym("ui", nu)
        ai = ca.SX.sym("ai", len(_ASCALE))  # scaled generalised accelerations (implicit form)
        p = ca.SX.sym("p", len(self.design_variables))
        kappa = ca.SX.sym("kappa")
        x = self._ref + self._xs * xi
        u = self._us * ui
        full = ca.SX.zeros(len(STATE_NAMES))
        for k, i in enumerate(_DYN):
            full[i] = x[k]
        xdot_full, residual = m.f_implicit(full, u, p, _ASCALE * ai)
        residual = residual / _RSCALE
        sig = m.signals(full, u, p)
        n, chi = x[nx - 2], x[nx - 1]
        vx, vy, wz = full[0], full[1], full[5]
        sdot = (vx * ca.cos(chi) - vy * ca.sin(chi)) / (1 - n * kappa)
        xdot = ca.vertcat(
            *[xdot_full[i] for i in _DYN], vx * ca.sin(chi) + vy * ca.cos(chi), wz - kappa * sdot
        )
        dxds = xdot / sdot / self._xs  # scaled derivative w.r.t. s
        dtds = 1.0 / sdot

        def s_(name):
            return sig[SIGNAL_NAMES.index(name)]

        lim = self.limits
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
        self._g_bounds = (lo, hi)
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
        self._g_bounds = (
            self._g_bounds[0] + [0.0] * len(_ASCALE),
            self._g_bounds[1] + [0.0] * len(_ASCALE),
        )
        self.node_signals = ca.Function("node_signals", [xi, ui, p], [ca.vertcat(x, u, sig)])
        # accelerations of a state (for guesses): a from the explicit model
        self._accel = ca.Function(
            "accel", [xi, ui, p], [self._accelerations(m, full, u, p) / _ASCALE]
        )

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

    # ------------------------------------------------------------------ NLP
    def _solver_for(
        self,
        free: tuple,
        warm: bool | float = False,
        mu_strategy: str | None = None,
        cap: int | None = None,
    ):
        """The IPOPT solver (and NLP layout) for ``free``; ``warm`` is False for a cold start,
        else True (barrier restarted at ``warm_mu_init``) or the barrier to restart at; ``cap``
        the iteration limit of a warm start (default ``warm_max_iter``)."""
        mu_strategy = mu_strategy or self.options["mu_strategy"]
        if warm is True:
            warm = self.options["warm_mu_init"]
        cap = int(cap or self.options["warm_max_iter"]) if warm else None
        key = (free, self.options["hessian"], self.options["jacobian"], warm, mu_strategy, cap)
        if key in self._solvers:
            return self._solvers[key]
        if free not in self._nlps:  # one NLP graph per set of freed variables
            self._nlps[free] = self._structured(free)
        structured = self._nlps[free]
        opts = {
            "ipopt.print_level": self.options["print_level"],
            "print_time": False,
            "ipopt.tol": self.options["tol"],
            "ipopt.max_iter": self.options["max_iter"],
            "ipopt.max_wall_time": self.options["max_wall_time"],
            "ipopt.linear_solver": "mumps",
            "ipopt.mu_strategy": mu_strategy,
            "ipopt.mu_init": self.options["mu_init"],
            "ipopt.sb": "yes",
            # cold start: equality multipliers at 0 instead of IPOPT's least-squares estimate,
            # bound multipliers mu/slack (class docstring: a third fewer iterations)
            "ipopt.constr_mult_init_max": 0.0,
            "ipopt.bound_mult_init_method": "mu-based",
        }
        opts.update({f"ipopt.{k}": v for k, v in self.options["ipopt_options"].items()})
        if structured is not None:
            nlp, layout = structured
            opts.update(
                grad_f=layout["grad_f"],
                jac_g=layout["jac_g"],
                hess_lag=layout["hess_lag"],
                calc_lam_p=False,  # the design gradient comes from the kernels (_run)
                calc_lam_x=False,  # IPOPT's own bound multipliers
                calc_multipliers=False,
            )
        else:
            nlp, layout = self._nlp_casadi_ad(free)
        if warm:
            # primal-dual warm start from a solution on the same mesh: start IPOPT near the
            # solution (small barrier, multipliers kept, bounds pushed only slightly)
            opts.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.warm_start_bound_push": 1e-6,
                    "ipopt.warm_start_slack_bound_push": 1e-6,
                    "ipopt.warm_start_mult_bound_push": 1e-6,
                    "ipopt.mu_init": float(warm),
                    "ipopt.max_iter": min(cap, self.options["max_iter"]),
                }
            )
        if self.options["hessian"] == "limited-memory":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        if self.options["jacobian"] == "finite-difference":
            # the paper's method: IPOPT's finite-difference constraint Jacobian (on CasADi's
            # sparsity pattern); combine with hessian="limited-memory" as in section IV-C
            opts["ipopt.jacobian_approximation"] = "finite-difference-values"
        # the watch (fullmodel.watch) stops a run past the call's deadline, past the cold cap
        # or with a stalled objective; the solver keeps it alive
        watch = AttemptWatch(nlp["x"].numel(), nlp["g"].numel(), nlp["p"].numel())
        opts["iteration_callback"] = watch
        solver = ca.nlpsol("laptime", "ipopt", nlp, opts)
        solver.watch = watch
        self._solvers[key] = (solver, layout)
        return self._solvers[key]

    def _decision_symbols(self, free):
        """The NLP's decision variables w = (X, U, A[, XM, UM, AM], P_free), the parameters
        P_par and the design vector P the node functions see (free entries from w)."""
        nx, nu, N = len(OCP_STATES), len(self.control_names), self.n_intervals
        hs = self.scheme == "hermite-simpson"
        n_nodes = N if self.track.closed else N + 1  # closed: node N is node 0
        na = len(_ASCALE)
        sym = dict(
            X=ca.MX.sym("X", nx, n_nodes),
            U=ca.MX.sym("U", nu, n_nodes),
            A=ca.MX.sym("A", na, n_nodes),
            XM=ca.MX.sym("XM", nx, N) if hs else None,
            UM=ca.MX.sym("UM", nu, N) if hs else None,
            AM=ca.MX.sym("AM", na, N) if hs else None,
            # energy-limited laps: the energy drawn since the start, at every node and at the
            # end of the lap (not periodic: node N is its own)
            E=ca.MX.sym("E", 1, N + 1) if self.energy_limited else None,
        )
        n_p = len(self.design_variables)
        free_idx = [self.design_variables.index(f) for f in free]
        P_par = ca.MX.sym("P", n_p)
        P_free = ca.MX.sym("Pfree", len(free))
        P = (
            ca.vertcat(
                *[P_free[free_idx.index(i)] if i in free_idx else P_par[i] for i in range(n_p)]
            )
            if n_p
            else ca.MX(0, 1)
        )
        names = ("X", "U", "A", "XM", "UM", "AM") if hs else ("X", "U", "A")
        if self.energy_limited:
            names += ("E",)
        w = ca.vertcat(*[ca.vec(sym[n]) for n in names], P_free)
        layout = dict(
            nx=nx, nu=nu, na=na, N=N, n_nodes=n_nodes, hs=hs, n_free=len(free),
            energy=self.energy_limited,
        )
        return sym, w, P_par, P, layout

    def _outer(self, sym, Y, layout):
        """Lap time, smoothing and constraints (with bounds) from the decision variables and
        the node outputs ``Y`` (rows dxds, dtds, g; columns the nodes, then the midpoints).
        Everything here is linear in (w, Y) except the smoothing term."""
        nx, N, n_nodes, hs = layout["nx"], layout["N"], layout["n_nodes"], layout["hs"]
        closed = self.track.closed
        h = np.diff(self.s)
        X = sym["X"]
        ne = 1 if layout["energy"] else 0  # the energy rate's row
        F, DT, G = Y[:nx, :n_nodes], Y[nx, :n_nodes], Y[nx + 1 + ne :, :n_nodes]
        idx_next = list(range(1, N)) + ([0] if closed else [N])
        X_k, X_k1 = X[:, :N], X[:, idx_next]
        F_k, F_k1 = F[:, :N], F[:, idx_next]
        DT_k, DT_k1 = DT[:, :N], DT[:, idx_next]
        H = ca.DM(h).T
        defects = []
        FM = DTM = GM = None
        if hs:
            FM, DTM, GM = Y[:nx, n_nodes:], Y[nx, n_nodes:], Y[nx + 1 + ne :, n_nodes:]
            XM = sym["XM"]
            defects.append(XM - 0.5 * (X_k + X_k1) - (F_k - F_k1) * ca.repmat(H, nx, 1) / 8)
            defects.append(X_k1 - X_k - (F_k + 4 * FM + F_k1) * ca.repmat(H, nx, 1) / 6)
            lap_time = ca.sum2((DT_k + 4 * DTM + DT_k1) * H / 6)
        else:
            defects.append(X_k1 - X_k - (F_k + F_k1) * ca.repmat(H, nx, 1) / 2)
            lap_time = ca.sum2((DT_k + DT_k1) * H / 2)
        if ne:  # the energy state: the lap time's quadrature of the energy rate
            E = sym["E"]
            R = Y[nx + 1, :n_nodes]
            R_k, R_k1 = R[:, :N], R[:, idx_next]
            if hs:
                gain = (R_k + 4 * Y[nx + 1, n_nodes:] + R_k1) * H / 6
            else:
                gain = (R_k + R_k1) * H / 2
            defects.append(E[:, 1:] - E[:, :N] - gain)
        smoothing = self._control_rate_penalty(
            sym["U"], sym["UM"], DT, DTM if hs else None, h, idx_next, N
        ) + self._arc_length_penalty(sym["U"], sym["UM"], h, N)
        g_parts = [ca.vec(d) for d in defects] + [ca.vec(G)]
        lbg = [np.zeros(int(d.numel())) for d in defects]
        ubg = [np.zeros(int(d.numel())) for d in defects]
        glo, ghi = self._g_bounds
        lbg.append(np.tile(np.array(glo, dtype=float), n_nodes))
        ubg.append(np.tile(np.array(ghi, dtype=float), n_nodes))
        if hs:
            g_parts.append(ca.vec(GM))
            lbg.append(np.tile(np.array(glo, dtype=float), N))
            ubg.append(np.tile(np.array(ghi, dtype=float), N))
        return lap_time, smoothing, ca.vertcat(*g_parts), np.concatenate(lbg), np.concatenate(ubg)

    def _curvatures(self, layout):
        kap = self.track.curvature_at(self.s)[: layout["n_nodes"]]
        if layout["hs"]:
            kap = np.concatenate([kap, self.track.curvature_at(0.5 * (self.s[:-1] + self.s[1:]))])
        return kap

    def _local_inputs(self, sym, P, layout):
        """The node functions' inputs at every point: nz x n_points (x, u, a, p stacked)."""
        cols = [ca.vertcat(sym["X"], sym["U"], sym["A"])]
        if layout["hs"]:
            cols.append(ca.vertcat(sym["XM"], sym["UM"], sym["AM"]))
        Z = ca.horzcat(*cols)
        if P.numel():
            Z = ca.vertcat(Z, ca.repmat(P, 1, Z.shape[1]))
        return Z

    def _nlp_casadi_ad(self, free):
        """The NLP with CasADi's own derivatives of the mapped node function (the earlier
        path, ``derivatives="casadi"``)."""
        sym, w, P_par, P, layout = self._decision_symbols(free)
        nx, nu, na = layout["nx"], layout["nu"], layout["na"]
        Z = self._local_inputs(sym, P, layout)
        kap = self._curvatures(layout)
        n_pts = Z.shape[1]
        cuts = [0, nx, nx + nu, nx + nu + na]
        F, DT, G = self.node.map(n_pts, "serial")(
            Z[cuts[0] : cuts[1], :],
            Z[cuts[1] : cuts[2], :],
            Z[cuts[2] : cuts[3], :],
            P,
            kap.reshape(1, -1),
        )
        Y = ca.vertcat(F, DT, G)
        lap_time, smoothing, g, lbg, ubg = self._outer(sym, Y, layout)
        nlp = {"x": w, "p": P_par, "f": lap_time + smoothing, "g": g}
        layout.update(
            lbg=lbg,
            ubg=ubg,
            lap_of=ca.Function("lap_time", [w, P_par], [lap_time, smoothing]),
            symbols=dict(w=w, p=P_par, f=nlp["f"], g=g, lap=lap_time),
        )
        return nlp, layout

    def _structured(self, free):
        """The NLP with derivatives assembled from the node kernels (:mod:`fullmodel.kernels`).

        With v = (w, P_par), Y the node outputs at all points (Y = K(Z), Z = S v gathered by a
        constant selection S) and the outer functions f(w, Y), g(w, Y) of :meth:`_outer`
        (g linear in both), the chain rule gives

            J_Y = blockdiag(dy_j/dz_j) S,      dg/dv = g_w + g_Y J_Y,
            grad f = f_w + J_Y^T f_Y,
            H = sigma T^T d2f/dq2 T + S^T blockdiag(d2(mu_j . y_j)/dz_j^2) S,
            mu = sigma f_Y + g_Y^T lambda,  T = dq/dv, q = (w, Y),

        which is exact (the tests compare it with CasADi's automatic derivatives). None when
        ``derivatives="casadi"`` or a quasi-Newton/finite-difference option asks for the
        earlier path."""
        if (
            self.options["derivatives"] != "kernels"
            or self.options["hessian"] != "exact"
            or self.options["jacobian"] != "exact"
        ):
            return None
        K = self._node_kernels()
        sym, w, P_par, P, layout = self._decision_symbols(free)
        nw, n_p = int(w.numel()), len(self.design_variables)
        nv = nw + n_p
        Z = self._local_inputs(sym, P, layout)
        n_pts = int(Z.shape[1])
        kap = ca.DM(self._curvatures(layout)).T
        threads = max(1, int(self.options["threads"]))
        mode = ("thread", threads) if threads > 1 else ("serial",)
        kval = K.functions["value"].map(n_pts, *mode)
        kjac = K.functions["jac"].map(n_pts, *mode)
        khess = K.functions["hess"].map(n_pts, *mode)
        ny = K.ny
        Ysym = ca.MX.sym("Y", ny, n_pts)
        lap_s, smooth_s, g_s, lbg, ubg = self._outer(sym, Ysym, layout)
        f_s = lap_s + smooth_s
        vecY = ca.vec(Ysym)
        # constant parts of the linear constraints
        lin = ca.Function("lin", [w, vecY], [ca.jacobian(g_s, w), ca.jacobian(g_s, vecY)])
        g_w, g_Y = (ca.DM(m) for m in lin(np.zeros(nw), np.zeros(ny * n_pts)))
        g_w = ca.horzcat(g_w, ca.DM(g_w.shape[0], n_p))
        lap_Y = ca.DM(ca.Function("lapY", [vecY], [ca.jacobian(lap_s, vecY)])(0.0)).T
        # selection S: local variable r of point j -> index in v = (w, P_par)
        nx, nu, na = layout["nx"], layout["nu"], layout["na"]
        n_nodes, N = layout["n_nodes"], layout["N"]
        offs, o = {}, 0
        for name, rows, cols in (("X", nx, n_nodes), ("U", nu, n_nodes), ("A", na, n_nodes)) + (
            (("XM", nx, N), ("UM", nu, N), ("AM", na, N)) if layout["hs"] else ()
        ):
            offs[name] = o
            o += rows * cols
        sel_rows, sel_cols = [], []
        for j in range(n_pts):
            mid = j >= n_nodes
            k = j - n_nodes if mid else j
            base = j * K.nz
            r = 0
            for name, size in (
                (("XM", nx), ("UM", nu), ("AM", na)) if mid else (("X", nx), ("U", nu), ("A", na))
            ):
                sel_rows.extend(range(base + r, base + r + size))
                sel_cols.extend(range(offs[name] + k * size, offs[name] + (k + 1) * size))
                r += size
            for i, name in enumerate(self.design_variables):
                sel_rows.append(base + r + i)
                sel_cols.append(nw - len(free) + free.index(name) if name in free else nw + i)
        S = ca.DM(ca.Sparsity.triplet(n_pts * K.nz, nv, sel_rows, sel_cols), 1.0)
        jac_block = ca.diagcat(*([ca.DM(K.jac_sparsity, 1.0)] * n_pts)).sparsity()
        hess_block = ca.diagcat(*([ca.DM(K.hess_sparsity, 1.0)] * n_pts)).sparsity()
        # the functions IPOPT calls
        Y, Jnz = kjac(Z, kap)
        J_Y = ca.mtimes(ca.MX(jac_block, ca.vec(Jnz)), S)
        J = g_w + ca.mtimes(g_Y, J_Y)
        outer = ca.Function(
            "outer",
            [w, vecY],
            [f_s, g_s, lap_s, smooth_s, ca.gradient(f_s, w), ca.gradient(f_s, vecY)],
        )
        f_v, g_v, lap_v, smooth_v, f_w, f_Y = outer(w, ca.vec(Y))
        Yv = kval(Z, kap)
        f_val, g_val, lap_val, smooth_val = outer(w, ca.vec(Yv))[:4]
        grad_v = ca.vertcat(f_w, ca.MX(n_p, 1)) + ca.mtimes(J_Y.T, f_Y)
        sigma = ca.MX.sym("lam_f")
        lam = ca.MX.sym("lam_g", g_s.numel())
        q = ca.vertcat(w, vecY)
        hess_f = ca.Function("hess_f", [w, vecY], [ca.hessian(f_s, q)[0]])(w, ca.vec(Y))
        T = ca.vertcat(ca.horzcat(ca.DM.eye(nw), ca.DM(nw, n_p)), J_Y)
        mu = sigma * f_Y + ca.mtimes(g_Y.T, lam)
        Hnz = khess(Z, kap, ca.reshape(mu, ny, n_pts))
        H_nodes = ca.mtimes(S.T, ca.mtimes(ca.MX(hess_block, ca.vec(Hnz)), S))
        H = sigma * ca.mtimes(T.T, ca.mtimes(hess_f, T)) + H_nodes
        Hww = H[:nw, :nw]
        layout.update(
            lbg=lbg,
            ubg=ubg,
            lap_of=ca.Function("lap_time", [w, P_par], [lap_val, smooth_val]),
            grad_f=ca.Function(
                "nlp_grad_f", [w, P_par], [f_v, grad_v[:nw]], ["x", "p"], ["f", "grad_f_x"]
            ),
            jac_g=ca.Function(
                "nlp_jac_g", [w, P_par], [g_v, J[:, :nw]], ["x", "p"], ["g", "jac_g_x"]
            ),
            hess_lag=ca.Function(
                "nlp_hess_l",
                [w, P_par, sigma, lam],
                [ca.triu(Hww)],
                ["x", "p", "lam_f", "lam_g"],
                ["hess_gamma_x_x"],
            ),
            # at a solution: d(objective)/dp = mu^T dY/dp, and what the lap's own gradient
            # needs (_lap_gradient)
            objective_p=ca.Function(
                "objective_p",
                [w, P_par, lam],
                [ca.substitute(ca.mtimes(J_Y[:, nw:].T, mu), sigma, 1.0)],
            ),
            sensitivity=ca.Function(
                "lap_sensitivity",
                [w, P_par, lam],
                [ca.substitute(H, sigma, 1.0), J, g_v, ca.mtimes(J_Y.T, lap_Y)],
            ),
        )
        nlp = {"x": w, "p": P_par, "f": f_val, "g": g_val}
        return nlp, layout

    def _node_kernels(self):
        if getattr(self, "_kernels", None) is None:
            from fullmodel.kernels import NodeKernels

            # the self-check point: the static equilibrium at 30 m/s, the vehicle's design
            x = self._x_rolling
            z = np.concatenate(
                [
                    (x - self._ref) / self._xs,
                    np.zeros(len(self.control_names) + len(_ASCALE)),
                    self.model.params({}),
                ]
            )
            self._kernels = NodeKernels(self.node, point=(z, 1e-3))
            self._kernels.use_compiled(self.options["compile"])
        return self._kernels

    def _lap_gradient(self, solver, layout, w, lam_g, lam_x, p, lbx, ubx, upper=None):
        """d(lap time)/dp at a solution of the smoothed problem (objective = lap + smoothing).

        The multipliers give d(objective)/dp (envelope theorem); the lap alone also moves with
        the solution, dw/dp, which follows from differentiating the optimality conditions as
        IPOPT states them at its final iterate (the interior-point form, so a degenerate active
        set does no harm): an inequality g_i or bound w_i with multiplier lam_i at distance d_i
        from its bound keeps lam_i d_i = mu, so d lam_i = sigma_i d(g_i), sigma_i = |lam_i| / d_i
        (huge when active, ~0 when not). With H the Hessian of the Lagrangian, J_E, J_I the
        equality and inequality Jacobians and Sigma_x, sigma the bound and inequality terms:

            K = [[H + J_I^T sigma J_I + Sigma_x, J_E^T], [J_E, 0]],
            K [dw; dlam_E] = -[d2L/dw dp + J_I^T sigma dg_I/dp; dg_E/dp],

        and one adjoint solve K z = [d lap/dw; 0] gives
        d lap/dp = d lap/dp|_w - z^T [d2L/dw dp + J_I^T sigma dg_I/dp; dg_E/dp]
        (fixed variables, lbx = ubx, are left out). The sparse LU is of the size of one IPOPT
        iteration's KKT matrix.

        With ``upper`` (the index of a variable in w whose upper bound b is active: the energy
        state at the end of an energy-limited lap) it returns (gradient, d lap / d b): the
        variable is held at its bound (w_upper = b, left out of the system like a fixed one)
        and b is one more parameter, whose cross term is the system's own column of that
        variable. (Differentiating the variable's complementarity instead, d z = sigma (dw - db)
        with sigma ~ 1e8 at an active bound, loses digits to cancellation: 5% on Norisring.)"""
        import scipy.sparse as sparse
        from scipy.sparse.linalg import splu

        def scipy_of(matrix):
            rows, cols = matrix.sparsity().get_triplet()
            return sparse.csc_matrix(
                (np.asarray(matrix.nonzeros()), (rows, cols)), shape=matrix.shape
            )

        nw = len(w)
        if "symbols" not in layout:  # structured derivatives: one call gives every block
            H_v, J_v, g_val, lap_v = layout["sensitivity"](w, p, lam_g)
            H_v, J_v = scipy_of(H_v), scipy_of(J_v).tocsr()
            H = H_v[:nw][:, :nw]
            J = J_v[:, :nw]
            hwp = H_v[:nw][:, nw:].toarray()
            gp = J_v[:, nw:].toarray()
            lap_v = np.asarray(lap_v).ravel()
            lap_w, lap_p = lap_v[:nw], lap_v[nw:]
        else:
            sym = layout["symbols"]
            if "sensitivity" not in layout:
                lam = ca.MX.sym("lam_g", sym["g"].numel())
                grad_l = ca.gradient(sym["f"] + ca.dot(lam, sym["g"]), sym["w"])
                layout["sensitivity"] = ca.Function(
                    "lap_sensitivity",
                    [sym["w"], sym["p"], lam],
                    [
                        ca.jacobian(grad_l, sym["p"]),
                        ca.jacobian(sym["g"], sym["p"]),
                        ca.gradient(sym["lap"], sym["w"]),
                        ca.jacobian(sym["lap"], sym["p"]),
                    ],
                )
            H = scipy_of(ca.triu2symm(solver.get_function("nlp_hess_l")(w, p, 1.0, lam_g)))
            g_val, jac = solver.get_function("nlp_jac_g")(w, p)
            J = scipy_of(jac).tocsr()
            hwp, gp, lap_w, lap_p = (np.asarray(v) for v in layout["sensitivity"](w, p, lam_g))
        g_val = np.asarray(g_val).ravel()
        lbg, ubg = layout["lbg"], layout["ubg"]
        equal = lbg == ubg
        # distances to the bounds, floored at 1e-10 (the NLP is scaled to O(1); IPOPT's relaxed
        # bounds can leave a converged iterate on or just past a bound): a floored term is
        # active either way, and the floor keeps the products finite
        gap = np.where(lam_g > 0, ubg - g_val, g_val - lbg)
        sigma = np.where(equal, 0.0, np.abs(lam_g) / np.maximum(gap, 1e-10))
        gap_x = np.where(lam_x > 0, ubx - w, w - lbx)
        sigma_x = np.abs(lam_x) / np.maximum(gap_x, 1e-10)
        keep = np.flatnonzero((lbx < ubx) & (np.arange(nw) != (-1 if upper is None else upper)))
        ineq = np.flatnonzero(~equal)
        J_E, J_I = J[np.flatnonzero(equal)][:, keep], J[ineq][:, keep]
        top = (
            H[keep][:, keep] + J_I.T @ sparse.diags(sigma[ineq]) @ J_I + sparse.diags(sigma_x[keep])
        )
        K = sparse.bmat([[top, J_E.T], [J_E, None]], format="csc")
        rhs = np.concatenate([lap_w.ravel()[keep], np.zeros(J_E.shape[0])])
        lu = splu(K)
        z = lu.solve(rhs)
        cross_w = hwp[keep] + J_I.T @ (sigma[ineq][:, None] * gp[ineq])
        cross = np.vstack([cross_w, gp[equal]])
        grad = lap_p.ravel() - z @ cross
        if upper is None:
            return grad
        J_up = J[:, [upper]].toarray().ravel()
        col = H[keep][:, [upper]].toarray().ravel() + J_I.T @ (sigma[ineq] * J_up[ineq])
        cross_b = np.concatenate([col, J_up[equal]])
        return grad, float(lap_w.ravel()[upper] - z @ cross_b)

    def _control_rate_penalty(self, U, UM, DT, DTM, h, idx_next, N):
        """The smoothing term: weight * integral of (du/dt / reference rate)^2 dt summed over
        the controls, on the controls in the order the car meets them (node, midpoint, node,
        ...) with the time of each piece; 0 when the weight is 0."""
        weight = self.options["control_rate_weight"]
        if weight == 0:
            return ca.MX(0.0)
        nu = U.shape[0]
        if UM is None:
            seq, dts, ds = U[:, :N], DT[:, :N], h
        else:  # interleave node and midpoint columns
            seq = ca.reshape(ca.vertcat(U[:, :N], UM), nu, 2 * N)
            dts = ca.reshape(ca.vertcat(DT[:, :N], DTM), 1, 2 * N)
            ds = np.repeat(h / 2, 2)
        closed = self.track.closed
        seq = ca.horzcat(seq, U[:, 0] if closed else U[:, N])
        dts = ca.horzcat(dts, DT[:, 0] if closed else DT[:, N])
        n_pieces = seq.shape[1] - 1
        tau = 0.5 * (dts[:, :n_pieces] + dts[:, 1:]) * ca.DM(ds).T  # time of each piece [s]
        ref = np.array([self.control_rate_ref[n] for n in self.control_names])
        step = (seq[:, 1:] - seq[:, :n_pieces]) * ca.repmat(ca.DM(self._us / ref), 1, n_pieces)
        # (step / tau)^2 * tau: the squared rate in units of the reference rate, times the time
        return weight * ca.sum2(ca.sum1(step * step) / tau)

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

    def _arc_length_penalty(self, U, UM, h, N):
        """fastest-lap's control regularisation: sum over the controls of w * integral of
        (du/ds)^2 ds, on the controls in the order the car meets them, in the peer's units:
        ``steer`` as the road-wheel angle [rad] (the input over the steering ratio), ``pedal``
        (engine car) throttle - brake / full brake demand in [-1, 1] (its signed throttle),
        any other control in its own unit; 0 when no weight is given."""
        if not self.arc_length_weights:
            return ca.MX(0.0)
        nu = U.shape[0]
        if UM is None:
            seq, ds = U[:, :N], h
        else:
            seq = ca.reshape(ca.vertcat(U[:, :N], UM), nu, 2 * N)
            ds = np.repeat(h / 2, 2)
        seq = ca.horzcat(seq, U[:, 0] if self.track.closed else U[:, N])
        seq = seq * ca.repmat(ca.DM(self._us), 1, seq.shape[1])  # physical units
        names = list(self.control_names)
        total = ca.MX(0.0)
        for name, weight in self.arc_length_weights.items():
            if name == "pedal" and "pedal" not in names:
                full = self.model.full_brake_demand()
                row = seq[names.index("throttle"), :] - seq[names.index("brake"), :] / full
            elif name == "steer":
                row = seq[names.index("steer"), :] / self.model.steering_ratio
            else:
                row = seq[names.index(name), :]
            step = row[:, 1:] - row[:, :-1]
            total += weight * ca.sum2(step * step / ca.DM(ds).T)
        return total

    # ------------------------------------------------------------------ guesses and bounds
    def _bounds(self, layout, free, free_bounds, budget=None):
        nx, n_nodes, N = layout["nx"], layout["n_nodes"], layout["N"]
        s = self.s[:n_nodes]
        wl, wr = self.track.width_at(s)
        half = self._half_width()
        xlo = np.full((nx, n_nodes), -np.inf)
        xhi = np.full((nx, n_nodes), np.inf)
        i_n, i_vx = OCP_STATES.index("n"), OCP_STATES.index("vx")
        xlo[i_n] = (-(wr - half)) / self._xs[i_n]
        xhi[i_n] = (wl - half) / self._xs[i_n]
        xlo[i_vx] = (0.5 - self._ref[i_vx]) / self._xs[i_vx]
        i_chi = OCP_STATES.index("chi")
        xlo[i_chi], xhi[i_chi] = -1.0 / self._xs[i_chi], 1.0 / self._xs[i_chi]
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
        ulo = np.tile(np.array(u_lo)[:, None] / self._us[:, None], (1, n_nodes))
        uhi = np.tile(np.array(u_hi)[:, None] / self._us[:, None], (1, n_nodes))
        if not self.track.closed:
            x0 = self._start_vector()
            xlo[:, 0] = xhi[:, 0] = (x0 - self._ref) / self._xs
        na = layout["na"]
        parts_lo = [xlo.ravel(order="F"), ulo.ravel(order="F"), np.full(na * n_nodes, -np.inf)]
        parts_hi = [xhi.ravel(order="F"), uhi.ravel(order="F"), np.full(na * n_nodes, np.inf)]
        if layout["hs"]:
            mid = 0.5 * (self.s[:-1] + self.s[1:])
            wlm, wrm = self.track.width_at(mid)
            xlom = np.full((nx, N), -np.inf)
            xhim = np.full((nx, N), np.inf)
            xlom[i_n] = (-(wrm - half)) / self._xs[i_n]
            xhim[i_n] = (wlm - half) / self._xs[i_n]
            xlom[i_vx] = (0.5 - self._ref[i_vx]) / self._xs[i_vx]
            xlom[i_chi], xhim[i_chi] = xlo[i_chi, 0], xhi[i_chi, 0]
            parts_lo += [
                xlom.ravel(order="F"),
                ulo[:, :1].repeat(N, axis=1).ravel(order="F"),
                np.full(na * N, -np.inf),
            ]
            parts_hi += [
                xhim.ravel(order="F"),
                uhi[:, :1].repeat(N, axis=1).ravel(order="F"),
                np.full(na * N, np.inf),
            ]
        if layout["energy"]:  # none drawn at the start, at most the budget at the end
            elo, ehi = np.full(N + 1, -np.inf), np.full(N + 1, np.inf)
            elo[0] = ehi[0] = 0.0
            ehi[N] = 1e6 * (self.energy_budget if budget is None else budget) / ENERGY_UNIT_J
            parts_lo.append(elo)
            parts_hi.append(ehi)
        plo = [free_bounds[f][0] for f in free]
        phi = [free_bounds[f][1] for f in free]
        return np.concatenate(parts_lo + [plo]), np.concatenate(parts_hi + [phi])

    def _half_width(self) -> float:
        """Half the car's width [m]: ``half_width`` when given, else half the wider track plus
        half a tire (0.15 m)."""
        if self._half_width_given is not None:
            return float(self._half_width_given)
        g = self.vehicle.geometry
        return 0.5 * max(g.track_front, g.track_rear) + 0.15

    def _start_vector(self) -> np.ndarray:
        """The given start state; unspecified entries from the static equilibrium at the start
        speed (free-rolling wheels), default a standing start at 0.5 m/s."""
        start = dict(self.start_state or {})
        speed = max(float(start.get("vx", 0.5)), 0.5)
        eq = static_equilibrium(self.model, speed)
        x = np.array([eq.state[i] for i in _DYN] + [0.0, 0.0])
        for name, value in start.items():
            if name not in OCP_STATES:
                raise UnknownNameError(
                    f"start_state: unknown state {name!r}; {close_matches_hint(name, OCP_STATES)}"
                )
            x[OCP_STATES.index(name)] = value
        x[OCP_STATES.index("vx")] = max(x[OCP_STATES.index("vx")], 0.5)
        return x

    def _qss_guess(self, layout, p):
        n_nodes = layout["n_nodes"]
        v0 = None if self.track.closed else self._start_vector()[OCP_STATES.index("vx")]
        if getattr(self, "_envelope", None) is None:
            # the initial guess only: the preset's envelope serves every design of the problem
            self._envelope = envelope(self.vehicle)
        qss = qss_lap(self.vehicle, self.track, s=self.s, start_speed=v0, env=self._envelope)
        speed = np.maximum(qss.speed, 1.0)
        ax = qss.ax
        design = dict(zip(self.design_variables, p, strict=True))
        eq = static_equilibrium(self.model, float(np.mean(speed)), design=design)
        base = np.array([eq.state[i] for i in _DYN] + [0.0, 0.0])
        kap = self.track.curvature_at(self.s)
        mass = self.model.mass_summary(design)["total"]
        radius = float(np.mean(eq.wheel_height))

        def state_at(v, k):
            x = base.copy()
            x[OCP_STATES.index("vx")] = v
            x[OCP_STATES.index("yaw_rate")] = v * k
            for c in CORNERS:
                x[OCP_STATES.index(f"omega_{c}")] = v / radius
            return (x - self._ref) / self._xs

        ideal = self.model.options.brakes == "ideal"

        def control_at(k, a, v):
            steer = self.model.steering_ratio * self.vehicle.geometry.wheelbase * k
            lo, hi = self.model.steer_range
            torque = mass * a * radius  # all four wheels
            drive, brake = (torque, 0.0) if (torque >= 0 or ideal) else (0.0, -torque)
            steer = np.clip(steer, 0.9 * lo, 0.9 * hi)
            if self.engine:  # the share of the engine's envelope at this speed
                pt = self.vehicle.powertrain
                limit = min(pt.max_torque, 1000.0 * design.get("engine_power_kw", pt.power_kw)
                            * radius / max(v, 0.5))
                throttle = min(drive / limit, 1.0)
                if "pedal" in self.control_names:
                    full = self.model.full_brake_demand()
                    return np.array([steer, throttle - min(brake / full, 1.0)]) / self._us
                return np.array([steer, throttle, brake]) / self._us
            return np.array([steer] + [drive / 4] * 4 + [brake]) / self._us

        X = np.column_stack([state_at(speed[k], kap[k]) for k in range(n_nodes)])
        U = np.column_stack([control_at(kap[k], ax[k], speed[k]) for k in range(n_nodes)])
        A = self._guess_accelerations(X, qss.time)
        return self._pack(layout, X, U, p, A=A), qss

    def _pack(self, layout, X, U, p, XM=None, UM=None, A=None):
        """Decision vector from node (and midpoint) states and controls; the accelerations
        ``A`` at the nodes (midpoints: the mean of their nodes) when given, else those of the
        explicit model at each point."""
        N = layout["N"]
        nxt = list(range(1, N)) + ([0] if self.track.closed else [N])
        if A is None:
            A = np.asarray(self._accel.map(X.shape[1])(X, U, p))
            AM = None
        else:
            AM = 0.5 * (A[:, :N] + A[:, nxt])
        parts = [X.ravel(order="F"), U.ravel(order="F"), A.ravel(order="F")]
        if layout["hs"]:
            if XM is None:
                XM, UM = 0.5 * (X[:, :N] + X[:, nxt]), 0.5 * (U[:, :N] + U[:, nxt])
            if AM is None:
                AM = np.asarray(self._accel.map(N)(XM, UM, p))
            parts += [XM.ravel(order="F"), UM.ravel(order="F"), AM.ravel(order="F")]
        if layout["energy"]:
            parts.append(self._energy_guess(X, U, p, layout))
        return np.concatenate(parts)

    def _energy_rate(self, X, U, p, s) -> np.ndarray:
        """dE/ds [J/m] of the energy source at scaled states ``X`` and controls ``U`` (columns
        at arc lengths ``s``): its power over the speed along the centre line."""
        net = np.asarray(self.node_energy.map(X.shape[1])(X, U, p))[0]
        return net / np.maximum(self._sdot(X, s), 0.5)

    def _sdot(self, X, s) -> np.ndarray:
        """ds/dt [m/s] of scaled states ``X`` at arc lengths ``s`` (the node function's own
        expression, in numpy)."""
        x = self._ref[:, None] + self._xs[:, None] * X
        i = {k: OCP_STATES.index(k) for k in ("vx", "vy", "n", "chi")}
        return (x[i["vx"]] * np.cos(x[i["chi"]]) - x[i["vy"]] * np.sin(x[i["chi"]])) / (
            1.0 - x[i["n"]] * self.track.curvature_at(s)
        )

    def _energy_guess(self, X, U, p, layout) -> np.ndarray:
        """The energy state of a guess: its energy rate integrated along the mesh (trapezoidal
        rule on the nodes), scaled down to the budget when the guess draws more."""
        N, n_nodes = layout["N"], layout["n_nodes"]
        rate = self._energy_rate(X, U, p, self.s[:n_nodes]) / ENERGY_UNIT_J
        if self.track.closed:
            rate = np.append(rate, rate[0])
        E = np.concatenate([[0.0], np.cumsum(0.5 * (rate[:-1] + rate[1:]) * np.diff(self.s))])
        budget = getattr(self, "_active_budget", None) or self.energy_budget
        cap = 1e6 * budget / ENERGY_UNIT_J
        if E[N] > cap:
            E *= cap / E[N]
        return E

    def _guess_accelerations(self, X, times) -> np.ndarray:
        """Scaled generalised accelerations that agree with the guess's own motion: the time
        derivative of its velocities by central differences (periodic on closed tracks), the
        frame's centripetal term in Y'', and no heave, roll or pitch acceleration. The explicit
        model at a guess state would instead turn the guess's force imbalance (static ride
        height in a corner at the limit) into accelerations that the defects then carry across
        the mesh (initial infeasibility 115 scaled units on Monza, 13 with these)."""
        x = self._ref[:, None] + self._xs[:, None] * X
        n = X.shape[1]
        if self.track.closed:
            prev, nxt = np.roll(np.arange(n), 1), np.roll(np.arange(n), -1)
            lap = times[-1] + (times[-1] - times[-2])
            dt = np.mod(times[nxt] - times[prev], lap)
        else:
            prev = np.maximum(np.arange(n) - 1, 0)
            nxt = np.minimum(np.arange(n) + 1, n - 1)
            dt = times[nxt] - times[prev]
        rate = (x[:, nxt] - x[:, prev]) / np.maximum(dt, 1e-6)
        i = {name: OCP_STATES.index(name) for name in ("vx", "vy", "yaw_rate")}
        A = np.zeros((len(_ASCALE), n))
        A[0] = rate[i["vx"]] - x[i["yaw_rate"]] * x[i["vy"]]
        A[1] = rate[i["vy"]] + x[i["yaw_rate"]] * x[i["vx"]]
        A[5] = rate[i["yaw_rate"]]
        for k, c in enumerate(CORNERS):
            A[10 + k] = rate[OCP_STATES.index(f"omega_{c}")]
        return A / _ASCALE[:, None]

    def _guess_from(self, result: LapTimeResult, layout, p) -> np.ndarray:
        """Initial guess interpolated from ``result`` (any mesh, any design variables): its
        states and controls, with the accelerations of this problem's parameters ``p``."""
        traj = result.trajectory
        n_nodes = layout["n_nodes"]
        src_s = traj["s"].to_numpy()
        length = self.track.length

        def interp(col, at):
            y = traj[col].to_numpy()
            if self.track.closed:
                return np.interp(np.mod(at, length), np.append(src_s, length), np.append(y, y[0]))
            return np.interp(at, src_s, y)

        def block(at):
            X = np.array(
                [(interp(n, at) - self._ref[i]) / self._xs[i] for i, n in enumerate(OCP_STATES)]
            )
            # a result of an earlier model may lack a control (the brake demand): start it at 0
            U = np.array(
                [
                    interp(n, at) / self._us[i] if n in traj else np.zeros(len(at))
                    for i, n in enumerate(self.control_names)
                ]
            )
            return X, U

        X, U = block(self.s[:n_nodes])
        XM = UM = None
        if layout["hs"]:
            XM, UM = block(0.5 * (self.s[:-1] + self.s[1:]))
        return self._pack(layout, X, U, p, XM, UM)

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        design: dict | None = None,
        warm_start: LapTimeResult | None = None,
        *,
        energy_per_lap_mj: float | None = None,
        time_limit_s: float | None = None,
        fallback: bool = False,
    ) -> LapTimeResult:
        """Minimum lap time for ``design`` (missing names take the vehicle's values);
        ``energy_per_lap_mj`` changes the budget of an energy-limited problem for this solve
        (the NLP is the same, only a bound moves); ``time_limit_s`` bounds all the solve's
        attempts together (default ``max_wall_time``); ``fallback``: the caller has a start
        of its own to try after a failure, so the last run of the ladder gives up at the
        stall cap too (without it the last run may go on to ``max_iter``)."""
        budget = self._budget(energy_per_lap_mj)
        return self._run(design or {}, (), {}, warm_start, budget, time_limit_s, fallback)

    def _budget(self, value) -> float | None:
        if value is None:
            return self.energy_budget if self.energy_limited else None
        if not self.energy_limited:
            raise ProblemError(
                f"energy_per_lap_mj = {value!r} given to a problem built without an energy "
                "bound; build it with LapTimeProblem(..., energy_per_lap_mj=...)"
            )
        return _check_budget(value)

    def refine(
        self,
        design: dict | None = None,
        free=(),
        bounds: dict | None = None,
        warm_start: LapTimeResult | None = None,
        *,
        energy_per_lap_mj: float | None = None,
        time_limit_s: float | None = None,
    ) -> LapTimeResult:
        """Solve with the design variables ``free`` as bounded decision variables (eq. 59);
        ``time_limit_s`` as for :meth:`solve`."""
        free = tuple(free)
        for name in free:
            if name not in self.design_variables:
                raise ProblemError(
                    f"refine: {name!r} is not a design variable of this problem "
                    f"({', '.join(self.design_variables) or 'none'}); build the problem with it"
                )
        box = {}
        for name in free:
            var = CATALOGUE[name]
            lo, hi = (bounds or {}).get(name, (var.low, var.high))
            if not lo < hi:
                raise ProblemError(
                    f"refine bounds for {name!r}: `low < high` must hold, "
                    f"but got low={lo}, high={hi}"
                )
            box[name] = (lo, hi)
        budget = self._budget(energy_per_lap_mj)
        return self._run(design or {}, free, box, warm_start, budget, time_limit_s)

    def _warm_cap(self) -> int:
        """Iteration cap of a warm start: half the median iteration count of this problem's
        successful cold solves (rounded to 5, at least 10), ``warm_max_iter`` before the first
        one. A warm start is only worth running while it can beat a cold one; one that is
        still going at half a cold solve has met a change of regime (Norisring, 3 powertrain
        variables: warm starts that converged took 3-34 iterations, the two that ran into a
        40-iteration cap changed the lap by 0.2 s and 7 s for a 2-10% design change; cold
        solves took 29-44)."""
        if not self._cold_iterations:
            return self.options["warm_max_iter"]
        half = 0.5 * float(np.median(self._cold_iterations))
        return int(min(self.options["warm_max_iter"], max(10, 5 * round(half / 5))))

    def _cold_start(self, layout, p, free, warm_start) -> np.ndarray:
        """A start without multipliers: the neighbour's trajectory interpolated onto this
        mesh, else the QSS guess."""
        if warm_start is not None:
            w0 = self._guess_from(warm_start, layout, p)
        else:
            w0, _ = self._qss_guess(layout, p)
        return np.concatenate([w0, [p[self.design_variables.index(f)] for f in free]])

    def _run(
        self, design, free, box, warm_start, budget=None, time_limit_s=None, fallback=False
    ) -> LapTimeResult:
        """One solve: its start (:meth:`_start`), the ladder of IPOPT runs behind it
        (:meth:`_ladder`) within ``time_limit_s``, and the result (:meth:`_result`)."""
        p = self.model.params(design)
        solver, layout = self._solver_for(free)
        self._active_budget = budget  # the guesses scale their energy state to it
        lbx, ubx = self._bounds(layout, free, box, budget)
        start, solver, layout, w0, duals, distance = self._start(
            free, p, layout, lbx, solver, warm_start, budget
        )
        t0 = time.perf_counter()
        limit = self.options["max_wall_time"] if time_limit_s is None else float(time_limit_s)
        sol, stats, solver, layout, attempts = self._ladder(
            free, p, lbx, ubx, solver, layout, w0, duals, start, distance, warm_start,
            deadline=t0 + limit,  # one budget for every attempt of this call
            fallback=fallback,
        )
        elapsed = time.perf_counter() - t0
        return self._result(
            free, p, lbx, ubx, solver, layout, sol, stats, attempts, elapsed, budget
        )

    def _start(self, free, p, layout, lbx, solver, warm_start, budget):
        """Where the first IPOPT run starts: ``(kind, solver, layout, x0, duals,
        distance)``, kind "warm" (a near neighbour's primal-dual solution on this mesh),
        "neighbour" (a near design's trajectory on another mesh) or "qss"; ``distance`` is the
        neighbour's largest design change as a share of its catalogue range (a budget change
        counts as its share of the budget)."""
        duals = {}
        raw = getattr(warm_start, "raw", None) or {}
        same_mesh = (
            warm_start is not None
            and warm_start.free == free
            and len(raw.get("x", ())) == len(lbx)
            and warm_start.n_nodes == layout["n_nodes"]
            and warm_start.track == self.track.name
        )
        # how far the neighbour is: the largest design change as a share of its catalogue range
        old_p = (
            self.model.params(
                {k: v for k, v in warm_start.design.items() if k in self.design_variables}
            )
            if warm_start is not None
            else p
        )
        spans = np.array([CATALOGUE[n].high - CATALOGUE[n].low for n in self.design_variables])
        distance = float(np.max(np.abs(p - old_p) / spans)) if len(spans) else 0.0
        moved_budget = False
        if budget is not None and warm_start is not None:
            # a budget change counts as a design change of its share of the budget
            old_budget = (warm_start.energy or {}).get("budget_mj", budget)
            distance = max(distance, abs(budget - old_budget) / budget)
            moved_budget = abs(budget - old_budget) > 1e-9 * budget
        start = "qss"
        if same_mesh and distance <= self.WARM_FAR:
            start = "warm"
            # same mesh and variables, a near neighbour: reuse the primal and dual solution;
            # the barrier restarts at warm_mu_init for a small change (<= 5% of a range: 4-5
            # iterations on Catalunya and Norisring for 2%), at 1e-4 for a larger one (from
            # 1e-8 such starts ran into the iteration cap on Norisring)
            mu0 = self.options["warm_mu_init"] if distance <= self.WARM_NEAR else 1e-4
            cap = self._warm_cap()
            if moved_budget:
                # a new budget moves the lift-and-coast points all round the lap (an
                # active-set change at many nodes): from 1e-8 and 1e-6 a 2% change ran past
                # 15-20 iterations, from 1e-4 it took 22 where a cold solve takes 33-42
                # (Norisring): restart at 1e-4 and let it run as long as a cold solve
                mu0 = 1e-4
                cap = max(cap, int(np.median(self._cold_iterations or [cap])))
            solver, layout = self._solver_for(free, warm=mu0, cap=cap)
            w0 = raw["x"].copy()
            w0[len(w0) - len(free) :] = [p[self.design_variables.index(f)] for f in free]
            duals = dict(lam_x0=raw["lam_x"], lam_g0=raw["lam_g"])
        elif (
            warm_start is not None
            and distance <= self.WARM_FAR
            and warm_start.track == self.track.name
        ):
            # a near design on another mesh (or with other freed variables): its trajectory
            start = "neighbour"
            w0 = self._cold_start(layout, p, free, warm_start)
        else:
            # a far neighbour's trajectory is a worse start than the QSS guess (Norisring, 3
            # powertrain variables, far Sobol designs: 24-65 iterations from the neighbour,
            # 29-44 from the QSS guess)
            w0 = self._cold_start(layout, p, free, None)
        return start, solver, layout, w0, duals, distance

    def _ladder(self, free, p, lbx, ubx, solver, layout, w0, duals, start, distance,
                warm_start, *, deadline, fallback=False):
        """The IPOPT runs of one solve until one succeeds or ``deadline`` passes: the first
        from ``w0``, then the ladder (class docstring of :class:`LapTimeResult`); returns
        ``(sol, stats, solver, layout, attempts)`` of the last run."""
        attempts = []

        def attempt(run, mu_strategy, x0, duals, start, last):
            ta = time.perf_counter()
            # a cold run with a rung after it is capped at a few times the problem's typical
            # count (fullmodel.watch); the last one may use IPOPT's max_iter; a warm one has
            # its own cap (_warm_cap); all stop at the call's deadline
            max_iter = self.options["max_iter"]
            cap = max_iter if duals or last else stall_cap(self._cold_iterations, max_iter)
            run.watch.arm(deadline, cap)
            out = run(
                x0=np.clip(x0, lbx, ubx),
                p=p,
                lbx=lbx,
                ubx=ubx,
                lbg=layout["lbg"],
                ubg=layout["ubg"],
                **duals,
            )
            st = run.stats()
            attempts.append(
                dict(
                    mu_strategy=mu_strategy,
                    warm=bool(duals),
                    start=start,
                    distance=round(distance, 4),
                    status=st.get("return_status", "unknown"),
                    iterations=int(st.get("iter_count", -1)),
                    seconds=round(time.perf_counter() - ta, 3),
                    stopped=run.watch.reason,
                )
            )
            if not duals and st.get("success", False):
                self._cold_iterations.append(int(st.get("iter_count", 0)))
            return out, st

        mu = self.options["mu_strategy"]
        near = warm_start is not None and warm_start.track == self.track.name
        # the rungs after the first run, each tried while the runs before failed and the
        # call has time left: a failed warm start -> cold from the QSS guess; a failed cold
        # one -> the neighbour's trajectory at any distance (another operating point, not the
        # same start again); with the adaptive barrier -> the monotone one (OCP_NOTES: the
        # adaptive update is faster but not always robust)
        rungs = ["qss"] if duals else []
        if near and start != "neighbour":
            rungs.append("neighbour")
        if mu == "adaptive":
            rungs.append("monotone")

        def run_rung(kind):
            nonlocal solver, layout
            if kind == "monotone":
                retry, _ = self._solver_for(free, mu_strategy="monotone")
                again = warm_start if start == "neighbour" else None
                x0 = self._cold_start(layout, p, free, again)
                name = "neighbour" if again is not None else "qss"
                return attempt(retry, "monotone", x0, {}, name, last=kind == final)
            solver, layout = self._solver_for(free)
            x0 = self._cold_start(layout, p, free, warm_start if kind == "neighbour" else None)
            return attempt(solver, mu, x0, {}, kind, last=kind == final)

        final = None if fallback else (rungs[-1] if rungs else start)
        sol, stats = attempt(solver, mu, w0, duals, start, last=not rungs and not fallback)
        for kind in rungs:
            if stats.get("success", False) or time.perf_counter() >= deadline:
                break
            sol, stats = run_rung(kind)
        return sol, stats, solver, layout, attempts

    def _result(self, free, p, lbx, ubx, solver, layout, sol, stats, attempts, elapsed, budget):
        """The :class:`LapTimeResult` of the last IPOPT run: the design gradient (envelope
        theorem, or the lap's own share through the KKT system when smoothed), trajectory,
        lap, energy (and dT/dE when energy-limited)."""
        status = stats.get("return_status", "unknown")
        success = bool(stats.get("success", False))
        w = np.asarray(sol["x"]).ravel()
        p_used = p.copy()
        for k, f in enumerate(free):
            p_used[self.design_variables.index(f)] = w[-len(free) + k]
        if "objective_p" in layout:  # structured: d(objective)/dp from the kernels
            lam_p = -np.asarray(
                layout["objective_p"](w, p, np.asarray(sol["lam_g"]).ravel())
            ).ravel()
        else:
            lam_p = np.asarray(sol["lam_p"]).ravel()
        gradient = {}
        if success:
            # envelope theorem: d(lap time)/dp = -lam_p (CasADi's sign convention, checked
            # against finite differences); for a freed variable the gradient is minus its
            # bound multiplier (0 when interior)
            lam_x = np.asarray(sol["lam_x"]).ravel()
            smoothed = self.options["control_rate_weight"] > 0 or bool(self.arc_length_weights)
            if smoothed and len(lam_p) > len(free):
                # the smoothing term is part of the objective: the lap's own gradient
                lap_grad = self._lap_gradient(
                    solver, layout, w, np.asarray(sol["lam_g"]).ravel(), lam_x, p, lbx, ubx
                )
            else:
                lap_grad = -lam_p
            for i, name in enumerate(self.design_variables):
                if name in free:
                    gradient[name] = -float(lam_x[len(lam_x) - len(free) + free.index(name)])
                else:
                    gradient[name] = float(lap_grad[i])
        traj = self._trajectory(w, layout, p_used)
        lap_time = float(layout["lap_of"](w, p)[0])
        energy = self._energy_report(w, layout, p_used)
        if layout["energy"]:
            energy["budget_mj"] = float(budget)
            energy["state_end_mj"] = float(w[len(w) - len(free) - 1]) * ENERGY_UNIT_J / 1e6
            energy["dlap_denergy_s_per_mj"] = float("nan")
            if success:
                energy.update(self._energy_slope(solver, layout, w, sol, p, lbx, ubx, free))
        return LapTimeResult(
            success=success,
            status=status,
            iterations=sum(a["iterations"] for a in attempts),
            solve_time_s=elapsed,
            attempts=tuple(attempts),
            build_time_s=self.build_time_s,
            lap_time_s=lap_time,
            objective=float(sol["f"]),
            gradient=gradient,
            design=dict(zip(self.design_variables, map(float, p_used), strict=True)),
            trajectory=traj,
            n_nodes=layout["n_nodes"],
            scheme=self.scheme,
            track=self.track.name,
            free=free,
            energy=energy,
            raw=dict(
                x=w,
                lam_g=np.asarray(sol["lam_g"]).ravel(),
                lam_x=np.asarray(sol["lam_x"]).ravel(),
            ),
        )

    def _energy_slope(self, solver, layout, w, sol, p, lbx, ubx, free) -> dict:
        """dT/dE [s/MJ] of an energy-limited solve: the lap's sensitivity to the budget, the
        upper bound of the energy state at the end of the lap. Without smoothing it is minus
        that bound's multiplier (envelope theorem); with it, the lap's own share through the
        KKT sensitivity (:meth:`_lap_gradient`), as for the design gradient; the multiplier's
        (the objective's slope, smoothing included) is kept beside it.

        Warm starts at another budget (a sweep) take 20-25 iterations on Norisring for a 2%
        change where a cold solve takes 33: the energy's price changes where the car lifts
        and regenerates all round the lap, an active-set change at many nodes; a first-order
        step along the solution's tangent dw/db saved no iteration."""
        end = len(w) - len(free) - 1
        lam_x = np.asarray(sol["lam_x"]).ravel()
        per_mj = 1e6 / ENERGY_UNIT_J
        lam_g = np.asarray(sol["lam_g"]).ravel()
        _, slope = self._lap_gradient(solver, layout, w, lam_g, lam_x, p, lbx, ubx, upper=end)
        smoothed = self.options["control_rate_weight"] > 0 or bool(self.arc_length_weights)
        return dict(
            dlap_denergy_s_per_mj=(slope if smoothed else -float(lam_x[end])) * per_mj,
            dobjective_denergy_s_per_mj=-float(lam_x[end]) * per_mj,
        )

    def _energy_report(self, w, layout, p) -> dict:
        """Energy per lap of a solution [MJ] (:data:`~fullmodel.energy.ENERGY_FIELDS`): the
        source's net energy, what it gave and got back, the mechanical work of the motors (or
        engine) driving and regenerating and the losses, each the integral over the lap's
        time by the scheme's own quadrature (nodes and midpoints with Simpson's weights for
        Hermite-Simpson, the trapezoidal rule otherwise), the one the energy state uses."""
        nx, nu, na, N = layout["nx"], layout["nu"], layout["na"], layout["N"]
        n = layout["n_nodes"]
        X = w[: nx * n].reshape(nx, n, order="F")
        U = w[nx * n : (nx + nu) * n].reshape(nu, n, order="F")
        idx_next = list(range(1, N)) + ([0] if self.track.closed else [N])
        h = np.diff(self.s)

        def per_metre(Xp, Up, s):
            parts = np.asarray(self.node_energy.map(Xp.shape[1])(Xp, Up, p))
            net, mech, loss = parts / self._sdot(Xp, s)
            return np.vstack(
                [net, np.maximum(net, 0), np.maximum(-net, 0),
                 np.maximum(mech, 0), np.maximum(-mech, 0), loss]
            )

        node = per_metre(X, U, self.s[:n])
        if layout["hs"]:
            start = (nx + nu + na) * n
            XM = w[start : start + nx * N].reshape(nx, N, order="F")
            UM = w[start + nx * N : start + (nx + nu) * N].reshape(nu, N, order="F")
            mid = per_metre(XM, UM, 0.5 * (self.s[:-1] + self.s[1:]))
            total = ((node[:, :N] + 4 * mid + node[:, idx_next]) * h / 6).sum(axis=1)
        else:
            total = ((node[:, :N] + node[:, idx_next]) * h / 2).sum(axis=1)
        net, drawn, regen, drive, braking, losses = total / 1e6
        return dict(
            energy_per_lap_mj=float(net),
            drawn_mj=float(drawn),
            regenerated_mj=float(regen),
            regenerated_share=float(regen / drawn) if drawn > 0 else 0.0,
            mechanical_drive_mj=float(drive),
            mechanical_regen_mj=float(braking),
            losses_mj=float(losses),
        )

    def controls_applied(self, result: LapTimeResult) -> pd.DataFrame:
        """The controls in the order the car meets them: node, midpoint (Hermite-Simpson),
        next node, ... with their arc length; the nodes only when ``result`` has no raw
        solution (a loaded result) or the scheme is trapezoidal."""
        traj = result.trajectory
        raw = result.raw.get("x") if result.raw else None
        solver_layout = self._solver_for(result.free)[1]
        if raw is None or not solver_layout["hs"] or result.n_nodes != solver_layout["n_nodes"]:
            return traj[["s", *self.control_names]].copy()
        nx, nu, na = solver_layout["nx"], solver_layout["nu"], solver_layout["na"]
        n, N = solver_layout["n_nodes"], solver_layout["N"]
        U = raw[nx * n : (nx + nu) * n].reshape(nu, n, order="F") * self._us[:, None]
        start = (nx + nu + na) * n + nx * N
        UM = raw[start : start + nu * N].reshape(nu, N, order="F") * self._us[:, None]
        seq = np.empty((nu, 2 * N))
        seq[:, 0::2], seq[:, 1::2] = U[:, :N], UM
        s = np.empty(2 * N)
        s[0::2], s[1::2] = self.s[:N], 0.5 * (self.s[:-1] + self.s[1:])
        if not self.track.closed:
            seq = np.column_stack([seq, U[:, N]])
            s = np.append(s, self.s[N])
        return pd.DataFrame(np.column_stack([s, seq.T]), columns=["s", *self.control_names])

    def steering_smoothness(self, result: LapTimeResult) -> dict:
        """Total variation [rad] of the steering input as applied (:meth:`controls_applied`)
        and of the kinematic steering L kappa i_s that follows the racing line's curvature
        (kappa of a cubic spline through the solution's path, periodic on closed tracks,
        L the wheelbase, i_s the steering ratio), and their ratio; a chattering solution has a
        ratio well above 1."""
        from scipy.interpolate import CubicSpline

        traj = result.trajectory
        x, y = self.track.to_global(traj["s"].to_numpy(), traj["n"].to_numpy())
        closed = self.track.closed
        if closed:
            x, y = np.append(x, x[0]), np.append(y, y[0])
        u = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        bc = "periodic" if closed else "natural"
        cx, cy = CubicSpline(u, x, bc_type=bc), CubicSpline(u, y, bc_type=bc)
        curvature = (cx(u, 1) * cy(u, 2) - cx(u, 2) * cy(u, 1)) / np.power(
            cx(u, 1) ** 2 + cy(u, 1) ** 2, 1.5
        )
        kinematic = self.model.steering_ratio * self.vehicle.geometry.wheelbase * curvature
        steer = self.controls_applied(result)["steer"].to_numpy()
        if closed:
            steer = np.append(steer, steer[0])
        tv_steer = float(np.abs(np.diff(steer)).sum())
        tv_kinematic = float(np.abs(np.diff(kinematic)).sum())
        return dict(
            steer_tv=tv_steer, kinematic_tv=tv_kinematic, ratio=tv_steer / max(tv_kinematic, 1e-12)
        )

    def _trajectory(self, w, layout, p) -> pd.DataFrame:
        nx, nu, n_nodes = layout["nx"], layout["nu"], layout["n_nodes"]
        X = w[: nx * n_nodes].reshape(nx, n_nodes, order="F")
        U = w[nx * n_nodes : (nx + nu) * n_nodes].reshape(nu, n_nodes, order="F")
        out = np.asarray(self.node_signals.map(n_nodes)(X, U, p))
        names = list(OCP_STATES) + list(self.control_names) + list(SIGNAL_NAMES)
        df = pd.DataFrame(out.T, columns=names)
        if "pedal" in self.control_names:  # the single pedal's throttle and brake demand
            throttle, front, rear = self.model.pedal_parts(df["pedal"].to_numpy(), np.sqrt)
            df["throttle"] = throttle
            balance = float(self.model.brake_balance(p))
            full = self.model.full_brake_demand(balance)
            df["brake"] = full * (balance * front + (1.0 - balance) * rear)
        s = self.s[:n_nodes]
        df.insert(0, "s", s)
        na = layout["na"]
        A = w[(nx + nu) * n_nodes : (nx + nu + na) * n_nodes].reshape(na, n_nodes, order="F")
        dt = np.asarray(
            self.node.map(n_nodes)(X, U, A, p, self.track.curvature_at(s).reshape(1, -1))[1]
        ).ravel()
        ds = np.diff(self.s)  # N intervals
        dt_next = np.roll(dt, -1) if self.track.closed else dt[1:]
        seg = 0.5 * (dt[: len(ds)] + dt_next[: len(ds)]) * ds
        t = np.concatenate([[0.0], np.cumsum(seg)])[:n_nodes]
        df.insert(1, "t", t)
        return df

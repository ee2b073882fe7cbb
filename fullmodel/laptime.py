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
  time's (the multipliers give the objective's; :mod:`fullmodel.ocp.sensitivity` takes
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

import time

import numpy as np

from fullmodel.energy import LossModel
from fullmodel.model import ModelOptions
from fullmodel.ocp.guess import Guesses
from fullmodel.ocp.ladder import StartLadder
from fullmodel.ocp.problem import (
    CONTROL_RATE_REF,
    CONTROL_RATE_WEIGHT,
    OCP_STATES,
    LapOcp,
    ProblemError,
    check_budget,
)
from fullmodel.ocp.result import LapTimeResult, Results
from fullmodel.ocp.sizing import check_fits
from fullmodel.ocp.solver import SolverOptions, Solvers
from fullmodel.ocp.transcription import transcription
from fullmodel.track import Track, load_track
from fullmodel.vehicle import CATALOGUE, Vehicle

__all__ = [
    "LapTimeProblem",
    "LapTimeResult",
    "SCHEMES",
    "CONTROL_RATE_REF",
    "CONTROL_RATE_WEIGHT",
    "OCP_STATES",
    "ProblemError",
]

SCHEMES = ("hermite-simpson", "trapezoidal")


class LapTimeProblem:
    """Minimum-lap-time problem of ``vehicle`` on ``track``, built once, solved many times.

    The problem (:class:`~fullmodel.ocp.problem.LapOcp`): ``design_variables`` (catalogue
    names that become NLP parameters), ``start_state`` (open tracks: a dict of state values,
    default a standing start), ``fz_min``, ``slip_ratio_max``, ``slip_angle_max``,
    ``brake_torque_max`` (path limits), ``model_options``
    (:class:`~fullmodel.model.ModelOptions`), ``control_rate_weight`` and
    ``control_rate_ref`` (the smoothing term, module docstring), ``half_width`` [m] (the
    car's half width for the track limits; default half the wider track + 0.15 m),
    ``arc_length_weights`` (fastest-lap's control regularisation, weight per control of the
    integral of (du/ds)^2 ds; ``{"steer": 50, "pedal": 0.016}`` are the peer's for its F1
    lap; part of ``objective``, not of ``lap_time_s``), ``energy_per_lap_mj`` (a bound on the
    energy per lap [MJ]; each solve may move it), ``losses``
    (:class:`~fullmodel.energy.LossModel`). An engine car has the model's engine controls:
    the throttle in [0, 1] and the brake demand, or one signed pedal in [-1, 1] with
    ``ModelOptions(pedal="single")``.

    The mesh: ``spacing`` [m] and ``scheme`` (one of :data:`SCHEMES`,
    :mod:`fullmodel.ocp.transcription`). A mesh whose estimated memory is above what the
    machine has available is refused before anything is built
    (:func:`fullmodel.ocp.sizing.check_fits`; ``size_check=False`` builds it anyway).

    The solver (:class:`~fullmodel.ocp.solver.SolverOptions`): ``hessian``, ``jacobian``
    ("finite-difference": the paper's method), ``tol``, ``max_iter``, ``max_wall_time`` [s],
    ``mu_strategy`` ("monotone" by default; "adaptive" took 15-35% fewer iterations on
    closed circuits but converged to a 2% slower local optimum on a standing-start straight,
    and is retried with "monotone" when it fails), ``mu_init`` (1e-2: from IPOPT's 0.1 the
    first barrier problem, with its ~16,000 inequality terms, outweighs a 100 s lap and walks
    a nearly feasible start towards the analytic centre: Catalunya stuck at 162 s),
    ``ipopt_options`` (extra IPOPT options, without the ``ipopt.`` prefix), ``derivatives``
    ("kernels": the Jacobian and Hessian from per-point node kernels,
    :mod:`fullmodel.ocp.assembly`; "casadi": CasADi's own AD, 3-4x slower, the same
    iterates), ``compile`` ("auto" by default through ``CHICANE_COMPILE``; "on", "off": the
    kernels as C compiled once per model structure into the user's cache), ``threads``,
    ``warm_mu_init`` and ``warm_max_iter`` (warm starts, :mod:`fullmodel.ocp.ladder`),
    ``linear_solver`` ("mumps" or "spral").

    Cold starts set the equality multipliers to zero (``constr_mult_init_max`` 0) and the
    bound multipliers to mu/slack (``bound_mult_init_method`` "mu-based"). IPOPT's default
    least-squares multiplier estimate at a guess that is far from feasible (scaled defects
    near 9) gives large multipliers whose constraint curvature makes the Hessian indefinite:
    about 30 iterations of Hessian regularisation and short steps. Measured at HS 20 m
    (defaults -> these): Catalunya 55 -> 31 iterations, Norisring 61 -> 36, Monza 60 -> 40,
    Nuerburgring 39 -> 31, each to the same lap (1e-6 s).

    Warm starts (a neighbour's primal-dual solution on the same mesh) restart the barrier at
    ``warm_mu_init`` = 1e-8 when no design variable moved by more than 5% of its catalogue
    range (a 2% change then takes 4 iterations on Catalunya where 1e-4 took 19 and 1e-6 took
    8; a first-order prediction from the KKT sensitivities saved no iteration), at 1e-4 out
    to the problem's learned warm-start radius (a trust region,
    :meth:`fullmodel.ocp.ladder.StartLadder.learn`); farther neighbours get a cold start from
    the QSS guess of their own design. Every run is in :attr:`LapTimeResult.attempts`.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        track: Track | str,
        *,
        design_variables=(),
        spacing: float = 10.0,
        scheme: str = "hermite-simpson",
        start_state: dict | None = None,
        fz_min: float = 50.0,
        slip_ratio_max: float = 0.2,
        slip_angle_max: float = 0.25,
        brake_torque_max: float = 2000.0,
        model_options: ModelOptions | None = None,
        control_rate_weight: float = CONTROL_RATE_WEIGHT,
        control_rate_ref: dict | None = None,
        half_width: float | None = None,
        arc_length_weights: dict | None = None,
        energy_per_lap_mj: float | None = None,
        losses: LossModel | None = None,
        size_check: bool = True,
        **solver_options,
    ):
        if scheme not in SCHEMES:
            raise ProblemError(f"scheme = {scheme!r}; expected one of {', '.join(SCHEMES)}")
        unknown = set(solver_options) - set(SolverOptions.__dataclass_fields__)
        if unknown:
            name = sorted(unknown)[0]
            raise TypeError(f"LapTimeProblem() got an unexpected keyword argument {name!r}")
        self.options = SolverOptions(**solver_options)
        if not spacing > 0:
            raise ProblemError(f"spacing = {spacing!r} m: must be > 0")
        t0 = time.perf_counter()
        track = track if isinstance(track, Track) else load_track(track)
        standing = not track.closed and float((start_state or {}).get("vx", 0.5)) < 5.0
        mesh = track.mesh(spacing, grade_start=standing)
        if size_check:  # before the model is built: a mesh too fine for the machine is refused
            check_fits(len(mesh) - 1, track=track.name, length_m=track.length, spacing=spacing)
        limits = dict(fz_min=fz_min, slip_ratio_max=slip_ratio_max,
                      slip_angle_max=slip_angle_max, brake_torque_max=brake_torque_max)
        self.ocp = LapOcp(
            vehicle, track, tuple(design_variables), model_options=model_options,
            limits=limits, start_state=start_state, half_width=half_width,
            control_rate_weight=control_rate_weight, control_rate_ref=control_rate_ref,
            arc_length_weights=arc_length_weights, energy_per_lap_mj=energy_per_lap_mj,
            losses=losses,
        )
        self.scheme, self.spacing = scheme, spacing
        self.s = mesh
        self._check_width()
        self.transcription = transcription(scheme, self.ocp, self.s)
        self.solvers = Solvers(self.transcription, self.options)
        self.guesses = Guesses(self.transcription)
        self.ladder = StartLadder(self.solvers, self.guesses, self.options)
        self.solvers.get(())  # the solve() NLP, built once
        self.build_time_s = time.perf_counter() - t0
        self.results = Results(self.transcription, self.build_time_s)

    def _check_width(self) -> None:
        """Refuse a track narrower than the car anywhere on the mesh."""
        half = self.ocp.half_width()
        wl, wr = self.track.width_at(self.s)
        narrow = wl + wr <= 2 * half
        if narrow.any():
            k = int(np.flatnonzero(narrow)[0])
            raise ProblemError(
                f"track {self.track.name!r} at s = {self.s[k]:.1f} m is {wl[k] + wr[k]:.2f} m "
                f"wide, narrower than the car ({2 * half:.2f} m with wheels)"
            )

    # the problem's public face (read-only views of its parts)
    vehicle = property(lambda self: self.ocp.vehicle)
    track = property(lambda self: self.ocp.track)
    model = property(lambda self: self.ocp.model)
    node = property(lambda self: self.ocp.node)
    design_variables = property(lambda self: self.ocp.design_variables)
    control_names = property(lambda self: self.ocp.control_names)
    engine = property(lambda self: self.ocp.engine)
    limits = property(lambda self: self.ocp.limits)
    energy_limited = property(lambda self: self.ocp.energy_limited)
    energy_budget = property(lambda self: self.ocp.energy_budget)
    arc_length_weights = property(lambda self: self.ocp.arc_length_weights)
    n_intervals = property(lambda self: self.transcription.N)
    _cold_iterations = property(lambda self: self.ladder.cold_iterations)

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

    def _budget(self, value) -> float | None:
        if value is None:
            return self.energy_budget if self.energy_limited else None
        if not self.energy_limited:
            raise ProblemError(
                f"energy_per_lap_mj = {value!r} given to a problem built without an energy "
                "bound; build it with LapTimeProblem(..., energy_per_lap_mj=...)"
            )
        return check_budget(value)

    def _run(
        self, design, free, box, warm_start, budget=None, time_limit_s=None, fallback=False
    ) -> LapTimeResult:
        """One solve: its first start and the ladder of IPOPT runs behind it
        (:class:`~fullmodel.ocp.ladder.StartLadder`) within ``time_limit_s``, and the result
        (:class:`~fullmodel.ocp.result.Results`)."""
        p = self.model.params(design)
        layout = self.solvers.get(free)[1].layout
        lbx, ubx = self.transcription.bounds(layout, free, box, budget)
        start = self.ladder.start(free, p, lbx, warm_start, budget)
        t0 = time.perf_counter()
        limit = self.options.max_wall_time if time_limit_s is None else float(time_limit_s)
        sol, stats, solver, fns, attempts = self.ladder.run(
            free, p, lbx, ubx, start, warm_start, budget,
            deadline=t0 + limit,  # one budget for every attempt of this call
            fallback=fallback,
        )
        elapsed = time.perf_counter() - t0
        return self.results.make(
            free, p, lbx, ubx, solver, fns, sol, stats, attempts, elapsed, budget
        )

    def controls_applied(self, result: LapTimeResult):
        """The controls in the order the car meets them: node, midpoint (Hermite-Simpson),
        next node, ... with their arc length (:meth:`fullmodel.ocp.result.Results
        .controls_applied`)."""
        return self.results.controls_applied(result, self.solvers.get(result.free)[1].layout)

    def steering_smoothness(self, result: LapTimeResult) -> dict:
        """Total variation of the steering as applied against the racing line's kinematic
        steering, and their ratio (:meth:`fullmodel.ocp.result.Results.steering_smoothness`);
        a chattering solution has a ratio well above 1."""
        return self.results.steering_smoothness(result, self.controls_applied(result))

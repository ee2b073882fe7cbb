"""The minimum-lap-time problem: analytic checks, gradient, refinement, results, robustness."""

from __future__ import annotations

import numpy as np
import pytest

import fullmodel as fm
from fullmodel.laptime import LapTimeResult, ProblemError
from fullmodel.qss import qss_lap
from fullmodel.simulation import acceleration
from fullmodel.track import track_from_points


@pytest.fixture(scope="module")
def car():
    return fm.load_vehicle()


@pytest.fixture(scope="module")
def skidpad():
    """A 25 m circle only 2 m wide: the car must drive the centre line, so the lap is the
    steady-state cornering limit at that radius."""
    a = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    w = np.full(len(a), 1.0)
    return track_from_points(
        25 * np.sin(a),
        25 * (1 - np.cos(a)),
        w,
        w,
        name="narrow-skidpad",
        closed=True,
        smoothing=0.0,
    )


@pytest.fixture(scope="module")
def skidpad_problem(car, skidpad):
    return fm.LapTimeProblem(
        car, skidpad, spacing=10.0, design_variables=["cog_to_front_axle", "wheel_inertia"]
    )


@pytest.fixture(scope="module")
def skidpad_result(skidpad_problem):
    return skidpad_problem.solve()


def test_skidpad_lap_is_the_steady_state_cornering_limit(car, skidpad, skidpad_result):
    assert skidpad_result.success, skidpad_result.status
    limit = qss_lap(car, skidpad).lap_time_s
    # 1.5%: the QSS point mass knows load transfer and aero but not the combined slip that
    # the drive force for drag needs nor the 14-DOF camber; measured 0.9%
    assert skidpad_result.lap_time_s == pytest.approx(limit, rel=0.015)


def test_schemes_agree_on_the_skidpad(car, skidpad, skidpad_result):
    trap = fm.LapTimeProblem(car, skidpad, spacing=5.0, scheme="trapezoidal").solve()
    assert trap.success
    # constant curvature: both schemes are exact for a steady state; 1e-4 = IPOPT tolerance
    assert trap.lap_time_s == pytest.approx(skidpad_result.lap_time_s, rel=1e-4)


def test_gradient_agrees_with_central_differences(skidpad_problem, skidpad_result):
    grad = skidpad_result.gradient["cog_to_front_axle"]
    h = 0.02
    lf = skidpad_result.design["cog_to_front_axle"]
    hi = skidpad_problem.solve({"cog_to_front_axle": lf + h}, warm_start=skidpad_result)
    lo = skidpad_problem.solve({"cog_to_front_axle": lf - h}, warm_start=skidpad_result)
    assert hi.success and lo.success
    fd = (hi.lap_time_s - lo.lap_time_s) / (2 * h)
    assert abs(grad) > 1e-3  # the mass centre matters on a skidpad
    assert grad == pytest.approx(fd, rel=0.02)


def test_refine_moves_the_design_and_does_not_lose_time(skidpad_problem, skidpad_result):
    refined = skidpad_problem.refine(
        free=["cog_to_front_axle"],
        bounds={"cog_to_front_axle": (1.3, 1.8)},
        warm_start=skidpad_result,
    )
    assert refined.success, refined.status
    assert refined.lap_time_s <= skidpad_result.lap_time_s + 1e-6
    assert 1.3 - 1e-9 <= refined.design["cog_to_front_axle"] <= 1.8 + 1e-9
    assert refined.design["cog_to_front_axle"] != pytest.approx(
        skidpad_result.design["cog_to_front_axle"], abs=1e-3
    )


def test_result_saves_and_loads(tmp_path, skidpad_result):
    skidpad_result.save(tmp_path / "run")
    back = LapTimeResult.load(tmp_path / "run")
    assert back.lap_time_s == skidpad_result.lap_time_s and back.gradient == skidpad_result.gradient
    assert list(back.trajectory.columns) == list(skidpad_result.trajectory.columns)
    np.testing.assert_array_equal(back.trajectory.to_numpy(), skidpad_result.trajectory.to_numpy())
    for col in ("s", "t", "vx", "n", "steer", "fz_fr", "fx_rl", "motor_speed_rpm_fr"):
        assert col in back.trajectory


def test_standing_start_straight_matches_a_full_power_forward_simulation(car):
    result = fm.LapTimeProblem(car, "straight:200", spacing=5.0, start_state={"vx": 0.5}).solve()
    assert result.success, result.status
    df = fm.simulate(car, acceleration(speed=0.5, duration=8.0, rise=0.0), dt=0.001)
    distance = np.concatenate(
        [[0.0], np.cumsum(0.5 * (df.vx.values[1:] + df.vx.values[:-1]) * np.diff(df.t.values))]
    )
    t_sim = float(np.interp(200.0, distance, df.t.values))
    assert result.lap_time_s == pytest.approx(t_sim, rel=0.005)


def test_unreachable_start_speed_ends_as_a_failed_status(car):
    problem = fm.LapTimeProblem(
        car,
        "straight:100",
        spacing=10.0,
        start_state={"vx": 120.0},
        max_iter=200,
        max_wall_time=60.0,
    )
    result = problem.solve()
    assert not result.success
    # IPOPT's verdict on an unreachable start (120 m/s on a 100 m straight from rest bounds):
    # one of its failure statuses, never a success spelled differently
    assert result.status in {"Infeasible_Problem_Detected", "Restoration_Failed",
                             "Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded",
                             "Error_In_Step_Computation", "Local_Infeasibility",
                             "Search_Direction_Becomes_Too_Small"}, result.status
    assert result.to_dict()["status"] == result.status


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(scheme="rk4"), "scheme = 'rk4'; expected one of hermite-simpson, trapezoidal"),
        (dict(spacing=0.0), "spacing = 0.0 m: must be > 0"),
        (dict(design_variables=["gear_ration"]), "best matches are 'gear_ratio'"),
        (dict(hessian="bfgs"), "hessian = 'bfgs'"),
    ],
)
def test_bad_arguments(car, skidpad, kwargs, message):
    with pytest.raises((ProblemError, fm.UnknownNameError), match=message):
        fm.LapTimeProblem(car, skidpad, **kwargs)


def test_refine_bounds_and_names_are_checked(skidpad_problem):
    with pytest.raises(ProblemError, match="`low < high` must hold, but got low=1.8, high=1.3"):
        skidpad_problem.refine(free=["cog_to_front_axle"], bounds={"cog_to_front_axle": (1.8, 1.3)})
    with pytest.raises(ProblemError, match="'gear_ratio' is not a design variable of this problem"):
        skidpad_problem.refine(free=["gear_ratio"])


def test_a_mesh_too_fine_for_any_machine_is_refused_before_building(car):
    # 1e-4 m on a 514 m track: 5 million intervals, about 4.5 TB by the linear estimate
    with pytest.raises(ProblemError, match=r"5143897 intervals need about 45\d\d\.\d GB of memory"):
        fm.LapTimeProblem(car, "chicane-short", spacing=1e-4)


def test_the_spacing_a_refusal_advises_fits_the_memory_it_names():
    from fullmodel.ocp.sizing import check_fits, estimate

    length, have = 514.39, 2000.0  # MB
    with pytest.raises(ProblemError, match="expected a spacing of at least") as err:
        check_fits(int(length / 0.1), track="t", length_m=length, spacing=0.1, available=have)
    advised = float(str(err.value).split("at least ")[1].split(" m")[0])
    # the advice is the finest spacing that fits, rounded up to 2 digits: its mesh fits
    assert estimate(int(length / advised)).memory_mb <= have
    assert estimate(int(length / (0.9 * advised))).memory_mb > 0.95 * have  # and is not wasteful
    assert check_fits(int(length / 1.0), track="t", length_m=length, spacing=1.0,
                      available=have).memory_mb < have


@pytest.mark.slow
def test_the_memory_estimate_agrees_with_a_measured_build_and_solve(tmp_path):
    """Peak resident memory of a fresh process that builds and solves chicane-short at 5 m
    against :func:`fullmodel.ocp.sizing.estimate`: within 25% (the constants were measured on
    one machine; allocator and BLAS differ between machines, and the estimate is a guard, not
    a prediction to the MB). The peak is the process's own VmHWM: ``ru_maxrss`` survives exec
    and gave the pytest parent's 1040 MB in a full test run."""
    import json
    import subprocess
    import sys

    from fullmodel.ocp.sizing import estimate

    code = (
        "import json, fullmodel as fm\n"
        "p = fm.LapTimeProblem(fm.load_vehicle('yu2018-f3-electric'), 'chicane-short', "
        "spacing=5.0)\n"
        "p.solve({})\n"
        "hwm = [ln for ln in open('/proc/self/status') if ln.startswith('VmHWM')][0]\n"
        "print(json.dumps([p.n_intervals, int(hwm.split()[1]) / 1024]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=tmp_path).stdout
    n, peak_mb = json.loads(out.strip().splitlines()[-1])
    assert estimate(n).memory_mb == pytest.approx(peak_mb, rel=0.25)


def test_track_narrower_than_the_car_is_refused(car):
    x = np.linspace(0, 300, 61)
    w = np.full(len(x), 0.5)
    narrow = track_from_points(x, 0 * x, w, w, name="alley", closed=False, smoothing=0.0)
    with pytest.raises(ProblemError, match="narrower than the car"):
        fm.LapTimeProblem(car, narrow)


def test_paper_trends_unsprung_inertia_and_mass_centre(car):
    """Table IV: more unsprung rotational inertia, a slower lap (monotonically); section VI-A:
    an optimised mass-centre position beats the preset's."""
    problem = fm.LapTimeProblem(
        car, "chicane-short", spacing=20.0, design_variables=["wheel_inertia", "cog_to_front_axle"]
    )
    laps, previous = [], None
    for inertia in (0.5, 0.75, 1.0, 1.25):
        result = problem.solve({"wheel_inertia": inertia}, warm_start=previous)
        assert result.success, result.status
        laps.append(result.lap_time_s)
        previous = result
    assert all(b > a for a, b in zip(laps, laps[1:], strict=False)), laps
    base = problem.solve()
    refined = problem.refine(free=["cog_to_front_axle"], warm_start=base)
    assert refined.success and refined.lap_time_s < base.lap_time_s - 1e-3


def test_warm_start_policy_by_design_distance(skidpad_problem, skidpad_result):
    """A neighbour within 5% of every catalogue range gives a primal-dual warm start; one
    farther than 25% a cold start from the QSS guess. The chosen start and the distance are
    in ``attempts``; both reach the cold solve's lap (1e-5 relative, as below); the warm cap
    is half the median count of the problem's cold solves (rounded to 5, at least 10)."""
    near = skidpad_problem.solve({"wheel_inertia": 0.52}, warm_start=skidpad_result)
    assert near.success and near.attempts[0]["start"] == "warm"
    assert near.attempts[0]["distance"] == pytest.approx(0.02 / 1.2, abs=1e-4)
    far = skidpad_problem.solve({"cog_to_front_axle": 1.35}, warm_start=skidpad_result)
    cold = skidpad_problem.solve({"cog_to_front_axle": 1.35})
    assert far.success and cold.success
    assert [a["start"] for a in far.attempts] == ["qss"]
    assert far.attempts[0]["distance"] == pytest.approx(0.245 / 0.8, abs=1e-4)
    assert far.lap_time_s == pytest.approx(cold.lap_time_s, rel=1e-5)
    counts = skidpad_problem._cold_iterations
    assert cold.iterations in counts
    saved = list(counts)
    try:
        for seen, cap in (([30, 41, 50], 20), ([12], 10), ([200], 40), ([], 40)):
            skidpad_problem._cold_iterations[:] = seen
            assert skidpad_problem.ladder.warm_cap() == cap, seen
    finally:
        skidpad_problem._cold_iterations[:] = saved


def test_warm_start_from_a_problem_with_other_design_variables(car, skidpad, skidpad_result):
    """A guess interpolated from another problem's result (here: one without design
    parameters, on another mesh) takes this problem's parameters for its accelerations; the
    solve reaches the cold solve's optimum. Tolerance 1e-5 relative: IPOPT's tol = 1e-6
    bounds the scaled KKT error, not the objective; two converged runs of the same NLP from
    different starts were measured 1.1e-6 apart here (a wrong local optimum or a broken guess
    differs by far more)."""
    other = fm.LapTimeProblem(car, skidpad, spacing=4.0,
                              design_variables=("gear_ratio", "wheel_inertia"))
    warm = other.solve({"gear_ratio": 8.0}, warm_start=skidpad_result)
    cold = other.solve({"gear_ratio": 8.0})
    assert warm.success and cold.success
    assert warm.lap_time_s == pytest.approx(cold.lap_time_s, rel=1e-5)


@pytest.fixture(scope="module")
def braking_problem(car):
    """An open track that forces hard braking: entered at 40 m/s, a 120 m straight into a
    90 deg hairpin of radius 15 m, 40 m out; the brake balance is a design variable."""
    xs, ys = list(np.linspace(0, 120, 25)), [0.0] * 25
    arc = np.linspace(0, np.pi / 2, 12)[1:]
    xs += list(120 + 15 * np.sin(arc))
    ys += list(15 * (1 - np.cos(arc)))
    out = np.linspace(15, 55, 9)[1:]
    xs += [135.0] * len(out)
    ys += list(out)
    w = np.full(len(xs), 4.0)
    track = track_from_points(
        np.array(xs), np.array(ys), w, w, name="brake-test", closed=False, smoothing=0.1
    )
    return fm.LapTimeProblem(
        car, track, spacing=5.0, design_variables=["brake_balance", "gear_ratio"],
        start_state={"vx": 40.0}, tol=1e-8,
    )


def test_brake_balance_gradient_is_the_lap_time_gradient(braking_problem):
    """With the control smoothing in the objective, the multipliers give the gradient of lap
    plus smoothing; the result carries the lap's own gradient (the smoothing's dependence taken
    out through the KKT sensitivity). It agrees with central differences of two solves to 2%
    (measured 0.25% and 0.18% with steps 0.001 and 0.02; the lap bends where a motor's
    regeneration saturates, so wider steps are biased: 1.5% at 0.002, 5% at 0.004), where the
    objective's gradient differs from the lap's by more than 10% (the correction is needed:
    here the lap gradient is small, the regeneration re-balancing most of the braking)."""
    centre = braking_problem.solve({"brake_balance": 0.72})
    assert centre.success, centre.status
    for name, h in (("brake_balance", 0.001), ("gear_ratio", 0.02)):
        x0 = centre.design[name]
        hi = braking_problem.solve({**centre.design, name: x0 + h}, warm_start=centre)
        lo = braking_problem.solve({**centre.design, name: x0 - h}, warm_start=centre)
        assert hi.success and lo.success
        fd = (hi.lap_time_s - lo.lap_time_s) / (2 * h)
        assert centre.gradient[name] == pytest.approx(fd, rel=0.02)
        if name == "brake_balance":  # the smoothing's share is large here: the correction counts
            fd_objective = (hi.objective - lo.objective) / (2 * h)
            assert abs(fd_objective - fd) > 0.1 * abs(fd)


def test_brake_balance_has_an_interior_best(braking_problem):
    """The friction brakes' fixed balance matters: too far rear (0.50) and too far front
    (0.72) both cost lap time here, so the lap-time gradient changes sign in between (the
    regeneration of the four motors re-balances the braking until a motor saturates)."""
    rear = braking_problem.solve({"brake_balance": 0.50})
    front = braking_problem.solve({"brake_balance": 0.72}, warm_start=rear)
    assert rear.success and front.success
    assert rear.gradient["brake_balance"] < 0 < front.gradient["brake_balance"]


def test_every_ipopt_attempt_is_recorded(car, tmp_path):
    """With the adaptive barrier a failed first run is retried with the monotone update; both
    runs are in ``attempts`` and ``iterations`` is their total (a long failing first attempt
    used to be invisible). An iteration cap of 3 makes both runs fail deterministically."""
    problem = fm.LapTimeProblem(car, "straight:100", spacing=10.0, mu_strategy="adaptive",
                                max_iter=3)
    result = problem.solve()
    assert [a["mu_strategy"] for a in result.attempts] == ["adaptive", "monotone"]
    assert all(a["status"] == "Maximum_Iterations_Exceeded" for a in result.attempts)
    assert result.iterations == sum(a["iterations"] for a in result.attempts) == 6
    assert sum(a["seconds"] for a in result.attempts) <= result.solve_time_s + 0.01
    assert result.to_dict()["attempts"] == [dict(a) for a in result.attempts]
    result.save(tmp_path / "r")
    assert fm.LapTimeResult.load(tmp_path / "r").attempts == result.attempts
    one = fm.LapTimeProblem(car, "straight:100", spacing=10.0, max_iter=3).solve()
    assert [a["mu_strategy"] for a in one.attempts] == ["monotone"]  # the default: one run
    assert one.iterations == one.attempts[0]["iterations"] == 3


def test_the_warm_start_radius_is_a_trust_region(skidpad_problem, skidpad_result):
    """The primal-dual warm-start radius starts at WARM_RADIUS (= WARM_NEAR), shrinks below
    an abandoned start's distance (x 0.7, never below WARM_NEAR), widens 1.5-fold after a
    quick success near its edge (never past WARM_FAR) and not after a slow one; a same-mesh
    neighbour beyond it starts from the QSS guess, one inside it warm."""
    from fullmodel.ocp.ladder import WARM_FAR, WARM_NEAR, WARM_RADIUS

    ladder = skidpad_problem.ladder
    saved = ladder.warm_radius
    try:
        assert WARM_RADIUS == WARM_NEAR
        ladder.warm_radius = 0.1
        ladder.learn(0.2, False, 20, 20)
        assert ladder.warm_radius == pytest.approx(0.07)
        ladder.learn(0.03, False, 20, 20)
        assert ladder.warm_radius == WARM_NEAR
        ladder.learn(0.045, True, 11, 20)  # slow: no change
        assert ladder.warm_radius == WARM_NEAR
        ladder.learn(0.045, True, 6, 20)
        assert ladder.warm_radius == pytest.approx(1.5 * WARM_NEAR)
        for _ in range(10):
            ladder.learn(ladder.warm_radius, True, 3, 20)
        assert ladder.warm_radius == WARM_FAR
        ladder.warm_radius = 0.1
        beyond = skidpad_problem.solve({"cog_to_front_axle": 1.45}, warm_start=skidpad_result)
        assert beyond.attempts[0]["distance"] > 0.1
        assert beyond.success and [a["start"] for a in beyond.attempts] == ["qss"]
        inside = skidpad_problem.solve({"cog_to_front_axle": 1.53}, warm_start=skidpad_result)
        assert inside.attempts[0]["distance"] < 0.1
        assert inside.success and inside.attempts[0]["start"] == "warm"
    finally:
        ladder.warm_radius = saved

"""Slow lap-time checks (minutes): run with ``pytest -m slow`` (CI runs them in their own step)."""

from __future__ import annotations

import pytest

import fullmodel as fm

pytestmark = pytest.mark.slow


def test_halving_the_mesh_changes_the_default_circuit_lap_by_less_than_0_2_percent():
    car = fm.load_vehicle()
    coarse = fm.LapTimeProblem(car, "chicane-circuit", spacing=20.0).solve()
    fine = fm.LapTimeProblem(car, "chicane-circuit", spacing=10.0).solve(warm_start=coarse)
    assert coarse.success and fine.success
    # measured 0.05% (65.246 s at 20 m, 65.278 s at 10 m, Hermite-Simpson)
    assert fine.lap_time_s == pytest.approx(coarse.lap_time_s, rel=2e-3)


@pytest.mark.parametrize("circuit", ["norisring", "catalunya", "monza", "nuerburgring"])
def test_real_circuits_solve_cold_with_steering_a_driver_could_apply(circuit):
    """Every built-in real circuit solves cold at the default mesh (Hermite-Simpson 20 m), and
    the steering input as applied (nodes and midpoints) varies at most 1.5x as much as the
    kinematic steering of the racing line (measured 0.87 / 1.34 / 1.33 / 1.29x; without the
    control smoothing 1.3-2.4x)."""
    problem = fm.LapTimeProblem(fm.load_vehicle(), circuit, spacing=20.0)
    result = problem.solve()
    assert result.status == "Solve_Succeeded"
    assert problem.steering_smoothness(result)["ratio"] <= 1.5


def test_control_smoothing_costs_less_than_0_05_percent_of_the_lap():
    """The smoothing term moves the lap by less than 0.05% (measured 0.009% on Norisring)."""
    car = fm.load_vehicle()
    smooth = fm.LapTimeProblem(car, "norisring", spacing=20.0).solve()
    raw = fm.LapTimeProblem(car, "norisring", spacing=20.0, control_rate_weight=0.0).solve()
    assert smooth.success and raw.success
    assert smooth.lap_time_s == pytest.approx(raw.lap_time_s, rel=5e-4)


def test_designs_that_park_a_wheel_on_the_tire_files_fzmin_solve_cold():
    """Two Norisring designs proposed by samplers (front ARB 0 / rear 6.65, and 1.38 / 4.42)
    unload an inner wheel at the hairpin to the tire file's FZMIN (100 N), where TNO's
    low-load factors of Mx and My have a kink: with the kink IPOPT cycled across it for 1,500
    iterations (the dual infeasibility stuck at 6.5e-5, the lap converged). With the model's
    C2 blend (ModelOptions.tire_low_load_blend) both solve cold from the QSS guess in the
    iterations of a typical design (measured 43 and 32; typical cold solves take 30-50)."""
    designs = (
        dict(antiroll_scale_front=0.0, antiroll_scale_rear=6.65301,
             cog_to_front_axle=1.56844, power_rear_kw=117.771),
        dict(antiroll_scale_front=1.3810, antiroll_scale_rear=4.4187,
             cog_to_front_axle=1.73113, power_rear_kw=93.036),
    )
    problem = fm.LapTimeProblem(
        fm.load_vehicle(), "norisring", design_variables=tuple(designs[0]), spacing=20.0
    )
    fzmin = problem.model.tires[0].parameters.ranges["FZMIN"]
    for design in designs:
        result = problem.solve(design)
        assert result.status == "Solve_Succeeded", (design, result.status)
        assert result.iterations <= 100
        loads = result.trajectory[[f"fz_{c}" for c in ("fr", "fl", "rr", "rl")]].to_numpy()
        # the design exercises the blend: a wheel's load comes within 20% of FZMIN
        assert loads.min() < 1.2 * fzmin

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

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

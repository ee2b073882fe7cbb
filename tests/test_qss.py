"""Quasi-steady-state lap simulation: limits, profiles, speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fullmodel as fm
from fullmodel.qss import envelope, qss_lap


@pytest.fixture(scope="module")
def car():
    return fm.load_vehicle()


@pytest.fixture(scope="module")
def env(car):
    return envelope(car)


def test_skidpad_speed_is_the_lateral_limit(car, env):
    track = fm.load_track("skidpad:40")
    result = qss_lap(car, track, env=env)
    v = result.speed.mean()
    ay_max = np.interp(v, env.speed, env.lateral)
    assert v**2 / 40.0 == pytest.approx(ay_max, rel=1e-3)  # fixed point of v^2 / R = a_y,max(v)
    assert result.lap_time_s == pytest.approx(track.length / v, rel=1e-3)


def test_envelope_is_physical(car, env):
    g = car.gravity
    # a slick-shod winged car: 1.5-2.5 g lateral at low speed, more with downforce
    assert 1.5 * g < env.lateral[0] < 2.5 * g
    assert env.lateral[-1] > env.lateral[0]
    # power-limited traction falls with speed; P_max / (m v) bounds it
    v = env.speed[-1]
    assert env.traction[-1] < 1000 * car.powertrain.total_power_kw / (500.0 * v)
    # top speed from N_max = n_b beta through the gear
    pt = car.powertrain
    n_max = pt.front.base_speed_rpm * pt.front.cpsr
    assert env.top_speed < n_max * 2 * math.pi / 60 / pt.front.gear_ratio * 0.3


def test_standing_start_profile_accelerates(car, env):
    track = fm.load_track("straight:500")
    result = qss_lap(car, track, env=env)
    assert result.speed[0] == pytest.approx(0.5)
    assert np.all(np.diff(result.speed) >= -1e-9)  # no braking needed on an open straight
    # independent reference: the same traction limit integrated in time (dv/dt = a(v), RK45
    # to 1e-10) instead of in distance. The QSS pass is first order in ds (explicit in v^2):
    # 0.17% short on the 2 m nodes, and it converges to the ODE on a fine grid.
    from scipy.integrate import solve_ivp

    def end(t, y):
        return y[0] - 500.0

    end.terminal = True
    sol = solve_ivp(lambda t, y: [y[1], np.interp(y[1], env.speed, env.traction)], (0, 200),
                    [0.0, 0.5], events=end, rtol=1e-10, atol=1e-10, max_step=0.01)
    t_ode = float(sol.t_events[0][0])
    assert result.lap_time_s == pytest.approx(t_ode, rel=5e-3)
    fine = qss_lap(car, track, s=np.linspace(0.0, 500.0, 20001), env=env)
    assert fine.lap_time_s == pytest.approx(t_ode, rel=1e-4)


def test_circuit_profile_respects_the_cornering_limit(car, env):
    track = fm.load_track("chicane-circuit")
    result = qss_lap(car, track, env=env)
    kappa = np.abs(track.curvature_at(result.s))
    ay_max = np.interp(result.speed, env.speed, env.lateral)
    assert np.all(result.speed**2 * kappa <= ay_max * (1 + 1e-3))
    assert 55.0 < result.lap_time_s < 90.0

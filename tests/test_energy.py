"""Energy per lap: the loss model, the energy state of energy-limited laps, dT/dE, the balance."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fullmodel as fm
from fullmodel.energy import EnergyError, LossModel, motor_losses
from fullmodel.laptime import LapTimeResult, ProblemError
from fullmodel.powertrain import RPM_TO_RAD_S
from fullmodel.track import track_from_points

CORNERS = ("fr", "fl", "rr", "rl")


@pytest.fixture(scope="module")
def car():
    return fm.load_vehicle()


@pytest.fixture(scope="module")
def skidpad():
    """A 25 m circle 2 m wide (as in test_laptime): the car drives the centre line at the
    cornering limit, or slower when the energy is short."""
    a = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    w = np.full(len(a), 1.0)
    return track_from_points(
        25 * np.sin(a), 25 * (1 - np.cos(a)), w, w, name="narrow-skidpad", closed=True,
        smoothing=0.0,
    )


@pytest.fixture(scope="module")
def free_lap(car, skidpad):
    return fm.LapTimeProblem(car, skidpad, spacing=5.0, scheme="trapezoidal").solve()


@pytest.fixture(scope="module")
def limited(car, skidpad, free_lap):
    # 0.55: on the skidpad the free lap is grip-limited with power to spare, so its energy is
    # not unique (brakes may drag at no cost in time: 0.478 MJ where 0.332 MJ make the same
    # lap); the bound has to be below what the fastest lap needs at least
    budget = 0.55 * free_lap.energy_per_lap_mj
    problem = fm.LapTimeProblem(
        car, skidpad, spacing=5.0, scheme="trapezoidal", energy_per_lap_mj=budget
    )
    return problem, problem.solve(), budget


def test_loss_model_efficiency_at_the_rated_point():
    """At peak torque and base speed the motor loses copper + iron + windage shares of its
    rating (the definition of the coefficients): 5% + 1.5% + 0.5% of 100 kW."""
    p_kw, n_b = 100.0, 4000.0
    t_b = 1000.0 * p_kw / (n_b * RPM_TO_RAD_S)
    copper, iron, windage = (float(x) for x in motor_losses(t_b, n_b, p_kw, n_b, LossModel()))
    assert copper == pytest.approx(5000.0, rel=1e-6)
    # iron and windage see a smooth |omega| (1e-2 rad/s wide): 1e-6 relative at 419 rad/s
    assert iron == pytest.approx(1500.0, rel=1e-6)
    assert windage == pytest.approx(500.0, rel=1e-6)
    # half torque at half speed: copper / 4, iron / 2, windage / 8
    c2, i2, w2 = (float(x) for x in motor_losses(t_b / 2, n_b / 2, p_kw, n_b, LossModel()))
    assert (c2, i2, w2) == pytest.approx((1250.0, 750.0, 62.5), rel=1e-6)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(copper_share=-0.1), "LossModel.copper_share = -0.1; expected a share in [0, 0.5)"),
        (dict(inverter_efficiency=1.2), "LossModel.inverter_efficiency = 1.2; expected (0.5, 1]"),
    ],
)
def test_bad_loss_model(kwargs, message):
    with pytest.raises(EnergyError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[")):
        LossModel(**kwargs)


@pytest.mark.parametrize("budget", [0.0, -1.0, float("nan"), "lots"])
def test_bad_budget_is_refused(car, budget):
    with pytest.raises(ProblemError, match="energy_per_lap_mj = .*; expected a number of MJ > 0"):
        fm.LapTimeProblem(car, "straight:100", spacing=10.0, energy_per_lap_mj=budget)


def test_budget_on_a_problem_without_energy_bound_is_refused(car):
    problem = fm.LapTimeProblem(car, "straight:100", spacing=10.0)
    with pytest.raises(ProblemError, match="built without an energy bound"):
        problem.solve(energy_per_lap_mj=1.0)


def test_free_lap_reports_its_energy(free_lap):
    e = free_lap.energy
    assert free_lap.success
    assert e["energy_per_lap_mj"] > 0 and e["losses_mj"] > 0
    # identities of the report: net = drawn - regenerated = mechanical + losses (1e-12: sums
    # of the same quadrature)
    assert e["energy_per_lap_mj"] == pytest.approx(e["drawn_mj"] - e["regenerated_mj"], rel=1e-9)
    assert e["energy_per_lap_mj"] == pytest.approx(
        e["mechanical_drive_mj"] - e["mechanical_regen_mj"] + e["losses_mj"], rel=1e-9
    )
    assert "budget_mj" not in e


def test_energy_limited_lap_uses_its_budget_and_is_slower(limited, free_lap):
    _, result, budget = limited
    assert result.success, result.status
    assert result.lap_time_s > free_lap.lap_time_s + 1e-3
    e = result.energy
    # the bound is active: the energy state ends on the budget (IPOPT's tolerance, 1e-6 MJ)
    assert e["state_end_mj"] == pytest.approx(budget, abs=1e-6)
    # and the reported energy is the same quadrature as the state (1e-6 MJ)
    assert e["energy_per_lap_mj"] == pytest.approx(budget, abs=1e-6)
    assert e["dlap_denergy_s_per_mj"] < 0


def _sdot(traj, track):
    kap = track.curvature_at(traj["s"].to_numpy())
    return (traj.vx * np.cos(traj.chi) - traj.vy * np.sin(traj.chi)) / (1 - traj.n * kap)


def test_energy_balance_of_a_solved_lap(limited, car, skidpad):
    """Battery energy (the NLP's energy state) = mechanical work of the motors at the wheels
    + motor and inverter losses - what regeneration returns, each recomputed here from the
    trajectory alone: the motors' power as torque x the wheel's spin relative to the body
    (not the model's generalised-force power that the state integrates) and the losses from
    the loss model's formulas restated in numpy. 1e-6 of the energy flows: the NLP's
    defects are met to ~1e-9 and both sides use the trapezoidal rule on the same nodes."""
    problem, result, _ = limited
    traj = result.trajectory
    mech = np.zeros(len(traj))
    for c in CORNERS:
        delta = traj[f"steer_angle_{c}"]
        rel = traj[f"omega_{c}"] + np.sin(delta) * traj.roll_rate - np.cos(delta) * traj.pitch_rate
        mech += traj[f"torque_{c}"] * rel
    np.testing.assert_allclose(mech, traj.power_motor, rtol=1e-9, atol=1e-6 * np.abs(mech).max())
    p = problem.model.params(result.design)
    ratings, speeds = (np.asarray(x).ravel() for x in problem.model.motor_rating(p))
    lm = LossModel()
    losses = np.zeros(len(traj))
    for i, c in enumerate(CORNERS):
        pmax, wb = 1000 * ratings[i], speeds[i] * 2 * math.pi / 60
        tb = pmax / wb
        w = np.sqrt((traj[f"motor_speed_rpm_{c}"] * 2 * math.pi / 60) ** 2 + 1e-4)
        losses += (
            lm.copper_share * pmax * (traj[f"motor_torque_{c}"] / tb) ** 2
            + lm.iron_share * pmax * w / wb
            + lm.windage_share * pmax * (w / wb) ** 3
        )
    electrical = mech + losses
    battery = electrical + (1 - lm.inverter_efficiency) * np.sqrt(electrical**2 + 2000.0**2)
    per_m = battery / _sdot(traj, skidpad)
    h = np.diff(np.append(traj.s, skidpad.length))
    rate = np.append(per_m, per_m[0])
    energy = float(np.sum(0.5 * (rate[:-1] + rate[1:]) * h)) / 1e6
    mech_rate = np.append(mech / _sdot(traj, skidpad), mech[0] / _sdot(traj, skidpad)[0])
    mech_work = float(np.sum(0.5 * (mech_rate[:-1] + mech_rate[1:]) * h)) / 1e6
    e = result.energy
    flows = e["drawn_mj"] + e["regenerated_mj"]
    assert energy == pytest.approx(e["state_end_mj"], abs=1e-6 * flows)
    assert mech_work == pytest.approx(e["mechanical_drive_mj"] - e["mechanical_regen_mj"],
                                      abs=1e-6 * flows)
    assert e["state_end_mj"] == pytest.approx(
        mech_work + e["losses_mj"], abs=1e-6 * flows
    )


def test_slope_agrees_with_central_differences(limited):
    """dT/dE of the solve against two solves at +-2% of the budget: within 2% (the skidpad's
    lap is a smooth function of the energy: one steady state per budget)."""
    problem, result, budget = limited
    slope = result.energy["dlap_denergy_s_per_mj"]
    hi = problem.solve(energy_per_lap_mj=1.02 * budget, warm_start=result)
    lo = problem.solve(energy_per_lap_mj=0.98 * budget, warm_start=result)
    assert hi.success and lo.success
    fd = (hi.lap_time_s - lo.lap_time_s) / (0.04 * budget)
    assert slope == pytest.approx(fd, rel=0.02)
    assert hi.energy["budget_mj"] == pytest.approx(1.02 * budget)


def test_energy_limited_result_saves_and_loads(tmp_path, limited):
    _, result, _ = limited
    result.save(tmp_path / "lap")
    back = LapTimeResult.load(tmp_path / "lap")
    assert back.energy == result.energy
    assert back.energy_per_lap_mj == result.energy_per_lap_mj


def test_free_problem_is_built_without_the_energy_state(car, skidpad, free_lap):
    """No bound, no state: the node function and the decision vector are those of a lap
    without energy, so such laps are unchanged (bench/electric_unchanged.py measures it)."""
    problem = fm.LapTimeProblem(car, skidpad, spacing=5.0, scheme="trapezoidal")
    assert problem.node.name_out() == ["dxds", "dtds", "g"]
    limited = fm.LapTimeProblem(
        car, skidpad, spacing=5.0, scheme="trapezoidal", energy_per_lap_mj=1.0
    )
    assert limited.node.name_out() == ["dxds", "dtds", "deds", "g"]
    free_layout, limited_layout = problem.solvers.get(())[1], limited.solvers.get(())[1]
    n_intervals = problem.n_intervals
    assert len(limited_layout.lbg) == len(free_layout.lbg) + n_intervals
    lbx_free, _ = problem.transcription.bounds(free_layout.layout, (), {})
    lbx_limited, _ = limited.transcription.bounds(limited_layout.layout, (), {})
    assert len(lbx_limited) == len(lbx_free) + n_intervals + 1
    assert len(free_lap.raw["x"]) == len(lbx_free)

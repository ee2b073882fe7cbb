"""Energy as a design question: the energy budget in a spec, as a design axis, the front of
lap time against energy, the report and the what-if on it."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from specs import campaign_spec

from campaigns.errors import CampaignError
from campaigns.spec import ENERGY_AXIS, load_spec, preset_specs
from campaigns.table import TARGET, pareto_front


def write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


AXIS = {"gear_ratio": [6.0, 10.0], ENERGY_AXIS: [1.2, 1.6]}


def test_energy_axis_and_budget_load(tmp_path):
    spec = load_spec(write(tmp_path, campaign_spec(design=AXIS)))
    assert spec.energy_axis.low == 1.2 and spec.energy_axis.high == 1.6
    assert spec.energy_limited and spec.energy_per_lap_mj is None
    fixed = load_spec(
        write(tmp_path, campaign_spec(evaluator={"energy_per_lap_mj": 1.4}), "f.toml"))
    assert fixed.energy_per_lap_mj == 1.4 and fixed.energy_axis is None
    free = load_spec(write(tmp_path, campaign_spec(), "g.toml"))
    assert not free.energy_limited
    # campaigns from before energy keep their fingerprint: no energy field in it
    assert "energy_per_lap_mj" not in free.fingerprint() and free.fingerprint() != (
        fixed.fingerprint())


@pytest.mark.parametrize("kwargs, message", [
    (dict(design={"gear_ratio": [6.0, 10.0], ENERGY_AXIS: [0.0, 1.0]}),
     "design.energy_budget_mj.low: expected a finite number > 0, got 0.0"),
    (dict(design={"gear_ratio": [6.0, 10.0], ENERGY_AXIS: [2.0, 1.0]}),
     "design.energy_budget_mj: `low < high` must hold, but got low=2, high=1"),
    (dict(design={"gear_ratio": [6.0, 10.0], ENERGY_AXIS: 3.0}),
     "design.energy_budget_mj: expected [low, high] in MJ per lap, got 3.0"),
    (dict(evaluator={"energy_per_lap_mj": -1.0}),
     "evaluator.energy_per_lap_mj: expected a finite number > 0, got -1.0"),
    (dict(design=AXIS, evaluator={"energy_per_lap_mj": 1.4}),
     "evaluator.energy_per_lap_mj: the energy budget is also a design axis"),
])
def test_bad_energy_fields(tmp_path, kwargs, message):
    path = write(tmp_path, campaign_spec(**kwargs))
    with pytest.raises(CampaignError) as exc:
        load_spec(path)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_the_energy_preset_loads():
    spec = load_spec(preset_specs()["paper-energy-pareto"])
    assert spec.energy_axis is not None and spec.track_name == "nuerburgring"
    assert {d.name for d in spec.design} == {"base_speed_rpm", "cpsr", "gear_ratio", ENERGY_AXIS}


def _check_front(frame, front):
    """Non-dominated (no feasible trial is at least as good in both and better in one) and
    monotone (energy rising, lap falling strictly along it)."""
    feas = frame[frame["feasible"] & frame["energy_per_lap_mj"].notna()]
    for _, p in front.iterrows():
        better = feas[(feas["energy_per_lap_mj"] <= p["energy_per_lap_mj"])
                      & (feas[TARGET] <= p[TARGET])
                      & ((feas["energy_per_lap_mj"] < p["energy_per_lap_mj"])
                         | (feas[TARGET] < p[TARGET]))]
        assert better.empty, (p.to_dict(), better)
    assert np.all(np.diff(front["energy_per_lap_mj"].to_numpy()) > 0)
    assert np.all(np.diff(front[TARGET].to_numpy()) < 0)
    # and complete: every feasible trial off the front is dominated by one on it
    off = feas.drop(front.index)
    for _, q in off.iterrows():
        assert ((front["energy_per_lap_mj"] <= q["energy_per_lap_mj"])
                & (front[TARGET] <= q[TARGET])).any()


def test_pareto_front_of_random_trials():
    rng = np.random.default_rng(3)
    n = 200
    energy = rng.uniform(10, 16, n)
    lap = 120 - 1.5 * energy + rng.normal(0, 1.0, n)
    feasible = rng.random(n) > 0.1
    frame = pd.DataFrame({"energy_per_lap_mj": energy, TARGET: lap, "feasible": feasible})
    frame.loc[5, "energy_per_lap_mj"] = np.nan  # a trial from before energy was reported
    frame.loc[[7, 8], ["energy_per_lap_mj", TARGET]] = [[12.0, 90.0], [12.0, 90.0]]  # a tie
    frame.loc[[7, 8], "feasible"] = True
    front = pareto_front(frame)
    assert 3 <= len(front) < n / 4
    _check_front(frame, front)
    assert not (frame.loc[~frame["feasible"]].index.isin(front.index)).any()


@pytest.mark.slow
def test_energy_axis_campaign_front_report_and_whatif(tmp_path):
    """A real campaign with the energy budget as a design axis (the short track, coarse mesh,
    6 solves, the budget the only axis): every trial carries its energy and dT/dE as the
    axis's gradient, the front is non-dominated and monotone, the report draws it, the
    what-if trades lap for energy."""
    from campaigns.campaign import run_campaign
    from campaigns.table import trials_frame
    from campaigns.whatif import whatif

    # the budget alone (with a design variable beside it the random designs' spread hides
    # the trade: one trial can beat all others in both); no refinement (more energy is faster)
    path = write(tmp_path, campaign_spec(
        "energy", solves=6, design={ENERGY_AXIS: [1.2, 1.6]}, sampler="random", seed=2,
        evaluator={"time_limit_s": 300}, refine_top=0))
    folder = run_campaign(path, root=tmp_path / "run", workers=1, report=True)
    from campaigns.campaign import load_study

    study = load_study(folder)
    frame = trials_frame(study, folder.spec)
    solved = frame[frame["feasible"]]
    assert len(solved) >= 5, frame[["trial", "outcome"]]
    # the bound is met (the solve's energy state ends on its budget, 1e-4 MJ) or not active
    assert (solved["energy_per_lap_mj"] <= solved[ENERGY_AXIS] + 1e-4).all()
    # more energy never costs time; an inactive bound's slope is 0 up to the interior point's
    # residual (measured up to 1e-5 s/MJ where active ones are -0.005 to -0.2)
    assert (solved["dlap_denergy_s_per_mj"] <= 1e-4).all()
    grads = [t.user_attrs["gradient"] for t in study.trials if "gradient" in t.user_attrs]
    assert all(ENERGY_AXIS in g for g in grads)
    front = pareto_front(frame)
    assert len(front) >= 2
    _check_front(frame, front)
    page = (folder.root / "report" / "index.html").read_text()
    assert "pareto.png" in page and (folder.root / "report" / "pareto.png").is_file()
    out = whatif(folder.root, **{ENERGY_AXIS: "1.3"})
    assert len(out["energy_trade"]) == 5 and np.isfinite(out["dlap_denergy_s_per_mj"])
    best = solved.sort_values(TARGET).iloc[0]
    assert out["best_energy_per_lap_mj"] == pytest.approx(best["energy_per_lap_mj"])

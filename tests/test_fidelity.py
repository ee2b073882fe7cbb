"""Multi-fidelity screening (explore.fidelity, ``SurrogateSampler(low_fidelity=...)``) on analytic
functions with a known cheap-to-costly relation, and the campaign's fidelity summary."""

from __future__ import annotations

import math

import numpy as np
import optuna
import pytest
import torch

import explore
from campaigns.fidelity import fidelity_summary
from explore.fidelity import PriorMeanModel, calibrate

optuna.logging.set_verbosity(optuna.logging.ERROR)

OPT = np.array([0.3, -0.4, 0.55])
SPACE = {"x0": (-1.0, 1.0), "x1": (-1.0, 1.0), "x2": (-1.0, 1.0)}
W = np.array([1.0, 3.0, 10.0])


def costly(p):
    x = np.array([p[n] for n in SPACE])
    return 2.0 + float((W * (x - OPT) ** 2).sum())


def costly_with_gradient(p):
    x = np.array([p[n] for n in SPACE])
    return costly(p), dict(zip(SPACE, (2 * W * (x - OPT)).tolist(), strict=True))


def affine_cheap(p):
    """Exactly 0.5 costly + 7: the cheap model ranks designs as the costly one does."""
    return 0.5 * costly(p) + 7.0


def test_calibrate_known_answers():
    g = np.linspace(0.0, 1.0, 8)
    a, b = calibrate(g, 0.5 * g + 1.0, prior_weight=0.0)  # plain least squares: exact
    assert a == pytest.approx(1.0, abs=1e-12) and b == pytest.approx(0.5, abs=1e-12)
    # shrunk towards b = 1 with the weight of two results: b = (Sgy + k) / (Sgg + k),
    # k = 2 Sgg / n, so b = (0.5 + 2/8) / (1 + 2/8) = 0.6
    a, b = calibrate(g, 0.5 * g + 1.0)
    assert b == pytest.approx(0.6, abs=1e-12)
    assert a == pytest.approx(np.mean(0.5 * g + 1.0) - 0.6 * g.mean(), abs=1e-12)
    # a cheap model that ranks designs the other way round is no prior: slope 0, the mean
    a, b = calibrate(g, -3.0 * g)
    assert b == 0.0 and a == pytest.approx(np.mean(-3.0 * g))
    assert calibrate([], []) == (0.0, 1.0)


def test_prior_mean_model_adds_its_parts_in_numpy_and_torch():
    import pandas as pd

    from surrogates import DesignBox
    from surrogates.gek import GradientGP

    box = DesignBox.from_bounds({"u": (0.0, 1.0), "v": (0.0, 1.0)})
    rng = np.random.default_rng(0)
    X = rng.random((20, 2))
    cheap = GradientGP(box, target="y", gradients=False).fit(
        pd.DataFrame({"u": X[:, 0], "v": X[:, 1], "y": np.sin(3 * X[:, 0]) + X[:, 1]}))
    resid = GradientGP(box, target="y", gradients=False).fit(
        pd.DataFrame({"u": X[:10, 0], "v": X[:10, 1], "y": 0.1 * X[:10, 0]}))
    m = PriorMeanModel(cheap, a=1.5, b=0.7, residual=resid)
    U = rng.random((7, 2))
    mu, sd = m.predict_unit(U)
    mg, sg = cheap.predict_unit(U)
    mr, sr = resid.predict_unit(U)
    assert np.allclose(mu, 1.5 + 0.7 * mg + mr, atol=1e-12)
    assert np.allclose(sd, np.sqrt(sr**2 + (0.7 * sg) ** 2), atol=1e-12)
    with torch.no_grad():
        tm, ts = m.torch_predict(torch.as_tensor(U))
    assert np.allclose(tm.numpy(), mu, atol=1e-10) and np.allclose(ts.numpy(), sd, atol=1e-10)


def test_first_costly_design_is_the_cheap_models_best():
    """With an exact affine cheap model the first costly design (no costly result yet) is the
    cheap GP's minimiser: a GP on 40 random values of a 3-D quadratic locates the minimum to a
    few hundredths of the box, where a random start-up point lies ~0.6 away on average."""
    smp = explore.SurrogateSampler(SPACE, seed=3, low_fidelity=affine_cheap)
    study = optuna.create_study(sampler=smp)
    trial = study.ask(explore.as_distributions(SPACE))
    x = np.array([trial.params[n] for n in SPACE])
    assert np.linalg.norm((x - OPT) / 2.0) < 0.05, x
    rec = study.trials[0].system_attrs["chicane:fidelity"]
    assert rec["evals"] == smp.multi_fidelity.cheap.n_evals >= 40  # the start design is counted
    assert rec["value"] == pytest.approx(affine_cheap(trial.params), rel=1e-12)


def test_shifted_cheap_model_with_gradients_reaches_the_costly_optimum():
    """The cheap model's optimum is 0.1 off the costly one (in x0 and x2): the residual model
    (gradient-enhanced) must move the search there. After 10 costly evaluations the regret is
    below 1e-3, 0.01% of the value range (~13.6) -- a value the prior alone, without the residual
    model, does not reach (measured: regret 0.105 after 10 evaluations; without the cheap
    fidelity, the gradient-enhanced GP after a random start-up: 2.94)."""
    def shifted_cheap(p):
        q = dict(p)
        q["x0"] += 0.1
        q["x2"] -= 0.1
        return 0.8 * costly(q) + 3.0

    study = explore.minimize(costly_with_gradient, SPACE, 10, seed=0, sampler=explore.
                             SurrogateSampler(SPACE, seed=0, low_fidelity=shifted_cheap))
    assert study.best_value - 2.0 < 1e-3, study.best_value
    assert {t.system_attrs["chicane:proposal"] for t in study.trials} == {"multi-fidelity"}


def affine_cheap_with_gradient(p):
    v, g = costly_with_gradient(p)
    return 0.5 * v + 7.0, {k: 0.5 * x for k, x in g.items()}


@pytest.mark.parametrize("log_warp", [False, True])
def test_a_cheap_fidelity_with_gradients_gives_a_gradient_enhanced_cheap_model(log_warp):
    """A cheap fidelity that returns ``(value, gradient)`` (the coarse-mesh solve) gives a
    gradient-enhanced cheap GP: its posterior mean's gradient at the start designs equals the
    given gradient (the GEK conditions on it; on the log scale, by the chain rule
    dv / (v - lo + delta)), to 2% of the gradients' scale (the fit's small noise term)."""
    from explore.fidelity import CheapFidelity
    from surrogates import DesignBox

    box = DesignBox.from_bounds(SPACE)
    names = list(SPACE)

    def to_params(u):
        return dict(zip(names, box.from_unit(np.atleast_2d(u))[0].tolist(), strict=True))

    cheap = CheapFidelity(affine_cheap_with_gradient, box, n_start=6, entropy=0)
    cheap.log_warp = log_warp
    cheap.start(to_params)
    gp = cheap.model()
    assert cheap.has_gradients and gp.metadata["used_gradients"]
    X = box.from_unit(np.array(cheap.U))
    G = np.array(cheap.G)
    if log_warp:
        lo, delta = cheap.warp_params
        G = G / (np.array(cheap.y) - lo + delta)[:, None]
    assert np.abs(gp.gradient(X) - G).max() < 0.02 * np.abs(G).max()
    # a value-only one in the same store is a plain GP
    plain = CheapFidelity(affine_cheap, box, n_start=6, entropy=0)
    plain.start(to_params)
    assert not plain.has_gradients and not plain.model().metadata["used_gradients"]


def test_with_cheap_gradients_six_cheap_values_locate_the_optimum():
    """Six cheap start designs in 3-D: with the cheap gradients (24 data) the first costly
    design lies within 0.15 of the optimum (unit box, median of 5 seeds; measured 0.11), where
    the same six values alone leave it ~0.4 away (measured median 0.39)."""
    dist = []
    for seed in range(5):
        smp = explore.SurrogateSampler(SPACE, seed=seed, low_fidelity=affine_cheap_with_gradient,
                                       low_fidelity_start=6, low_fidelity_local=0)
        trial = optuna.create_study(sampler=smp).ask(explore.as_distributions(SPACE))
        x = np.array([trial.params[n] for n in SPACE])
        dist.append(float(np.linalg.norm((x - OPT) / 2.0)))
    assert float(np.median(dist)) < 0.15, dist


def test_cheap_failures_are_counted_and_a_cheap_model_that_never_works_is_an_error():
    def half(p):
        if p["x0"] > 0.5:
            raise RuntimeError("no lap")
        return affine_cheap(p)

    smp = explore.SurrogateSampler(SPACE, seed=1, low_fidelity=half)
    study = explore.minimize(costly, SPACE, 3, seed=1, sampler=smp)
    assert len(study.trials) == 3 and smp.multi_fidelity.cheap.n_failed > 0
    assert study.trials[-1].system_attrs["chicane:fidelity"]["failed_total"] == \
        smp.multi_fidelity.cheap.n_failed

    def never(p):
        return math.nan

    study = optuna.create_study(sampler=explore.SurrogateSampler(
        SPACE, seed=1, low_fidelity=never, low_fidelity_name="qss"))
    with pytest.raises(explore.ExploreError, match="cheap fidelity 'qss' gave no value at 40 "
                                                   "of 40 start designs"):
        study.ask(explore.as_distributions(SPACE))


def test_fidelity_summary_counts_every_cheap_evaluation_and_measures_the_prediction():
    smp = explore.SurrogateSampler(SPACE, seed=2, low_fidelity=affine_cheap,
                                   low_fidelity_name="qss")
    study = explore.minimize(costly, SPACE, 6, seed=2, sampler=smp)
    fid = fidelity_summary(study)
    assert fid["cheap"]["fidelity"] == "qss"
    assert fid["cheap"]["evaluations"] == smp.multi_fidelity.cheap.n_evals
    assert fid["full"]["solves"] == 6
    p = fid["prediction"]
    # costly = 2 (cheap - 7) exactly: the calibration recovers it, R^2 = 1, tau = 1
    assert p["n"] == 6 and p["b"] == pytest.approx(2.0, rel=1e-9)
    assert p["a"] == pytest.approx(-14.0, rel=1e-9)
    assert p["r2"] == pytest.approx(1.0, abs=1e-9) and p["kendall_tau"] == pytest.approx(1.0)
    assert fidelity_summary(optuna.create_study()) is None


def _mf_campaign(tmp_path, name: str, solves: int, fidelities: list):
    """Run a one-worker surrogate campaign on the two-variable box with ``fidelities``; check
    that it completed ``solves`` trials, each proposed by the multi-fidelity model, and return
    ``(root, folder, trials)``."""
    from specs import TWO_VARIABLES, campaign_spec

    from campaigns.campaign import run_campaign
    from campaigns.folder import CampaignFolder

    spec = tmp_path / f"{name}.toml"
    spec.write_text(campaign_spec(name, solves=solves, design=TWO_VARIABLES, sampler="surrogate",
                                  seed=0, refine_top=0, fidelities=fidelities,
                                  evaluator={"time_limit_s": 300}))
    root = tmp_path / name
    run_campaign(spec, root=root, workers=1, progress=False, refine=False)
    folder = CampaignFolder.open(root)
    study = optuna.load_study(study_name=name, storage=folder.storage())
    trials = [t for t in study.trials if t.state.name == "COMPLETE"]
    assert len(trials) == solves
    assert {t.system_attrs["chicane:proposal"] for t in trials} == {"multi-fidelity"}
    return root, folder, trials


@pytest.mark.slow
def test_a_campaign_screens_with_the_qss_lap_and_reports_each_fidelity(tmp_path):
    """A real campaign with ``fidelities = ["qss", "full"]``: every proposal is made by the
    multi-fidelity model; the QSS value recorded with each trial is the QSS lap of its design
    (recomputed independently here); the report counts the solves of each fidelity."""
    import json

    from campaigns.report import write_report
    from fullmodel import apply_design, load_vehicle
    from fullmodel.qss import qss_lap
    from fullmodel.track import load_track

    root, _, trials = _mf_campaign(tmp_path, "mf", 3, ["qss", "full"])
    vehicle = apply_design(load_vehicle("yu2018-f3-electric"), {"mounting": "on-board"})
    track = load_track("chicane-short")
    for t in trials:
        q = qss_lap(apply_design(vehicle, t.params), track).lap_time_s
        assert t.system_attrs["chicane:fidelity"]["value"] == pytest.approx(q, rel=1e-12)
    page = write_report(root, solve_preset=False)
    fid = json.loads((page.parent / "fidelities.json").read_text())
    assert fid["full"]["solves"] == 3
    assert fid["cheap"]["fidelity"] == "qss"
    # the start design (max(10 d, 40) = 40) plus the cheap value at each costly design
    assert fid["cheap"]["evaluations"] >= 40 + 2
    assert fid["prediction"]["n"] == 3
    assert "<h2>Fidelities</h2>" in page.read_text()


@pytest.mark.slow
def test_a_campaign_screens_with_the_coarse_solve_and_its_gradients(tmp_path):
    """A real campaign with ``fidelities = ["coarse", "full"]``: the coarse solve returns the
    gradient in every design variable (what makes the cheap GP gradient-enhanced), the coarse
    lap recorded with each trial is the lap of a cold coarse solve of its design (to 1e-4
    relative: warm and cold starts meet at IPOPT's tolerance), and the report counts at least
    the start design of ceil(10 d / (d + 1)) = 7 coarse solves plus one per trial."""
    import json

    from specs import TWO_VARIABLES

    from campaigns.fidelity import cheap_lap
    from campaigns.report import write_report

    root, folder, trials = _mf_campaign(tmp_path, "mfc", 2, ["coarse", "full"])
    for t in trials:
        lap, grad = cheap_lap(folder.spec, "coarse")(t.params)  # a fresh one: a cold start
        assert set(grad) == set(TWO_VARIABLES)
        assert t.system_attrs["chicane:fidelity"]["value"] == pytest.approx(lap, rel=1e-4)
    fid = json.loads((write_report(root, solve_preset=False).parent /
                      "fidelities.json").read_text())
    assert fid["cheap"]["fidelity"] == "coarse" and fid["full"]["solves"] == 2
    assert fid["cheap"]["evaluations"] >= 7 + 2


def test_the_prior_is_used_when_it_explains_the_costly_results_and_not_otherwise():
    """The prior-mean model and the plain GP are compared by marginal likelihood: with an exact
    affine cheap model the prior is kept; with a cheap model unrelated to the costly one (a
    wave across x1, ~5 in amplitude against a quadratic) the plain GP is used, so that an
    uninformative cheap fidelity does not make the residual rougher than the objective."""
    def unrelated(p):
        return 5.0 * math.cos(7.0 * p["x1"]) + 2.0 * p["x0"]

    for cheap, used in ((affine_cheap, True), (unrelated, False)):
        smp = explore.SurrogateSampler(SPACE, seed=4, low_fidelity=cheap)
        study = explore.minimize(costly_with_gradient, SPACE, 8, seed=4, sampler=smp)
        assert study.trials[-1].system_attrs["chicane:fidelity"]["prior"] is used
        assert smp.multi_fidelity.last_calibration[2] == ("prior" if used else "plain")


def test_the_warm_started_coarse_lap_equals_a_cold_one(tmp_path):
    """The coarse fidelity warm-starts a solve from the nearest coarse solve before it when
    that one is close (``NEAR``); the lap and its gradient must be the cold solve's (the same
    NLP to IPOPT's tolerance: lap to 1e-4 relative, measured 2e-6; gradient to 2% of its
    largest component)."""
    from specs import POWERTRAIN, campaign_spec, write_spec

    from campaigns.fidelity import NEAR, cheap_lap
    from campaigns.spec import load_spec

    spec = load_spec(write_spec(tmp_path, campaign_spec(
        "cw", design=POWERTRAIN, sampler="surrogate", fidelities=["coarse", "full"],
        spacing=10.0)))
    warm = cheap_lap(spec, "coarse")
    first = {"base_speed_rpm": 6000.0, "cpsr": 3.0, "gear_ratio": 8.0}
    second = {"base_speed_rpm": 6300.0, "cpsr": 3.2, "gear_ratio": 8.3}
    unit = [(second[n] - first[n]) / (hi - lo) for n, (lo, hi) in POWERTRAIN.items()]
    assert np.sqrt(np.mean(np.square(unit))) < NEAR  # the second solve is a warm one
    warm(first)
    lap_w, grad_w = warm(second)
    lap_c, grad_c = cheap_lap(spec, "coarse")(second)
    assert lap_w == pytest.approx(lap_c, rel=1e-4)
    gw, gc = (np.array([g[n] for n in POWERTRAIN]) for g in (grad_w, grad_c))
    assert np.abs(gw - gc).max() <= 0.02 * np.abs(gc).max(), (gw, gc)

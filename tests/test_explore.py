"""The Optuna loop: space checks, the three outcomes, Sobol start, pending-trial penalty,
GP fallback, parallel workers and refinement, on analytic functions with known optima."""

from __future__ import annotations

import time
import warnings

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState
from scipy.stats import qmc

import explore

optuna.logging.set_verbosity(optuna.logging.ERROR)
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

CENTRE = {"a": 0.3, "b": -0.2, "c": 0.7}
SPACE = {"a": (-1.0, 1.0), "b": (-1.0, 1.0), "c": (0.1, 2.0, "log")}


def quad(p):
    """Convex quadratic with its minimum 1.0 at CENTRE (inside the box), with gradient."""
    g = {k: 2 * (p[k] - CENTRE[k]) * w for k, w in zip(CENTRE, (1.0, 2.0, 3.0), strict=True)}
    v = 1.0 + sum(w * (p[k] - CENTRE[k]) ** 2 for k, w in zip(CENTRE, (1.0, 2.0, 3.0),
                                                              strict=True))
    return v, g


def test_space_errors_name_the_variable():
    with pytest.raises(explore.ExploreError, match=r"'x': `low < high` \(finite\) must hold, "
                                                   r"but got low=2.0, high=1.0"):
        explore.minimize(lambda p: 0.0, {"x": (2, 1)}, 3)
    with pytest.raises(explore.ExploreError, match="non-empty"):
        explore.minimize(lambda p: 0.0, {}, 3)
    with pytest.raises(explore.ExploreError, match="'k': a log range needs low > 0"):
        explore.as_distributions({"k": (0.0, 1.0, "log")})
    with pytest.raises(explore.ExploreError, match="'z': expected"):
        explore.as_distributions({"z": "wide"})
    with pytest.raises(explore.ExploreError, match="sampler must be one of"):
        explore.minimize(lambda p: 0.0, {"x": (0, 1)}, 3, sampler="cmaes-ish")
    with pytest.raises(explore.ExploreError, match="n_trials"):
        explore.minimize(lambda p: 0.0, {"x": (0, 1)}, 0)


def test_three_outcomes_and_one_retry():
    calls = []

    def objective(p, attempt=0):
        calls.append((round(p["a"], 12), attempt))
        if p["a"] > 0.6:
            raise explore.Infeasible("too far right", value=5.0, violation=p["a"] - 0.6)
        if p["a"] < -0.6:
            raise explore.SolveFailed("diverged")  # fails on both attempts
        if p["b"] > 0.6 and attempt == 0:
            raise explore.SolveFailed("bad initial guess")  # the retry succeeds
        return quad(p)

    study = explore.minimize(objective, SPACE, 24, seed=1, sampler="random")
    states = {}
    for t in study.trials:
        if t.params["a"] > 0.6:
            assert t.state == TrialState.COMPLETE and t.value == 5.0
            assert t.constraints["violation"] == pytest.approx(t.params["a"] - 0.6)
            assert t.user_attrs["infeasible_reason"] == "too far right"
            states["infeasible"] = True
        elif t.params["a"] < -0.6:
            assert t.state == TrialState.FAIL and t.user_attrs["fail_reason"] == "diverged"
            assert t.user_attrs["attempts"] == 2
            states["fail"] = True
        else:
            assert t.state == TrialState.COMPLETE and t.constraints["violation"] == 0.0
            assert t.value == pytest.approx(quad(t.params)[0], rel=1e-12)
            assert set(t.user_attrs["gradient"]) == set(SPACE)
            assert t.user_attrs["attempts"] == (2 if t.params["b"] > 0.6 else 1)
            states["complete"] = True
    assert states == {"infeasible": True, "fail": True, "complete": True}
    # Each failed design was tried exactly twice, with attempts 0 then 1.
    failed = [round(t.params["a"], 12) for t in study.trials if t.state == TrialState.FAIL]
    for a in failed:
        assert [att for (x, att) in calls if x == a] == [0, 1]
    # The best trial is a feasible one even though infeasible trials have values too.
    assert explore.is_feasible(study.best_trial)


def test_non_finite_value_is_a_failure_not_a_value():
    study = explore.minimize(lambda p: float("nan"), {"x": (0, 1)}, 2, sampler="random", seed=0)
    assert all(t.state == TrialState.FAIL for t in study.trials)
    assert "non-finite" in study.trials[0].user_attrs["fail_reason"]


def test_sobol_start_up_design_is_the_scrambled_sobol_sequence():
    dists = explore.as_distributions(SPACE)
    smp = explore.SurrogateSampler(dists, seed=3, startup="sobol")
    study = explore.minimize(lambda p: quad(p)[0], SPACE, 8, seed=3, sampler=smp)
    box = explore.numeric_box(dists)
    U = box.to_unit(np.array([[t.params[n] for n in box.names] for t in study.trials]))
    ref = qmc.Sobol(d=3, scramble=True, seed=3).random_base2(5)[:8]
    np.testing.assert_allclose(U, ref, atol=1e-12)
    assert {t.system_attrs["chicane:proposal"] for t in study.trials} == {"sobol"}


def test_random_start_up_design_is_shared_by_workers_and_keyed_by_trial_number():
    """The default random start-up: two samplers with the campaign seed but different worker
    streams (``reseed_rng``, as campaign workers do) propose the same point for the same trial
    number, and the points of different trials differ, so parallel workers neither repeat
    each other's start-up designs nor skip any."""
    dists = explore.as_distributions(SPACE)
    box = explore.numeric_box(dists)
    designs = []
    for worker in (11, 12):
        smp = explore.SurrogateSampler(dists, seed=5)
        smp.reseed_rng(worker)
        study = explore.minimize(lambda p: quad(p)[0], SPACE, 6, seed=5, sampler=smp)
        designs.append(box.to_unit(np.array([[t.params[n] for n in box.names]
                                             for t in study.trials])))
        assert {t.system_attrs["chicane:proposal"] for t in study.trials} == {"random"}
    np.testing.assert_array_equal(designs[0], designs[1])
    d2 = ((designs[0][:, None] - designs[0][None]) ** 2).sum(-1) + np.eye(6)
    assert d2.min() > 1e-6


def test_surrogate_sampler_converges_on_a_quadratic_with_gradients():
    study = explore.minimize(quad, SPACE, 20, seed=0, sampler="surrogate")
    # Analytic optimum 1.0; 20 evaluations with gradients get within 1e-3 of it (random search
    # at this budget is typically ~0.1 away).
    assert study.best_value - 1.0 < 1e-3, study.best_value
    kinds = {t.system_attrs.get("chicane:proposal") for t in study.trials[10:]}
    assert kinds <= {"surrogate", "surrogate-explore", "gp", "gp-fallback"}


def _seeded_study(n=14, seed=0, sampler=None, predicted=None):
    dists = explore.as_distributions(SPACE)
    sampler = sampler or explore.SurrogateSampler(dists, seed=seed)
    study = optuna.create_study(sampler=sampler)
    rng = np.random.default_rng(seed)
    for i in range(n):
        p = {"a": rng.uniform(-1, 1), "b": rng.uniform(-1, 1), "c": float(np.exp(
            rng.uniform(np.log(0.1), np.log(2.0))))}
        v, g = quad(p)
        attrs = {"constraints:violation": 0.0}
        if predicted is not None and i >= n - 8:
            attrs["chicane:predicted"] = predicted(v)
        study.add_trial(optuna.trial.create_trial(
            params=p, distributions=dists, value=v, user_attrs={"gradient": g},
            system_attrs=attrs))
    return study, dists, sampler


def test_pending_trials_push_the_next_proposal_away():
    """A RUNNING trial multiplies the acquisition by 1 - exp(-d^2 / 2 r^2) around it (r = 0.05
    sqrt(d) = 0.087 here): the next proposal lies beyond that radius, on three seeds."""
    import math

    for seed in (0, 1, 2):
        study, dists, sampler = _seeded_study(seed=seed)
        first = study.ask(dists)  # left RUNNING
        second = study.ask(dists)
        box = explore.numeric_box(dists)
        u1 = box.to_unit(np.array([[first.params[n] for n in box.names]]))
        u2 = box.to_unit(np.array([[second.params[n] for n in box.names]]))
        radius = 0.05 * math.sqrt(box.dim)
        assert np.linalg.norm(u1 - u2) > radius, (seed, np.linalg.norm(u1 - u2))
        study.tell(first, quad(first.params)[0])


def test_bad_ranking_falls_back_to_gp_and_is_recorded():
    # Predictions recorded for the last 8 results rank them in reverse (tau = -1).
    # The ensemble model is forced: when the GP wins the model choice the proposal is GP-EI
    # anyway and there is nothing to fall back from.
    dists = explore.as_distributions(SPACE)
    smp = explore.SurrogateSampler(dists, seed=2, model="ensemble")
    study, dists, sampler = _seeded_study(n=12, seed=2, predicted=lambda v: -v, sampler=smp)
    trial = study.ask(dists)
    attrs = study._storage.get_trial_system_attrs(trial._trial_id)
    assert attrs["chicane:proposal"] == "gp-fallback"
    assert sampler.last_tau == pytest.approx(-1.0)
    assert "chicane:predicted" in attrs


def test_gradient_enhanced_gp_does_not_fall_back_to_values_only_gp():
    """The same reversed ranking with the gradient-enhanced GP (the default with gradients):
    Optuna's values-only GP knows less than it, so the sampler's own proposal is made."""
    study, dists, sampler = _seeded_study(n=12, seed=2, predicted=lambda v: -v)
    trial = study.ask(dists)
    attrs = study._storage.get_trial_system_attrs(trial._trial_id)
    assert attrs["chicane:model"] == "gradient-gp"
    assert attrs["chicane:proposal"] in ("surrogate", "surrogate-explore")


def test_parallel_threads_respect_the_budget_and_do_not_repeat():
    study = explore.minimize(quad, SPACE, 16, seed=0, sampler="surrogate", n_workers=2)
    assert len(study.trials) == 16
    pts = {tuple(round(v, 9) for v in t.params.values()) for t in study.trials}
    assert len(pts) == 16


def _slow_quad(p):
    time.sleep(0.05)  # long enough that the processes' count-then-ask calls interleave
    return quad(p)[0]


def test_worker_processes_share_a_storage_and_never_overrun(tmp_path):
    """Processes on one storage run exactly n_trials between them (a lock per process once let
    each count the same total and ask: up to K - 1 trials too many); three runs, 3 workers."""
    for k in range(3):
        url = f"sqlite:///{tmp_path / f'study{k}.db'}"
        study = explore.minimize(_slow_quad, SPACE, 10, seed=k, sampler="random",
                                 storage=url, study_name="s", n_workers=3)
        back = optuna.load_study(study_name="s", storage=url)
        assert len(back.trials) == 10, len(back.trials)
        assert all(t.state == TrialState.COMPLETE for t in back.trials)
        assert study.study_name == "s"


def test_refinement_reaches_the_analytic_optimum():
    study = explore.minimize(quad, SPACE, 12, seed=0, sampler="random", refine=True,
                             refine_top=1)
    refined = [t for t in study.trials if t.system_attrs.get("chicane:proposal") == "refine"]
    assert len(refined) == 1
    src = study.trials[refined[0].user_attrs["refined_from"]]
    assert refined[0].value <= src.value
    assert refined[0].value == pytest.approx(1.0, abs=1e-8)  # L-BFGS-B on a quadratic
    for k, c in CENTRE.items():
        assert refined[0].params[k] == pytest.approx(c, abs=1e-4)
    # A custom refine callable plugs in the same way.
    study2 = explore.minimize(quad, SPACE, 5, seed=0, sampler="random",
                              refine=lambda p: (dict(CENTRE), 1.0), refine_top=2)
    assert sum(t.system_attrs.get("chicane:proposal") == "refine" for t in study2.trials) == 2


def test_infeasible_and_failed_designs_train_the_classifier():
    def objective(p):
        if p["a"] + p["b"] > 0.5:
            raise explore.Infeasible("over the line", value=9.0, violation=p["a"] + p["b"] - 0.5)
        return quad(p)

    study = explore.minimize(objective, SPACE, 22, seed=4, sampler="surrogate")
    sampler = study.sampler
    model, clf = sampler.models.latest
    assert clf is not None and clf.metadata["n_feasible"] < clf.metadata["n_train"]
    # The classifier trusts the feasible corner and distrusts the infeasible one.
    box = explore.numeric_box(explore.as_distributions(SPACE))
    p = clf.predict_proba(np.array([[-0.8, -0.8, 0.7], [0.9, 0.9, 0.7]]))
    assert p[0] > 0.7 and p[1] < 0.3, p
    assert box.dim == 3
    # Proposals after the start-up stay on the feasible side more often than random sampling,
    # whose feasible share here is the area of a + b <= 0.5 in [-1, 1]^2: 1 - 1.5^2 / 8 = 72%
    # (7.2 of these 10); the classifier-weighted proposals give at least 8 (9 when written).
    late = study.trials[12:]
    random_share = 1 - 1.5**2 / 8
    assert sum(explore.is_feasible(t) for t in late) > random_share * len(late)


def test_ensemble_must_beat_the_gp_clearly_on_the_same_rows():
    """The values-only model choice: the ensemble replaces the GP only when its out-of-bag
    squared errors are below the GP's leave-one-out ones on the same rows by more than two
    standard errors. A lower RMSE within noise keeps the GP."""
    from types import SimpleNamespace

    from explore.models import clearly_better as _clearly_better

    r = np.random.default_rng(0)
    r_gp = r.standard_normal(40)
    r_gp[1::2] *= 2.0  # the GP's worst rows are not among the ensemble's out-of-bag ones
    gp = SimpleNamespace(loo_residuals=lambda: r_gp)
    rows = np.arange(0, 40, 2)  # the ensemble's out-of-bag rows: every other one
    half = SimpleNamespace(oob_residuals=(rows, 0.5 * r_gp[rows]))
    noisy = r_gp[rows] * (1.0 + 0.3 * r.standard_normal(len(rows)))
    close = SimpleNamespace(oob_residuals=(rows, noisy))
    # the unpaired comparison would take the ensemble; on the same rows it is no better
    assert np.sqrt(np.mean(noisy**2)) < np.sqrt(np.mean(r_gp**2))
    assert _clearly_better(half, gp)
    assert not _clearly_better(close, gp)
    assert not _clearly_better(SimpleNamespace(), gp)  # no out-of-bag rows: keep the GP


def test_log_floor_follows_the_incumbents_progress_with_gradients():
    """With gradients the log warping's delta (how far below the incumbent the models can
    predict) is at least the running minimum's fall over the last 3 results; values only it is
    the 10% rule alone. Hand-computed on 7 results, laps 5, 4, 3, 2.9, 2.6, 2.3, 2.2: the
    running minimum was 2.9 three results back and is 2.2 now, a fall of 0.7, against 10% of
    (median 2.9 - min 2.2) = 0.07."""
    import pandas as pd

    from explore.results import TARGET
    from explore.warping import OutputWarp, recent_progress
    from surrogates import DesignBox, gradient_column

    y = np.array([5.0, 4.0, 3.0, 2.9, 2.6, 2.3, 2.2])
    assert recent_progress(y) == pytest.approx(2.9 - 2.2, abs=1e-12)
    assert recent_progress(y[:3]) == 0.0  # no result three back yet
    assert recent_progress(np.array([1.0, 3.0, 4.0, 5.0, 6.0])) == 0.0  # no improvement
    box = DesignBox([("a", 0.0, 1.0), ("b", 0.0, 1.0)])
    U = np.random.default_rng(0).random((len(y), 2))
    table = pd.DataFrame({"a": U[:, 0], "b": U[:, 1], "feasible": True, TARGET: y})
    warp = OutputWarp("log")
    warp.apply(table, box)
    assert warp.params == pytest.approx((2.2, 0.1 * (2.9 - 2.2)))
    grads = table.assign(**{gradient_column(TARGET, n): 0.1 for n in box.names})
    out = warp.apply(grads, box)
    assert warp.params == pytest.approx((2.2, 0.7))
    shifted = y - 2.2 + 0.7
    np.testing.assert_allclose(out[TARGET], np.log(shifted))
    np.testing.assert_allclose(out[gradient_column(TARGET, "a")], 0.1 / shifted)


def test_output_warping_is_chosen_by_the_likelihood():
    """Values only, the output scale is the one with the highest marginal likelihood (with the
    Jacobian of the warping): for y = exp(4 sum x) the log scale (on which y is nearly linear),
    for a linear y the identity (the log would bend it). Both clear-cut on 30 random points."""
    import pandas as pd

    from explore.fidelity import log_shift
    from explore.warping import OutputWarp
    from surrogates import DesignBox

    box = DesignBox([("a", 0.0, 1.0), ("b", 0.0, 1.0), ("c", 0.0, 1.0)])
    U = np.random.default_rng(0).random((30, 3))
    X = pd.DataFrame(U, columns=list("abc"))
    for y, log in ((np.exp(4 * U.sum(1)), True), (U @ [1.0, 2.0, 3.0], False)):
        lo, delta = log_shift(y)
        assert OutputWarp()._use_log(X, y, lo, delta, box, False) == log
        # with gradients, or fixed by the user, there is no choice
        assert OutputWarp()._use_log(X, y, lo, delta, box, True)
        assert not OutputWarp("none")._use_log(X, y, lo, delta, box, False)


def _quad_study(sampler, dists):
    """A study of 12 random designs of ``quad`` (seeded): enough for the GP to win the model
    choice, so that the proposal is Optuna's GP-EI."""
    study = optuna.create_study(sampler=sampler)
    rng = np.random.default_rng(0)
    for _ in range(12):
        p = {"a": rng.uniform(-1, 1), "b": rng.uniform(-1, 1),
             "c": float(np.exp(rng.uniform(np.log(0.1), np.log(2.0))))}
        study.add_trial(optuna.trial.create_trial(params=p, distributions=dists,
                                                  value=quad(p)[0]))
    return study


def test_a_gp_proposal_that_repeats_an_evaluated_design_is_replaced(monkeypatch):
    """When Optuna's GP-EI returns a design already evaluated (a wasted evaluation on a
    deterministic objective), the sampler's own acquisition proposes instead, away from it,
    and the trial records the repeat."""
    dists = explore.as_distributions(SPACE)
    smp = explore.SurrogateSampler(dists, seed=0, n_startup_trials=5)
    study = _quad_study(smp, dists)
    old = dict(study.trials[3].params)
    for gp in (smp.gp.raw, smp.gp.log):
        monkeypatch.setattr(gp, "sample_relative", lambda *a, **k: dict(old))
    trial = study.ask(dists)
    attrs = study._storage.get_trial_system_attrs(trial._trial_id)
    assert attrs.get("chicane:gp_repeat") is True
    assert attrs["chicane:proposal"].startswith("surrogate")
    box = explore.space.numeric_box(dists)
    u_new = box.to_unit(np.array([[trial.params[n] for n in box.names]]))[0]
    u_old = box.to_unit(np.array([[old[n] for n in box.names]]))[0]
    assert np.linalg.norm(u_new - u_old) > 1e-3


def test_two_workers_proposing_one_design_at_once_do_not_both_get_it(monkeypatch):
    """Two workers (two samplers on one storage) that fitted the same models propose the same
    design while neither trial's params are stored yet (the race a chaos soak hit: a corner
    design solved twice). The first proposal claims it (``chicane:design``), the second sees
    the claim and moves away; both check and claim under ``design_lock``."""

    class Lock:
        def __init__(self):
            self.depth, self.acquired = 0, 0

        def acquire(self):
            self.depth += 1
            self.acquired += 1

        def release(self):
            self.depth -= 1

    dists = explore.as_distributions(SPACE)
    samplers = [explore.SurrogateSampler(dists, seed=0, n_startup_trials=5) for _ in range(2)]
    samplers[1].reseed_rng(1)  # a second worker: the same start-up design, its own streams
    study = _quad_study(samplers[0], dists)
    corner = {"a": 1.0, "b": -1.0, "c": 2.0}
    for smp in samplers:
        smp.design_lock = Lock()
        for gp in (smp.gp.raw, smp.gp.log):
            monkeypatch.setattr(gp, "sample_relative", lambda *a, **k: dict(corner))
    # both trials asked, neither sampled: what two workers see between ask and params
    trials = [study.ask() for _ in samplers]
    proposals = []
    for smp, tr in zip(samplers, trials, strict=True):
        frozen = study._storage.get_trial(tr._trial_id)
        proposals.append(smp.sample_relative(study, frozen, dists))
    attrs = [study._storage.get_trial_system_attrs(t._trial_id) for t in trials]
    assert attrs[0]["chicane:proposal"] == "gp", attrs[0]  # the corner came from GP-EI
    assert proposals[0] == corner
    box = explore.space.numeric_box(dists)
    u = box.to_unit(np.array([[p[n] for n in box.names] for p in proposals]))
    assert np.linalg.norm(u[1] - u[0]) > 1e-3, proposals  # the second worker moved away
    assert [a["chicane:design"] for a in attrs] == proposals
    # the second worker's GP-EI check found the claim here; in the race it checks before the
    # first claim is written and only the claim, made under the lock, stops the repeat
    third = study.ask()
    moved = samplers[1]._claim(study, study._storage.get_trial(third._trial_id), box,
                               dict(corner), dists)
    assert np.linalg.norm(box.to_unit(np.array([[moved[n] for n in box.names]]))[0]
                          - u[0]) > 1e-3, moved
    third_attrs = study._storage.get_trial_system_attrs(third._trial_id)
    assert third_attrs.get("chicane:claim_race") is True, third_attrs
    assert "chicane:claim_race" not in attrs[0]
    assert all(s.design_lock.acquired >= 1 and s.design_lock.depth == 0 for s in samplers)


def test_the_gp_proposals_fit_a_bounded_share_of_a_big_study(monkeypatch):
    """Optuna's GP-EI costs O(n^3) per likelihood evaluation: in a 2-hour chaos soak the median
    ask grew from 2 s to 85 s at 1300 trials. Beyond ``GP_MAX`` finished trials its shadow
    study holds the ``GP_BEST`` best feasible ones (EI needs the model right near the
    incumbent), a seeded random share of the others (the same for the same trial) and every
    running trial; the trial records how many were kept. Below the cap nothing changes."""
    import explore.optuna_gp as es

    dists = explore.as_distributions(SPACE)
    smp = explore.SurrogateSampler(dists, seed=0)
    study = optuna.create_study(sampler=smp)
    rng = np.random.default_rng(1)
    values = {}
    for _ in range(40):
        p = {"a": rng.uniform(-1, 1), "b": rng.uniform(-1, 1),
             "c": float(np.exp(rng.uniform(np.log(0.1), np.log(2.0))))}
        t = optuna.trial.create_trial(params=p, distributions=dists, value=quad(p)[0])
        study.add_trial(t)
        values[tuple(p.values())] = quad(p)[0]
    for _ in range(2):
        study.add_trial(optuna.trial.create_trial(
            state=TrialState.RUNNING, distributions=dists,
            params={"a": rng.uniform(-1, 1), "b": 0.0, "c": 1.0}))
    tid = study._storage.create_new_trial(study._study_id)
    trial = study._storage.get_trial(tid)
    box = explore.numeric_box(dists)

    def shadow_designs():
        shadow, _ = smp.gp.shadow_study(study, trial, box, smp.output)
        done = [tuple(t.params[n] for n in box.names) for t in shadow.trials
                if t.state == TrialState.COMPLETE]
        running = [t for t in shadow.trials if t.state == TrialState.RUNNING]
        return done, running

    done, running = shadow_designs()  # below the cap: every trial
    assert len(done) == 40 and len(running) == 3  # 2 running + the shadow's own trial
    assert "chicane:gp_rows" not in study._storage.get_trial_system_attrs(tid)
    monkeypatch.setattr(es, "GP_MAX", 20)
    monkeypatch.setattr(es, "GP_BEST", 5)
    done, running = shadow_designs()
    assert len(done) == 20 and len(set(done)) == 20 and len(running) == 3
    best = sorted(values, key=values.get)[:5]
    assert set(best) <= set(done)
    assert sorted(values[d] for d in done) != sorted(values.values())[:20]  # not just the best
    assert study._storage.get_trial_system_attrs(tid)["chicane:gp_rows"] == [20, 40]
    again, _ = shadow_designs()
    assert again == done


def test_the_sampler_does_not_repeat_a_design_at_a_box_corner_optimum():
    """A deterministic objective learns nothing from a repeated design. On a 2-D function
    whose optimum is a corner of the box the sampler's own proposals (and GP-EI's) kept
    landing on the corner: 20 of 60 evaluations at one design before proposals that repeat
    an evaluated design were moved. Now every design differs, and the corner is still found
    (its value 0 within 1e-3: the function rises 0.3 per unit along the first variable)."""
    def f(p):
        return 0.3 * (p["a"] - 6.0) + 0.05 * (p["a"] - 6.0) ** 2 + 0.1 * (p["b"] - 2.0) ** 2

    study = explore.minimize(f, {"a": (6.0, 10.0), "b": (2.0, 5.0)}, 40, seed=0)
    keys = [tuple(sorted(t.params.items())) for t in study.trials]
    assert len(set(keys)) == len(keys)
    assert study.best_value < 1e-3

"""Design claims around any Optuna sampler (explore.claims.ClaimingSampler)."""

from __future__ import annotations

import numpy as np
import optuna
import pytest

from explore.claims import DESIGN, ClaimingSampler

DISTS = {"a": optuna.distributions.FloatDistribution(0.0, 1.0),
         "b": optuna.distributions.FloatDistribution(-2.0, 3.0)}


class Corner(optuna.samplers.RandomSampler):
    """Proposes the box corner (a=1, b=-2) every time: the repeat a corner optimum makes."""

    def sample_independent(self, study, trial, name, dist):
        return {"a": 1.0, "b": -2.0}[name]


def _designs(study):
    return [(t.params["a"], t.params["b"]) for t in study.trials if t.params]


def test_a_sampler_that_repeats_one_design_never_gets_it_twice():
    """20 trials from a sampler that always proposes the same corner: the first gets it, every
    later one is moved off the designs already seen (distinct to 1e-6 of the box) and stays
    inside the box; each trial's claim equals its params."""
    study = optuna.create_study(sampler=ClaimingSampler(Corner(seed=0), DISTS, seed=1))
    study.optimize(lambda t: (t.suggest_float("a", 0.0, 1.0) - 1) ** 2
                   + t.suggest_float("b", -2.0, 3.0) ** 2, n_trials=20)
    d = np.array(_designs(study))
    assert tuple(d[0]) == (1.0, -2.0)
    u = (d - [0.0, -2.0]) / [1.0, 5.0]
    gaps = np.sqrt(((u[:, None] - u[None]) ** 2).sum(-1)) + np.eye(len(u))
    assert gaps.min() > 1e-6, gaps.min()
    assert ((d[:, 0] >= 0) & (d[:, 0] <= 1) & (d[:, 1] >= -2) & (d[:, 1] <= 3)).all()
    for t in study.trials:
        assert t.system_attrs[DESIGN] == t.params


@pytest.mark.parametrize("inner", ["gp", "tpe"])
def test_optunas_samplers_under_claims_keep_sampling_and_hold_the_lock(inner):
    """GPSampler and TPE wrapped: 14 trials (their start-up and model phases) of a quadratic
    whose optimum is a corner; every design distinct, every claim made under the lock."""

    class Lock:
        def __init__(self):
            self.depth = self.acquired = 0

        def acquire(self):
            assert self.depth == 0
            self.depth += 1
            self.acquired += 1

        def release(self):
            self.depth -= 1

    base = (optuna.samplers.GPSampler(seed=0, n_startup_trials=5) if inner == "gp"
            else optuna.samplers.TPESampler(seed=0, n_startup_trials=5))
    lock = Lock()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=ClaimingSampler(base, DISTS, lock=lock, seed=0))
    study.optimize(lambda t: (t.suggest_float("a", 0.0, 1.0) - 1) ** 2
                   + (t.suggest_float("b", -2.0, 3.0) + 2) ** 2, n_trials=14)
    d = np.array(_designs(study))
    assert len(d) == 14 and len({tuple(x) for x in d}) == 14
    assert lock.acquired == 14 and lock.depth == 0
    assert study.best_value < 0.5  # still optimising: near the corner (0 there)


def test_a_category_makes_a_design_distinct_and_survives_a_move():
    """With a categorical variable the corner repeats only within one category: the corner
    with the other category is a new design; a moved design keeps its category."""
    dists = DISTS | {"m": optuna.distributions.CategoricalDistribution(["x", "y"])}

    class CornerCat(Corner):
        def sample_independent(self, study, trial, name, dist):
            return {"a": 1.0, "b": -2.0, "m": "xy"[trial.number % 2]}[name]

    study = optuna.create_study(sampler=ClaimingSampler(CornerCat(seed=0), dists, seed=1))
    study.optimize(lambda t: t.suggest_float("a", 0.0, 1.0) + t.suggest_float("b", -2.0, 3.0)
                   + (t.suggest_categorical("m", ["x", "y"]) == "y"), n_trials=6)
    p = [t.params for t in study.trials]
    assert p[0] == {"a": 1.0, "b": -2.0, "m": "x"} and p[1] == {"a": 1.0, "b": -2.0, "m": "y"}
    assert [q["m"] for q in p] == ["x", "y"] * 3  # kept through the moves
    assert len({tuple(sorted(q.items())) for q in p}) == 6

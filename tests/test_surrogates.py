"""Surrogates: accuracy and calibration on classic smooth functions, gradients, persistence.

Accuracy tolerances are the issue's contract (R2 >= 0.98, 90% intervals covering 80-97% of
held-out points, >= 30% lower RMSE with gradients at equal sample count), checked on 2000
held-out points per function with fixed seeds, so a regression in the model or its calibration
fails here.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from smooth_functions import FUNCTIONS, gradient, sample

import surrogates as S  # noqa: N812 - short alias, used throughout


def table(name, n, seed, grads=False, target="y"):
    fn, bounds = FUNCTIONS[name]
    box = S.DesignBox.from_bounds(bounds)
    X = sample(bounds, n, seed)
    df = pd.DataFrame(X, columns=box.names)
    df[target] = fn(X)
    if grads:
        G = gradient(fn, X)
        for j, nm in enumerate(box.names):
            df[S.gradient_column(target, nm)] = G[:, j]
    return box, df


def held_out(name, n=2000, seed=12345):
    fn, bounds = FUNCTIONS[name]
    X = sample(bounds, n, seed)
    return X, fn(X)


@pytest.fixture(scope="module")
def fitted():
    """Deep ensembles fitted once per function (values only), reused by several tests."""
    out = {}
    for name in FUNCTIONS:
        box, df = table(name, 100, seed=0)
        out[name] = (box, df, S.DeepEnsemble(box, target="y", seed=0).fit(df))
    return out


@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_ensemble_accuracy_and_coverage(fitted, name):
    box, _, model = fitted[name]
    X, y = held_out(name)
    mean, std = model.predict(X)
    m = S.metrics(y, mean, std)
    assert m["r2"] >= 0.98, m
    assert 0.80 <= m["coverage90"] <= 0.97, m
    assert box.dim in (6, 8, 10)


@pytest.mark.parametrize("name", ["otl", "borehole"])
def test_gradients_cut_rmse(fitted, name):
    _, _, plain = fitted[name]
    box, dfg = table(name, 100, seed=0, grads=True)
    sob = S.DeepEnsemble(box, target="y", seed=0).fit(dfg)
    assert sob.metadata["used_gradients"] and not plain.metadata["used_gradients"]
    X, y = held_out(name)
    rmse_plain = np.sqrt(np.mean((plain.predict(X, return_std=False) - y) ** 2))
    rmse_sob = np.sqrt(np.mean((sob.predict(X, return_std=False) - y) ** 2))
    assert rmse_sob <= 0.7 * rmse_plain, (rmse_sob, rmse_plain)
    # A Sobolev-trained model also learns the gradient itself: within 10% (Frobenius norm, in
    # unit-box coordinates so that variables are comparable) of the exact gradient on held-out
    # points (complex-step reference).
    fn, _ = FUNCTIONS[name]
    span = box.high - box.low
    g_true = gradient(fn, X[:200]) * span
    g_sur = sob.gradient(X[:200]) * span
    rel = np.linalg.norm(g_sur - g_true) / np.linalg.norm(g_true)
    assert rel < 0.10, rel


def test_autograd_gradient_matches_finite_differences(fitted):
    box, _, model = fitted["borehole"]
    X, _ = held_out("borehole", n=5)
    g = model.gradient(X)
    h = 1e-6 * (box.high - box.low)
    for j in range(box.dim):
        up, dn = X.copy(), X.copy()
        up[:, j] += h[j]
        dn[:, j] -= h[j]
        fd = (model.predict(up, return_std=False)
              - model.predict(dn, return_std=False)) / (2 * h[j])
        np.testing.assert_allclose(g[:, j], fd, rtol=1e-5, atol=1e-8 * np.abs(fd).max())


def test_inputs_as_dict_dataframe_and_array_agree(fitted):
    box, df, model = fitted["otl"]
    row = df.iloc[:3]
    a = model.predict(row)[0]
    b = model.predict(row[list(box.names)].to_numpy())[0]
    c = model.predict({n: row[n].to_numpy() for n in box.names})[0]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_save_load_round_trip_and_box_check(fitted, tmp_path):
    box, df, model = fitted["otl"]
    path = model.save(tmp_path / "m.npz", validation={"r2": 0.99})
    back = S.load(path, box=box)
    X, _ = held_out("otl", n=50)
    np.testing.assert_array_equal(model.predict(X)[0], back.predict(X)[0])
    np.testing.assert_array_equal(model.predict(X)[1], back.predict(X)[1])
    assert back.metadata["training_set_sha256"] == model.metadata["training_set_sha256"]
    assert back.validation == {"r2": 0.99}
    assert set(back.versions) == {"chicane", "torch", "scikit-learn"}
    other = S.DesignBox([v if v.name != "Rf" else S.Variable("Rf", 0.5, 4.0)
                         for v in box.variables])
    with pytest.raises(S.SurrogateError, match=r"'Rf': model \[0.5, 3\] vs requested \[0.5, 4\]"):
        S.load(path, box=other)
    renamed = S.DesignBox([S.Variable("beta2" if v.name == "beta" else v.name, v.low, v.high)
                           for v in box.variables])
    with pytest.raises(S.SurrogateError, match="only in the model: \\['beta'\\]"):
        S.load(path, box=renamed)
    (tmp_path / "bad.npz").write_bytes(b"not a model")
    with pytest.raises(S.SurrogateError, match="bad.npz"):
        S.load(tmp_path / "bad.npz")


def _small_fit(kind: str):
    """Every registered model kind fitted on a small 3-D table (values and gradients)."""
    box = S.DesignBox.from_bounds({"a": (0.0, 1.0), "b": (1.0, 10.0), "c": (-2.0, 2.0)}, log=["b"])
    rng = np.random.default_rng(4)
    X = box.from_unit(rng.random((24, 3)))
    df = pd.DataFrame(X, columns=box.names)
    df["y"] = np.sin(3 * X[:, 0]) + np.log(X[:, 1]) + 0.3 * X[:, 2] ** 2
    for j, n in enumerate(box.names):
        df[S.gradient_column("y", n)] = [3 * np.cos(3 * X[:, 0]), 1 / X[:, 1], 0.6 * X[:, 2]][j]
    df["feasible"] = X[:, 0] + 0.1 * X[:, 2] < 0.7
    cls = S.registry()[kind]
    if kind == "feasibility-classifier":
        return box, X, cls(box, max_iter=50).fit(df)
    fast = {"deep-ensemble": dict(max_iter=50), "gradient-gp": dict(steps=10),
            "gaussian-process": dict(n_restarts=0), "gradient-boosting": dict(n_estimators=20)}
    return box, X, cls(box, target="y", feasible_column=None, **fast.get(kind, {})).fit(df)


def test_registry_holds_every_model_class_of_the_package():
    """The loader's registry is filled by the classes themselves: every exported class that can
    be saved (has ``_state``) is in it, so a new kind cannot be forgotten (GradientGP once was)."""
    kinds = S.registry()
    saveable = {getattr(S, n) for n in S.__all__ if isinstance(getattr(S, n), type)
                and "_state" in vars(getattr(S, n)) and getattr(S, n) is not S.Surrogate}
    assert saveable and saveable <= set(kinds.values()), saveable - set(kinds.values())
    assert {"deep-ensemble", "feasibility-classifier", "gaussian-process", "gradient-boosting",
            "gradient-gp"} <= set(kinds)


@pytest.mark.parametrize("kind", sorted(S.registry()))
def test_every_kind_round_trips_exactly(kind, tmp_path):
    """Save and load give the same predictions (to rounding: the scikit-learn GP is rebuilt
    from its data and fitted hyperparameters, the same arithmetic) and the same metadata."""
    box, X, model = _small_fit(kind)
    path = model.save(tmp_path / "m", validation={"r2": 0.5})
    assert path.suffix == ".npz" and path.with_name(path.name + ".json").is_file()
    back = S.load(path, box=box)
    assert type(back) is type(model) and back.validation == {"r2": 0.5}
    assert back.metadata == model.metadata
    Xq = box.from_unit(np.random.default_rng(9).random((40, 3)))
    if kind == "feasibility-classifier":
        np.testing.assert_allclose(back.predict_proba(Xq), model.predict_proba(Xq), rtol=1e-12)
    else:
        for a, b in zip(model.predict(Xq), back.predict(Xq), strict=True):
            np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-12)


def test_a_planted_pickle_is_refused_without_running_it(tmp_path):
    """A campaign folder from someone else may hold a pickle under the model's name: loading
    it must not execute it (the payload would create a file) and must say why."""
    import pickle

    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    bad = tmp_path / "lap_time.npz"
    bad.write_bytes(pickle.dumps(Payload()))
    with pytest.raises(S.SurrogateError, match=r"lap_time.npz.*is a Python pickle"):
        S.load(bad)
    assert not marker.exists()
    # an .npz with a pickled object array inside is refused by numpy's allow_pickle=False
    np.savez(tmp_path / "obj.npz", __header__=np.array([{"x": 1}], dtype=object))
    with pytest.raises(S.SurrogateError, match="obj.npz"):
        S.load(tmp_path / "obj.npz")


def test_gp_and_boosting_baselines_share_the_interface():
    box, df = table("otl", 100, seed=0)
    X, y = held_out("otl", n=1000)
    gp = S.GaussianProcessSurrogate(box, target="y").fit(df)
    gb = S.GradientBoostingSurrogate(box, target="y").fit(df)
    mg = S.metrics(y, *gp.predict(X))
    mb = S.metrics(y, *gb.predict(X))
    assert mg["r2"] >= 0.98  # a GP on a smooth 6-D function with 100 points
    assert 0.5 < mb["r2"] < mg["r2"]  # trees are the weak baseline here, as expected
    assert gp.gradient(X[:3]).shape == (3, box.dim)


def test_cross_validation_reports_all_metrics():
    box, df = table("otl", 60, seed=3)
    rep = S.cross_validate(S.GaussianProcessSurrogate(box, target="y"), df, folds=5)
    assert rep.n == 60 and rep.folds == 5
    assert rep.r2 > 0.95 and rep.kendall_tau > 0.9  # a GP on a smooth 6-D function
    # pooled out-of-fold 90% intervals are calibrated: the contract's 80-97% (the binomial
    # standard deviation of a coverage on 60 points is 3.9 points)
    assert 0.80 <= rep.coverage90 <= 0.97, rep.coverage90
    assert "Kendall tau" in str(rep)
    with pytest.raises(S.SurrogateError, match="folds"):
        S.cross_validate(S.GaussianProcessSurrogate(box, target="y"), df, folds=1)


def test_metrics_known_answers():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    m = S.metrics(y, y, np.full(4, 1e-9))
    assert m["r2"] == 1.0 and m["rmse"] == 0.0 and m["kendall_tau"] == pytest.approx(1.0)
    assert m["coverage90"] == 1.0
    m = S.metrics(y, y[::-1], np.ones(4))
    assert m["kendall_tau"] == pytest.approx(-1.0)


def test_feasibility_classifier_learns_a_boundary():
    rng = np.random.default_rng(0)
    box = S.DesignBox.from_bounds({"a": (0, 1), "b": (0, 1), "c": (0, 1)})
    X = rng.random((200, 3))
    df = pd.DataFrame(X, columns=box.names)
    df["feasible"] = X[:, 0] + X[:, 1] < 1.0
    clf = S.FeasibilityClassifier(box).fit(df)
    Xt = rng.random((2000, 3))
    p = clf.predict_proba(Xt)
    truth = Xt[:, 0] + Xt[:, 1] < 1.0
    assert np.mean((p > 0.5) == truth) > 0.93
    assert np.all((p >= 0) & (p <= 1))
    # Far from the boundary it is confident.
    assert clf.predict_proba(np.array([[0.05, 0.05, 0.5]]))[0] > 0.9
    assert clf.predict_proba(np.array([[0.95, 0.95, 0.5]]))[0] < 0.1
    # One class only: the Laplace estimate, not a boundary.
    df["feasible"] = True
    clf1 = S.FeasibilityClassifier(box).fit(df)
    np.testing.assert_allclose(clf1.predict_proba(Xt[:4]), 201 / 202)


def test_regressor_uses_only_feasible_rows_and_names_bad_columns():
    box, df = table("otl", 40, seed=1)
    df["feasible"] = True
    df.loc[:4, "feasible"] = False
    df.loc[:4, "y"] = np.nan  # infeasible rows may lack an outcome
    model = S.GaussianProcessSurrogate(box, target="y").fit(df)
    assert model.metadata["n_train"] == 35
    bad = df.copy()
    bad.loc[10, "y"] = np.nan
    with pytest.raises(S.SurrogateError, match="column 'y' has 1 NaN"):
        S.GaussianProcessSurrogate(box, target="y").fit(bad)
    with pytest.raises(S.SurrogateError, match="no outcome column 'lap_time'"):
        S.GaussianProcessSurrogate(box).fit(df)
    with pytest.raises(S.SurrogateError, match=r"lacks the design-variable columns \['Rf'\]"):
        S.GaussianProcessSurrogate(box, target="y").fit(df.drop(columns="Rf"))
    g = df.copy()
    for n in box.names:
        g[S.gradient_column("y", n)] = 1.0
    g.loc[20, S.gradient_column("y", "beta")] = np.nan
    with pytest.raises(S.SurrogateError, match="gradient column 'dy/dbeta'"):
        S.DeepEnsemble(box, target="y", gradients=True).fit(g)
    # "auto" learns from values only when a gradient is missing somewhere.
    partial = S.GaussianProcessSurrogate(box, target="y").fit(g)
    assert partial.metadata["used_gradients"] is False
    with pytest.raises(S.SurrogateError, match="empty"):
        S.DeepEnsemble(box, target="y").fit(df.iloc[:0])
    with pytest.raises(S.SurrogateError, match="not fitted"):
        S.DeepEnsemble(box, target="y").predict(df)
    with pytest.raises(S.SurrogateError, match="unknown settings \\['hiden'\\]"):
        S.DeepEnsemble(box, hiden=3)


def test_box_validation_and_maps():
    with pytest.raises(S.SurrogateError, match=r"'a': `low < high` must hold, but got low=2.0"):
        S.DesignBox.from_bounds({"a": (2, 1)})
    with pytest.raises(S.SurrogateError, match="empty"):
        S.DesignBox([])
    with pytest.raises(S.SurrogateError, match="log variable needs low > 0"):
        S.DesignBox([S.Variable("k", 0.0, 1.0, log=True)])
    with pytest.raises(S.SurrogateError, match="finite"):
        S.DesignBox.from_bounds({"a": (0, np.inf)})
    box = S.DesignBox([S.Variable("k", 1.0, 100.0, log=True), S.Variable("m", -1.0, 1.0)])
    U = box.to_unit(np.array([[10.0, 0.0], [1.0, 1.0]]))
    np.testing.assert_allclose(U, [[0.5, 0.5], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(box.from_unit(U), [[10.0, 0.0], [1.0, 1.0]], rtol=1e-14)
    with pytest.raises(S.SurrogateError, match="column 'm' has NaN"):
        box.to_unit(np.array([[1.0, np.nan]]))
    with pytest.raises(S.SurrogateError, match="unknown \\['z'\\]"):
        box.to_unit({"k": 1.0, "m": 0.0, "z": 3.0})
    assert S.DesignBox.from_dict(box.to_dict()) == box


def test_lite_export_matches_the_torch_model(fitted, tmp_path):
    box, df, model = fitted["otl"]
    clf_df = df.assign(feasible=df["Rf"] < 2.0)
    clf = S.FeasibilityClassifier(box).fit(clf_df)
    path = model.export_lite(tmp_path / "m.npz", classifier=clf, meta={"best": 1.0})
    lite = S.LiteModel(path)
    X, _ = held_out("otl", n=100)
    mean, std, p = lite.predict(X)
    m2, s2 = model.predict(X)
    np.testing.assert_allclose(mean, m2, rtol=1e-12)
    np.testing.assert_allclose(std, s2, rtol=1e-9)
    np.testing.assert_allclose(p, clf.predict_proba(X), rtol=1e-9)
    assert lite.meta == {"best": 1.0} and lite.box == box


def test_gradient_enhanced_gp_uses_gradients():
    """GEK on the OTL circuit (6-D), 60 points: with gradients (60 x 7 data) the held-out RMSE
    falls by far more than 30% (measured 10x), and the 90% interval stays calibrated."""
    box, dfg = table("otl", 60, seed=0, grads=True)
    X, y = held_out("otl")
    plain = S.GradientGP(box, target="y", gradients=False).fit(dfg)
    gek = S.GradientGP(box, target="y").fit(dfg)
    mp = S.metrics(y, *plain.predict(X))
    mg = S.metrics(y, *gek.predict(X))
    assert gek.metadata["used_gradients"] and not plain.metadata["used_gradients"]
    assert mg["r2"] >= 0.999 and mg["rmse"] <= 0.3 * mp["rmse"], (mg, mp)
    assert 0.80 <= mg["coverage90"] <= 0.97, mg
    # Its mean's autograd gradient matches the exact gradient (the data it was given).
    fn, _ = FUNCTIONS["otl"]
    span = box.high - box.low
    g_true = gradient(fn, X[:200]) * span
    rel = np.linalg.norm(gek.gradient(X[:200]) * span - g_true) / np.linalg.norm(g_true)
    assert rel < 0.02, rel


def test_gek_likelihood_gradient_equals_autograd_through_the_cholesky_factor():
    """GradientGP's fit takes the gradient of the negative log marginal likelihood as that of
    sum(W * K), W = (K^-1 - alpha alpha^T) / 2 held fixed (Rasmussen & Williams eq. 5.9);
    the reference is torch's autograd through the Cholesky factor. Values and gradients,
    15 points in 3-D: they agree to rounding (1e-9 relative)."""
    import math

    import torch

    from surrogates.gek import GradientGP

    box = S.DesignBox.from_bounds({f"x{i}": (0.0, 1.0) for i in range(3)})
    gp = GradientGP(box, target="y")
    rng = np.random.default_rng(0)
    U = torch.as_tensor(rng.random((15, 3)))
    y = torch.as_tensor(rng.standard_normal(15 * 4))[:, None]
    theta = torch.tensor([math.log(0.3), math.log(0.5), math.log(0.2), 0.1, math.log(1e-3),
                          math.log(1e-3)], dtype=torch.float64)
    ref = theta.clone().requires_grad_(True)
    L = torch.linalg.cholesky(gp._kernel_matrix(ref, U, 15, True))
    nll = 0.5 * (y * torch.cholesky_solve(y, L)).sum() + torch.log(torch.diagonal(L)).sum()
    nll.backward()
    ours = theta.clone().requires_grad_(True)
    K = gp._kernel_matrix(ours, U, 15, True)
    L = torch.linalg.cholesky(K.detach())
    alpha = torch.cholesky_solve(y, L)
    (0.5 * (torch.cholesky_inverse(L) - alpha @ alpha.T) * K).sum().backward()
    assert torch.allclose(ours.grad, ref.grad, rtol=1e-9, atol=1e-9 * float(ref.grad.abs().max()))


@pytest.mark.parametrize("kernel", ["se", "matern52"])
def test_gek_derivative_blocks_are_the_kernels_derivatives(kernel):
    """The value-gradient covariance blocks of both kernels against a second derivation:
    torch's autograd of the scalar kernel k(a, b) (first derivatives in a and in b, the mixed
    second derivative), pair by pair, 6 and 5 points in 3-D with unequal length scales. Equal
    to rounding (1e-10 absolute on unit-variance blocks); the pairs include a == b, where
    Matern-5/2's r = sqrt(s) has no derivative and the closed forms must take the limit."""
    import torch

    from surrogates.gek import GradientGP

    box = S.DesignBox.from_bounds({f"x{i}": (0.0, 1.0) for i in range(3)})
    gp = GradientGP(box, target="y", kernel=kernel)
    rng = np.random.default_rng(3)
    A = torch.as_tensor(rng.random((6, 3)))
    B = torch.cat([A[:2], torch.as_tensor(rng.random((3, 3)))])  # two shared points
    ell = torch.tensor([0.3, 0.7, 0.45], dtype=torch.float64)
    K = gp._blocks(A, B, ell, True, True)
    m, n, d = 6, 5, 3

    def k(a, b):
        s = (((a - b) / ell) ** 2).sum()
        if kernel == "se":
            return torch.exp(-0.5 * s)
        r = torch.sqrt(s)  # fine away from a == b; the shared pairs use the limits below
        return (1 + 5**0.5 * r + 5 / 3 * s) * torch.exp(-(5**0.5) * r)

    ref = torch.zeros(m * (d + 1), n * (d + 1), dtype=torch.float64)
    for i in range(m):
        for j in range(n):
            a, b = A[i], B[j]
            if torch.equal(a, b):  # the limits: k = 1, no first derivatives, -2 k'(0) / l^2
                k0 = -0.5 if kernel == "se" else -5.0 / 6.0  # d kappa / ds at s = 0, by hand
                ref[i, j] = 1.0
                for p in range(d):
                    ref[m + i * d + p, n + j * d + p] = -2.0 * k0 / ell[p] ** 2
                continue
            ref[i, j] = k(a, b)
            ga, gb = torch.autograd.functional.jacobian(k, (a, b))
            ref[m + i * d: m + (i + 1) * d, j] = ga
            ref[i, n + j * d: n + (j + 1) * d] = gb
            H = torch.autograd.functional.hessian(k, (a, b))[0][1]  # d2k / da db
            ref[m + i * d: m + (i + 1) * d, n + j * d: n + (j + 1) * d] = H
    assert torch.allclose(K, ref, atol=1e-10, rtol=0), float((K - ref).abs().max())


def test_gek_matern_lbfgs_uses_gradients_and_checks_its_settings():
    """The Matern-5/2 GEK fitted by L-BFGS-B from 3 starts on the OTL circuit (6-D, 60 points):
    with gradients the held-out RMSE is at most 0.3x the values-only fit's (the same bar as
    the squared-exponential GEK's test; measured about 0.1x), and settings outside the
    allowed values are one-line errors that name them."""
    box, dfg = table("otl", 60, seed=0, grads=True)
    X, y = held_out("otl")
    kw = dict(target="y", kernel="matern52", optimizer="lbfgs", starts=3)
    plain = S.GradientGP(box, gradients=False, **kw).fit(dfg)
    gek = S.GradientGP(box, **kw).fit(dfg)
    mp, mg = S.metrics(y, *plain.predict(X)), S.metrics(y, *gek.predict(X))
    assert mg["r2"] >= 0.99 and mg["rmse"] <= 0.3 * mp["rmse"], (mg, mp)
    for bad, words in ((dict(kernel="rbf"), "kernel = 'rbf'"),
                       (dict(optimizer="sgd"), "optimizer = 'sgd'"),
                       (dict(starts=0), "starts = 0")):
        with pytest.raises(S.SurrogateError, match=words):
            S.GradientGP(box, target="y", **bad)


def test_gek_in_the_gradients_axes_learns_a_diagonal_ridge(tmp_path):
    """A function of one diagonal combination t = (a - b) / sqrt(2) (plus a weak third
    variable), 12 points with gradients in 3-D, 4 seeds. Analytic: every gradient is parallel
    to w = (1, -1, 0) / sqrt(2) up to the 0.05 of the third variable, so the first principal
    axis is w (|cos| >= 0.999). With ``rotate="auto"`` the rotated frame is chosen and its
    held-out RMSE is below the axis-aligned fit's on every seed (ratio under 0.8; median
    under 0.7; measured 0.11-0.72, median 0.59): the kernel needs one long and one short length
    scale instead of two short ones. Saved and loaded, it predicts the same (the frame is part
    of its state)."""
    box = S.DesignBox.from_bounds({"a": (0.0, 1.0), "b": (0.0, 1.0), "c": (0.0, 1.0)})
    w = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)

    def f(X):
        t = X @ w
        return np.sin(4 * t) + 2 * t**2 + 0.05 * X[:, 2]

    def grad(X):
        t = X @ w
        return (4 * np.cos(4 * t) + 4 * t)[:, None] * w + np.array([0.0, 0.0, 0.05])

    kw = dict(target="y", kernel="matern52", optimizer="lbfgs", starts=3)
    ratios = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        X, Xq = rng.random((12, 3)), rng.random((2000, 3))
        df = pd.DataFrame(X, columns=box.names)
        df["y"] = f(X)
        for j, name in enumerate(box.names):
            df[S.gradient_column("y", name)] = grad(X)[:, j]
        plain = S.GradientGP(box, **kw).fit(df)
        rot = S.GradientGP(box, rotate="auto", **kw).fit(df)
        assert rot.metadata["rotated"] is True, seed
        assert abs(float(rot._W[:, 0].numpy() @ w)) >= 0.999, seed
        ratio = S.metrics(f(Xq), *rot.predict(Xq))["rmse"] / S.metrics(
            f(Xq), *plain.predict(Xq))["rmse"]
        assert ratio < 0.8, (seed, ratio)
        ratios.append(ratio)
    assert float(np.median(ratios)) < 0.7, ratios
    back = S.load(rot.save(tmp_path / "rot.npz"), box=box)
    assert np.allclose(back.predict(Xq[:50])[0], rot.predict(Xq[:50])[0], rtol=0, atol=1e-12)
    with pytest.raises(S.SurrogateError, match="rotate = 'pca'"):
        S.GradientGP(box, target="y", rotate="pca")


def test_gp_leave_one_out_residuals_equal_refits_without_each_row():
    """The closed-form LOO residuals (R&W eq. 5.12) against a second derivation: at the fitted
    kernel, condition on every row but i and predict row i (numpy solves, on the model's own
    standardisation). Agreement to 1e-6 of the value scale: both are exact, up to the
    conditioning of a 30-point kernel matrix with a fitted noise term."""
    box, df = table("otl", 30, seed=1)
    gp = S.GaussianProcessSurrogate(box, target="y").fit(df)
    res = gp.loo_residuals()
    U, y = gp._train
    kern = gp.model.kernel_
    mean = float(np.ravel(gp.model._y_train_mean)[0])
    sd = float(np.ravel(gp.model._y_train_std)[0])
    z = (y - mean) / sd
    K = kern(U)
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        pred = K[i, keep] @ np.linalg.solve(K[np.ix_(keep, keep)], z[keep])
        assert res[i] == pytest.approx((z[i] - pred) * sd, abs=1e-6 * np.ptp(y))
    assert gp.loo_rmse() == pytest.approx(float(np.sqrt(np.mean(res**2))))


def test_exact_gps_fit_a_seeded_subset_beyond_their_cap():
    """An exact GP costs O(n^3), so beyond ``max_rows`` (GP) or ``max_data`` (GEK: values plus
    gradient components) it fits a seeded random subset of the rows. The subset has the stated
    size, is the same on a second fit of the same table (identical predictions), and is drawn
    from the whole table, so OTL (6-D) is still learned over the whole box: held-out R2 at
    least 0.995 from 40 value-only rows and 0.99 from 20 rows with gradients (the GEK's 140
    data); measured 0.999 for both. A subset of the best rows instead (a local model) fails
    both: 0.969 and 0.892."""
    box, df = table("otl", 200, seed=3, grads=True)
    X, y = held_out("otl")
    gp = S.GaussianProcessSurrogate(box, target="y", gradients=False, max_rows=40).fit(df)
    again = S.GaussianProcessSurrogate(box, target="y", gradients=False, max_rows=40).fit(df)
    assert gp.metadata["rows_used"] == [40, 200] and len(gp._train[1]) == 40
    assert gp.metadata["n_train"] == 200  # the metadata names the whole table, as the digest
    assert np.array_equal(gp.predict(X[:50])[0], again.predict(X[:50])[0])
    assert S.metrics(y, *gp.predict(X))["r2"] >= 0.995
    gek = S.GradientGP(box, target="y", max_data=140).fit(df)
    assert gek.metadata["rows_used"] == [20, 200] and gek._U.shape[0] == 20
    assert S.metrics(y, *gek.predict(X))["r2"] >= 0.99
    # below the cap, or without one, every row is used
    assert "rows_used" not in S.GaussianProcessSurrogate(box, target="y").fit(df.head(30)).metadata
    assert S.GradientGP(box, target="y", max_data=10_000).fit(df.head(30))._U.shape[0] == 30


def test_the_campaign_fits_run_on_one_torch_thread_and_restore_the_callers_setting(monkeypatch):
    """The report and the campaign's surrogate training run their many small fits with torch
    on one thread (on torch's default two, a report beside busy processes took 3x to over 10x
    as long, bench/report_threads.py); the caller's setting comes back after the block, also
    when it raises. Each entry point is stopped at its first step with the thread
    count recorded. Fails if the pin is dropped from either or the setting leaks."""
    import types

    import torch

    import campaigns.campaign as cc
    import campaigns.folder as cf
    import campaigns.report as cr

    seen = []

    class StopHereError(Exception):
        pass

    def record(*args, **kwargs):
        seen.append(torch.get_num_threads())
        raise StopHereError

    monkeypatch.setattr(cc, "trials_frame", record)
    monkeypatch.setattr(cf.CampaignFolder, "open", staticmethod(record))
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with pytest.raises(StopHereError):
            cc.train_surrogates(types.SimpleNamespace(spec=None), study=object())
        assert torch.get_num_threads() == 2
        with pytest.raises(StopHereError):
            cr.write_report("unused")
        assert torch.get_num_threads() == 2
        assert seen == [1, 1]
    finally:
        torch.set_num_threads(before)

"""Node kernels and the compiled-kernel cache: exact derivatives, one entry for concurrent
builders, corrupt entries rebuilt, identical results with and without compiled code, nothing
written outside the cache."""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import fullmodel as fm
from fullmodel.kernels import LIBRARY, MANIFEST, NodeKernels, load_or_build
from fullmodel.ocp import assembly

REPO = Path(__file__).resolve().parents[1]
DESIGN = ["gear_ratio", "brake_balance"]


def kernels_of(problem):
    """The node kernels a problem was built with."""
    return problem.ocp.node_kernels(problem.options.compile)


def have_compiler() -> bool:
    return shutil.which(os.environ.get("CC", "gcc")) is not None


needs_cc = pytest.mark.skipif(not have_compiler(), reason="no C compiler on PATH")


@pytest.fixture(scope="module")
def car():
    return fm.load_vehicle()


@pytest.fixture(scope="module")
def problem(car):
    return fm.LapTimeProblem(
        car, "chicane-short", spacing=20.0, design_variables=DESIGN, compile="off"
    )


@pytest.fixture(scope="module")
def built(problem, tmp_path_factory):
    """One compiled entry, built once for the module in a private cache folder."""
    if not have_compiler():
        pytest.skip("no C compiler on PATH")
    base = tmp_path_factory.mktemp("cache")  # as CHICANE_CACHE_DIR: entries in base/kernels
    functions, entry = load_or_build(kernels_of(problem), root=base / "kernels")
    return base / "kernels", entry


def _point(problem, free, seed):
    """A random but physical point: the QSS guess with noise, random multipliers."""
    _, fns = problem.solvers.get(free)
    p = problem.model.params({})
    w0, _ = problem.guesses.qss(fns.layout, p)
    rng = np.random.default_rng(seed)
    w = np.concatenate([w0, [p[DESIGN.index(f)] for f in free]])
    w = w + 0.02 * rng.standard_normal(len(w))
    lam = rng.standard_normal(len(fns.lbg))
    return w, p, lam


@pytest.mark.parametrize("free", [(), ("gear_ratio",)])
def test_kernel_derivatives_equal_casadi_automatic_derivatives(problem, free):
    """The assembled Jacobian, gradient, Hessian of the Lagrangian and design gradient against
    CasADi's own automatic differentiation of the mapped graph (an independent derivation of
    the same NLP). 1e-9 relative: both are exact, so only rounding differs."""
    _, fns = problem.solvers.get(free)
    nlp, ref = assembly.casadi_ad_nlp(problem.transcription, free)
    sym = ref.symbols
    w, p, lam = _point(problem, free, seed=7)
    jac_ref = ca.Function("j", [sym["w"], sym["p"]], [ca.jacobian(sym["g"], sym["w"])])(w, p)
    grad_ref = ca.Function("g", [sym["w"], sym["p"]], [ca.gradient(sym["f"], sym["w"])])(w, p)
    lag = 0.7 * sym["f"] + ca.dot(lam, sym["g"])
    hess_ref = ca.Function("h", [sym["w"], sym["p"]], [ca.triu(ca.hessian(lag, sym["w"])[0])])(w, p)
    lagp_ref = ca.Function(
        "lp", [sym["w"], sym["p"]], [ca.gradient(sym["f"] + ca.dot(lam, sym["g"]), sym["p"])]
    )(w, p)

    def close(got, want, what):
        got, want = ca.densify(ca.DM(got)).full(), ca.densify(ca.DM(want)).full()
        scale = max(1.0, np.abs(want).max())
        assert np.abs(got - want).max() <= 1e-9 * scale, what

    g_val, jac = fns.jac_g(w, p)
    close(jac, jac_ref, "constraint Jacobian")
    close(g_val, ca.Function("g", [sym["w"], sym["p"]], [sym["g"]])(w, p), "constraints")
    close(fns.grad_f(w, p)[1], grad_ref, "objective gradient")
    close(fns.hess_lag(w, p, 0.7, lam), hess_ref, "Hessian of the Lagrangian")
    if not free:
        close(fns.objective_p(w, p, lam), lagp_ref, "d(Lagrangian)/d(design)")


@needs_cc
def test_compiled_and_vm_kernels_give_the_same_lap(car, built, monkeypatch):
    """Compiled kernels change the arithmetic's order only: lap time within 1e-9 s."""
    root, entry = built
    monkeypatch.setenv("CHICANE_CACHE_DIR", str(root.parent))
    vm = fm.LapTimeProblem(
        car, "chicane-short", spacing=20.0, design_variables=DESIGN, compile="off"
    ).solve()
    compiled_problem = fm.LapTimeProblem(
        car, "chicane-short", spacing=20.0, design_variables=DESIGN, compile="on"
    )
    assert kernels_of(compiled_problem).compiled is not None
    assert kernels_of(compiled_problem).compiled == entry  # loaded, not built again
    compiled = compiled_problem.solve()
    assert vm.success and compiled.success
    assert compiled.lap_time_s == pytest.approx(vm.lap_time_s, abs=1e-9)
    assert compiled.iterations == vm.iterations
    for name in DESIGN:
        assert compiled.gradient[name] == pytest.approx(vm.gradient[name], rel=1e-6, abs=1e-9)


@needs_cc
def test_a_corrupt_entry_is_logged_and_rebuilt_never_loaded(problem, built, tmp_path, caplog):
    root, entry = built
    copy = tmp_path / "cache"
    shutil.copytree(root, copy)
    lib = copy / entry.name / LIBRARY
    data = bytearray(lib.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64  # flipped bytes in the code
    lib.write_bytes(bytes(data))
    with caplog.at_level(logging.INFO, logger="chicane.kernels"):
        functions, again = load_or_build(kernels_of(problem), root=copy)
    assert again == copy / entry.name
    assert any(
        "corrupt or stale" in r.getMessage() and "checksum" in r.getMessage()
        for r in caplog.records
    ), [r.getMessage() for r in caplog.records]
    assert any("compiled kernels in" in r.getMessage() for r in caplog.records)
    assert kernels_of(problem).agree(functions) is None
    # a manifest that does not parse is treated the same way
    (copy / entry.name / MANIFEST).write_text("{not json")
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="chicane.kernels"):
        load_or_build(kernels_of(problem), root=copy)
    assert any("manifest unreadable" in r.getMessage() for r in caplog.records)
    assert sorted(p.name for p in copy.iterdir() if not p.name.endswith(".lock")) == [entry.name]


@needs_cc
def test_two_processes_building_the_same_entry_end_with_one_working_entry(tmp_path):
    cache = tmp_path / "cache"
    script = textwrap.dedent(
        f"""
        import fullmodel as fm
        pb = fm.LapTimeProblem(fm.load_vehicle(), "chicane-short", spacing=20.0,
                               design_variables={DESIGN!r}, compile="on")
        assert pb.ocp.node_kernels(pb.options.compile).compiled is not None
        r = pb.solve()
        print(repr(r.lap_time_s), r.success)
        """
    )
    env = dict(os.environ, CHICANE_CACHE_DIR=str(cache))
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script],
            cwd=tmp_path,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=900) for p in procs]
    for p, (_out, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err[-2000:]
    laps = {out.split()[0] for out, _ in outs}
    assert len(laps) == 1 and all(out.split()[1] == "True" for out, _ in outs)
    entries = [p.name for p in (cache / "kernels").iterdir() if not p.name.endswith(".lock")]
    assert len(entries) == 1, entries  # no second entry, no leftover build folder
    # nothing written to the working directory by a solve
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]


def test_the_cache_follows_the_environment(monkeypatch, tmp_path):
    from fullmodel.kernels import cache_dir

    monkeypatch.delenv("CHICANE_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "chicane" / "kernels"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "chicane" / "kernels"


def test_bad_compile_mode_is_one_clear_line(car):
    with pytest.raises(fm.laptime.ProblemError, match="compile = 'sometimes'"):
        fm.LapTimeProblem(car, "chicane-short", spacing=20.0, compile="sometimes")


def test_node_kernels_are_the_node_function():
    """The value kernel is the node function itself at a random point (no reordering)."""
    pb = fm.LapTimeProblem(fm.load_vehicle(), "chicane-short", spacing=20.0, compile="off")
    k = NodeKernels(pb.node)
    z, kappa, _ = k.test_point()
    cuts = np.cumsum([0, k.nx, k.nu, k.na, k.np])
    parts = [z[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    want = np.concatenate([np.asarray(v).ravel() for v in pb.node(*parts, kappa)])
    assert np.allclose(np.asarray(k.vm["value"](z, kappa)).ravel(), want, rtol=0, atol=1e-12)

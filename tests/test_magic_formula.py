"""Magic Formula physics: invariants, a second derivation, signs, derivatives.

Tolerances: the CasADi Function and the plain-Python derivation evaluate the same formulas in a
different order, so they agree to a few ulps of the largest term: 1e-9 relative is generous
and still catches any wrong coefficient (each changes forces by >1e-4). The B-factor guard
eps = 1e-6 added to C*D (~1e3-1e4 N) moves forces by <1e-9 relative.
"""

from __future__ import annotations

import itertools
import math
import shutil
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType

import mf_reference as ref
import numpy as np
import pytest
from conftest import shared_tire

from fullmodel.tire import (
    FORCE_NAMES,
    MagicFormula,
    Regularisation,
    parameters_from_tir,
    read_tir,
)

SHIFTS = """PHX1 PHX2 PVX1 PVX2 PHY1 PHY2 PHY3 PVY1 PVY2 PVY3 PVY4 PKY6 PKY7 RHX1 RHY1 RHY2
RVY1 RVY2 RVY3 QHZ1 QHZ2 QHZ3 QHZ4 QDZ6 QDZ7 QDZ8 QDZ9 QDZ10 QDZ11 QSX1 QSX2 QSX3 QSX4 QSX10
QSX12 QSX13 SSZ1 SSZ2 SSZ3 SSZ4""".split()

BOX_LOADS = (0.5, 1.0, 1.5)
BOX_SLIPS = np.linspace(-0.3, 0.3, 13)  # includes exact zero
BOX_CAMBERS = (0.0, 0.05)


def load(path, **options) -> MagicFormula:
    return MagicFormula.from_tir(path, **options)


def without_shifts(tire: MagicFormula) -> MagicFormula:
    """The same tire with every shift, ply-steer, conicity and camber-thrust term set to 0."""
    values = dict(tire.parameters.values)
    values.update({k: 0.0 for k in SHIFTS})
    return MagicFormula(replace(tire.parameters, values=MappingProxyType(values)))


def box_grid(tire: MagicFormula):
    grid = np.array(list(itertools.product(BOX_LOADS, BOX_SLIPS, BOX_SLIPS, BOX_CAMBERS)))
    return dict(
        fz=grid[:, 0] * tire.fnomin,
        slip_ratio=grid[:, 1],
        slip_angle=grid[:, 2],
        camber=grid[:, 3],
        vx=20.0,
    )


def test_pure_and_combined_forces_match_a_second_derivation(tire_path):
    tire = load(tire_path)
    c, v = dict(tire.parameters.values), tire.version
    pts = box_grid(tire)
    out = tire.evaluate(**pts)
    scale_x = np.max(np.abs(out["Fx"]))
    scale_y = np.max(np.abs(out["Fy"]))
    for i in range(0, len(pts["fz"]), 7):
        fz, k, a, g = (float(pts[n][i]) for n in ("fz", "slip_ratio", "slip_angle", "camber"))
        fx0 = ref.pure_longitudinal(c, v, fz, k, g)
        fy0, muy = ref.pure_lateral(c, v, fz, a, g)
        fx, fy = ref.combined(c, v, fz, k, a, g)
        assert out["Fx0"][i] == pytest.approx(fx0, abs=1e-9 * scale_x)
        assert out["Fy0"][i] == pytest.approx(fy0, abs=1e-9 * scale_y)
        assert out["muy"][i] == pytest.approx(muy, rel=1e-12)
        assert out["Fx"][i] == pytest.approx(fx, abs=1e-9 * scale_x)
        assert out["Fy"][i] == pytest.approx(fy, abs=1e-9 * scale_y)


def test_zero_slip_and_camber_leave_only_the_shifts(tire_path):
    tire = load(tire_path)
    clean = without_shifts(tire)
    fz = np.array(BOX_LOADS) * tire.fnomin
    out = clean.evaluate(fz=fz, vx=20.0)
    for name in ("Fx", "Fy", "Mz", "Mx"):
        np.testing.assert_allclose(out[name], 0.0, atol=1e-9, err_msg=name)
    # With its shifts the tire gives Fx0 = MF(SHx) + SVx at kappa = 0: the second derivation.
    full = tire.evaluate(fz=fz, vx=20.0)
    c = dict(tire.parameters.values)
    for i, f in enumerate(fz.tolist()):
        assert full["Fx0"][i] == pytest.approx(
            ref.pure_longitudinal(c, tire.version, f, 0, 0), abs=1e-7
        )


def test_peak_of_pure_longitudinal_force_equals_D(tire_path):
    tire = without_shifts(load(tire_path))
    kappa = np.linspace(0.0, 0.6, 60001)
    for load_factor in BOX_LOADS:
        fz = load_factor * tire.fnomin
        out = tire.evaluate(fz=fz, slip_ratio=kappa, vx=20.0)
        D = float(out["mux"][0]) * fz
        if tire.parameters["PCX1"] <= 1.0:
            pytest.skip("C <= 1: the curve has no interior peak")
        # Near the peak Fx0 = D (1 - O(dk^2)); with dk = 1e-5 the grid error is < 1e-8 D.
        assert out["Fx0"].max() == pytest.approx(D, rel=1e-7)


def test_combined_weights_are_one_at_zero_opposite_slip(tire_path):
    tire = load(tire_path)
    fz = np.repeat(np.array(BOX_LOADS) * tire.fnomin, len(BOX_SLIPS))
    s = np.tile(BOX_SLIPS, len(BOX_LOADS))
    for g in BOX_CAMBERS:
        lon = tire.evaluate(fz=fz, slip_ratio=s, slip_angle=0.0, camber=g, vx=20.0)
        np.testing.assert_allclose(lon["Fx"], lon["Fx0"], rtol=1e-12, atol=1e-9)
        lat = tire.evaluate(fz=fz, slip_ratio=0.0, slip_angle=s, camber=g, vx=20.0)
        np.testing.assert_allclose(lat["Fy"], lat["Fy0"], rtol=1e-12, atol=1e-9)


def _friction_bound(p, camber: float) -> dict:
    """An upper bound of |F| / Fz from the file's own coefficients, at loads below FNOMIN
    (-1 <= dfz <= 0) and nominal pressure: the peak factor |PD*1| + |PD*2| with its camber
    factor, plus the vertical shifts (for Fy also the combined-slip shift SVyk <= mu_y
    (|RVY1| + |RVY2| + |RVY3 gamma|)), times the friction scaling factor. Combined-slip
    weights are at most one."""
    c = lambda k: abs(p.values.get(k, 0.0))  # noqa: E731 - a local shorthand
    g2 = camber * camber
    mux = (c("PDX1") + c("PDX2")) * (1 + c("PDX3") * g2) * c("LMUX")
    muy = (c("PDY1") + c("PDY2")) * (1 + c("PDY3") * g2) * c("LMUY")
    svx = (c("PVX1") + c("PVX2")) * c("LMUX")
    svy = (c("PVY1") + c("PVY2") + (c("PVY3") + c("PVY4")) * abs(camber)) * c("LMUY")
    svyk = muy * (c("RVY1") + c("RVY2") + c("RVY3") * abs(camber))
    return {"Fx": mux + svx, "Fy": muy + svy + svyk}


def test_forces_and_moments_vanish_with_load(tire_path):
    tire = load(tire_path)
    bound = _friction_bound(tire.parameters, 0.05)
    assert bound["Fy"] < 4.0  # a real tire: the bound is tight enough to mean something
    for fz in (1e-3, 1e-2, 1.0):
        out = tire.evaluate(fz=fz, slip_ratio=0.1, slip_angle=0.1, camber=0.05, vx=20.0)
        for name in ("Fx", "Fy"):
            assert abs(out[name]) <= bound[name] * fz * (1 + 1e-9), (name, out[name] / fz)
        for name in ("Mx", "My", "Mz"):
            assert abs(out[name]) <= 5.0 * fz * tire.parameters.unloaded_radius + 1e-2 * fz**0.5, (
                name
            )


def test_values_and_gradients_are_finite_over_the_box_including_zero_slip(tire_path):
    tire = load(tire_path)
    pts = box_grid(tire)
    forces, jac = tire.evaluate_with_jacobian(**pts)
    for name in FORCE_NAMES:
        assert np.isfinite(forces[name]).all(), name
    assert np.isfinite(jac).all()
    # exactly straight running: kappa = alpha = gamma = 0 (the sqrt of the equivalent slip)
    _, jac0 = tire.evaluate_with_jacobian(fz=tire.fnomin, vx=20.0)
    assert np.isfinite(jac0).all()


def test_jacobian_matches_central_differences():
    tire = load(shared_tire("MagicFormula61_Parameters.tir"))
    x0 = dict(fz=6000.0, slip_ratio=0.05, slip_angle=0.08, camber=0.03, vx=20.0)
    forces, jac = tire.evaluate_with_jacobian(**x0)
    for j, name in enumerate(("fz", "slip_ratio", "slip_angle", "camber", "vx")):
        h = 1e-5 * max(1.0, abs(x0[name]))
        hi, lo = dict(x0), dict(x0)
        hi[name] += h
        lo[name] -= h
        a, b = tire.evaluate(**hi), tire.evaluate(**lo)
        fd = np.array([(a[k] - b[k]) / (2 * h) for k in FORCE_NAMES]).ravel()
        # central differences are O(h^2) accurate: 1e-6 of the column's largest entry
        np.testing.assert_allclose(jac[0, :, j], fd, atol=1e-6 * max(1.0, np.abs(fd).max()))


def test_iso_w_signs():
    tire = load(shared_tire("MagicFormula61_Parameters.tir"))
    fz, v0 = tire.fnomin, tire.parameters["LONGVL"]
    assert tire.evaluate(fz=fz, slip_angle=0.1, vx=v0)["Fy"] < 0  # +alpha gives -Fy
    assert tire.evaluate(fz=fz, slip_angle=0.02, vx=v0)["Mz"] > 0  # restoring
    assert tire.evaluate(fz=fz, slip_ratio=0.1, vx=v0)["Fx"] > 0  # driving
    assert tire.evaluate(fz=fz, slip_ratio=-0.1, vx=v0)["Fx"] < 0  # braking
    assert tire.evaluate(fz=fz, vx=v0)["My"] < 0  # rolling resistance opposes rolling
    # MFeval's published check on this file: alpha = +0.1 rad at FNOMIN gives Fy near -6.8 kN
    assert -7.0e3 < tire.evaluate(fz=fz, slip_angle=0.1, vx=v0)["Fy"] < -6.5e3


def test_stiffness_outputs_are_the_slopes_at_the_origin(tire_path):
    tire = load(tire_path)
    c = tire.parameters
    for f in BOX_LOADS:
        fz = f * tire.fnomin
        out = tire.evaluate(fz=fz, vx=20.0)
        fz0p = c["FNOMIN"] * c["LFZO"]
        dfz = (fz - fz0p) / fz0p
        kappa0 = -(c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]  # where kappa_x = 0
        h = 1e-6
        lo = tire.evaluate(fz=fz, slip_ratio=kappa0 - h, vx=20.0)["Fx0"]
        hi = tire.evaluate(fz=fz, slip_ratio=kappa0 + h, vx=20.0)["Fx0"]
        assert (hi - lo) / (2 * h) == pytest.approx(out["Kxk"], rel=1e-5)


def test_curvature_factor_is_clamped_to_one():
    """suv_Pac02Tire has REX1 = 1.644: Exa > 1 unless clamped (MF_NOTES pitfall 6)."""
    path = shared_tire("suv_Pac02Tire.tir")
    tire = load(path)
    c = dict(tire.parameters.values)
    fz, k, a = 4000.0, 0.1, 0.2
    clamped = ref.combined(c, "5.2", fz, k, a, 0.0, clamp=True)
    unclamped = ref.combined(c, "5.2", fz, k, a, 0.0, clamp=False)
    assert abs(clamped[0] - unclamped[0]) > 50.0  # the clamp matters here
    got = tire.evaluate(fz=fz, slip_ratio=k, slip_angle=a, vx=20.0)
    assert got["Fx"] == pytest.approx(clamped[0], rel=1e-10)


def test_limit_checks_change_nothing_inside_the_ranges_and_saturate_outside():
    path = shared_tire("MagicFormula61_Parameters.tir")
    free, limited = load(path), load(path, limit_checks=True)
    pts = box_grid(free)
    a, b = free.evaluate(**pts), limited.evaluate(**pts)
    for name in FORCE_NAMES:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-12, atol=1e-9, err_msg=name)
    kpumax = limited.parameters.ranges["KPUMAX"]
    beyond = limited.evaluate(fz=6000.0, slip_ratio=kpumax + 0.5, vx=20.0)
    at = limited.evaluate(fz=6000.0, slip_ratio=kpumax, vx=20.0)
    assert beyond["Fx"] == pytest.approx(at["Fx"], rel=1e-12)


def test_standstill_is_finite_and_has_no_rolling_resistance(tire_path):
    tire = load(tire_path)
    out = tire.evaluate(fz=tire.fnomin, slip_ratio=0.0, slip_angle=0.0, vx=0.0)
    assert all(np.isfinite(out[n]).all() for n in FORCE_NAMES)
    assert out["My"] == 0.0


def test_mf52_camber_scaling_factors_enter_as_gamma_y():
    """In MF 5.2 camber enters Fy as gamma_y = gamma * LGAY: doubling LGAY at gamma equals
    LGAY = 1 at 2 gamma (all other Fy terms are camber-free)."""
    tire = load(shared_tire("MagicFormula52_Parameters.tir"))
    values = dict(tire.parameters.values)
    values["LGAY"] = 2.0
    scaled = MagicFormula(replace(tire.parameters, values=MappingProxyType(values)))
    a = scaled.evaluate(fz=9000.0, slip_angle=0.05, camber=0.02, vx=20.0)["Fy0"]
    b = tire.evaluate(fz=9000.0, slip_angle=0.05, camber=0.04, vx=20.0)["Fy0"]
    assert a == pytest.approx(b, rel=1e-12)


def test_batch_equals_pointwise_and_keeps_shape():
    tire = load(shared_tire("PacejkaBook_Defaults.tir"))
    fz = np.full((3, 4), 4000.0)
    alpha = np.linspace(-0.2, 0.2, 12).reshape(3, 4)
    out = tire.evaluate(fz=fz, slip_angle=alpha, slip_ratio=0.05, vx=20.0)
    assert out["Fy"].shape == (3, 4)
    single = tire.evaluate(fz=4000.0, slip_angle=alpha[1, 2], slip_ratio=0.05, vx=20.0)
    assert out["Fy"][1, 2] == single["Fy"]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="the JIT needs a C compiler")
def test_jit_gives_identical_numbers():
    """2500 points: two compiled chunks of 1024 plus a remainder through the VM."""
    path = shared_tire("MagicFormula61_Parameters.tir")
    vm, jit = load(path), load(path, jit=True)
    rng = np.random.default_rng(7)
    n = 2500
    pts = dict(
        fz=rng.uniform(0.5, 1.5, n) * vm.fnomin,
        slip_ratio=rng.uniform(-0.3, 0.3, n),
        slip_angle=rng.uniform(-0.3, 0.3, n),
        camber=rng.choice([0.0, 0.05], n),
        vx=20.0,
    )
    a, b = vm.evaluate(**pts), jit.evaluate(**pts)
    for name in FORCE_NAMES:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-13, atol=1e-10)
    (_, ja), (_, jb) = vm.evaluate_with_jacobian(**pts), jit.evaluate_with_jacobian(**pts)
    np.testing.assert_allclose(ja, jb, rtol=1e-12, atol=1e-9)


def test_tire_function_is_the_symbolic_path_too():
    """The same casadi.Function serves symbols: its output is an SX expression of the inputs."""
    import casadi as ca

    tire = load(shared_tire("mf_185_80R14.tir"))
    fz, k, a = ca.SX.sym("fz"), ca.SX.sym("k"), ca.SX.sym("a")
    fx = tire.function(fz=fz, slip_ratio=k, slip_angle=a, camber=0.0, vx=30.0)["Fx"]
    f = ca.Function("f", [fz, k, a], [fx])
    num = tire.evaluate(fz=3000.0, slip_ratio=0.07, slip_angle=0.03, vx=30.0)["Fx"]
    assert float(f(3000.0, 0.07, 0.03)) == pytest.approx(float(num), rel=1e-14)
    assert math.isfinite(float(ca.Function("g", [fz, k, a], [ca.gradient(fx, k)])(3000, 0, 0)))


def test_parameters_are_plain_floats(tire_path):
    params = parameters_from_tir(read_tir(tire_path))
    assert all(type(v) is float for v in params.values.values())


def test_low_load_blend_joins_tno_factors_smoothly_and_changes_nothing_outside():
    """TNO's low-load factors of Mx and My switch at FZMIN with a kink (their slope jumps from
    3 and 2 to 1); the blend over FZMIN (1 +- 0.1) leaves every output outside that band
    equal to MF-Tyre's to rounding, and makes dMx/dFz and dMy/dFz continuous across FZMIN and
    both band edges (the one-sided slopes 1e-6 N apart agree to 1e-4 of the slope; the kink's
    jump, asserted too, is of order 1)."""
    path = Path(__file__).resolve().parents[1] / "fullmodel/data/tires/chicane_f3_slick.tir"
    exact = load(path)
    blended = load(path, regularisation=Regularisation(low_load_blend=0.1))
    fzmin = exact.parameters.ranges["FZMIN"]
    slips = dict(slip_ratio=0.08, slip_angle=0.06, camber=0.03, vx=20.0)
    outside = np.array([20.0, 60.0, 0.89 * fzmin, 1.11 * fzmin, 500.0, 3000.0])
    a, b = exact.evaluate(fz=outside, **slips), blended.evaluate(fz=outside, **slips)
    for k in FORCE_NAMES:
        np.testing.assert_allclose(b[k], a[k], rtol=1e-14, atol=0.0)

    def slopes(tire, fz, h=1e-6):
        """d(Mx, My)/dFz just below and just above ``fz``."""
        out = []
        for x in (fz - h, fz + h):
            _, jac = tire.evaluate_with_jacobian(fz=x, **slips)
            out.append(jac[0, [2, 3], 0])
        return np.array(out)

    jump = slopes(exact, fzmin)
    assert np.all(np.abs(jump[1] - jump[0]) > 0.1 * np.abs(jump[1])), jump
    for fz in (0.9 * fzmin, fzmin, 1.1 * fzmin):
        below, above = slopes(blended, fz)
        np.testing.assert_allclose(below, above, rtol=1e-4, atol=1e-9)

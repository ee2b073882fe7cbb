"""The package's own F3 slick meets the targets stated in its header."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fullmodel.tire import MagicFormula

SLICK = (
    Path(__file__).resolve().parents[1] / "fullmodel" / "data" / "tires" / "chicane_f3_slick.tir"
)


@pytest.fixture(scope="module")
def slick():
    return MagicFormula.from_tir(SLICK)


def test_peak_friction_and_its_load_sensitivity(slick):
    alpha = np.linspace(0.0, 0.4, 40001)
    kappa = np.linspace(0.0, 0.4, 40001)
    # the header's targets: mu = PD*1 + PD*2 dfz, 10% per 50% of load either way
    for load, mu_y, mu_x in ((0.5, 1.782, 1.870), (1.0, 1.62, 1.70), (1.5, 1.458, 1.530)):
        fz = load * slick.fnomin
        fy = slick.evaluate(fz=fz, slip_angle=alpha, vx=20.0)["Fy"]
        fx = slick.evaluate(fz=fz, slip_ratio=kappa, vx=20.0)["Fx"]
        # grid of 1e-5 rad: the sampled peak is within 1e-7 of the true one
        assert -fy.min() / fz == pytest.approx(mu_y, rel=1e-6)
        assert fx.max() / fz == pytest.approx(mu_x, rel=1e-6)


def test_peak_slip_and_stiffness_at_nominal_load(slick):
    fz = slick.fnomin
    alpha = np.linspace(0.0, 0.4, 4001)
    kappa = np.linspace(0.0, 0.4, 4001)
    fy = slick.evaluate(fz=fz, slip_angle=alpha, vx=20.0)["Fy"]
    fx = slick.evaluate(fz=fz, slip_ratio=kappa, vx=20.0)["Fx"]
    assert alpha[np.argmin(fy)] == pytest.approx(0.117, abs=2e-3)
    assert kappa[np.argmax(fx)] == pytest.approx(0.106, abs=2e-3)
    out = slick.evaluate(fz=fz, vx=20.0)
    assert out["Kya"] / fz == pytest.approx(-35.0, rel=1e-6)
    assert out["Kxk"] / fz == pytest.approx(40.0, rel=1e-12)


def test_symmetric_without_camber(slick):
    a = np.linspace(-0.3, 0.3, 61)
    out = slick.evaluate(fz=2500.0, slip_angle=a, slip_ratio=0.0, vx=30.0)
    np.testing.assert_allclose(out["Fy"], -out["Fy"][::-1], atol=1e-9)
    np.testing.assert_allclose(out["Mz"], -out["Mz"][::-1], atol=1e-9)


def test_pneumatic_trail_near_26_mm(slick):
    out = slick.evaluate(fz=slick.fnomin, slip_angle=0.005, vx=20.0)
    assert out["Mz"] / -out["Fy"] == pytest.approx(0.026, abs=1e-3)

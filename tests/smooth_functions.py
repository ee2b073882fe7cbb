"""Classic smooth engineering test functions for surrogate modelling, with exact gradients.

Definitions and input ranges from the Virtual Library of Simulation Experiments (Surjanovic &
Bingham, https://www.sfu.ca/~ssurjano/): OTL circuit (6-D), piston (7-D, not used), borehole
(8-D, Harper & Gupta 1983), wing weight (10-D, Forrester et al. 2008). Gradients are computed
by complex-step differentiation of the closed forms (exact to rounding), an independent route
from the surrogates' autograd.
"""

from __future__ import annotations

import numpy as np

BOREHOLE = {
    "rw": (0.05, 0.15), "r": (100.0, 50000.0), "Tu": (63070.0, 115600.0), "Hu": (990.0, 1110.0),
    "Tl": (63.1, 116.0), "Hl": (700.0, 820.0), "L": (1120.0, 1680.0), "Kw": (9855.0, 12045.0),
}
WING = {
    "Sw": (150.0, 200.0), "Wfw": (220.0, 300.0), "A": (6.0, 10.0), "Lam": (-10.0, 10.0),
    "q": (16.0, 45.0), "lam": (0.5, 1.0), "tc": (0.08, 0.18), "Nz": (2.5, 6.0),
    "Wdg": (1700.0, 2500.0), "Wp": (0.025, 0.08),
}
OTL = {
    "Rb1": (50.0, 150.0), "Rb2": (25.0, 70.0), "Rf": (0.5, 3.0), "Rc1": (1.2, 2.5),
    "Rc2": (0.25, 1.2), "beta": (50.0, 300.0),
}


def borehole(X):
    rw, r, Tu, Hu, Tl, Hl, L, Kw = (X[:, i] for i in range(8))
    lr = np.log(r / rw)
    return 2 * np.pi * Tu * (Hu - Hl) / (lr * (1 + 2 * L * Tu / (lr * rw**2 * Kw) + Tu / Tl))


def wing(X):
    Sw, Wfw, A, Lam, q, lam, tc, Nz, Wdg, Wp = (X[:, i] for i in range(10))
    c = np.cos(Lam * (np.pi / 180.0))
    return (0.036 * Sw**0.758 * Wfw**0.0035 * (A / c**2) ** 0.6 * q**0.006 * lam**0.04
            * (100 * tc / c) ** (-0.3) * (Nz * Wdg) ** 0.49 + Sw * Wp)


def otl(X):
    Rb1, Rb2, Rf, Rc1, Rc2, b = (X[:, i] for i in range(6))
    Vb1 = 12 * Rb2 / (Rb1 + Rb2)
    den = b * (Rc2 + 9) + Rf
    return ((Vb1 + 0.74) * b * (Rc2 + 9) / den + 11.35 * Rf / den
            + 0.74 * Rf * b * (Rc2 + 9) / (den * Rc1))


FUNCTIONS = {"otl": (otl, OTL), "borehole": (borehole, BOREHOLE), "wing": (wing, WING)}


def gradient(fn, X, h=1e-30):
    """Complex-step derivative of ``fn`` at ``X`` (shape (n, d)), exact to rounding."""
    X = np.asarray(X, dtype=complex)
    out = np.empty(X.shape)
    for j in range(X.shape[1]):
        Xc = X.copy()
        Xc[:, j] += 1j * h
        out[:, j] = fn(Xc).imag / h
    return out


def sample(bounds, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([b[0] for b in bounds.values()])
    hi = np.array([b[1] for b in bounds.values()])
    return lo + rng.random((n, len(bounds))) * (hi - lo)

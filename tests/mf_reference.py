"""A second, plain-Python derivation of the pure-slip and combined-slip force equations.

Scalar ``math`` code written directly from Pacejka (2012) eqs. (4.E9)-(4.E30) and
(4.E50)-(4.E67), with the TNO choices (curvature clamp, A_mu = 1, no alpha*). It shares nothing
with :mod:`fullmodel.tire.equations` but the coefficient dictionary, so agreement to rounding
error checks the CasADi transcription term by term. Turn slip, limit checks and low speed are
not covered here.
"""

from __future__ import annotations

import math


def _sign_pos(x: float) -> float:
    return 1.0 if x >= 0 else -1.0


def _sign(x: float) -> float:
    return float(x > 0) - float(x < 0)


def _magic(B, C, D, E, x):
    return D * math.sin(C * math.atan(B * x - E * (B * x - math.atan(B * x))))


def pure_longitudinal(c: dict, version: str, fz: float, kappa: float, gamma: float) -> float:
    """Fx0 [N] at pressure INFLPRES (6.1) or without pressure terms (5.2)."""
    fz0p = c["FNOMIN"] * c["LFZO"]
    dfz = (fz - fz0p) / fz0p
    dpi = 0.0 if version == "5.2" else (c["INFLPRES"] - c["NOMPRES"]) / c["NOMPRES"]
    g = gamma * (c["LGAX"] if version == "5.2" else 1.0)
    C = c["PCX1"] * c["LCX"]
    mu = (c["PDX1"] + c["PDX2"] * dfz) * (1 + c["PPX3"] * dpi + c["PPX4"] * dpi**2)
    mu *= (1 - c["PDX3"] * g * g) * c["LMUX"]
    D = mu * fz
    K = fz * (c["PKX1"] + c["PKX2"] * dfz) * math.exp(c["PKX3"] * dfz)
    K *= (1 + c["PPX1"] * dpi + c["PPX2"] * dpi**2) * c["LKX"]
    B = K / (C * D + 1e-6 * _sign_pos(D))
    SH = (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]
    SV = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * c["LMUX"]
    x = kappa + SH
    E = (c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz**2) * (1 - c["PEX4"] * _sign(x)) * c["LEX"]
    return _magic(B, C, D, min(E, 1.0), x) + SV


def pure_lateral(
    c: dict, version: str, fz: float, alpha: float, gamma: float
) -> tuple[float, float]:
    """(Fy0 [N], mu_y [-])."""
    fz0p = c["FNOMIN"] * c["LFZO"]
    dfz = (fz - fz0p) / fz0p
    if version == "5.2":
        dpi, g, pky4, pky5 = 0.0, gamma * c["LGAY"], 2.0, 0.0
    else:
        dpi = (c["INFLPRES"] - c["NOMPRES"]) / c["NOMPRES"]
        g, pky4, pky5 = gamma, c["PKY4"], c["PKY5"]
    K = c["PKY1"] * fz0p * (1 + c["PPY1"] * dpi) * (1 - c["PKY3"] * abs(g))
    K *= math.sin(
        pky4 * math.atan(fz / fz0p / ((c["PKY2"] + pky5 * g * g) * (1 + c["PPY2"] * dpi)))
    )
    K *= c["LKY"]
    if version == "5.2":
        SH = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * g
        SV = (
            fz
            * (c["PVY1"] + c["PVY2"] * dfz + (c["PVY3"] + c["PVY4"] * dfz) * g)
            * c["LVY"]
            * c["LMUY"]
        )
    else:
        SVg = fz * (c["PVY3"] + c["PVY4"] * dfz) * g * c["LKYC"] * c["LMUY"]
        Kg = fz * (c["PKY6"] + c["PKY7"] * dfz) * (1 + c["PPY5"] * dpi) * c["LKYC"]
        SH = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + (Kg * g - SVg) / (K + 1e-6 * _sign_pos(K))
        SV = fz * (c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] * c["LMUY"] + SVg
    x = alpha + SH
    C = c["PCY1"] * c["LCY"]
    mu = (c["PDY1"] + c["PDY2"] * dfz) * (1 + c["PPY3"] * dpi + c["PPY4"] * dpi**2)
    mu *= (1 - c["PDY3"] * g * g) * c["LMUY"]
    D = mu * fz
    E = (c["PEY1"] + c["PEY2"] * dfz) * (
        1 + c["PEY5"] * g * g - (c["PEY3"] + c["PEY4"] * g) * _sign_pos(x)
    )
    E *= c["LEY"]
    B = K / (C * D + 1e-6 * _sign_pos(D))
    return _magic(B, C, D, min(E, 1.0), x) + SV, mu


def combined(
    c: dict, version: str, fz: float, kappa: float, alpha: float, gamma: float, clamp: bool = True
) -> tuple[float, float]:
    """(Fx, Fy) [N] under combined slip; ``clamp=False`` skips the E <= 1 limit of Exa, Eyk."""
    fz0p = c["FNOMIN"] * c["LFZO"]
    dfz = (fz - fz0p) / fz0p
    gy = gamma * (c["LGAY"] if version == "5.2" else 1.0)
    gx = gamma * (c["LGAX"] if version == "5.2" else 1.0)
    fx0 = pure_longitudinal(c, version, fz, kappa, gamma)
    fy0, muy = pure_lateral(c, version, fz, alpha, gamma)

    def weight(B, C, E, x):
        return math.cos(C * math.atan(B * x - E * (B * x - math.atan(B * x))))

    Exa = c["REX1"] + c["REX2"] * dfz
    Eyk = c["REY1"] + c["REY2"] * dfz
    if clamp:
        Exa, Eyk = min(Exa, 1.0), min(Eyk, 1.0)
    Bxa = (c["RBX1"] + c["RBX3"] * gx * gx) * math.cos(math.atan(c["RBX2"] * kappa)) * c["LXAL"]
    Gxa = weight(Bxa, c["RCX1"], Exa, alpha + c["RHX1"]) / weight(Bxa, c["RCX1"], Exa, c["RHX1"])
    SHyk = c["RHY1"] + c["RHY2"] * dfz
    Byk = (
        (c["RBY1"] + c["RBY4"] * gy * gy)
        * math.cos(math.atan(c["RBY2"] * (alpha - c["RBY3"])))
        * c["LYKA"]
    )
    Gyk = weight(Byk, c["RCY1"], Eyk, kappa + SHyk) / weight(Byk, c["RCY1"], Eyk, SHyk)
    DVyk = (
        muy
        * fz
        * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * gy)
        * math.cos(math.atan(c["RVY4"] * alpha))
    )
    SVyk = DVyk * math.sin(c["RVY5"] * math.atan(c["RVY6"] * kappa)) * c["LVYKA"]
    return Gxa * fx0, Gyk * fy0 + SVyk

"""Steady-state Magic Formula equations (MF 5.2 / PAC2002 and MF 6.1) as CasADi expressions.

Written once, symbolically; :class:`fullmodel.tire.MagicFormula` traces them into a
``casadi.Function`` that serves numbers (``.evaluate``, ``.map``), the vehicle model and the NLP.

Sources and choices
-------------------
Equation numbers ``(4.Exx)`` are those of Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. (2012),
section 4.3.2; ``(Axx)`` those of Besselink, Schmeitz, Pacejka, "An improved Magic Formula/Swift
tyre model that can handle inflation pressure changes", VSD 48 (2010), appendix. The target
behaviour is TNO MF-Tyre's, as documented by MFeval (which is correlated against it); where the
book and TNO differ the TNO choice is taken (``shared/tires/MF_NOTES.md`` pitfall 5):

* slip angle used as given (no ``tan``), camber as given (no ``sin``): MF-Tyre's default;
* A_mu = 1 in the "digressive" friction scaling, so lambda_mu' = lambda_mu*;
* curvature factors Ex, Ey, Et, Exa, Eyk clamped to at most 1 (``fmin``);
* Bt with QBZ4*gamma + QBZ5*|gamma| (A58); Dt with QDZ3*gamma, no abs (A60);
* equivalent slip angles of the combined-slip Mz in the atan/tan form (A54, A55);
* moment arm s with the unscaled Fz0 (A56); pneumatic trail multiplied by LFZO;
* My of the paper form (A48) for 6.1, negative for forward rolling in ISO, and of the MF-Tyre
  5.2 manual for 5.2; Mx of the TNO manual form with QSX1-QSX14;
* the low-load factors of Mx and My below FZMIN and the near-lock My interpolation of TNO.

MF 5.2 specifics (MF-Tyre 5.2 manual): camber enters as gamma_x,y,z = gamma * LGAX, LGAY, LGAZ;
PKY4 is the fixed 2 and PKY5 = 0; the camber shift of Fy is PHY3*gamma_y and the camber part of
SVy is scaled by LVY; the trail multiplies Fy - SVyk. No pressure dependence (dpi = 0).

Guards (each a named constant of :class:`Regularisation`)
----------------------------------------------------------
* ``sign(0) = +1`` wherever a sign guards a denominator (B = K / (C D + eps sgn D), Kya');
* ``Vc' = Vc + eps_v`` in cos(alpha') = Vcx / Vc';
* the combined-slip equivalent angle uses sqrt(x + eps_sqrt**2): the plain sqrt has a NaN
  derivative at alpha = kappa = 0, which would poison NLP Jacobians at straight running;
* negative loads are set to 0 (MF describes a tyre in contact only).

Axes: ISO-W (TYDEX W) of the file: x forward, y left, z up, Fz a positive load; with usual
files positive slip angle gives negative Fy, a restoring (positive) Mz and negative My.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from fullmodel.errors import TireFileError
from fullmodel.tire.parameters import MF52, TireParameters

__all__ = ["Regularisation", "magic_formula_expressions", "OUTPUT_NAMES"]

OUTPUT_NAMES = ("Fx", "Fy", "Mx", "My", "Mz", "Fx0", "Fy0", "Kxk", "Kya", "mux", "muy")


@dataclass(frozen=True)
class Regularisation:
    """Small constants that keep the equations finite.

    eps: denominator guard of B factors and Kya' (MFeval uses 1e-6; magnitudes there are
        1e2-1e5, so the relative effect is below 1e-8).
    eps_v: speed guard in cos(alpha') = Vcx / (Vc + eps_v) [m/s].
    eps_sqrt: radius [rad] added inside the sqrt of the combined-slip equivalent angles so that
        their derivative exists at alpha = kappa = 0; shifts the angle by at most eps_sqrt.
    low_load_blend: half-width, as a share of FZMIN, of a C2 blend of TNO's low-load factors
        of Mx and My (Fz (Fz / FZMIN)^2 and Fz (Fz / FZMIN) below FZMIN, Fz above) across
        FZMIN; 0 (the default, MF-Tyre's) switches with a kink: the factors' slope jumps from
        3 and 2 to 1 there. An optimiser's iterate that parks a wheel's load on the kink cycles
        across it (a Norisring lap with its inner front wheel at 100.3 N: 1,500 iterations, the
        dual infeasibility stuck at 6.5e-5); the vehicle model blends over 10%. Loads outside
        FZMIN (1 +- low_load_blend) are unchanged.
    """

    eps: float = 1e-6
    eps_v: float = 1e-6
    eps_sqrt: float = 1e-9
    low_load_blend: float = 0.0


DEFAULT_REGULARISATION = Regularisation()


def _low_load(fz, fzmin, power, blend):
    """TNO's low-load factor Fz (Fz / FZMIN)^power below FZMIN, Fz above; with ``blend`` > 0
    the two branches are joined by the quintic smoothstep S(t) = 6t^5 - 15t^4 + 10t^3 over
    FZMIN (1 +- blend) (S' and S'' vanish at both ends, so the factor is C2)."""
    low = fz * (fz / fzmin) ** power
    if blend <= 0:
        return ca.if_else(fz < fzmin, low, fz)
    a, b = fzmin * (1.0 - blend), fzmin * (1.0 + blend)
    t = ca.fmin(ca.fmax((fz - a) / (b - a), 0.0), 1.0)
    step = t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
    return ca.if_else(fz <= a, low, ca.if_else(fz >= b, fz, low + step * (fz - low)))


def _sgn(x):
    """sign with sign(0) = +1, as the MF denominators need (MF_NOTES pitfall 7)."""
    return ca.if_else(x >= 0, 1.0, -1.0)


def _cos_atan(x):
    """cos(atan(x)) written as 1/sqrt(1 + x**2): the same number, a third of the cost."""
    return 1.0 / ca.sqrt(1.0 + x * x)


def _mf_core(B, C, D, E, x):
    """D sin(C atan(B x - E (B x - atan(B x)))), the Magic Formula core."""
    Bx = B * x
    return D * ca.sin(C * ca.atan(Bx - E * (Bx - ca.atan(Bx))))


def _weight(B, C, E, x):
    """cos(C atan(B x - E (B x - atan(B x)))), the combined-slip weighting core."""
    Bx = B * x
    return ca.cos(C * ca.atan(Bx - E * (Bx - ca.atan(Bx))))


def magic_formula_expressions(
    p: TireParameters,
    fz,
    kappa,
    alpha,
    gamma,
    vx,
    *,
    pressure: float | None = None,
    limit_checks: bool = False,
    reg: Regularisation = DEFAULT_REGULARISATION,
) -> dict:
    """Return the outputs of :data:`OUTPUT_NAMES` as CasADi expressions of the inputs.

    Inputs: fz normal load [N] (>= 0), kappa slip ratio [-], alpha slip angle [rad], gamma
    inclination (camber) [rad], vx forward speed of the wheel centre [m/s]; all in ISO-W.
    ``pressure`` [Pa] (MF 6.1 only) defaults to the file's INFLPRES. ``limit_checks``
    saturates the inputs to the file's validity ranges and applies the low-speed reductions
    below VXLOW, as MF-Tyre does with its "limit checks" use mode.
    """
    c = p.values
    v52 = p.version == MF52
    eps = reg.eps

    Fz0 = c["FNOMIN"]
    R0 = c["UNLOADED_RADIUS"]
    V0 = c["LONGVL"]
    LFZO = c["LFZO"]
    Fz0p = LFZO * Fz0  # (4.E1)
    kappa_raw = kappa

    fz = ca.fmax(fz, 0.0)  # MF describes a tyre in contact: negative loads are zeroed
    fz_mz = fz
    red_smooth = 1.0
    if limit_checks:
        need = ("FZMIN", "FZMAX", "KPUMIN", "KPUMAX", "ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX")
        missing = [k for k in need if k not in p.ranges]
        if missing:
            raise TireFileError(
                f"{p.source}: limit checks need the range key(s) {', '.join(missing)}"
            )
        r = p.ranges
        vxlow = c["VXLOW"]
        low = ca.fabs(vx) <= vxlow
        red_lin = ca.if_else(low, ca.fabs(vx) / vxlow, 1.0)
        red_smooth = ca.if_else(low, 1.0 - 0.5 * (1.0 + ca.cos(math.pi * vx / vxlow)), 1.0)
        kappa = kappa * red_lin
        speed_sum = ca.fabs(vx) + ca.fabs(ca.tan(alpha) * vx)
        alpha = ca.if_else(speed_sum < vxlow, alpha * speed_sum / vxlow, alpha)
        alpha = ca.fmin(ca.fmax(alpha, r["ALPMIN"]), r["ALPMAX"])
        gamma = ca.fmin(ca.fmax(gamma, r["CAMMIN"]), r["CAMMAX"])
        kappa = ca.fmin(ca.fmax(kappa, r["KPUMIN"]), r["KPUMAX"])
        fz = ca.fmin(fz, r["FZMAX"])
        fz_mz = ca.fmax(fz, r["FZMIN"])  # TNO uses Fz >= FZMIN in the Mz terms

    dfz = (fz - Fz0p) / Fz0p  # (4.E2a)
    if v52:
        dpi = 0.0
        p_ratio = 1.0
        gx, gy, gz = gamma * c["LGAX"], gamma * c["LGAY"], gamma * c["LGAZ"]
        PKY4, PKY5 = 2.0, 0.0
    else:
        pres = c["INFLPRES"] if pressure is None else float(pressure)
        dpi = (pres - c["NOMPRES"]) / c["NOMPRES"]  # (4.E2b)
        p_ratio = pres / c["NOMPRES"]
        gx = gy = gz = gamma
        PKY4, PKY5 = c["PKY4"], c["PKY5"]

    # Slip velocities and the friction decay with slip speed (4.E7, LMUV = 0 is neutral).
    avx = ca.fabs(vx)
    Vsx = -kappa * avx
    Vsy = ca.tan(alpha) * avx
    Vs = ca.sqrt(Vsx**2 + Vsy**2 + reg.eps_sqrt**2)
    Vc = ca.sqrt(vx**2 + Vsy**2 + reg.eps_v**2)  # eps_v keeps d(Vc) finite at standstill
    cos_alpha_prime = vx / (Vc + reg.eps_v)  # cos(acos(Vcx/Vc')) (4.E6), written directly
    LMUX = c["LMUX"] / (1.0 + c["LMUV"] * Vs / V0)
    LMUY = c["LMUY"] / (1.0 + c["LMUV"] * Vs / V0)
    LMUXp, LMUYp = LMUX, LMUY  # A_mu = 1 (TNO)

    # ---- pure longitudinal slip (4.E9-4.E18) -------------------------------------------
    Cx = c["PCX1"] * c["LCX"]
    mux = (
        (c["PDX1"] + c["PDX2"] * dfz)
        * (1.0 + c["PPX3"] * dpi + c["PPX4"] * dpi**2)
        * (1.0 - c["PDX3"] * gx**2)
        * LMUX
    )
    Dx = mux * fz
    Kxk = (
        fz
        * (c["PKX1"] + c["PKX2"] * dfz)
        * ca.exp(c["PKX3"] * dfz)
        * (1.0 + c["PPX1"] * dpi + c["PPX2"] * dpi**2)
        * c["LKX"]
    )
    Bx = Kxk / (Cx * Dx + eps * _sgn(Dx))
    SHx = (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"] * red_smooth
    SVx = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * LMUXp * red_smooth
    kx = kappa + SHx
    Ex = ca.fmin(
        (c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz**2)
        * (1.0 - c["PEX4"] * ca.sign(kx))
        * c["LEX"],
        1.0,
    )
    Fx0 = _mf_core(Bx, Cx, Dx, Ex, kx) + SVx
    Fx0 = ca.if_else(vx < 0, -Fx0, Fx0)

    # ---- pure lateral slip (4.E19-4.E30), written once for any camber -------------------
    def lateral(g):
        Kya = (
            c["PKY1"]
            * Fz0p
            * (1.0 + c["PPY1"] * dpi)
            * (1.0 - c["PKY3"] * ca.fabs(g))
            * ca.sin(
                PKY4 * ca.atan((fz / Fz0p) / ((c["PKY2"] + PKY5 * g**2) * (1.0 + c["PPY2"] * dpi)))
            )
            * c["LKY"]
        )
        Kya_p = Kya + eps * _sgn(Kya)  # (4.E39)
        if v52:
            SHy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * g
            SVy = (
                fz
                * (c["PVY1"] + c["PVY2"] * dfz + (c["PVY3"] + c["PVY4"] * dfz) * g)
                * c["LVY"]
                * LMUYp
            )
        else:
            SVyg = fz * (c["PVY3"] + c["PVY4"] * dfz) * g * c["LKYC"] * LMUYp  # (4.E28)
            Kyg0 = (
                fz * (c["PKY6"] + c["PKY7"] * dfz) * (1.0 + c["PPY5"] * dpi) * c["LKYC"]
            )  # (4.E30)
            SHy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + (Kyg0 * g - SVyg) / Kya_p  # (4.E27)
            SVy = fz * (c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] * LMUYp + SVyg  # (4.E29)
        SHy = SHy * red_smooth
        SVy = SVy * red_smooth
        ay = alpha + SHy
        Cy = c["PCY1"] * c["LCY"]
        muy = (
            (c["PDY1"] + c["PDY2"] * dfz)
            * (1.0 + c["PPY3"] * dpi + c["PPY4"] * dpi**2)
            * (1.0 - c["PDY3"] * g**2)
            * LMUY
        )
        Dy = muy * fz
        Ey = ca.fmin(
            (c["PEY1"] + c["PEY2"] * dfz)
            * (1.0 + c["PEY5"] * g**2 - (c["PEY3"] + c["PEY4"] * g) * _sgn(ay))
            * c["LEY"],
            1.0,
        )
        By = Kya / (Cy * Dy + eps * _sgn(Dy))
        Fy0 = _mf_core(By, Cy, Dy, Ey, ay) + SVy
        return dict(Fy0=Fy0, Kya=Kya, Kya_p=Kya_p, SHy=SHy, SVy=SVy, By=By, Cy=Cy, muy=muy)

    lat = lateral(gy)
    Fy0, muy = lat["Fy0"], lat["muy"]

    # ---- combined slip (4.E50-4.E67) ------------------------------------------------------
    Exa = ca.fmin(c["REX1"] + c["REX2"] * dfz, 1.0)
    SHxa = c["RHX1"]
    Bxa = (c["RBX1"] + c["RBX3"] * gx**2) * _cos_atan(c["RBX2"] * kappa) * c["LXAL"]
    Gxa = _weight(Bxa, c["RCX1"], Exa, alpha + SHxa) / _weight(Bxa, c["RCX1"], Exa, SHxa)
    Fx = Gxa * Fx0

    DVyk = muy * fz * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * gy) * _cos_atan(c["RVY4"] * alpha)
    SVyk = DVyk * ca.sin(c["RVY5"] * ca.atan(c["RVY6"] * kappa)) * c["LVYKA"] * red_smooth
    SHyk = c["RHY1"] + c["RHY2"] * dfz
    Eyk = ca.fmin(c["REY1"] + c["REY2"] * dfz, 1.0)
    Byk = (c["RBY1"] + c["RBY4"] * gy**2) * _cos_atan(c["RBY2"] * (alpha - c["RBY3"])) * c["LYKA"]
    Gyk = _weight(Byk, c["RCY1"], Eyk, kappa + SHyk) / _weight(Byk, c["RCY1"], Eyk, SHyk)
    Fy = Gyk * Fy0 + SVyk

    # ---- aligning moment (4.E31-4.E49, 4.E71-4.E78) --------------------------------------
    Kya_p = lat["Kya_p"]
    SHf = lat["SHy"] + lat["SVy"] / Kya_p  # (4.E38)
    alpha_r = alpha + SHf
    SHt = c["QHZ1"] + c["QHZ2"] * dfz + (c["QHZ3"] + c["QHZ4"] * dfz) * gz
    alpha_t = alpha + SHt
    Bt = (
        (c["QBZ1"] + c["QBZ2"] * dfz + c["QBZ3"] * dfz**2)
        * (1.0 + c["QBZ4"] * gz + c["QBZ5"] * ca.fabs(gz))
        * c["LKY"]
        / LMUY
    )  # (A58)
    Ct = c["QCZ1"]
    Dt = (
        (c["QDZ1"] + c["QDZ2"] * dfz)
        * (1.0 - c["PPZ1"] * dpi)
        * (1.0 + c["QDZ3"] * gz + c["QDZ4"] * gz**2)
        * fz_mz
        * (R0 / Fz0p)
        * c["LTR"]
    )  # (A60)
    Et = ca.fmin(
        (c["QEZ1"] + c["QEZ2"] * dfz + c["QEZ3"] * dfz**2)
        * (1.0 + (c["QEZ4"] + c["QEZ5"] * gz) * (2.0 / math.pi) * ca.atan(Bt * Ct * alpha_t)),
        1.0,
    )
    Br = c["QBZ9"] * c["LKY"] / LMUY + c["QBZ10"] * lat["By"] * lat["Cy"]
    Dr = (
        fz_mz
        * R0
        * (
            (c["QDZ6"] + c["QDZ7"] * dfz) * c["LRES"]
            + (
                (c["QDZ8"] + c["QDZ9"] * dfz) * (1.0 + c["PPZ2"] * dpi)
                + (c["QDZ10"] + c["QDZ11"] * dfz) * ca.fabs(gz)
            )
            * gz
            * c["LKZC"]
        )
        * LMUY
        * _sgn(vx)
        * ca.cos(alpha)
    )  # (4.E47)
    ratio2 = (Kxk / Kya_p) ** 2 * kappa**2
    r2 = reg.eps_sqrt**2
    alpha_r_eq = ca.atan(ca.sqrt(ca.tan(alpha_r) ** 2 + ratio2 + r2)) * _sgn(alpha_r)  # (A54)
    alpha_t_eq = ca.atan(ca.sqrt(ca.tan(alpha_t) ** 2 + ratio2 + r2)) * _sgn(alpha_t)  # (A55)
    s = R0 * (c["SSZ1"] + c["SSZ2"] * (Fy / Fz0) + (c["SSZ3"] + c["SSZ4"] * dfz) * gamma) * c["LS"]
    Mzr = Dr * _cos_atan(Br * alpha_r_eq) * red_smooth  # (4.E75), Cr = 1
    t = (
        Dt
        * _weight(Bt, Ct, Et, alpha_t_eq)
        * cos_alpha_prime
        * LFZO  # TNO: trail times LFZO (MFeval, found against MF-Tyre)
        * red_smooth
    )  # (4.E73)
    if v52:
        Mz = -t * (Fy - SVyk) + Mzr + s * Fx  # MF-Tyre 5.2 manual
    else:
        Fy0_g0 = lateral(0.0)["Fy0"]
        Mz = -t * (Gyk * Fy0_g0) + Mzr + s * Fx  # (4.E71, 4.E72, 4.E74)

    # ---- overturning moment (TNO manual form, QSX1-QSX14) -------------------------------
    fzmin = p.ranges.get("FZMIN")
    if fzmin is not None and fzmin <= 0:
        fzmin = None  # a zero FZMIN disables the low-load factors (and avoids 0/0)
    fz_mx = fz if fzmin is None else _low_load(fz, fzmin, 2, reg.low_load_blend)
    Mx = R0 * fz_mx * c["LMX"] * (
        c["QSX1"] * c["LVMX"]
        - c["QSX2"] * gamma * (1.0 + c["PPMX1"] * dpi)
        + c["QSX3"] * Fy / Fz0
        + c["QSX4"]
        * ca.cos(c["QSX5"] * ca.atan((c["QSX6"] * fz_mx / Fz0) ** 2))
        * ca.sin(c["QSX7"] * gamma + c["QSX8"] * ca.atan(c["QSX9"] * Fy / Fz0))
        + c["QSX10"] * ca.atan(c["QSX11"] * fz_mx / Fz0) * gamma
    ) + R0 * c["LMX"] * (
        Fy * (c["QSX13"] + c["QSX14"] * ca.fabs(gamma))
        - fz_mx * c["QSX12"] * gamma * ca.fabs(gamma)
    )

    # ---- rolling resistance moment ---------------------------------------------------------
    fz_my = fz if fzmin is None else _low_load(fz, fzmin, 1, reg.low_load_blend)
    speed_terms = (
        c["QSY1"] + c["QSY2"] * Fx / Fz0 + c["QSY3"] * ca.fabs(vx / V0) + c["QSY4"] * (vx / V0) ** 4
    )
    if v52:
        My = -R0 * fz_my * c["LMY"] * speed_terms
    else:
        My = (
            -R0
            * Fz0
            * c["LMY"]
            * (speed_terms + (c["QSY5"] + c["QSY6"] * fz_my / Fz0) * gamma**2)
            * ((fz_my / Fz0) ** c["QSY7"] * p_ratio ** c["QSY8"])
        )  # (A48)
    My = ca.if_else(vx < 0, -My, My)
    # TNO near-lock interpolation: My fades to 0 as the wheel stops turning (kappa -> -1).
    vxlow = c["VXLOW"]
    high = vxlow / (avx + 1e-12) - 1.0
    low_lim = -1.0 - vxlow - high
    fade = ca.sin((math.pi / 2.0) * (kappa_raw + 1.0) / (high + 1.0))
    My = ca.if_else(
        ca.logic_and(kappa_raw >= low_lim, kappa_raw <= high),
        My * fade,
        ca.if_else(kappa_raw < low_lim, -My, My),
    )
    My = ca.if_else(vx == 0, 0.0, My)

    return dict(
        Fx=Fx,
        Fy=Fy,
        Mx=Mx,
        My=My,
        Mz=Mz,
        Fx0=Fx0,
        Fy0=Fy0,
        Kxk=Kxk,
        Kya=lat["Kya"],
        mux=mux,
        muy=muy,
    )

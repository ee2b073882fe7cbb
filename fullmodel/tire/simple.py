"""The "simple Pacejka" tire of fastest-lap, beside the Magic Formula.

The model fastest-lap (J. Manzanero, MIT licence) uses for its ``limebeer-2014-f1`` car
(``tire-pacejka-simple``): a handful of parameters per tire instead of a ``.tir`` file. The
equations are learnt from its published source (``src/core/tire/tire_pacejka.hpp``, class
``Pacejka_simple_model``) and written here anew; the car file gives the numbers.

With F_z the normal load [N], two reference loads F_z1 < F_z2 and a property X given at both
(X_1, X_2), every load-dependent property is the straight line through them,
X(F_z) = X_1 + (F_z - F_z1) (X_2 - X_1) / (F_z2 - F_z1). Then

* peak friction mu_x,max(F_z), mu_y,max(F_z), floored smoothly at ``mu_min`` (1.0 in the
  peer: a friction coefficient never falls below it however high the load);
* peak slip ratio kappa_max(F_z) and peak slip angle lambda_max(F_z) [rad];
* normalised slips kappa_n = kappa / kappa_max, lambda_n = lambda / lambda_max with
  lambda = tan(alpha) (the peer's lateral slip is -v_y / v_x, the tangent of the slip angle),
  and their combination rho = sqrt(kappa_n^2 + lambda_n^2 + rho_eps^2);
* shape factors Q_x, Q_y with S = pi / (2 atan(Q)), and

      F_x = mu_x,max F_z sin(Q_x atan(S_x rho)) kappa_n / rho,
      F_y = -mu_y,max F_z sin(Q_y atan(S_y rho)) lambda_n / rho,

  so that combined slip shares one normalised slip rho between the two directions (a friction
  ellipse by construction); the sign of F_y is that of the ISO-W axes of the Magic Formula in
  chicane (positive slip angle, negative lateral force). The peer's lateral axis points right,
  so its F_y = +f(lambda) with lambda = -v_y/v_x is the same force.

Moments are zero: the peer's model has no aligning, overturning or rolling-resistance moment.
The vertical data the 14-DOF model needs (stiffness, damping) are not part of the peer's 3-DOF
model (its file gives ``radial-stiffness`` 0); the parameters carry them with their source. The
rolling radius is the loaded radius R_l (kappa = (omega R_l - v_x) / v_x). The peer's rigid
wheel uses R0 for both the slip and the lever arm of the tire force, and so does a stiff tire
here; a compliant tire with R0 in the slip and R_l as the lever arm would make power: with no
rolling resistance moment, T omega - F_x v = F_x (omega R_l - v), which is >= 0 for every slip
only when the slip's radius is R_l (measured: with 250 kN/m tires and R0 in the slip, 357 km/h
on 735 kW where the power meets the drag at 344 km/h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import casadi as ca

from fullmodel.errors import TireInputError
from fullmodel.tire.model import INPUT_NAMES, TireModel

__all__ = ["SimplePacejkaParameters", "SimplePacejka"]


@dataclass(frozen=True, kw_only=True)
class SimplePacejkaParameters:
    """Parameters of the simple Pacejka tire (SI; angles in rad).

    radius: unloaded radius R0 [m]; reference_load_1, reference_load_2: F_z1 < F_z2 [N];
    mu_x_max_1/2, mu_y_max_1/2: peak friction coefficients at those loads [-];
    kappa_max_1/2: slip ratio of the peak [-]; lambda_max_1/2: slip angle of the peak [rad];
    shape_x, shape_y: Q_x, Q_y [-]; mu_min: the floor of the friction coefficients [-];
    mu_smoothing: width of that smooth floor [-]; rho_epsilon: keeps rho > 0 at zero slip [-];
    vertical_stiffness [N/m] and vertical_damping [N s/m] of the tire (for the 14-DOF model);
    source: where the numbers come from (a file and element, for messages).
    """

    radius: float
    reference_load_1: float
    reference_load_2: float
    mu_x_max_1: float
    mu_x_max_2: float
    mu_y_max_1: float
    mu_y_max_2: float
    kappa_max_1: float
    kappa_max_2: float
    lambda_max_1: float
    lambda_max_2: float
    shape_x: float
    shape_y: float
    vertical_stiffness: float
    vertical_damping: float = 0.0
    mu_min: float = 1.0
    mu_smoothing: float = 1e-5
    rho_epsilon: float = 1e-6
    source: str = ""

    def __post_init__(self):
        for f in fields(self):
            if f.name == "source":
                continue
            value = getattr(self, f.name)
            ok = math.isfinite(value) and (
                value >= 0 if f.name == "vertical_damping" else value > 0
            )
            if not ok:
                need = ">= 0" if f.name == "vertical_damping" else "> 0"
                raise TireInputError(
                    f"{self.source or 'simple Pacejka tire'}: {f.name} = {value!r} must be "
                    f"finite and {need}"
                )
        if not self.reference_load_1 < self.reference_load_2:
            raise TireInputError(
                f"{self.source or 'simple Pacejka tire'}: `reference_load_1 < "
                f"reference_load_2` must hold, but got {self.reference_load_1:g} N and "
                f"{self.reference_load_2:g} N"
            )


def _smooth_floor(x, floor, eps):
    """floor + a smooth max(x - floor, 0) of width eps."""
    d = x - floor
    return floor + 0.5 * (d + ca.sqrt(d * d + eps * eps))


class SimplePacejka(TireModel):
    """The simple Pacejka tire (module docstring) as a traced CasADi Function, with the same
    inputs and outputs as :class:`~fullmodel.tire.MagicFormula`: ``Fx0, Fy0`` are the pure-slip
    forces, ``Kxk`` and ``Kya`` the slip stiffnesses at zero slip, ``mux, muy`` the peak
    friction coefficients at the load."""

    def __init__(self, parameters: SimplePacejkaParameters):
        self.parameters = parameters
        syms = [ca.SX.sym(n) for n in INPUT_NAMES]
        out = self.expressions(*syms)
        self._build_functions("simple_pacejka", syms, out)

    def _line(self, fz, x1: float, x2: float):
        p = self.parameters
        return x1 + (fz - p.reference_load_1) * (x2 - x1) / (
            p.reference_load_2 - p.reference_load_1
        )

    def expressions(self, fz, slip_ratio, slip_angle, camber, vx) -> dict:
        """The outputs as expressions of the inputs (camber and speed do not enter)."""
        p = self.parameters
        fz = ca.fmax(fz, 0.0)  # a tyre in contact only, as the Magic Formula
        mu_x = _smooth_floor(self._line(fz, p.mu_x_max_1, p.mu_x_max_2), p.mu_min, p.mu_smoothing)
        mu_y = _smooth_floor(self._line(fz, p.mu_y_max_1, p.mu_y_max_2), p.mu_min, p.mu_smoothing)
        kappa_n = slip_ratio / self._line(fz, p.kappa_max_1, p.kappa_max_2)
        lambda_max = self._line(fz, p.lambda_max_1, p.lambda_max_2)
        lambda_n = ca.tan(slip_angle) / lambda_max
        s_x = math.pi / (2.0 * math.atan(p.shape_x))
        s_y = math.pi / (2.0 * math.atan(p.shape_y))

        def shape(q, s, rho):
            return ca.sin(q * ca.atan(s * rho))

        eps2 = p.rho_epsilon**2
        rho = ca.sqrt(kappa_n * kappa_n + lambda_n * lambda_n + eps2)
        fx = mu_x * fz * shape(p.shape_x, s_x, rho) * kappa_n / rho
        fy = -mu_y * fz * shape(p.shape_y, s_y, rho) * lambda_n / rho
        rho_x = ca.sqrt(kappa_n * kappa_n + eps2)
        rho_y = ca.sqrt(lambda_n * lambda_n + eps2)
        zero = ca.SX(0.0)
        # slip stiffnesses at zero slip: d/dkappa of mu F sin(Q atan(S rho)) kappa_n / rho
        k_x = mu_x * fz * p.shape_x * s_x / self._line(fz, p.kappa_max_1, p.kappa_max_2)
        k_y = mu_y * fz * p.shape_y * s_y / lambda_max
        return dict(
            Fx=fx,
            Fy=fy,
            Mx=zero,
            My=zero,
            Mz=zero,
            Fx0=mu_x * fz * shape(p.shape_x, s_x, rho_x) * kappa_n / rho_x,
            Fy0=-mu_y * fz * shape(p.shape_y, s_y, rho_y) * lambda_n / rho_y,
            Kxk=k_x,
            Kya=k_y,
            mux=mu_x,
            muy=mu_y,
        )

    @property
    def fnomin(self) -> float:
        return self.parameters.reference_load_2

    @property
    def unloaded_radius(self) -> float:
        return self.parameters.radius

    def vertical_properties(self) -> dict:
        p = self.parameters
        # no BREFF/DREFF/FREFF: the effective rolling radius is the loaded radius (module
        # docstring: with R0 a deflected tire would give more power at the road than the
        # torque puts in)
        return dict(
            stiffness=p.vertical_stiffness,
            damping=p.vertical_damping,
            unloaded_radius=p.radius,
            nominal_load=p.reference_load_2,
            breff=None,
            dreff=None,
            freff=None,
            source=p.source,
        )

    def summary(self) -> str:
        p = self.parameters
        lines = [f"tire           {p.source or 'simple Pacejka'} (fastest-lap tire-pacejka-simple)"]
        for name in (
            "radius",
            "reference_load_1",
            "reference_load_2",
            "mu_x_max_1",
            "mu_x_max_2",
            "mu_y_max_1",
            "mu_y_max_2",
            "kappa_max_1",
            "kappa_max_2",
            "lambda_max_1",
            "lambda_max_2",
            "shape_x",
            "shape_y",
            "vertical_stiffness",
        ):
            lines.append(f"{name:18s} {getattr(p, name):g}")
        return "\n".join(lines)

"""Energy per lap: what the battery gives (electric car) or the engine delivers (engine car).

Electric car
------------
Each motor's mechanical power is its torque times the wheel's spin relative to the body (the
power of the motor torques in the model's own generalised forces, ``power_motor``: positive
driving, negative regenerating). Its electrical power adds the losses of motor and inverter,

    P_elec,i = P_mech,i + P_cu,i + P_fe,i + P_w,i,
    P_cu = k_c T^2,  P_fe = k_i |omega|,  P_w = k_w |omega|^3,

the loss form of Larminie and Lowry, *Electric Vehicle Technology Explained*, 2nd ed., Wiley
2012, ch. 6 (copper losses in the square of the torque, iron losses in the speed, windage in
its cube), with T and omega at the motor shaft. The coefficients follow the motor's size: each
is fixed by the share of the motor's rated power P_max it loses at its rated point (peak
torque T_b at base speed omega_b),

    k_c = f_cu P_max / T_b^2,  k_i = f_fe P_max / omega_b,  k_w = f_w P_max / omega_b^3,

so that the efficiency map scales with the rating (a motor with twice the power loses twice
as much at its own rated point: the usual scaling of efficiency maps in vehicle simulation);
the defaults (:class:`LossModel`) give the motor 93% at its rated point and 94% at half torque
and base speed (the inverter another 98%), in the range of permanent-magnet traction motors. The
inverter then loses ``1 - inverter_efficiency`` of the electrical power that passes through it
either way (|P| rounded over :data:`INVERTER_SMOOTHING_W`, so the NLP sees a differentiable
expression), and the battery power is

    P_batt = sum_i P_elec,i + (1 - eta_inv) |sum_i P_elec,i|:

positive when the battery gives power, negative when regeneration returns it. The energy per
lap is the integral of P_batt over the lap time; what regeneration returns is the integral of
its negative part. Gearbox losses are not modelled (their efficiency is 1 in the paper too).

Engine car
----------
The energy per lap is the engine's shaft work, the integral of torque times the driven axle's
spin relative to the body (``engine_power``): the quantity fastest-lap bounds as
``engine-energy`` for its energy-limited F1 lap. Fuel energy would divide it by the engine's
brake thermal efficiency, which the peer does not model either.

Every function here works on floats and on CasADi symbols alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from fullmodel.errors import ChicaneError
from fullmodel.powertrain import RPM_TO_RAD_S

__all__ = ["LossModel", "EnergyError", "battery_power", "motor_losses", "ENERGY_FIELDS"]

# what every result reports (MJ per lap; the share is a fraction of the energy drawn)
ENERGY_FIELDS = (
    "energy_per_lap_mj",
    "drawn_mj",
    "regenerated_mj",
    "regenerated_share",
    "mechanical_drive_mj",
    "mechanical_regen_mj",
    "losses_mj",
)


# width of the inverter loss's smooth |P| [W]. An energy-limited lap coasts, at zero power,
# exactly where |P| has its kink: with 1 W the kink stayed a kink to IPOPT and the dual
# infeasibility stalled at 6e-5 for hundreds of iterations (chicane-short, 1.3 MJ); 2 kW,
# about 1% of the motors' power, rounds it for (1 - eta) x 2 kW = 40 W of loss at zero power
INVERTER_SMOOTHING_W = 2000.0


class EnergyError(ChicaneError, ValueError):
    """Bad energy settings (a budget that is not a positive number, bad loss shares)."""


@dataclass(frozen=True)
class LossModel:
    """Loss shares of a motor at its rated point (fractions of its P_max) and the inverter's
    efficiency (module docstring)."""

    copper_share: float = 0.05
    iron_share: float = 0.015
    windage_share: float = 0.005
    inverter_efficiency: float = 0.98

    def __post_init__(self):
        for name in ("copper_share", "iron_share", "windage_share"):
            value = getattr(self, name)
            if not (0.0 <= value < 0.5):
                raise EnergyError(f"LossModel.{name} = {value!r}; expected a share in [0, 0.5)")
        if not (0.5 < self.inverter_efficiency <= 1.0):
            raise EnergyError(
                f"LossModel.inverter_efficiency = {self.inverter_efficiency!r}; expected (0.5, 1]"
            )


def _smooth_abs(x, eps):
    return ca.sqrt(x * x + eps * eps)


def motor_losses(torque, speed_rpm, power_kw, base_speed_rpm, losses: LossModel):
    """Copper, iron and windage losses [W] of one motor at shaft torque ``torque`` [N m] and
    speed ``speed_rpm``, rated ``power_kw`` at ``base_speed_rpm``; 0 for a motor of no power."""
    p_max = 1000.0 * power_kw
    omega_b = base_speed_rpm * RPM_TO_RAD_S + 1e-9
    t_b = p_max / omega_b + 1e-9
    w = _smooth_abs(speed_rpm * RPM_TO_RAD_S, 1e-2)
    copper = losses.copper_share * p_max * (torque / t_b) ** 2
    iron = losses.iron_share * p_max * w / omega_b
    windage = losses.windage_share * p_max * (w / omega_b) ** 3
    return copper, iron, windage


def battery_power(mechanical, torques, speeds_rpm, powers_kw, base_speeds_rpm, losses):
    """(P_batt, P_losses) [W] of the electric car: ``mechanical`` the motors' mechanical
    power (``power_motor``), the four motors' shaft torques, speeds, ratings; the losses are
    motor plus inverter (module docstring)."""
    motor = 0.0
    for i in range(4):
        motor = motor + sum(
            motor_losses(torques[i], speeds_rpm[i], powers_kw[i], base_speeds_rpm[i], losses)
        )
    electrical = mechanical + motor
    inverter = (1.0 - losses.inverter_efficiency) * _smooth_abs(electrical, INVERTER_SMOOTHING_W)
    return electrical + inverter, motor + inverter

"""Friction brakes and regeneration.

The car has two ways to brake a wheel:

* **regeneration**: the wheel's motor runs as a generator. Its torque is one of the four
  torque controls (the paper's T_i of eq. 8, at the wheel, after the gear), bounded on both
  sides by the motor envelope |T_i| <= i_g T_max(N_m) (eq. 11), and the four motors together
  may send at most the battery's charge power back: sum_i T_i (omega_i - Omega . e_a) >= -P_ch
  (the minimum-lap-time problem states both bounds);
* **hydraulic friction brakes**: one pedal, the demand ``brake`` >= 0 [N m], the total
  friction torque of the four wheels, split by the fixed brake balance b_f (front share):
  b_f / 2 on each front wheel, (1 - b_f) / 2 on each rear wheel (equal left and right), each
  axle limited to its brakes' maximum torque. A friction torque opposes the wheel's rotation:
  -share brake tanh(omega / omega_eps), smooth through omega = 0 over ``speed_smoothing``
  (0.1 rad/s, 0.03 m/s at the rim), so a wheel never turns backwards under the brake alone.

``brakes="ideal"`` keeps the earlier model: the four torque controls are the whole wheel
torques, bounded below only by a brake limit per wheel (four brake-by-wire friction brakes
with no balance); the ``brake`` control is then unused.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["BRAKE_MODELS", "axle_shares", "friction_torque"]

BRAKE_MODELS = ("physical", "ideal")


def axle_shares(balance):
    """Share of the brake demand at each wheel fr, fl, rr, rl."""
    return (0.5 * balance, 0.5 * balance, 0.5 * (1.0 - balance), 0.5 * (1.0 - balance))


def friction_torque(share, demand, omega, speed_smoothing):
    """Friction brake torque on one wheel [N m] (<= 0 for a wheel turning forward)."""
    return -share * demand * ca.tanh(omega / speed_smoothing)

"""Powertrains: the electric motors' torque envelope (eqs. 9-11) and mass model (eqs. 57-58),
and a conventional engine with a differential on one axle.

Every function works on floats and on CasADi symbols alike (plain arithmetic and ``casadi``
operators), so the same code serves numbers and the NLP.

Unit reading of eq. (58)
------------------------
The motor mass m_d = rho_m (P_max / n_b)^(3/4) reproduces Table II only with SI units inside
the bracket: P_max in W and the base speed in rad/s, i.e. m_d = rho_m T_b^(3/4) with
T_b = P_max / omega_b the motor's peak torque in N m (rho_m = 0.2845 of Table I). Each of the
four motors has P_max / 4 of the car's 165 kW (four uniform motors, section V; per axle pair
P_axle / 2, eq. 68); m_p of Table II is the mass of all four motors and gearboxes.

The gearbox term m_g = (500 T_in / K) psi rho_gc rho_g pi (1 + 1/i_g + i_g + i_g^2), with
T_in = T_b the input-shaft torque in N m, has the right form: with the first term fixed as
above, Table II's two rows fix the group c_g = 500 psi rho_gc rho_g pi / K to
1.1619e-3 kg/(N m) and both rows are then reproduced within 0.03%. The printed Table I
values (rho_g = 78550 kg/m^3, K = 8,920,000 N/mm^2) give 30.15 kg/(N m) in SI, 25,947 times
more, and no reading of their units (N/mm^2 or Pa, kg/m^3 or kg/mm^3, N m or N mm) closes
that gap; at least one of the two printed numbers is wrong. The preset therefore carries
c_g as a derived value (``gearbox_mass_coefficient``) next to the printed constants.
"""

from __future__ import annotations

import math

import casadi as ca

__all__ = [
    "RPM_TO_RAD_S",
    "motor_peak_torque",
    "motor_torque_limit",
    "motor_speed_limit",
    "motor_mass",
    "gearbox_mass",
    "corner_powertrain_mass",
    "powertrain_mass",
    "rotor_inertia",
    "engine_torque_limit",
    "differential_torques",
]

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def motor_peak_torque(power_kw, base_speed_rpm):
    """T_b = 9550 P_max / n_b [N m] (eq. 11 below base speed): P in kW, n_b in rpm."""
    return 1000.0 * power_kw / (base_speed_rpm * RPM_TO_RAD_S)


def motor_torque_limit(motor_speed_rpm, power_kw, base_speed_rpm, *, smoothing_rpm=50.0):
    """Envelope T_max(N_m) of eq. (11) at the motor shaft [N m].

    Constant T_b up to n_b, constant power above. The corner at n_b is rounded over
    ``smoothing_rpm`` (a smooth maximum of |N_m| and n_b) so that the NLP sees a differentiable
    constraint; the constant-power branch is exact above n_b + smoothing_rpm.
    """
    n = motor_speed_rpm
    n_abs = ca.sqrt(n * n + 1.0)
    d = n_abs - base_speed_rpm
    n_eff = base_speed_rpm + 0.5 * (d + ca.sqrt(d * d + smoothing_rpm**2))
    return 1000.0 * power_kw / (n_eff * RPM_TO_RAD_S)


def motor_speed_limit(base_speed_rpm, cpsr):
    """N_max = n_b beta [rpm] (eq. 9): the top of the constant-power range."""
    return base_speed_rpm * cpsr


def motor_mass(power_kw, base_speed_rpm, motor_mass_factor):
    """m_d = rho_m (P_max[W] / omega_b[rad/s])^(3/4) [kg] (eq. 58, see the unit reading)."""
    return motor_mass_factor * motor_peak_torque(power_kw, base_speed_rpm) ** 0.75


def gearbox_mass(power_kw, base_speed_rpm, gear_ratio, coefficient):
    """m_g = c_g T_in (1 + 1/i_g + i_g + i_g^2) [kg] with T_in the motor peak torque (eq. 58)."""
    i = gear_ratio
    return coefficient * motor_peak_torque(power_kw, base_speed_rpm) * (1.0 + 1.0 / i + i + i * i)


def corner_powertrain_mass(power_kw, base_speed_rpm, gear_ratio, components):
    """Mass of one motor and its gearbox [kg]; ``power_kw`` is that motor's P_max."""
    return motor_mass(power_kw, base_speed_rpm, components.motor_mass_factor) + gearbox_mass(
        power_kw, base_speed_rpm, gear_ratio, components.gearbox_mass_coefficient
    )


def powertrain_mass(vehicle) -> float:
    """m_p of Table II: the four motors and gearboxes of ``vehicle`` [kg]."""
    pt = vehicle.powertrain
    front = corner_powertrain_mass(
        pt.power_front_kw / 2, pt.front.base_speed_rpm, pt.front.gear_ratio, pt.components
    )
    rear = corner_powertrain_mass(
        pt.power_rear_kw / 2, pt.rear.base_speed_rpm, pt.rear.gear_ratio, pt.components
    )
    return float(2 * front + 2 * rear)


def rotor_inertia(power_kw, base_speed_rpm, components):
    """Rotor inertia J_d of one motor [kg m^2], from its size: J_d = c_J m_d^(5/3).

    Scaling law: under geometric similarity (every length of the machine scaled by one
    factor, as when a design is sized up for more torque at the same tangential stress;
    Pyrhoenen, Jokinen, Hrabovcova, *Design of Rotating Electrical Machines*, Wiley, sec. 6.1:
    torque ~ rotor volume D^2 L), a rotor's mass goes as r^3 and its inertia as m r^2, so
    J ~ m^(5/3). The motor mass m_d is that of eq. (58) (:func:`motor_mass`), so base speed and
    power carry their inertia cost, reflected to the wheel through i_g^2 (eq. 28); the
    coefficient c_J (``components.rotor_inertia_coefficient``) is the preset's.
    """
    m_d = motor_mass(power_kw, base_speed_rpm, components.motor_mass_factor)
    return components.rotor_inertia_coefficient * m_d ** (5.0 / 3.0)


def engine_torque_limit(axle_speed, power_kw, max_torque, *, smoothing=1.0):
    """Most torque an engine gives its driven axle [N m] at the axle's spin ``axle_speed``
    [rad/s] (the mean of the two driven wheels, relative to the body).

    P_max / omega at speed (the power cap); at low speed the torque tops out at ``max_torque``:
    the same rounded corner as the motors' envelope (:func:`motor_torque_limit`), a smooth
    maximum of |omega| and the corner speed omega_c = P_max / max_torque over ``smoothing``
    rad/s, so that torque x speed never exceeds P_max.
    """
    omega_abs = ca.sqrt(axle_speed * axle_speed + 1e-4)
    corner = 1000.0 * power_kw / max_torque
    d = omega_abs - corner
    omega_eff = corner + 0.5 * (d + ca.sqrt(d * d + smoothing**2))
    return 1000.0 * power_kw / omega_eff


def differential_torques(axle_torque, omega_left, omega_right, stiffness):
    """Drive torques (left, right) [N m] of a viscous differential: half the axle torque each,
    and k_d (omega_left - omega_right) moved from the faster wheel to the slower one, so the
    wheels' power is the engine's less k_d (omega_left - omega_right)^2 (the differential's
    dissipation). The model of fastest-lap's ``differential_stiffness`` (its axle_car_3dof), which
    cites Dal Bianco, Lot and Gadola, "Minimum time optimal control simulation of a GP2 race
    car", Proc. IMechE Part D 232 (2018)."""
    shift = stiffness * (omega_left - omega_right)
    return 0.5 * axle_torque - shift, 0.5 * axle_torque + shift

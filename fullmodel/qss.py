"""Quasi-steady-state (QSS) lap simulation on the centre line.

A point-mass speed profile from the vehicle's g-g-speed envelope:

* lateral limit a_y,max(v): every wheel at its peak lateral force mu_y(F_z) F_z (Magic Formula,
  pure slip, zero camber), with the static axle loads, the aerodynamic downforce at the axles
  and the lateral load transfer m a_y h / w split between the axles by their roll stiffness;
  solved as a fixed point in a_y;
* longitudinal limits at zero lateral acceleration: traction = min(tire peak mu_x F_z with the
  longitudinal load transfer, motor torque envelope through the gears, P_max / v) - drag;
  braking = the tire peak - drag; combined with the lateral use by a friction ellipse;
* top speed from the motors' N_max = n_b beta (eq. 9).

An engine car (:class:`~fullmodel.vehicle.EnginePowertrain`) drives one axle: traction is the
smaller of that axle's tire peak, the engine's low-speed torque through the wheel radius and
P_max / v, and the top speed is where P_max meets the drag (no gearbox limit).

The speed profile is the minimum of the cornering limit sqrt(a_y,max / |kappa|) and a forward
(acceleration) and a backward (braking) integration, wrapped around for closed tracks.
Vectorised over a speed grid; a lap takes a few milliseconds.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fullmodel.powertrain import RPM_TO_RAD_S, motor_peak_torque, powertrain_mass
from fullmodel.tire import TireModel, load_tire
from fullmodel.track import Track
from fullmodel.vehicle import Vehicle

__all__ = ["QSSResult", "Envelope", "envelope", "qss_lap"]


@dataclass(frozen=True)
class Envelope:
    """g-g-speed envelope on a speed grid: speeds [m/s], limits [m/s^2]."""

    speed: np.ndarray
    lateral: np.ndarray
    traction: np.ndarray
    braking: np.ndarray
    top_speed: float

    def at(self, v):
        return (
            np.interp(v, self.speed, self.lateral),
            np.interp(v, self.speed, self.traction),
            np.interp(v, self.speed, self.braking),
        )


@dataclass(frozen=True)
class QSSResult:
    """Speed profile on the track nodes and the lap time [s]."""

    s: np.ndarray
    speed: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    time: np.ndarray
    lap_time_s: float
    envelope: Envelope


def _peak_table(tire: TireModel, loads: np.ndarray):
    slips = np.linspace(0.0, 0.5, 501)
    fz = np.repeat(loads, len(slips))
    sl = np.tile(slips, len(loads))
    lat = tire.evaluate(fz=fz, slip_angle=sl, vx=20.0, outputs=("Fy",))["Fy"]
    lon = tire.evaluate(fz=fz, slip_ratio=sl, vx=20.0, outputs=("Fx",))["Fx"]
    fy_peak = np.abs(lat.reshape(len(loads), -1)).max(axis=1)
    fx_peak = np.abs(lon.reshape(len(loads), -1)).max(axis=1)
    return fy_peak, fx_peak


@functools.lru_cache(maxsize=16)
def _tire_peaks(front, rear):
    """Peak-force tables of the two tires (``.tir`` paths or simple-Pacejka parameters) on a
    load grid. They depend on the tires only, not on any design variable, so an outer loop
    over designs pays for them once (they were 90% of a QSS lap's 0.6 s)."""
    tires = (load_tire(front), load_tire(rear))
    loads = np.linspace(20.0, 4.0 * max(t.fnomin for t in tires), 200)
    radius = [t.unloaded_radius for t in tires]
    return loads, [_peak_table(t, loads) for t in tires], radius


def envelope(vehicle: Vehicle, *, n_speed: int = 121) -> Envelope:
    """The g-g-speed envelope of ``vehicle`` on ``n_speed`` speeds up to the top speed."""
    g = vehicle.gravity
    geo = vehicle.geometry
    engine = vehicle.powertrain_kind == "engine"
    m_pt = 0.0 if engine else powertrain_mass(vehicle)
    in_wheel = not engine and vehicle.powertrain.mounting == "in-wheel"
    L = geo.wheelbase
    # static axle loads (sprung CoG at lf; unsprung masses at their axles)
    sprung = vehicle.mass.body_mass + (0.0 if in_wheel else m_pt)
    unsprung = np.array(vehicle.mass.unsprung_mass)
    if in_wheel:
        unsprung = unsprung + m_pt / 4
    front_static = sprung * g * geo.cog_to_rear_axle / L + (unsprung[0] + unsprung[1]) * g
    rear_static = sprung * g * geo.cog_to_front_axle / L + (unsprung[2] + unsprung[3]) * g
    m = sprung + unsprung.sum()
    h = geo.cog_height
    aero = vehicle.aero
    qa = 0.5 * aero.air_density * aero.reference_area
    # roll stiffness split (springs + bars) for the lateral load transfer
    k_f = (
        vehicle.suspension_front.wheel_rate * geo.track_front**2 / 2
        + vehicle.antiroll_front.stiffness * vehicle.antiroll_front.scale * geo.track_front**2
    )
    k_r = (
        vehicle.suspension_rear.wheel_rate * geo.track_rear**2 / 2
        + vehicle.antiroll_rear.stiffness * vehicle.antiroll_rear.scale * geo.track_rear**2
    )
    share_f = k_f / (k_f + k_r)

    specs = [
        str(t) if isinstance(t, Path) else t for t in (vehicle.tires.front, vehicle.tires.rear)
    ]
    loads, peaks, unloaded = _tire_peaks(*specs)

    def peak(axle, fz, which):
        return np.interp(fz, loads, peaks[axle][which])

    pt = vehicle.powertrain
    radius = [r * 0.97 for r in unloaded]
    if engine:  # where the power meets the drag
        v_top = (1000.0 * pt.power_kw / (qa * aero.drag_coefficient)) ** (1.0 / 3.0)
    else:
        n_max = [pt.front.base_speed_rpm * pt.front.cpsr, pt.rear.base_speed_rpm * pt.rear.cpsr]
        v_top = min(
            n_max[0] * RPM_TO_RAD_S / pt.front.gear_ratio * radius[0],
            n_max[1] * RPM_TO_RAD_S / pt.rear.gear_ratio * radius[1],
        )
    v = np.linspace(0.5, v_top, n_speed)
    down_f = qa * aero.lift_coefficient_front * v**2
    down_r = qa * aero.lift_coefficient_rear * v**2
    drag = qa * aero.drag_coefficient * v**2
    fz_f = (front_static + down_f) / 2
    fz_r = (rear_static + down_r) / 2
    # lateral: fixed point in a_y with lateral load transfer
    ay = np.full_like(v, 1.5 * g)
    for _ in range(30):
        dfz_f = m * ay * h / geo.track_front * share_f
        dfz_r = m * ay * h / geo.track_rear * (1 - share_f)
        # dfz is added to the outer and removed from the inner wheel of each axle
        fy = (
            peak(0, np.maximum(fz_f + dfz_f, 1.0), 0)
            + peak(0, np.maximum(fz_f - dfz_f, 1.0), 0)
            + peak(1, np.maximum(fz_r + dfz_r, 1.0), 0)
            + peak(1, np.maximum(fz_r - dfz_r, 1.0), 0)
        )
        ay = 0.5 * ay + 0.5 * fy / m

    # longitudinal: traction (rear load grows with a_x) and braking (front grows)
    def tire_long(ax_sign, axles=(0, 1)):
        ax = np.full_like(v, g)
        for _ in range(30):
            dfz = m * ax * h / L * ax_sign / 2  # per wheel: the axle transfer m a_x h / L, halved
            fx = 2 * peak(0, np.maximum(fz_f - dfz, 1.0), 1) * (0 in axles) + 2 * peak(
                1, np.maximum(fz_r + dfz, 1.0), 1
            ) * (1 in axles)
            ax = 0.5 * ax + 0.5 * fx / m
        return ax

    tire_brk = tire_long(-1.0)
    if engine:
        driven = 0 if pt.driven_axle == "front" else 1
        tire_acc = tire_long(+1.0, (driven,))
        torque = pt.max_torque / radius[driven]
        power_limit = 1000.0 * pt.power_kw / v
        traction = np.minimum.reduce([tire_acc * m, np.full_like(v, torque), power_limit]) - drag
        return Envelope(
            speed=v, lateral=ay, traction=traction / m, braking=(tire_brk * m + drag) / m,
            top_speed=v_top,
        )
    tire_acc = tire_long(+1.0)
    motor = 0.0
    for axle_pt, power, r in (
        (pt.front, pt.power_front_kw, radius[0]),
        (pt.rear, pt.power_rear_kw, radius[1]),
    ):
        t_b = motor_peak_torque(power / 2, axle_pt.base_speed_rpm)
        omega_m = v / r * axle_pt.gear_ratio
        t_m = np.minimum(t_b, 1000.0 * power / 2 / np.maximum(omega_m, 1e-6))
        motor = motor + 2 * t_m * axle_pt.gear_ratio / r
    power_limit = 1000.0 * pt.total_power_kw / v
    traction = np.minimum.reduce([tire_acc * m, motor, power_limit]) - drag
    braking = tire_brk * m + drag
    return Envelope(
        speed=v, lateral=ay, traction=traction / m, braking=braking / m, top_speed=v_top
    )


def qss_lap(
    vehicle: Vehicle,
    track: Track,
    *,
    s=None,
    start_speed: float | None = None,
    env: Envelope | None = None,
) -> QSSResult:
    """Speed profile on ``s`` (default: the track nodes) and lap time.

    Closed tracks are periodic; open tracks start at ``start_speed`` (default 0.5 m/s, i.e.
    a standing start) and end free.
    """
    env = env or envelope(vehicle)
    s = track.s if s is None else np.asarray(s, dtype=float)
    kappa = np.abs(track.curvature_at(s))
    # cornering limit: v^2 |kappa| = a_y,max(v), solved by fixed point
    v_lim = np.full_like(s, env.top_speed)
    for _ in range(40):
        ay_max, _, _ = env.at(v_lim)
        v_new = np.minimum(np.sqrt(ay_max / np.maximum(kappa, 1e-9)), env.top_speed)
        v_lim = 0.5 * v_lim + 0.5 * v_new
    n = len(s)
    if track.closed:
        ds = np.diff(np.append(s, track.length))
        order = np.roll(np.arange(n), -int(np.argmin(v_lim)))
    else:
        ds = np.append(np.diff(s), 0.0)
        order = np.arange(n)

    def ellipse(v, k, limit):
        ay_max, _, _ = env.at(v)
        use = np.clip((v * v * k) / np.maximum(ay_max, 1e-9), 0.0, 1.0)
        return limit * np.sqrt(1.0 - use**2)

    v = v_lim.copy()
    v0 = 0.5 if start_speed is None else start_speed
    # forward pass
    if not track.closed:
        v[0] = min(v0, v_lim[0])
    for j in range(len(order) - (0 if track.closed else 1)):
        a, b = order[j], order[(j + 1) % n]
        if track.closed and j == n - 1:
            break
        _, acc, _ = env.at(v[a])
        acc = ellipse(v[a], kappa[a], acc)
        v[b] = min(v[b], math.sqrt(max(v[a] ** 2 + 2 * acc * ds[a], 0.0)))
    # backward pass
    rev = order[::-1]
    for j in range(len(rev) - 1):
        b, a = rev[j], rev[j + 1]
        _, _, brk = env.at(v[b])
        brk = ellipse(v[b], kappa[b], brk)
        v[a] = min(v[a], math.sqrt(v[b] ** 2 + 2 * brk * ds[a]))
    if track.closed:  # wrap: one more forward pass from the slowest point
        for j in range(n - 1):
            a, b = order[j], order[j + 1]
            _, acc, _ = env.at(v[a])
            acc = ellipse(v[a], kappa[a], acc)
            v[b] = min(v[b], math.sqrt(max(v[a] ** 2 + 2 * acc * ds[a], 0.0)))
    v_next = np.roll(v, -1) if track.closed else np.append(v[1:], v[-1])
    dt = 2 * ds / np.maximum(v + v_next, 1e-6)
    t = np.concatenate([[0.0], np.cumsum(dt)])[:n]
    ax = (v_next**2 - v**2) / (2 * np.maximum(ds, 1e-9))
    if not track.closed:
        ax[-1] = ax[-2]
    return QSSResult(
        s=s,
        speed=v,
        ax=ax,
        ay=v * v * track.curvature_at(s),
        time=t,
        lap_time_s=float(dt.sum()),
        envelope=env,
    )

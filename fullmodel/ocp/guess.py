"""Initial guesses of a solve: the QSS lap with a static ride height, or a neighbour's
trajectory interpolated onto this mesh.

Owns: the construction of a starting decision vector without multipliers. Touches the
problem (scales, model, vehicle), the transcription (mesh, packing) and the QSS solver
(:mod:`fullmodel.qss`); knows nothing of IPOPT.
"""

from __future__ import annotations

import numpy as np

from fullmodel.errors import ChicaneError
from fullmodel.ocp.problem import ACCEL_SCALE, CORNERS, DYN, OCP_STATES
from fullmodel.qss import envelope, qss_lap
from fullmodel.simulation import static_equilibrium
from fullmodel.vehicle import apply_design


class Guesses:
    """Starts for the transcription ``tr``. The QSS lap of a guess is the design's own: its
    g-g-speed envelope (about 10 ms) from the vehicle with the design applied, so that a car
    with short gears or little power starts from its own speed profile, not the preset's
    (Norisring, a Sobol design with a 70 s lap where the preset drives 48.5 s: 70 iterations
    from the preset's profile, 44 from its own, the same lap to 4e-8 s)."""

    def __init__(self, tr):
        self.tr = tr
        self.ocp = tr.ocp
        self._preset = None  # (vehicle, envelope) of the vehicle as given
        self._designed: dict[tuple, tuple] = {}  # the last few designs' (vehicle, envelope)

    def vehicle_at(self, p):
        """(vehicle, QSS envelope) at the design parameters ``p``: the vehicle as given for
        its own design (or one the catalogue cannot apply), else a copy with ``p`` applied."""
        ocp = self.ocp
        if self._preset is None:
            self._preset = (ocp.vehicle, envelope(ocp.vehicle))
        key = tuple(float(v) for v in p)
        if not key or np.array_equal(np.asarray(p), ocp.model.params({})):
            return self._preset
        if key not in self._designed:
            try:
                car = apply_design(ocp.vehicle, dict(zip(ocp.design_variables, key, strict=True)))
            except ChicaneError:  # e.g. a uniform and a per-axle variable both parameters
                return self._preset
            if len(self._designed) >= 8:
                self._designed.pop(next(iter(self._designed)))
            self._designed[key] = (car, envelope(car))
        return self._designed[key]

    def qss(self, layout, p, budget=None):
        """The QSS speed profile with the static ride height at the design ``p``, the
        kinematic steering, the torque of the QSS acceleration and accelerations that agree
        with the guess's motion (:meth:`accelerations`); returns (w0, the QSS lap)."""
        ocp, tr = self.ocp, self.tr
        v0 = None if tr.closed else ocp.start_vector()[OCP_STATES.index("vx")]
        car, env = self.vehicle_at(p)
        qss = qss_lap(car, ocp.track, s=tr.s, start_speed=v0, env=env)
        speed = np.maximum(qss.speed, 1.0)
        design = dict(zip(ocp.design_variables, p, strict=True))
        eq = static_equilibrium(ocp.model, float(np.mean(speed)), design=design)
        base = np.array([eq.state[i] for i in DYN] + [0.0, 0.0])
        kap = ocp.track.curvature_at(tr.s)
        radius = float(np.mean(eq.wheel_height))
        n = tr.n_nodes
        X = np.column_stack([self._state(base, speed[k], kap[k], radius) for k in range(n)])
        control = self._control_rule(design, radius)
        U = np.column_stack([control(kap[k], qss.ax[k], speed[k]) for k in range(n)])
        A = self.accelerations(X, qss.time)
        return tr.pack(layout, X, U, p, A=A, budget=budget), qss

    def _state(self, base, v, k, radius):
        x = base.copy()
        x[OCP_STATES.index("vx")] = v
        x[OCP_STATES.index("yaw_rate")] = v * k
        for c in CORNERS:
            x[OCP_STATES.index(f"omega_{c}")] = v / radius
        return (x - self.ocp.ref) / self.ocp.xs

    def _control_rule(self, design, radius):
        """The guess's controls at curvature k, acceleration a and speed v: kinematic
        steering, the QSS acceleration's torque shared by four wheels (or the brakes), an
        engine's share of its envelope."""
        ocp = self.ocp
        mass = ocp.model.mass_summary(design)["total"]
        ideal = ocp.model.options.brakes == "ideal"

        def control_at(k, a, v):
            steer = ocp.model.steering_ratio * ocp.vehicle.geometry.wheelbase * k
            lo, hi = ocp.model.steer_range
            torque = mass * a * radius  # all four wheels
            drive, brake = (torque, 0.0) if (torque >= 0 or ideal) else (0.0, -torque)
            steer = np.clip(steer, 0.9 * lo, 0.9 * hi)
            if ocp.engine:  # the share of the engine's envelope at this speed
                pt = ocp.vehicle.powertrain
                limit = min(pt.max_torque, 1000.0 * design.get("engine_power_kw", pt.power_kw)
                            * radius / max(v, 0.5))
                throttle = min(drive / limit, 1.0)
                if "pedal" in ocp.control_names:
                    full = ocp.model.full_brake_demand()
                    return np.array([steer, throttle - min(brake / full, 1.0)]) / ocp.us
                return np.array([steer, throttle, brake]) / ocp.us
            return np.array([steer] + [drive / 4] * 4 + [brake]) / ocp.us

        return control_at

    def accelerations(self, X, times) -> np.ndarray:
        """Scaled generalised accelerations that agree with the guess's own motion: the time
        derivative of its velocities by central differences (periodic on closed tracks), the
        frame's centripetal term in Y'', and no heave, roll or pitch acceleration. The explicit
        model at a guess state would instead turn the guess's force imbalance (static ride
        height in a corner at the limit) into accelerations that the defects then carry across
        the mesh (initial infeasibility 115 scaled units on Monza, 13 with these)."""
        ocp = self.ocp
        x = ocp.ref[:, None] + ocp.xs[:, None] * X
        n = X.shape[1]
        if self.tr.closed:
            prev, nxt = np.roll(np.arange(n), 1), np.roll(np.arange(n), -1)
            lap = times[-1] + (times[-1] - times[-2])
            dt = np.mod(times[nxt] - times[prev], lap)
        else:
            prev = np.maximum(np.arange(n) - 1, 0)
            nxt = np.minimum(np.arange(n) + 1, n - 1)
            dt = times[nxt] - times[prev]
        rate = (x[:, nxt] - x[:, prev]) / np.maximum(dt, 1e-6)
        i = {name: OCP_STATES.index(name) for name in ("vx", "vy", "yaw_rate")}
        A = np.zeros((len(ACCEL_SCALE), n))
        A[0] = rate[i["vx"]] - x[i["yaw_rate"]] * x[i["vy"]]
        A[1] = rate[i["vy"]] + x[i["yaw_rate"]] * x[i["vx"]]
        A[5] = rate[i["yaw_rate"]]
        for k, c in enumerate(CORNERS):
            A[10 + k] = rate[OCP_STATES.index(f"omega_{c}")]
        return A / ACCEL_SCALE[:, None]

    def from_result(self, result, layout, p, budget=None) -> np.ndarray:
        """Initial guess interpolated from ``result`` (any mesh, any design variables): its
        states and controls, with the accelerations of this problem's parameters ``p``."""
        ocp, tr = self.ocp, self.tr
        traj = result.trajectory
        src_s = traj["s"].to_numpy()
        length = ocp.track.length

        def interp(col, at):
            y = traj[col].to_numpy()
            if tr.closed:
                return np.interp(np.mod(at, length), np.append(src_s, length), np.append(y, y[0]))
            return np.interp(at, src_s, y)

        def block(at):
            X = np.array(
                [(interp(n, at) - ocp.ref[i]) / ocp.xs[i] for i, n in enumerate(OCP_STATES)]
            )
            # a result of an earlier model may lack a control (the brake demand): start it at 0
            U = np.array(
                [
                    interp(n, at) / ocp.us[i] if n in traj else np.zeros(len(at))
                    for i, n in enumerate(ocp.control_names)
                ]
            )
            return X, U

        X, U = block(tr.s[: tr.n_nodes])
        XM = UM = None
        if layout.midpoints:
            XM, UM = block(tr.mid_s)
        return tr.pack(layout, X, U, p, XM, UM, budget=budget)

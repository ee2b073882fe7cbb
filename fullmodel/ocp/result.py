"""The result of a solve: :class:`LapTimeResult` and how it is made from IPOPT's solution.

Owns: the result object (its save/load format), the design gradient (envelope theorem, or the
lap's own share through :mod:`fullmodel.ocp.sensitivity`), the trajectory with time and
signals, the energy report and dT/dE, and the controls as applied. Touches the problem's
node functions and the transcription's layout and mesh; knows nothing of starts.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fullmodel.model import SIGNAL_NAMES
from fullmodel.ocp.problem import ENERGY_UNIT_J, OCP_STATES
from fullmodel.ocp.sensitivity import lap_gradient


@dataclass
class LapTimeResult:
    """One solve. ``trajectory`` holds s, t, states, controls and derived signals on the mesh;
    ``lap_time_s`` is the lap, ``objective`` the lap plus the control-smoothing term.
    ``attempts`` records every IPOPT run of the solve (barrier strategy, warm or cold start,
    what it started from: ``start`` = "warm" (the neighbour's primal-dual solution),
    "neighbour" (its trajectory) or "qss"; ``distance``, the neighbour's largest design change
    as a share of the catalogue range; status, iterations, seconds; ``stopped``, why the
    watch ended the run early, else None: :mod:`fullmodel.watch`). The start ladder: a warm
    start that fails is followed by a cold one from the QSS guess, a cold one that fails by
    the neighbour's trajectory (at any distance), and with ``mu_strategy="adaptive"`` a failed
    run by the monotone update; one time limit (``solve(time_limit_s=...)``) bounds them all,
    and ``iterations`` / ``solve_time_s`` are the totals over all runs, so a long failing
    first attempt is visible."""

    success: bool
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    lap_time_s: float
    gradient: dict
    design: dict
    trajectory: pd.DataFrame
    n_nodes: int
    scheme: str
    track: str
    free: tuple = ()
    objective: float = float("nan")
    attempts: tuple = ()
    energy: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def energy_per_lap_mj(self) -> float:
        """The energy the car's source gave over the lap [MJ] (battery net of regeneration, or
        the engine's shaft work); NaN for a result saved before energy was reported."""
        return float(self.energy.get("energy_per_lap_mj", float("nan")))

    def to_dict(self) -> dict:
        return dict(
            lap_time_s=self.lap_time_s,
            success=self.success,
            status=self.status,
            iterations=self.iterations,
            solve_time_s=self.solve_time_s,
            build_time_s=self.build_time_s,
            n_nodes=self.n_nodes,
            design=self.design,
            gradient=self.gradient,
            scheme=self.scheme,
            track=self.track,
            free=list(self.free),
            objective=self.objective,
            attempts=[dict(a) for a in self.attempts],
            energy=dict(self.energy),
        )

    def save(self, stem: str | Path) -> tuple[Path, Path]:
        """Write ``stem.parquet`` (trajectory) and ``stem.json`` (everything else)."""
        stem = Path(stem)
        pq, js = stem.with_suffix(".parquet"), stem.with_suffix(".json")
        stem.parent.mkdir(parents=True, exist_ok=True)
        self.trajectory.to_parquet(pq, index=False)
        js.write_text(json.dumps(self.to_dict(), indent=2))
        return pq, js

    @classmethod
    def load(cls, stem: str | Path) -> LapTimeResult:
        stem = Path(stem)
        meta = json.loads(stem.with_suffix(".json").read_text())
        traj = pd.read_parquet(stem.with_suffix(".parquet"))
        return cls(
            success=meta["success"],
            status=meta["status"],
            iterations=meta["iterations"],
            solve_time_s=meta["solve_time_s"],
            build_time_s=meta["build_time_s"],
            lap_time_s=meta["lap_time_s"],
            gradient=meta["gradient"],
            design=meta["design"],
            trajectory=traj,
            n_nodes=meta["n_nodes"],
            scheme=meta["scheme"],
            track=meta["track"],
            free=tuple(meta.get("free", ())),
            objective=meta.get("objective", float("nan")),
            attempts=tuple(meta.get("attempts", ())),
            energy=dict(meta.get("energy", {})),
        )


class Results:
    """Makes :class:`LapTimeResult` objects for the transcription ``tr``."""

    def __init__(self, tr, build_time_s: float = 0.0):
        self.tr, self.ocp = tr, tr.ocp
        self.build_time_s = build_time_s

    def _gradient(self, solver, fns, sol, w, p, lbx, ubx, free) -> dict:
        """d(lap time)/dp of a successful solve: minus the parameters' multipliers (envelope
        theorem, CasADi's sign convention, checked against finite differences), or the lap's
        own share through the KKT system when the objective is smoothed; for a freed variable
        minus its bound multiplier (0 when interior)."""
        lam_g = np.asarray(sol["lam_g"]).ravel()
        if fns.objective_p is not None:  # structured: d(objective)/dp from the kernels
            lam_p = -np.asarray(fns.objective_p(w, p, lam_g)).ravel()
        else:
            lam_p = np.asarray(sol["lam_p"]).ravel()
        lam_x = np.asarray(sol["lam_x"]).ravel()
        if self.ocp.smoothed and len(lam_p) > len(free):
            lap_grad = lap_gradient(solver, fns, w, lam_g, lam_x, p, lbx, ubx)
        else:
            lap_grad = -lam_p
        gradient = {}
        for i, name in enumerate(self.ocp.design_variables):
            if name in free:
                gradient[name] = -float(lam_x[len(lam_x) - len(free) + free.index(name)])
            else:
                gradient[name] = float(lap_grad[i])
        return gradient

    def make(self, free, p, lbx, ubx, solver, fns, sol, stats, attempts, elapsed, budget):
        """The :class:`LapTimeResult` of the last IPOPT run."""
        ocp, layout = self.ocp, fns.layout
        success = bool(stats.get("success", False))
        w = np.asarray(sol["x"]).ravel()
        p_used = p.copy()
        for k, f in enumerate(free):
            p_used[ocp.design_variables.index(f)] = w[-len(free) + k]
        gradient = self._gradient(solver, fns, sol, w, p, lbx, ubx, free) if success else {}
        energy = self.energy_report(w, layout, p_used)
        if layout.energy:
            energy["budget_mj"] = float(budget)
            energy["state_end_mj"] = float(w[layout.energy_end]) * ENERGY_UNIT_J / 1e6
            energy["dlap_denergy_s_per_mj"] = float("nan")
            if success:
                energy.update(self.energy_slope(solver, fns, w, sol, p, lbx, ubx))
        return LapTimeResult(
            success=success,
            status=stats.get("return_status", "unknown"),
            iterations=sum(a["iterations"] for a in attempts),
            solve_time_s=elapsed,
            attempts=tuple(attempts),
            build_time_s=self.build_time_s,
            lap_time_s=float(fns.lap_of(w, p)[0]),
            objective=float(sol["f"]),
            gradient=gradient,
            design=dict(zip(ocp.design_variables, map(float, p_used), strict=True)),
            trajectory=self.trajectory(w, layout, p_used),
            n_nodes=layout.n_nodes,
            scheme=self.tr.name,
            track=ocp.track.name,
            free=free,
            energy=energy,
            raw=dict(
                x=w,
                lam_g=np.asarray(sol["lam_g"]).ravel(),
                lam_x=np.asarray(sol["lam_x"]).ravel(),
            ),
        )

    def energy_slope(self, solver, fns, w, sol, p, lbx, ubx) -> dict:
        """dT/dE [s/MJ] of an energy-limited solve: the lap's sensitivity to the budget, the
        upper bound of the energy state at the end of the lap. Without smoothing it is minus
        that bound's multiplier (envelope theorem); with it, the lap's own share through the
        KKT sensitivity (:func:`~fullmodel.ocp.sensitivity.lap_gradient`), as for the design
        gradient; the multiplier's (the objective's slope, smoothing included) is kept beside
        it.

        Warm starts at another budget (a sweep) take 20-25 iterations on Norisring for a 2%
        change where a cold solve takes 33: the energy's price changes where the car lifts
        and regenerates all round the lap, an active-set change at many nodes; a first-order
        step along the solution's tangent dw/db saved no iteration."""
        end = fns.layout.energy_end
        lam_x = np.asarray(sol["lam_x"]).ravel()
        per_mj = 1e6 / ENERGY_UNIT_J
        lam_g = np.asarray(sol["lam_g"]).ravel()
        _, slope = lap_gradient(solver, fns, w, lam_g, lam_x, p, lbx, ubx, upper=end)
        return dict(
            dlap_denergy_s_per_mj=(slope if self.ocp.smoothed else -float(lam_x[end])) * per_mj,
            dobjective_denergy_s_per_mj=-float(lam_x[end]) * per_mj,
        )

    def energy_report(self, w, layout, p) -> dict:
        """Energy per lap of a solution [MJ] (:data:`~fullmodel.energy.ENERGY_FIELDS`): the
        source's net energy, what it gave and got back, the mechanical work of the motors (or
        engine) driving and regenerating and the losses, each the integral over the lap's
        time by the scheme's own quadrature (the one the energy state uses)."""
        ocp, tr = self.ocp, self.tr
        N = layout.N
        nxt = tr.idx_next

        def per_metre(Xp, Up, s):
            parts = np.asarray(ocp.node_energy.map(Xp.shape[1])(Xp, Up, p))
            net, mech, loss = parts / ocp.sdot(Xp, s)
            return np.vstack(
                [net, np.maximum(net, 0), np.maximum(-net, 0),
                 np.maximum(mech, 0), np.maximum(-mech, 0), loss]
            )

        node = per_metre(layout.block(w, "X"), layout.block(w, "U"), tr.s[: layout.n_nodes])
        mid = None
        if layout.midpoints:
            mid = per_metre(layout.block(w, "XM"), layout.block(w, "UM"), tr.mid_s)
        total = tr.quadrature(node[:, :N], mid, node[:, nxt], tr.h).sum(axis=1)
        net, drawn, regen, drive, braking, losses = total / 1e6
        return dict(
            energy_per_lap_mj=float(net),
            drawn_mj=float(drawn),
            regenerated_mj=float(regen),
            regenerated_share=float(regen / drawn) if drawn > 0 else 0.0,
            mechanical_drive_mj=float(drive),
            mechanical_regen_mj=float(braking),
            losses_mj=float(losses),
        )

    def trajectory(self, w, layout, p) -> pd.DataFrame:
        """s, t, states, controls and signals at the nodes (t by the trapezoidal rule on
        dt/ds); a single pedal also as its throttle and brake demand."""
        ocp, tr = self.ocp, self.tr
        n_nodes = layout.n_nodes
        X, U = layout.block(w, "X"), layout.block(w, "U")
        out = np.asarray(ocp.node_signals.map(n_nodes)(X, U, p))
        names = list(OCP_STATES) + list(ocp.control_names) + list(SIGNAL_NAMES)
        df = pd.DataFrame(out.T, columns=names)
        if "pedal" in ocp.control_names:  # the single pedal's throttle and brake demand
            throttle, front, rear = ocp.model.pedal_parts(df["pedal"].to_numpy(), np.sqrt)
            df["throttle"] = throttle
            balance = float(ocp.model.brake_balance(p))
            full = ocp.model.full_brake_demand(balance)
            df["brake"] = full * (balance * front + (1.0 - balance) * rear)
        s = tr.s[:n_nodes]
        df.insert(0, "s", s)
        A = layout.block(w, "A")
        dt = np.asarray(
            ocp.node.map(n_nodes)(X, U, A, p, ocp.track.curvature_at(s).reshape(1, -1))[1]
        ).ravel()
        ds = tr.h  # N intervals
        dt_next = np.roll(dt, -1) if tr.closed else dt[1:]
        seg = 0.5 * (dt[: len(ds)] + dt_next[: len(ds)]) * ds
        t = np.concatenate([[0.0], np.cumsum(seg)])[:n_nodes]
        df.insert(1, "t", t)
        return df

    def controls_applied(self, result: LapTimeResult, layout) -> pd.DataFrame:
        """The controls in the order the car meets them: node, midpoint (Hermite-Simpson),
        next node, ... with their arc length; the nodes only when ``result`` has no raw
        solution (a loaded result) or the scheme has no midpoints."""
        ocp, tr = self.ocp, self.tr
        traj = result.trajectory
        raw = result.raw.get("x") if result.raw else None
        if raw is None or not layout.midpoints or result.n_nodes != layout.n_nodes:
            return traj[["s", *ocp.control_names]].copy()
        U = layout.block(raw, "U") * ocp.us[:, None]
        UM = layout.block(raw, "UM") * ocp.us[:, None]
        seq, _ = tr.interleave(U, UM)
        s, _ = tr.interleave(tr.s[None, : tr.n_nodes], tr.mid_s[None, :])
        s = s[0]
        if not tr.closed:
            seq = np.column_stack([seq, U[:, tr.N]])
            s = np.append(s, tr.s[tr.N])
        return pd.DataFrame(np.column_stack([s, seq.T]), columns=["s", *ocp.control_names])

    def steering_smoothness(self, result: LapTimeResult, applied: pd.DataFrame) -> dict:
        """Total variation [rad] of the steering input as applied (``applied``: the controls
        in the order the car meets them) and of the kinematic steering L kappa i_s that
        follows the racing line's curvature (kappa of a cubic spline through the solution's
        path, periodic on closed tracks, L the wheelbase, i_s the steering ratio), and their
        ratio; a chattering solution has a ratio well above 1."""
        from scipy.interpolate import CubicSpline

        ocp = self.ocp
        traj = result.trajectory
        x, y = ocp.track.to_global(traj["s"].to_numpy(), traj["n"].to_numpy())
        closed = ocp.track.closed
        if closed:
            x, y = np.append(x, x[0]), np.append(y, y[0])
        u = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        bc = "periodic" if closed else "natural"
        cx, cy = CubicSpline(u, x, bc_type=bc), CubicSpline(u, y, bc_type=bc)
        curvature = (cx(u, 1) * cy(u, 2) - cx(u, 2) * cy(u, 1)) / np.power(
            cx(u, 1) ** 2 + cy(u, 1) ** 2, 1.5
        )
        kinematic = ocp.model.steering_ratio * ocp.vehicle.geometry.wheelbase * curvature
        steer = applied["steer"].to_numpy()
        if closed:
            steer = np.append(steer, steer[0])
        tv_steer = float(np.abs(np.diff(steer)).sum())
        tv_kinematic = float(np.abs(np.diff(kinematic)).sum())
        return dict(
            steer_tv=tv_steer, kinematic_tv=tv_kinematic, ratio=tv_steer / max(tv_kinematic, 1e-12)
        )

"""Figures written by the command line (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["tire_curves_png", "simulation_png", "track_png", "solution_pngs", "pareto_png",
           "convergence_png", "partial_dependence_png"]


def tire_curves_png(tire, path: Path, *, vx: float = 20.0) -> Path:
    """Fx vs slip ratio and Fy vs slip angle at 0.5, 1 and 1.5 FNOMIN (zero camber), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    slip = np.linspace(-0.3, 0.3, 301)
    fig, (ax_x, ax_y) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for factor in (0.5, 1.0, 1.5):
        fz = factor * tire.fnomin
        lon = tire.evaluate(fz=fz, slip_ratio=slip, vx=vx)
        lat = tire.evaluate(fz=fz, slip_angle=slip, vx=vx)
        label = f"Fz = {fz:.0f} N"
        ax_x.plot(slip, lon["Fx"] / 1e3, label=label)
        ax_y.plot(np.degrees(slip), lat["Fy"] / 1e3, label=label)
    ax_x.set(xlabel="slip ratio [-]", ylabel="Fx [kN]", title="pure longitudinal slip")
    ax_y.set(xlabel="slip angle [deg]", ylabel="Fy [kN]", title="pure lateral slip (ISO-W)")
    for ax in (ax_x, ax_y):
        ax.grid(True, alpha=0.3)
        ax.axhline(0, color="k", lw=0.5)
        ax.legend()
    fig.suptitle(f"{Path(tire.parameters.source).name}  (MF {tire.version}, vx = {vx:g} m/s)")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def simulation_png(df, path: Path) -> Path:
    """Main signals of a manoeuvre: speed, yaw rate and steer, roll and pitch, normal loads."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    t = df["t"]
    axes[0, 0].plot(t, df["vx"], label="vx")
    axes[0, 0].plot(t, df["vy"], label="vy")
    axes[0, 0].set(ylabel="speed [m/s]")
    axes[0, 1].plot(t, df["yaw_rate"], label="yaw rate [rad/s]")
    axes[0, 1].plot(t, df["steer"], label="steering input [rad]")
    axes[1, 0].plot(t, np.degrees(df["roll"]), label="roll")
    axes[1, 0].plot(t, np.degrees(df["pitch"]), label="pitch (nose down +)")
    axes[1, 0].set(ylabel="angle [deg]", xlabel="t [s]")
    for c in ("fr", "fl", "rr", "rl"):
        axes[1, 1].plot(t, df[f"fz_{c}"], label=f"Fz {c}")
    axes[1, 1].set(ylabel="normal load [N]", xlabel="t [s]")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"14-DOF model: {df.attrs.get('maneuver', '')}")
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _edges(ax, track):
    xl, yl = track.to_global(track.s, track.width_left)
    xr, yr = track.to_global(track.s, -track.width_right)
    ax.plot(xl, yl, "k", lw=0.6)
    ax.plot(xr, yr, "k", lw=0.6)


def track_png(track, path: Path) -> Path:
    """The centre line and edges, coloured by curvature."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 6), constrained_layout=True)
    sc = ax.scatter(track.x, track.y, c=track.curvature, s=3, cmap="coolwarm")
    _edges(ax, track)
    fig.colorbar(sc, ax=ax, label="curvature [1/m]")
    ax.set(
        aspect="equal", xlabel="x [m]", ylabel="y [m]", title=f"{track.name}: {track.length:.0f} m"
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def solution_pngs(result, track, folder: Path) -> list[Path]:
    """The paper's figures: racing line (Fig. 8), speed and steering (Fig. 9), normal loads
    (Fig. 10) and average tire forces per corner (eqs. 71-72, Fig. 11)."""
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tr = result.trajectory
    out = []
    fig, ax = plt.subplots(figsize=(8, 6), constrained_layout=True)
    _edges(ax, track)
    from matplotlib.collections import LineCollection
    from scipy.interpolate import CubicSpline

    # a line, not dots: between mesh nodes the Hermite-Simpson state is a cubic in s, so a
    # cubic spline through the nodes draws it at 0.5 m resolution
    s_nodes = tr["s"].to_numpy()
    order = np.argsort(s_nodes)
    s_nodes = s_nodes[order]
    keep = np.concatenate([[True], np.diff(s_nodes) > 1e-9])
    s_nodes = s_nodes[keep]
    n_nodes = tr["n"].to_numpy()[order][keep]
    v_nodes = tr["vx"].to_numpy()[order][keep] * 3.6
    s_fine = np.linspace(s_nodes[0], s_nodes[-1], max(int((s_nodes[-1] - s_nodes[0]) / 0.5), 2))
    n_fine = CubicSpline(s_nodes, n_nodes)(s_fine) if len(s_nodes) > 3 else np.interp(
        s_fine, s_nodes, n_nodes)
    v_fine = np.interp(s_fine, s_nodes, v_nodes)
    x, y = track.to_global(s_fine, n_fine)
    pts = np.column_stack([x, y]).reshape(-1, 1, 2)
    lc = LineCollection(np.concatenate([pts[:-1], pts[1:]], axis=1), cmap="viridis",
                        linewidths=2.0)
    lc.set_array(0.5 * (v_fine[:-1] + v_fine[1:]))
    ax.add_collection(lc)
    ax.autoscale_view()
    fig.colorbar(lc, ax=ax, label="speed [km/h]")
    ax.set(aspect="equal", title=f"racing line, lap {result.lap_time_s:.3f} s")
    out.append(folder / "racing_line.png")
    fig.savefig(out[-1], dpi=100)
    plt.close(fig)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, constrained_layout=True)
    a1.plot(tr["s"], tr["vx"] * 3.6)
    a1.set(ylabel="speed [km/h]")
    a2.plot(tr["s"], np.degrees(tr["steer"]), lw=1.2)
    a2.set(ylabel="steering input [deg]", xlabel="s [m]")
    out.append(folder / "speed_steering.png")
    fig.savefig(out[-1], dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 4), constrained_layout=True)
    for c in ("fr", "fl", "rr", "rl"):
        ax.plot(tr["s"], tr[f"fz_{c}"], label=c)
    ax.set(xlabel="s [m]", ylabel="normal load [N]")
    ax.legend()
    out.append(folder / "normal_loads.png")
    fig.savefig(out[-1], dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    corners = ["fr", "fl", "rr", "rl"]
    mean = [float(np.mean(np.hypot(tr[f"fx_{c}"], tr[f"fy_{c}"]))) for c in corners]  # eq. 71
    total = float(
        np.mean(np.sqrt(sum(tr[f"fx_{c}"] ** 2 + tr[f"fy_{c}"] ** 2 for c in corners) / 4))
    )  # eq. 72
    ax.bar(corners + ["all"], mean + [total])
    ax.set(ylabel="average tire force [N]", title="eqs. (71)-(72)")
    out.append(folder / "tire_forces.png")
    fig.savefig(out[-1], dpi=100)
    plt.close(fig)
    return out


def pareto_png(frame, front, path: Path, *, energy: str = "energy_per_lap_mj",
               target: str = "lap_time") -> Path:
    """Lap time against energy per lap: every feasible trial, the non-dominated front, and
    at each front point its solve's dT/dE as a short tangent (the lap one more MJ buys)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    feas = frame[frame["feasible"] & frame[energy].notna()]
    ax.plot(feas[energy], feas[target], "o", color="0.7", ms=4, label="feasible trials")
    ax.plot(front[energy], front[target], "o-", color="tab:blue", ms=5, label="front")
    slope = "dlap_denergy_s_per_mj"
    if slope in front:
        span = 0.04 * max(float(feas[energy].max() - feas[energy].min()), 1e-3)
        for e, t, k in zip(front[energy], front[target], front[slope], strict=True):
            if np.isfinite(k):
                ax.plot([e - span, e + span], [t - k * span, t + k * span], color="tab:red",
                        lw=1.2)
        ax.plot([], [], color="tab:red", lw=1.2, label="dT/dE of the solve")
    if len(front):  # the front's range (a far slower design would flatten it)
        lo, hi = float(front[target].min()), float(front[target].max())
        hi = max(hi, float(feas[target].quantile(0.75)))
        pad = 0.05 * max(hi - lo, 0.1)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set(xlabel="energy per lap [MJ]", ylabel="lap time [s]",
           title="lap time against energy per lap")
    ax.legend()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def convergence_png(runs, path: Path, *, refinement: tuple[int, float] | None = None) -> Path:
    """Best feasible lap against solves for each ``(label, frame)`` in ``runs`` (sampled
    solves in trial order), and the final refinement as a star at ``(solves, lap)``: the best
    lap the campaign reports, after the solves."""
    from .table import TARGET

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for label, fr in runs:
        fr = fr[(fr["proposal"] != "refine") & fr["outcome"].isin(
            ["solved", "infeasible", "failed"])].sort_values("trial")
        best_so_far = fr[TARGET].where(fr["feasible"]).cummin().to_numpy()
        ax.plot(np.arange(1, len(best_so_far) + 1), best_so_far, marker=".", label=label)
    if refinement is not None:
        ax.plot([refinement[0]], [refinement[1]], marker="*", markersize=12, linestyle="none",
                label="final refinement (design free)")
    ax.set(xlabel="solves", ylabel="best feasible lap time [s]", title="convergence")
    ax.legend()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def partial_dependence_png(model, names: list[str], units: dict, path: Path) -> Path:
    """The surrogate's lap time against each of ``names``, averaged over 256 seeded random
    points of the rest of the box (partial dependence)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.5), squeeze=False,
                             constrained_layout=True)
    base = np.random.default_rng(0).random((256, model.box.dim))
    grid = np.linspace(0, 1, 25)
    for ax, n in zip(axes[0], names, strict=True):
        j = model.box.names.index(n)
        means = []
        for g in grid:
            U = base.copy()
            U[:, j] = g
            means.append(model.predict_unit(U)[0].mean())
        x = model.box.from_unit(np.tile(grid[:, None], (1, model.box.dim)))[:, j]
        ax.plot(x, means)
        ax.set(xlabel=f"{n} [{units.get(n, '')}]", ylabel="lap time [s]")
    fig.suptitle("partial dependence (surrogate, averaged over the box)")
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path

"""Figures written by the command line (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["tire_curves_png", "simulation_png"]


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

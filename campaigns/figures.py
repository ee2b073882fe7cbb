"""Figures written by the command line (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["tire_curves_png"]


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

"""chicane against another group's solver: fastest-lap's published F1 lap on Catalunya.

fastest-lap (J. Manzanero, MIT licence) stores its optimal lap of the Perantoni-Limebeer 2014
F1 car (``limebeer-2014-f1.xml``) on its Catalunya track (``catalunya.xml``): 77.791438 s, 3-DOF
car with quasi-static load transfer, trapezoidal transcription on the track's 500 points,
control regularisation steer 50 and throttle 20 x 8e-4 (``../shared/peers/fastest-lap``,
``SOURCES.md``). chicane reads the same two files and solves the lap with its 14-DOF model.

The ladder, one change per step from the configuration closest to the peer to chicane's own:

1. the 14-DOF car with the peer's parameters and a suspension stiff enough to behave rigidly
   (``read_vehicle(suspension="rigid", drag_moment="fastest-lap")``: the peer's drag moment),
   one signed pedal, trapezoidal on the peer's 500 points, the peer's regularisation, the
   peer's 0.73 m half width; beside it, each alone: (1a) the drag's pitching moment as the
   whole-vehicle balance says, (1b) drag along the body axis only (no side force in sideslip,
   the paper's eq. 33), (1c) two pedals, (1d) the peer's own wheel inertias 1.0 / 1.55 kg m^2
   (the peer's lap with them: 78.106952 s, its repository's
   ``f1_optimal_laptime_catalunya_discrete_with_wheel_inertia.xml`` at the commit of
   ``SOURCES.md``), (1e) no control regularisation at all;
2. a realistic F1 suspension (``suspension="f1"``);
3. chicane's default mesh and scheme (Hermite-Simpson, 10 m);
4. the peer's regularisation off (4a: none at all; 4: chicane's own time-rate smoothing);
5. the physical drag moment: chicane's default model of this car.

Beside the ladder, the peer's energy-limited lap (engine energy per lap <= 24 MJ, 79.733713 s):
E1 is step 1 with the bound, the peer's throttle weight and its wider smoothing on every part
of the pedal; E1a-E1c vary the smoothing; E1d smooths axle by axle as the peer does (throttle
and rear brakes 0.1 wide, front brakes 3.2e-3): the configuration closest to the peer.

Each run prints the lap, its difference to the peer, the speed difference after aligning by
arc length (chicane's trajectory interpolated at the peer's 500 points; RMS and largest), the
lateral position difference, and the normal-load differences; a figure of speed against arc
length (peer, step 1 and the last step done) is written beside the results.

Run: ``.venv/bin/python bench/peer_fastest_lap.py [--only 1 2 ...]``: the trapezoidal steps take
1-8 minutes each on one core, the Hermite-Simpson ones 5-30 (each capped at 30 minutes of
IPOPT); run two processes with disjoint ``--only`` lists to use both cores. Each run is in its
own folder under ``bench/results/peer_fastest_lap/``, skipped when done; the table and figure
cover the runs done. Skips with a message when ``../shared/peers/fastest-lap`` is absent.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import fullmodel as fm  # noqa: E402
from fullmodel.fastest_lap import read_lap, read_track, read_vehicle  # noqa: E402
from fullmodel.laptime import CONTROL_RATE_WEIGHT  # noqa: E402
from fullmodel.model import ModelOptions  # noqa: E402

PEERS = Path(__file__).resolve().parents[2] / "shared" / "peers" / "fastest-lap"
OUT = Path(__file__).resolve().parent / "results" / "peer_fastest_lap"
PEER_LAP = 77.791438
PEER_LAP_WHEEL_INERTIA = 78.106952
PEER_LAP_ENERGY = 79.733713  # engine energy per lap <= 24 MJ
PEER_WEIGHTS = {"steer": 50.0, "pedal": 20 * 8e-4}
FREE_LAP = "f1_optimal_laptime_catalunya_discrete.xml"
ENERGY_LAP = "f1_optimal_laptime_catalunya_engine_energy_limited.xml"

BASE = dict(
    suspension="rigid",
    drag_moment="fastest-lap",
    drag_direction="airflow",
    pedal="single",
    scheme="trapezoidal",
    nodes=500,
    spacing=None,
    weights=PEER_WEIGHTS,
    control_rate_weight=0.0,
    half_width=0.73,
    wheel_inertia=None,
    energy=None,
    pedal_smoothing=1e-3,
    brake_pedal_smoothing=None,
)
# the peer's energy-limited lap: 24 MJ of engine work per lap, throttle weight 8e-4 (not
# 20 x 8e-4) and its throttle smoothing ``smooth_throttle_coeff`` 1e-2 (1e-5 in the free lap).
# That coefficient is the square of the width (its smooth_pos(x, eps2) = (x + sqrt(x^2 +
# eps2)) / 2), so chicane's pedal_smoothing 0.1 is the peer's: a coasting car at zero pedal
# still draws 5% throttle, 37 kW, which the energy bound then pays for
ENERGY = BASE | dict(energy=24.0, weights={"steer": 50.0, "pedal": 8e-4}, pedal_smoothing=0.1)
STEP2 = BASE | dict(suspension="f1")
STEP3 = STEP2 | dict(scheme="hermite-simpson", nodes=None, spacing=10.0)
STEP4 = STEP3 | dict(weights=None, control_rate_weight=CONTROL_RATE_WEIGHT)
RUNS = {
    "1": ("rigid 14-DOF, the peer's parameters, mesh and regularisation", BASE),
    "1a": (
        "1 with the drag's pitching moment of the whole-vehicle balance",
        BASE | dict(drag_moment="physical"),
    ),
    "1b": ("1 with drag along the body axis (no side force)", BASE | dict(drag_direction="body-x")),
    "1c": ("1 with separate throttle and brake", BASE | dict(pedal="separate")),
    "1d": (
        "1 with wheel inertias 1.0 / 1.55 kg m^2 (peer: 78.107 s)",
        BASE | dict(wheel_inertia=(1.0, 1.55)),
    ),
    "1e": ("1 without the peer's regularisation", BASE | dict(weights=None)),
    "2": ("2: realistic F1 suspension", STEP2),
    "3": ("3: Hermite-Simpson 10 m (chicane's default mesh)", STEP3),
    "4a": ("3 with no regularisation at all", STEP3 | dict(weights=None)),
    "4": ("4: chicane's time-rate smoothing instead of the peer's", STEP4),
    "5": (
        "5: the physical drag moment (chicane's model of this car)",
        STEP4 | dict(drag_moment="physical"),
    ),
    "E1": ("E1: 1 with the engine energy per lap <= 24 MJ, the peer's throttle smoothing "
           "(peer: 79.734 s)", ENERGY),
    "E1a": ("E1 with a throttle smoothing 10x narrower (1e-2)",
            ENERGY | dict(pedal_smoothing=1e-2)),
    "E1b": ("E1 with step 1's throttle smoothing (1e-3)", ENERGY | dict(pedal_smoothing=1e-3)),
    # the peer widens the rear axle's smoothing only: its front brakes keep 1e-5 (3.2e-3 wide)
    "E1c": ("E1 with the brake part smoothed as the peer's front brakes (3.2e-3)",
            ENERGY | dict(brake_pedal_smoothing=1e-5**0.5)),
    # the peer's own mix: throttle and rear brakes 0.1 wide, front brakes 3.2e-3
    "E1d": ("E1 with the front brakes smoothed as the peer's (3.2e-3), the rear ones at 0.1",
            ENERGY | dict(brake_pedal_smoothing=1e-5**0.5, rear_brake_pedal_smoothing=0.1)),
    "E2": ("E2: E1 with a realistic F1 suspension", ENERGY | dict(suspension="f1")),
}


def vehicle_for(cfg):
    car = read_vehicle(
        PEERS / "limebeer-2014-f1.xml", suspension=cfg["suspension"], drag_moment=cfg["drag_moment"]
    )
    car = replace(car, aero=replace(car.aero, drag_direction=cfg["drag_direction"]))
    if cfg["wheel_inertia"] is not None:
        front, rear = cfg["wheel_inertia"]
        car = replace(car, mass=replace(car.mass, wheel_inertia=(front, front, rear, rear)))
    return car


# a step on chicane's mesh starts from the trajectory of the step before it (a neighbour on
# another mesh, as a user refines a coarse solve); the rest start cold from the QSS guess
STARTS = {"4a": "3", "4": "3", "5": "4"}


def solve(name: str, cfg: dict, track) -> dict:
    folder = OUT / name
    done = folder / "summary.json"
    if done.is_file():
        return json.loads(done.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    spacing = cfg["spacing"] or track.length / cfg["nodes"]
    t0 = time.perf_counter()
    problem = fm.LapTimeProblem(
        vehicle_for(cfg),
        track,
        spacing=spacing,
        scheme=cfg["scheme"],
        model_options=ModelOptions(
            pedal=cfg["pedal"],
            pedal_smoothing=cfg["pedal_smoothing"],
            brake_pedal_smoothing=cfg.get("brake_pedal_smoothing"),
            rear_brake_pedal_smoothing=cfg.get("rear_brake_pedal_smoothing"),
        ),
        half_width=cfg["half_width"],
        arc_length_weights=cfg["weights"],
        control_rate_weight=cfg["control_rate_weight"],
        max_wall_time=1800.0,
        energy_per_lap_mj=cfg["energy"],
    )
    start = None
    if name in STARTS and (OUT / STARTS[name] / "lap.json").is_file():
        from fullmodel.laptime import LapTimeResult

        start = LapTimeResult.load(OUT / STARTS[name] / "lap")
    result = problem.solve(warm_start=start)
    result.save(folder / "lap")
    summary = dict(
        name=name,
        config={k: v for k, v in cfg.items()},
        start=STARTS[name] if start is not None else "qss",
        status=result.status,
        lap=result.lap_time_s,
        objective=result.objective,
        iterations=result.iterations,
        seconds=time.perf_counter() - t0,
        energy=result.energy,
        **compare(result.trajectory, ENERGY_LAP if cfg["energy"] else FREE_LAP),
    )
    done.write_text(json.dumps(summary, indent=2, default=str))
    return summary


def compare(traj, reference=FREE_LAP) -> dict:
    """Differences to the peer's stored lap ``reference`` at its 500 points (chicane's
    trajectory interpolated periodically at the peer's arc lengths)."""
    lap = read_lap(PEERS / reference)
    s_peer = lap.s.to_numpy()
    s = traj.s.to_numpy()
    length = read_track(PEERS / "catalunya.xml").length

    def at(values):
        v = np.asarray(values)
        return np.interp(s_peer, np.append(s, length), np.append(v, v[0]))

    speed = at(np.hypot(traj.vx, traj.vy))
    dv = 3.6 * (speed - lap.speed.to_numpy())
    dn = at(traj.n) - lap.n.to_numpy()
    weight = 660.0 * 9.81
    loads = {}
    for c in ("fr", "fl", "rr", "rl"):
        peer = lap[f"fz_{c}_g"].to_numpy() * weight
        loads[c] = float(np.sqrt(np.mean((at(traj[f"fz_{c}"]) - peer) ** 2)))
    return dict(
        speed_rms_kmh=float(np.sqrt(np.mean(dv**2))),
        speed_max_kmh=float(np.max(np.abs(dv))),
        speed_max_at_m=float(s_peer[int(np.argmax(np.abs(dv)))]),
        n_rms_m=float(np.sqrt(np.mean(dn**2))),
        n_max_m=float(np.max(np.abs(dn))),
        fz_rms_n=loads,
        fz_mean_peer_n=float(np.mean([lap[f"fz_{c}_g"].mean() * weight for c in loads])),
    )


def figure(rows) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fullmodel.laptime import LapTimeResult

    lap = read_lap(PEERS / "f1_optimal_laptime_catalunya_discrete.xml")
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(11, 6.5), sharex=True, gridspec_kw=dict(height_ratios=[3, 1.3])
    )
    top.plot(lap.s, 3.6 * lap.speed, color="k", lw=1.6, label=f"fastest-lap {PEER_LAP:.3f} s")
    done = {r["name"] for r in rows}
    last = next((n for n in ("5", "4", "3", "2") if n in done), None)  # chicane's own end
    rows = [r for r in rows if not r["config"].get("energy")]
    for name, color in (("1", "tab:blue"), (last, "tab:orange")):
        row = next((r for r in rows if r["name"] == name), None)
        if row is None:
            continue
        traj = LapTimeResult.load(OUT / name / "lap").trajectory
        v = 3.6 * np.hypot(traj.vx, traj.vy)
        top.plot(traj.s, v, color=color, lw=1.0, label=f"chicane step {name}: {row['lap']:.3f} s")
        at = np.interp(lap.s, np.append(traj.s, lap.s.iloc[-1] + 9.2683), np.append(v, v.iloc[0]))
        bottom.plot(lap.s, at - 3.6 * lap.speed, color=color, lw=1.0)
    top.set_ylabel("speed [km/h]")
    top.legend(loc="lower left")
    top.set_title("limebeer-2014-f1 on Catalunya: chicane (14-DOF) and fastest-lap (3-DOF)")
    bottom.axhline(0.0, color="k", lw=0.6)
    bottom.set_ylabel("chicane - peer [km/h]")
    bottom.set_xlabel("arc length [m]")
    fig.tight_layout()
    path = OUT / "speed_vs_arclength.png"
    fig.savefig(path, dpi=120)
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="run only these ladder steps (default: all)")
    parser.add_argument(
        "--table",
        action="store_true",
        help="print the table and draw the figure of the runs done; solve none",
    )
    args = parser.parse_args()
    if not (PEERS / "limebeer-2014-f1.xml").is_file():
        print(f"skipped: {PEERS} is absent (the peer's files live in ../shared)")
        return 0
    track = read_track(PEERS / "catalunya.xml")
    rows = []
    for name, (label, cfg) in RUNS.items():
        if args.only and name not in args.only:
            continue
        if args.table and not (OUT / name / "summary.json").is_file():
            continue
        row = solve(name, cfg, track)
        row["label"] = label
        rows.append(row)
        print(
            f"{name:>3} {label}: {row['lap']:.3f} s ({row['status']}, {row['iterations']} it, "
            f"{row['seconds']:.0f} s)",
            flush=True,
        )
    print(f"\nfastest-lap: {PEER_LAP:.3f} s (with wheel inertia: {PEER_LAP_WHEEL_INERTIA:.3f} s)")
    print(
        "| step | configuration | lap [s] | vs peer | speed RMS / max [km/h] | "
        "n RMS / max [m] | Fz RMS [N] (mean load "
        f"{rows[0]['fz_mean_peer_n']:.0f} N) | iterations |"
        if rows
        else ""
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        ref = {"1d": PEER_LAP_WHEEL_INERTIA}.get(r["name"], PEER_LAP)
        if r["config"].get("energy"):
            ref = PEER_LAP_ENERGY
        fz = sum(r["fz_rms_n"].values()) / 4
        print(
            f"| {r['name']} | {r['label']} | {r['lap']:.3f} | "
            f"{100 * (r['lap'] - ref) / ref:+.2f}% | {r['speed_rms_kmh']:.2f} / "
            f"{r['speed_max_kmh']:.1f} | {r['n_rms_m']:.2f} / {r['n_max_m']:.2f} | "
            f"{fz:.0f} | {r['iterations']} |"
        )
    (OUT / "ladder.json").write_text(json.dumps(rows, indent=2, default=str))
    png = figure(rows)
    if png:
        print(f"\nwrote {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The ``chicane`` command line.

Subcommands today: ``tire show``, ``vehicle show``, ``design list`` and ``demo``. Bad input gives
one line on stderr naming the file, key or value, and exit status 2; ``--debug`` shows the
traceback instead.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fullmodel.errors import ChicaneError

__all__ = ["main"]


def _tire_show(args) -> int:
    from campaigns.figures import tire_curves_png
    from fullmodel.tire import MagicFormula

    tire = MagicFormula.from_tir(args.file)
    print(tire.summary())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    png = tire_curves_png(tire, out / f"{Path(args.file).stem}_curves.png")
    print(f"curves         {png}")
    return 0


def _vehicle_show(args) -> int:
    from fullmodel.vehicle import load_vehicle

    vehicle = load_vehicle(args.preset)
    print(f"vehicle {vehicle.name}")
    counts: dict[str, int] = {}
    for key, info in sorted(vehicle.sources.items()):
        counts[info["source"]] = counts.get(info["source"], 0) + 1
        note = info.get("ref") or info.get("why") or ""
        print(f"  {key:45s} {info['source']:8s} {note[:80]}")
    print("  sources: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return 0


def _design_list(args) -> int:
    from fullmodel.vehicle import CATALOGUE

    print(f"{'name':24s} {'symbol':8s} {'unit':7s} {'default':>10s} {'bounds':>22s} scale  source")
    for v in CATALOGUE.values():
        if v.categorical:
            bounds = "|".join(v.choices)
            default = str(v.default)
        else:
            bounds = f"[{v.low:g}, {v.high:g}]"
            default = f"{v.default:g}"
        print(
            f"{v.name:24s} {v.symbol:8s} {v.unit:7s} {default:>10s} {bounds:>22s} "
            f"{v.scale:6s} {v.source}"
        )
    return 0


def _parse_sets(items) -> dict:
    from fullmodel.errors import VehicleError

    design = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise VehicleError(f"--set {item!r}: expected name=value, e.g. --set gear_ratio=8.5")
        try:
            design[name.strip()] = float(value)
        except ValueError:
            design[name.strip()] = value.strip()
    return design


def _simulate(args) -> int:
    from campaigns.figures import simulation_png
    from fullmodel import apply_design, load_vehicle, simulate

    vehicle = apply_design(load_vehicle(args.vehicle), _parse_sets(args.set))
    print(f"simulating {args.maneuver} with {vehicle.name} ...", flush=True)
    df = simulate(vehicle, args.maneuver, dt=args.dt)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv = out / f"{args.maneuver}.csv"
    df.to_csv(csv, index=False)
    png = simulation_png(df, out / f"{args.maneuver}.png")
    last = df.iloc[-1]
    print(
        f"t = {last.t:.2f} s: vx {last.vx:.2f} m/s, yaw rate {last.yaw_rate:.4f} rad/s, "
        f"roll {last.roll:.4f} rad"
    )
    print(f"wrote {csv} ({len(df)} rows, {len(df.columns)} columns) and {png}")
    return 0


def _track_show(args) -> int:
    from campaigns.figures import track_png
    from fullmodel import load_track

    track = load_track(args.track)
    radius = 1 / max(float(abs(track.curvature).max()), 1e-12)
    print(
        f"track {track.name}: {'closed' if track.closed else 'open'}, {track.length:.1f} m, "
        f"{len(track.s)} nodes, tightest radius {radius:.1f} m, "
        f"width {float((track.width_left + track.width_right).min()):.1f}-"
        f"{float((track.width_left + track.width_right).max()):.1f} m"
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    png = track_png(track, out / f"{Path(str(args.track)).stem.replace(':', '_')}.png")
    print(f"wrote {png}")
    return 0


def _solve(args) -> int:
    import json

    from campaigns.figures import solution_pngs
    from fullmodel import LapTimeProblem, apply_design, load_vehicle

    vehicle = load_vehicle(args.vehicle)
    design = _parse_sets(args.set)
    free = [f for f in (args.free or "").split(",") if f]
    numeric = {k: v for k, v in design.items() if not isinstance(v, str)}
    structural = {k: v for k, v in design.items() if isinstance(v, str)}
    vehicle = apply_design(vehicle, structural)
    names = sorted(set(numeric) | set(free))
    print(
        f"building the problem: {args.track}, {args.scheme}, spacing {args.spacing} m ...",
        flush=True,
    )
    problem = LapTimeProblem(
        vehicle,
        args.track,
        design_variables=names,
        spacing=args.spacing,
        scheme=args.scheme,
        max_wall_time=args.time_limit,
        print_level=5 if args.verbose else 0,
    )
    print(f"built in {problem.build_time_s:.1f} s; solving ...", flush=True)
    if free:
        result = problem.refine(numeric, free=free)
    else:
        result = problem.solve(numeric)
    print(
        f"lap time {result.lap_time_s:.3f} s   status {result.status}   "
        f"iterations {result.iterations}   solve {result.solve_time_s:.1f} s"
    )
    for name, value in result.gradient.items():
        print(f"  d lap time / d {name} = {value:.6g}")
    if args.json:
        Path(args.json).write_text(json.dumps(result.to_dict(), indent=2))
        print(f"wrote {args.json}")
    if args.plot:
        for png in solution_pngs(result, problem.track, Path(args.plot)):
            print(f"wrote {png}")
    return 0 if result.success else 1


def _demo(args) -> int:
    """The most complete job the package has: preset car, tire, manoeuvre, QSS and a full
    14-DOF minimum-lap-time solve with its design gradient and the paper's figures."""
    from campaigns.figures import simulation_png, solution_pngs, tire_curves_png
    from fullmodel import LapTimeProblem, load_track, load_vehicle, qss_lap, simulate
    from fullmodel.tire import MagicFormula
    from fullmodel.vehicle import CATALOGUE

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vehicle = load_vehicle("yu2018-f3-electric")
    print(
        f"[1/5] vehicle {vehicle.name}: {len(vehicle.sources)} sourced values, "
        f"{len(CATALOGUE)} design variables in the catalogue",
        flush=True,
    )
    tire = MagicFormula.from_tir(vehicle.tires.front)
    print("[2/5] front tire\n      " + tire.summary().replace("\n", "\n      "))
    print(f"      curves: {tire_curves_png(tire, out / 'tire_curves.png')}", flush=True)
    df = simulate(vehicle, "step_steer")
    df.to_csv(out / "step_steer.csv", index=False)
    last = df.iloc[-1]
    print(
        f"[3/5] 14-DOF step steer: yaw rate {last.yaw_rate:.3f} rad/s, roll "
        f"{last.roll:.4f} rad at {last.vx:.1f} m/s; {simulation_png(df, out / 'step_steer.png')}",
        flush=True,
    )
    circuit = load_track("chicane-circuit")
    q = qss_lap(vehicle, circuit)
    print(
        f"[4/5] QSS lap of {circuit.name} ({circuit.length:.0f} m): {q.lap_time_s:.2f} s on the "
        "centre line",
        flush=True,
    )
    print(
        "[5/5] minimum-lap-time solve, 14-DOF, chicane-short, Hermite-Simpson 20 m ...", flush=True
    )
    problem = LapTimeProblem(
        vehicle,
        "chicane-short",
        spacing=20.0,
        design_variables=["wheel_inertia", "cog_to_front_axle"],
    )
    result = problem.solve()
    print(
        f"      lap {result.lap_time_s:.3f} s, {result.status}, {result.iterations} iterations, "
        f"{result.solve_time_s:.1f} s"
    )
    for name, value in result.gradient.items():
        print(f"      d lap time / d {name} = {value:.4g}")
    result.save(out / "chicane-short")
    for png in solution_pngs(result, problem.track, out / "figures"):
        print(f"      {png}")
    print(f"done: output in {out}/")
    return 0 if result.success else 1


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="chicane", description="Race-car design by minimum-lap-time optimal control."
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)

    tire = sub.add_parser("tire", help="inspect tire property files").add_subparsers(
        dest="tire_command", required=True
    )
    show = tire.add_parser("show", help="summary and a PNG of Fx and Fy curves")
    show.add_argument("file", help="a .tir file")
    show.add_argument("--out", default=".", help="folder for the PNG (default: .)")
    show.set_defaults(func=_tire_show)

    vehicle = sub.add_parser("vehicle", help="inspect vehicle presets").add_subparsers(
        dest="vehicle_command", required=True
    )
    vshow = vehicle.add_parser("show", help="parameters of a preset with their sources")
    vshow.add_argument("preset", nargs="?", default="yu2018-f3-electric")
    vshow.set_defaults(func=_vehicle_show)

    design = sub.add_parser("design", help="the design-variable catalogue").add_subparsers(
        dest="design_command", required=True
    )
    design.add_parser("list", help="list design variables").set_defaults(func=_design_list)

    track = sub.add_parser("track", help="inspect tracks").add_subparsers(
        dest="track_command", required=True
    )
    tshow = track.add_parser("show", help="summary and a PNG of a track")
    tshow.add_argument("track", help="built-in name (chicane-circuit, ...) or CSV file")
    tshow.add_argument("--out", default=".", help="folder for the PNG")
    tshow.set_defaults(func=_track_show)

    solve = sub.add_parser("solve", help="one full minimum-lap-time solve")
    solve.add_argument("--track", default="chicane-circuit")
    solve.add_argument("--vehicle", default="yu2018-f3-electric")
    solve.add_argument("--set", action="append", metavar="NAME=VALUE", help="design value")
    solve.add_argument("--spacing", type=float, default=20.0, help="mesh spacing [m]")
    solve.add_argument(
        "--scheme", default="hermite-simpson", choices=["hermite-simpson", "trapezoidal"]
    )
    solve.add_argument("--free", help="design variables to refine, comma separated")
    solve.add_argument("--json", help="write the result summary here")
    solve.add_argument("--plot", help="folder for the paper's figures")
    solve.add_argument("--time-limit", type=float, default=1800.0, help="solver wall time [s]")
    solve.add_argument("--verbose", action="store_true", help="show IPOPT's iterations")
    solve.set_defaults(func=_solve)

    sim = sub.add_parser("simulate", help="open-loop manoeuvre of the 14-DOF model")
    sim.add_argument(
        "maneuver",
        choices=["step_steer", "swept_sine", "acceleration", "braking", "constant_radius", "bump"],
    )
    sim.add_argument("--vehicle", default="yu2018-f3-electric", help="preset name or TOML file")
    sim.add_argument("--set", action="append", metavar="NAME=VALUE", help="design value")
    sim.add_argument("--dt", type=float, default=0.01, help="output step [s]")
    sim.add_argument("--out", default=".", help="folder for the CSV and PNG")
    sim.set_defaults(func=_simulate)

    demo = sub.add_parser("demo", help="run the main job on built-in defaults")
    demo.add_argument("--out", default="demo-output", help="output folder")
    demo.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except ChicaneError as exc:
        if args.debug:
            raise
        print(f"chicane: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head`: not an error
        return 0
    except OSError as exc:
        if args.debug:
            raise
        print(f"chicane: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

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


def _demo(args) -> int:
    """The most complete job the package has: the preset car, its tire and its design box."""
    from campaigns.figures import tire_curves_png
    from fullmodel.tire import MagicFormula
    from fullmodel.vehicle import CATALOGUE, apply_design, design_values, load_vehicle

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vehicle = load_vehicle("yu2018-f3-electric")
    print(f"[1/3] vehicle preset {vehicle.name}: {len(vehicle.sources)} values with sources")
    tire = MagicFormula.from_tir(vehicle.tires.front)
    print("[2/3] front tire")
    print("      " + tire.summary().replace("\n", "\n      "))
    png = tire_curves_png(tire, out / "tire_curves.png")
    print(f"      curves written to {png}")
    values = design_values(vehicle)
    print(f"[3/3] design catalogue: {len(CATALOGUE)} variables; a design at the box corners:")
    low = {
        n: v.low
        for n, v in CATALOGUE.items()
        if not v.categorical and n not in ("base_speed_rpm", "cpsr", "gear_ratio")
    }
    varied = apply_design(vehicle, low)
    for name in ("cog_to_front_axle", "power_rear_kw", "unsprung_mass_front"):
        print(f"      {name:24s} {values[name]:>10g} -> {design_values(varied, [name])[name]:g}")
    print(
        f"      body mass {vehicle.mass.body_mass:g} kg -> {varied.mass.body_mass:g} kg "
        "(Table III rule)"
    )
    print(f"done: output in {out}/")
    return 0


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

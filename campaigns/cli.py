"""The ``chicane`` command line.

Subcommands: ``tire show``, ``vehicle show``, ``design list``, ``track show``, ``solve``,
``simulate``, ``campaign run|create|worker|status|verify|export|report|presets``, ``whatif``
and ``demo``.
Bad input gives one line on stderr naming the file, key or value, and exit status 2;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import warnings
from pathlib import Path

from campaigns.paths import OUTPUT_ROOT
from fullmodel.errors import ChicaneError
from surrogates.box import SurrogateError  # surrogates imports nothing of ours (DESIGN.md)

__all__ = ["main"]


def _tire_show(args) -> int:
    from campaigns.figures import tire_curves_png
    from fullmodel.tire import MagicFormula

    with warnings.catch_warnings():  # the summary says it (a `warning` line)
        warnings.simplefilter("ignore", UserWarning)
        tire = MagicFormula.from_tir(args.file)
    print(tire.summary())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    png = tire_curves_png(tire, out / f"{Path(args.file).stem}_curves.png")
    print(f"curves         {png}")
    return 0


def _vehicle_show(args) -> int:
    import textwrap

    from fullmodel.vehicle import load_vehicle
    from fullmodel.vehicle.presets import preset_values

    vehicle = load_vehicle(args.preset)
    values = preset_values(args.preset) if Path(str(args.preset)).suffix != ".xml" else {}
    print(f"vehicle {vehicle.name}")
    counts: dict[str, int] = {}
    width = max(len(k) for k in vehicle.sources)
    for key, info in sorted(vehicle.sources.items()):
        counts[info["source"]] = counts.get(info["source"], 0) + 1
        value = values.get(key, "")
        shown = (", ".join(f"{v:g}" for v in value) if isinstance(value, list)
                 else f"{value:g}" if isinstance(value, float | int) else str(value))
        print(f"  {key:{width}s}  {shown} {info.get('unit', '')}".rstrip()
              + f"  [{info['source']}]")
        note = info.get("ref") or info.get("why") or ""
        for line in textwrap.wrap(note, 94):  # the whole reason, wrapped, never cut
            print(f"      {line}")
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
    """``--set name=value`` items, each checked against the catalogue (name, number, range)."""
    from fullmodel.errors import VehicleError
    from fullmodel.vehicle import check_design_value

    design = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise VehicleError(f"--set {item!r}: expected name=value, e.g. --set gear_ratio=8.5")
        design[name.strip()] = check_design_value(name.strip(), value.strip(), where="--set")
    return design


def _simulate(args) -> int:
    from campaigns.figures import simulation_png
    from fullmodel import apply_design, load_vehicle, simulate
    from fullmodel.model import VehicleModel

    vehicle = apply_design(load_vehicle(args.vehicle), _parse_sets(args.set))
    print(f"simulating {args.maneuver} with {vehicle.name} ...", flush=True)
    model = VehicleModel(vehicle, options=_model_options(args))
    df = simulate(model, args.maneuver, dt=args.dt)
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


def _model_options(args):
    from fullmodel.model import ModelOptions

    return ModelOptions(
        reaction_torque=args.reaction_torque, brakes=args.brakes, pedal=args.pedal
    )


def _arc_length_weights(text):
    """``steer=50,pedal=0.016`` -> {"steer": 50.0, "pedal": 0.016} (None when not given)."""
    if not text:
        return None
    out = {}
    for part in text.split(","):
        name, sep, value = part.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise SystemExit(
                f"--arc-length-weights: {part!r} is not NAME=NUMBER (e.g. steer=50,pedal=0.016)"
            ) from None
        if not sep:
            raise SystemExit(f"--arc-length-weights: {part!r} is not NAME=NUMBER")
    return out


def _add_model_arguments(parser) -> None:
    """--reaction-torque and --brakes: the physical model (default) or the paper's."""
    parser.add_argument(
        "--reaction-torque", default="physical", choices=["physical", "paper-eq35"],
        help="where the tire forces act: physical (default) or the paper's printed eq. 35",
    )
    parser.add_argument(
        "--brakes", default="physical", choices=["physical", "ideal"],
        help="friction brakes with a balance and regeneration (default) or ideal wheel brakes",
    )
    parser.add_argument(
        "--pedal", default="single", choices=["single", "separate"],
        help="engine cars: one signed pedal (default) or separate throttle and brake",
    )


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


@contextlib.contextmanager
def _interrupts_kept():
    """Ctrl-C inside IPOPT: CasADi turns the KeyboardInterrupt into a solver status
    (``NonIpopt_Exception_Thrown``) and returns an unfinished iterate as if it were a result;
    this raises the interrupt again when the solver is back, so that nothing is reported."""
    seen = []

    def handler(signum, frame):
        seen.append(signum)
        signal.default_int_handler(signum, frame)

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if seen:
        raise KeyboardInterrupt


def _solve(args) -> int:
    import json

    from campaigns.figures import solution_pngs
    from fullmodel import LapTimeProblem, apply_design, load_vehicle

    xml = Path(args.vehicle).suffix.lower() == ".xml"
    vehicle = load_vehicle(args.vehicle, suspension=args.suspension) if xml else load_vehicle(
        args.vehicle
    )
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
        model_options=_model_options(args),
        threads=args.threads,
        half_width=args.half_width,
        arc_length_weights=_arc_length_weights(args.arc_length_weights),
        control_rate_weight=args.control_rate_weight,
        energy_per_lap_mj=args.energy_per_lap_mj,
        size_check=not args.no_size_check,
    )
    print(f"built in {problem.build_time_s:.1f} s; solving ...", flush=True)
    with _interrupts_kept():
        result = problem.refine(numeric, free=free) if free else problem.solve(numeric)
    print(
        f"lap time {result.lap_time_s:.3f} s   status {result.status}   "
        f"iterations {result.iterations}   solve {result.solve_time_s:.1f} s"
    )
    for name, value in result.gradient.items():
        print(f"  d lap time / d {name} = {value:.6g}")
    e = result.energy
    if e:
        print(
            f"energy per lap {e['energy_per_lap_mj']:.4f} MJ   drawn {e['drawn_mj']:.4f} MJ   "
            f"regenerated {e['regenerated_mj']:.4f} MJ ({100 * e['regenerated_share']:.1f}%)   "
            f"losses {e['losses_mj']:.4f} MJ"
        )
    if "budget_mj" in e:
        print(
            f"  bound {e['budget_mj']:.4f} MJ: d lap time / d energy = "
            f"{e['dlap_denergy_s_per_mj']:.6g} s/MJ"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(result.to_dict(), indent=2))
        print(f"wrote {args.json}")
    if args.plot:
        for png in solution_pngs(result, problem.track, Path(args.plot)):
            print(f"wrote {png}")
    return 0 if result.success else 1


def _demo(args) -> int:
    """The main job on built-in defaults: a small real design campaign (the paper's powertrain
    case, eq. 67, on the short built-in track, a 5 m mesh within 0.1% of the converged lap,
    two worker processes, full 14-DOF solves), its final refinement, surrogates and report
    (checked in headless Chromium when one is installed)."""
    import time

    from campaigns.campaign import run_campaign
    from campaigns.spec import preset_specs

    t0 = time.time()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print("chicane demo: a 14-DOF design campaign (powertrain n_b, beta, i_g; on-board motors) "
          f"on chicane-short (5 m mesh), {args.workers} worker{'s' * (args.workers != 1)}, "
          "16 solves + 1 refinement", flush=True)
    folder = run_campaign(preset_specs()["demo"], root=out / "demo", workers=args.workers,
                          report=True, progress=True)
    page = folder.root / "report" / "index.html"
    from campaigns.browser import check_report, find_chromium

    if find_chromium() is not None:
        seen = check_report(page)
        print(f"report checked in Chromium: {seen['images']} images, "
              f"{len(seen['broken'])} broken, {len(seen['outside'])} links outside the "
              f"folder; screenshot {seen['screenshot']}")
    print(f"done in {(time.time() - t0) / 60:.1f} min: report {page}")
    print(f"try: chicane whatif {folder.root} --set gear_ratio=9.0")
    return 0


def _resolve_spec(ref: str) -> Path:
    """A spec file path, or the name of a packaged preset."""
    from campaigns.errors import CampaignError
    from campaigns.spec import preset_specs

    path = Path(ref)
    if path.is_file():
        return path
    presets = preset_specs()
    if ref in presets:
        return presets[ref]
    raise CampaignError(f"campaign spec {ref!r} is neither a file nor a preset; presets are "
                        + ", ".join(presets))


def _campaign_run(args) -> int:
    from campaigns.campaign import default_dir, run_campaign
    from campaigns.spec import load_spec

    spec_path = _resolve_spec(args.spec)
    root = args.dir or default_dir(load_spec(spec_path))
    folder = run_campaign(spec_path, root=root, workers=args.workers, storage_url=args.storage,
                          budget=args.budget, hours=args.hours, refine=not args.no_refine,
                          report=args.report)
    print(f"campaign folder: {folder.root}")
    return 0


def _campaign_create(args) -> int:
    from campaigns.campaign import default_dir, load_study
    from campaigns.folder import CampaignFolder
    from campaigns.spec import load_spec

    spec_path = _resolve_spec(args.spec)
    spec = load_spec(spec_path)
    root = Path(args.dir) if args.dir else default_dir(spec)
    folder = CampaignFolder.create_or_open(spec, root, args.storage)
    study = load_study(folder, args.storage)
    if args.budget is not None or args.hours is not None:
        if args.budget is not None and args.budget < 1:
            from campaigns.errors import CampaignError

            raise CampaignError(f"--budget {args.budget}: expected a positive number of solves")
        folder.set_budget(study, solves=args.budget, hours=args.hours)
    from campaigns.storage import redact

    print(f"campaign {spec.name} ready in {redact(folder.storage_url) or folder.root}")
    print(f"campaign folder: {folder.root}")
    return 0


def _campaign_worker(args) -> int:
    from campaigns.errors import CampaignError
    from campaigns.folder import CampaignFolder
    from campaigns.worker import run_worker

    if args.study:
        if not args.storage:
            raise CampaignError("--study needs --storage URL: the campaign is read from there")
        root = Path(args.dir or Path.cwd() / args.study)
        folder = CampaignFolder.join(args.storage, args.study, root)
        return run_worker(folder.root, args.storage)
    if not args.dir:
        raise CampaignError("campaign worker: give a campaign folder DIR, or --storage URL "
                            "--study NAME to join a campaign from its database")
    return run_worker(Path(args.dir), args.storage)


def _campaign_verify(args) -> int:
    from campaigns.campaign import load_study
    from campaigns.folder import CampaignFolder
    from campaigns.integrity import verify_campaign

    folder = CampaignFolder.open(args.dir)
    study = load_study(folder, args.storage)
    found = verify_campaign(folder, study, requeue=not args.no_requeue)
    from campaigns.folder import corrupt_trials

    known = corrupt_trials(study.user_attrs)
    for f in found:
        print(f"trial {f['trial']}: CORRUPT: {f['reason']}"
              + ("" if args.no_requeue else "; queued to be solved again"))
    print(f"{len(found)} newly corrupt, {len(known)} corrupt in all")
    return 1 if found else 0


def _campaign_repair(args) -> int:
    from campaigns.repair import repair_journal

    print("\n".join(repair_journal(args.dir).lines()))
    return 0


def _campaign_status(args) -> int:
    from campaigns.campaign import campaign_status

    print(campaign_status(args.dir, args.storage))
    return 0


def _campaign_export(args) -> int:
    from campaigns.campaign import export_campaign

    print(export_campaign(args.dir, args.out, args.format, args.storage))
    return 0


def _campaign_report(args) -> int:
    from campaigns.campaign import train_surrogates
    from campaigns.folder import CampaignFolder, load_study
    from campaigns.report import write_report

    folder = CampaignFolder.open(args.dir)
    study = load_study(folder, args.storage)
    train_surrogates(folder, study)  # a no-op when they are up to date (the data's digest)
    print(f"report: {write_report(args.dir, baseline=args.baseline, storage_url=args.storage)}")
    return 0


def _campaign_presets(args) -> int:
    from campaigns.spec import load_spec, preset_specs

    for name, path in preset_specs().items():
        spec = load_spec(path)
        print(f"{name:28s} {spec.description}")
    return 0


def _whatif(args) -> int:
    import json

    from campaigns.whatif import whatif

    values = {}
    for item in args.set or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            from campaigns.errors import CampaignError

            raise CampaignError(f"--set {item!r}: expected name=value, e.g. --set gear_ratio=8.5")
        values[name.strip()] = value.strip()
    out = whatif(args.dir, **values)
    if args.solve:
        from campaigns.evaluator import LapTimeEvaluator
        from campaigns.folder import CampaignFolder

        folder = CampaignFolder.open(args.dir)
        ev = LapTimeEvaluator(folder.spec, folder)
        params = dict(out["design"])
        lap, _ = ev.solve(params)
        out["solved_lap_time_s"] = lap
        out["surrogate_error_s"] = out["lap_time_s"] - lap
    if "warning" in out:
        print(f"chicane: warning: {out['warning']}", file=sys.stderr)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    d = out["design"]
    print("design: " + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                 for k, v in d.items()))
    print(f"predicted lap time {out['lap_time_s']:.3f} s +- {out['lap_time_std_s']:.3f} s "
          f"(1 sigma), P(feasible) {out['p_feasible']:.2f}, "
          f"{out['delta_to_best_s']:+.3f} s vs the best lap solved ({out['best_lap_time_s']:.3f} s"
          f", trial {out.get('best_trial')})")
    if "best_energy_per_lap_mj" in out:
        print(f"the best lap solved used {out['best_energy_per_lap_mj']:.3f} MJ per lap"
              + (f" ({100 * out['best_regenerated_share']:.1f}% regenerated)"
                 if "best_regenerated_share" in out else ""))
    if "energy_trade" in out:
        print(f"lap time against energy per lap at this design (dT/dE "
              f"{out['dlap_denergy_s_per_mj']:.4g} s/MJ at its budget): " + ", ".join(
                  f"{r['energy_per_lap_mj']:.2f} MJ {r['lap_time_s']:.3f} s"
                  for r in out["energy_trade"]))
    if "solved_lap_time_s" in out:
        print(f"full solve: {out['solved_lap_time_s']:.3f} s; surrogate error "
              f"{out['surrogate_error_s']:+.3f} s")
    return 0


class _Parser(argparse.ArgumentParser):
    """Every (sub)command shows its defaults in ``--help`` and accepts ``--debug`` after the
    subcommand as well as before it (``chicane solve ... --debug``)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*args, **kwargs)
        # SUPPRESS: a subcommand's parser leaves the top-level value alone unless given
        self.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                          help="show the traceback of an error instead of one line")




def _add_inspect_commands(sub) -> None:
    """tire, vehicle, design and track: look at the inputs."""
    tire = sub.add_parser("tire", help="inspect tire property files").add_subparsers(
        dest="tire_command", required=True
    )
    show = tire.add_parser("show", help="summary and a PNG of Fx and Fy curves")
    show.add_argument("file", help="a .tir file")
    show.add_argument("--out", default=str(OUTPUT_ROOT / "tire"), help="folder for the PNG")
    show.set_defaults(func=_tire_show)

    vehicle = sub.add_parser("vehicle", help="inspect vehicle presets").add_subparsers(
        dest="vehicle_command", required=True
    )
    vshow = vehicle.add_parser("show", help="parameters of a preset with their sources")
    vshow.add_argument("preset", nargs="?", default="yu2018-f3-electric",
                       help="preset name, vehicle TOML file or fastest-lap vehicle .xml")
    vshow.set_defaults(func=_vehicle_show)

    design = sub.add_parser("design", help="the design-variable catalogue").add_subparsers(
        dest="design_command", required=True
    )
    design.add_parser("list", help="list design variables").set_defaults(func=_design_list)

    track = sub.add_parser("track", help="inspect tracks").add_subparsers(
        dest="track_command", required=True
    )
    tshow = track.add_parser("show", help="summary and a PNG of a track")
    tshow.add_argument("track", help="built-in name (nuerburgring, chicane-short, ...) or CSV file")
    tshow.add_argument("--out", default=str(OUTPUT_ROOT / "track"), help="folder for the PNG")
    tshow.set_defaults(func=_track_show)


def _add_solve_command(sub) -> None:
    """solve: one full minimum-lap-time solve."""
    solve = sub.add_parser("solve", help="one full minimum-lap-time solve")
    solve.add_argument("--track", default="nuerburgring",
                       help="built-in track, CSV file or fastest-lap circuit .xml "
                       "(default: nuerburgring, the paper's)")
    solve.add_argument("--vehicle", default="yu2018-f3-electric",
                       help="preset name, vehicle TOML file or fastest-lap vehicle .xml")
    solve.add_argument("--set", action="append", metavar="NAME=VALUE", help="design value")
    solve.add_argument("--spacing", type=float, default=20.0, help="mesh spacing [m]")
    solve.add_argument(
        "--scheme", default="hermite-simpson", choices=["hermite-simpson", "trapezoidal"],
        help="collocation scheme of the direct transcription"
    )
    solve.add_argument("--free", help="design variables to refine, comma separated")
    solve.add_argument("--json", help="write the result summary to this JSON file")
    solve.add_argument("--plot", help="folder for the paper's figures (racing line, speed, "
                       "loads, tire forces)")
    solve.add_argument("--time-limit", type=float, default=1800.0, help="solver wall time [s]")
    solve.add_argument("--no-size-check", action="store_true",
                       help="build a mesh whose estimated memory is above what the machine has")
    solve.add_argument(
        "--threads", type=int, default=min(2, os.cpu_count() or 1),
        help="threads for the node kernels of this one solve (campaign workers use one each)",
    )
    solve.add_argument("--verbose", action="store_true", help="show IPOPT's iterations")
    solve.add_argument(
        "--suspension", default="rigid", choices=["rigid", "f1"],
        help="fastest-lap .xml vehicles: the 14-DOF suspension added to the 3-DOF file "
        "(rigid: behaves as its quasi-static load transfer; f1: realistic)",
    )
    solve.add_argument("--half-width", type=float, help="car half width for the track limits [m]")
    solve.add_argument(
        "--energy-per-lap-mj", type=float, metavar="E",
        help="bound the energy per lap [MJ] (battery net of regeneration; an engine car's "
        "shaft work) and report dT/dE",
    )
    solve.add_argument(
        "--control-rate-weight", type=float, default=5e-3,
        help="weight of chicane's control-rate smoothing (default 5e-3; 0 turns it off)",
    )
    solve.add_argument(
        "--arc-length-weights", metavar="NAME=W,...",
        help="fastest-lap's control regularisation, e.g. steer=50,pedal=0.016 (its F1 lap)",
    )
    _add_model_arguments(solve)
    solve.set_defaults(func=_solve)


def _add_simulate_command(sub) -> None:
    """simulate: an open-loop manoeuvre."""
    sim = sub.add_parser("simulate", help="open-loop manoeuvre of the 14-DOF model")
    sim.add_argument(
        "maneuver",
        choices=["step_steer", "swept_sine", "acceleration", "braking", "constant_radius", "bump"],
        help="open-loop manoeuvre",
    )
    sim.add_argument("--vehicle", default="yu2018-f3-electric",
                     help="preset name, vehicle TOML file or fastest-lap vehicle .xml")
    sim.add_argument("--set", action="append", metavar="NAME=VALUE", help="design value")
    sim.add_argument("--dt", type=float, default=0.01, help="output step [s]")
    sim.add_argument("--out", default=str(OUTPUT_ROOT / "simulate"),
                     help="folder for the CSV and PNG")
    _add_model_arguments(sim)
    sim.set_defaults(func=_simulate)


def _add_campaign_commands(sub) -> None:
    """campaign run/create/worker (running one) and the commands that read one."""
    camp = sub.add_parser("campaign", help="design campaigns").add_subparsers(
        dest="campaign_command", required=True)
    crun = camp.add_parser("run", help="create or resume a campaign and run it")
    crun.add_argument("spec", help="campaign TOML file or preset name (see campaign presets)")
    crun.add_argument("--dir", help="campaign folder (default: beside your spec, by its name; "
                      f"for a packaged preset ./{OUTPUT_ROOT}/NAME)")
    crun.add_argument("--workers", type=int, help="worker processes on this machine")
    crun.add_argument("--storage", help="Optuna storage URL (default: journal in the folder)")
    crun.add_argument("--budget", type=int, help="total number of solves")
    crun.add_argument("--hours", type=float, help="wall-clock budget [h]")
    crun.add_argument("--no-refine", action="store_true", help="skip the final refinement")
    crun.add_argument("--report", action="store_true", help="write the report at the end")
    crun.set_defaults(func=_campaign_run)
    ccre = camp.add_parser("create", help="create a campaign (and its database schema) once")
    ccre.add_argument("spec", help="campaign TOML file or preset name")
    ccre.add_argument("--dir", help="campaign folder (default: beside your spec, by its name; "
                      f"for a packaged preset ./{OUTPUT_ROOT}/NAME)")
    ccre.add_argument("--storage", help="storage URL, e.g. postgresql://user@host/db")
    ccre.add_argument("--budget", type=int, help="total number of solves")
    ccre.add_argument("--hours", type=float, help="wall-clock budget [h] from now")
    ccre.set_defaults(func=_campaign_create)
    cwork = camp.add_parser("worker", help="one worker on a campaign (this machine or another)")
    cwork.add_argument("dir", nargs="?", help="campaign folder (with --study: a local folder "
                       "for logs and the artifact cache, default ./STUDY)")
    cwork.add_argument("--storage", help="storage URL of the campaign")
    cwork.add_argument("--study", help="join campaign STUDY from --storage (another machine)")
    cwork.set_defaults(func=_campaign_worker)
    _add_campaign_readers(camp)


def _add_campaign_readers(camp) -> None:
    """campaign verify/repair/status/export/report/presets."""
    cver = camp.add_parser(
        "verify", help="check every stored solve against its checksum",
        description="Check every stored solve against its checksum. Exit status 0 when all "
                    "are intact, 1 when a corrupt result is found (it is queued to be solved "
                    "again unless --no-requeue), 2 on bad input.")
    cver.add_argument("dir", help="campaign folder")
    cver.add_argument("--storage", help="storage URL of the campaign (default: the folder's)")
    cver.add_argument("--no-requeue", action="store_true",
                      help="report only; do not queue corrupt results to be solved again")
    cver.set_defaults(func=_campaign_verify)
    crepair = camp.add_parser(
        "repair", help="make a journal with glued (torn) lines readable again",
        description="Split the journal's glued lines into their records, keep every intact "
                    "record, drop the torn pieces (a torn trial creation becomes a FAIL trial "
                    "so that later trials keep their numbers), and say what was dropped. A "
                    "byte-for-byte backup is written beside the journal first; a journal that "
                    "parses is left untouched. Stop the campaign's workers first.")
    crepair.add_argument("dir", help="campaign folder (its study.journal is repaired)")
    crepair.set_defaults(func=_campaign_repair)
    cstat = camp.add_parser("status", help="table of a campaign's trials")
    cstat.add_argument("dir", help="campaign folder")
    cstat.add_argument("--storage", help="storage URL of the campaign (default: the folder's)")
    cstat.set_defaults(func=_campaign_status)
    cexp = camp.add_parser("export", help="every trial as CSV or Parquet")
    cexp.add_argument("dir", help="campaign folder")
    cexp.add_argument("--out", help="output file (default: DIR/trials.csv)")
    cexp.add_argument("--format", choices=["csv", "parquet"],
                      help="file format (default: from --out's suffix, else csv)")
    cexp.add_argument("--storage", help="storage URL of the campaign (default: the folder's)")
    cexp.set_defaults(func=_campaign_export)
    crep = camp.add_parser("report", help="HTML report with figures")
    crep.add_argument("dir", help="campaign folder (the report goes to DIR/report/)")
    crep.add_argument("--baseline", help="another campaign folder to compare convergence with")
    crep.add_argument("--storage", help="storage URL of the campaign (default: the folder's)")
    crep.set_defaults(func=_campaign_report)
    camp.add_parser("presets", help="list the packaged campaign presets").set_defaults(
        func=_campaign_presets)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="chicane", description="Race-car design by minimum-lap-time optimal control.",
        epilog=f"Outputs go to ./{OUTPUT_ROOT}/ unless --out or --dir says otherwise.",
    )
    parser.set_defaults(debug=False)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_inspect_commands(sub)
    _add_solve_command(sub)
    _add_simulate_command(sub)
    _add_campaign_commands(sub)
    wif = sub.add_parser("whatif", help="surrogate prediction for a design of a campaign")
    wif.add_argument("dir", help="campaign folder")
    wif.add_argument("--set", action="append", metavar="NAME=VALUE", help="design value")
    wif.add_argument("--json", action="store_true", help="print JSON")
    wif.add_argument("--solve", action="store_true", help="also run the full solve")
    wif.set_defaults(func=_whatif)

    demo = sub.add_parser("demo", help="run the main job on built-in defaults")
    demo.add_argument("--out", default=str(OUTPUT_ROOT), help="output folder (the campaign "
                      "goes to OUT/demo)")
    demo.add_argument("--workers", type=int, default=2, help="worker processes")
    demo.set_defaults(func=_demo)
    return parser


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"chicane: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if not args.debug:  # a warning is one line too (its source line is no use to a user)
        warnings.formatwarning = _one_line_warning
    try:
        return args.func(args)
    except (ChicaneError, SurrogateError) as exc:
        if args.debug:
            raise
        print(f"chicane: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head`: not an error
        return 0
    except KeyboardInterrupt:  # Ctrl-C: one line, the shell's exit status for SIGINT
        if args.debug:
            raise
        print("chicane: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        if args.debug:
            raise
        print(f"chicane: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

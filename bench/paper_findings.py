"""The paper's findings, reproduced (or not) on the paper's circuit, under two models.

Yu, Cheli, Castelli-Dezza (IEEE TVT 2018): Table II (in-wheel motors close to or better than
on-board at equal inertia), Table III (lap time falls as mass moves from sprung to unsprung at
fixed total mass and inertia), Table IV (lap time rises with the unsprung rotational inertia),
and the successive gains of sections VI-A to VI-D (adding l_f, two motor pairs, anti-roll bars,
springs and dampers to the design vector); plus a row of our own: the friction brake balance.

Full 14-DOF minimum-lap-time solves on ``nuerburgring`` (the GP circuit, 5.1 km; the paper
names the Nuerburgring but not its layout, and its 88 s lap is not reproduced), Hermite-Simpson
20 m mesh. The design-vector studies use the paper's direct approach (design variables free in
the NLP, ``LapTimeProblem.refine``), each started from the previous optimum. Every study runs
twice: with the physical model (forces where they act, friction brakes with a balance and
regeneration: the default) and with the paper's printed eq. (35) and ideal brakes, so that the
table says whether each finding holds and which modelling choice decides it.

Run: ``.venv/bin/python bench/paper_findings.py [--model physical|paper|both]`` (about an
hour per model on one core; the two models can run in two processes at once). Writes
``bench/results/paper_findings_<model>.json`` and prints the table of what is there.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fullmodel import LapTimeProblem, apply_design, load_vehicle  # noqa: E402
from fullmodel.model import ModelOptions  # noqa: E402
from fullmodel.vehicle import CATALOGUE  # noqa: E402

TRACK, SPACING = "nuerburgring", 20.0
RESULTS = Path(__file__).resolve().parent / "results"
MODELS = {
    "physical": ModelOptions(),
    "paper": ModelOptions(reaction_torque="paper-eq35", brakes="ideal"),
}
UNIFORM = ["base_speed_rpm", "cpsr", "gear_ratio", "cog_to_front_axle", "unsprung_mass_front",
           "unsprung_mass_rear", "wheel_inertia", "brake_balance"]
EQ67 = ["base_speed_rpm", "cpsr", "gear_ratio"]
EQ68 = ["cpsr_front", "base_speed_rpm_front", "gear_ratio_front", "cpsr_rear",
        "base_speed_rpm_rear", "gear_ratio_rear", "power_rear_kw", "cog_to_front_axle"]
EQ69 = EQ68 + ["antiroll_scale_front", "antiroll_scale_rear"]
EQ70 = EQ68 + ["spring_stiffness_front", "spring_stiffness_rear", "damping_scale_front",
               "damping_scale_rear", "antiroll_scale_front", "antiroll_scale_rear"]
TABLE2 = {"on-board": {"base_speed_rpm": 6195.0, "cpsr": 3.92, "gear_ratio": 7.86},
          "in-wheel": {"base_speed_rpm": 6208.0, "cpsr": 4.02, "gear_ratio": 8.60}}


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def bounds(names):
    return {n: (CATALOGUE[n].low, CATALOGUE[n].high) for n in names}


def study(label: str, options: ModelOptions, record) -> None:
    """Every study of the paper under one model; ``record(key, value)`` stores a result."""
    base = load_vehicle()
    problems = {m: LapTimeProblem(apply_design(base, {"mounting": m}), TRACK,
                                  design_variables=UNIFORM, spacing=SPACING,
                                  model_options=options)
                for m in ("on-board", "in-wheel")}
    warm = {}
    for m, design in TABLE2.items():  # Table II at the paper's designs, then eq. 67 optima
        r = problems[m].solve(design)
        warm[m] = r
        log(f"{label}: Table II {m} at the paper's design: {r.lap_time_s:.3f} s ({r.status})")
        record(f"table2_{m}", r.lap_time_s)
        rr = problems[m].refine(design, free=EQ67, bounds=bounds(EQ67), warm_start=r)
        log(f"{label}: Table II {m} eq. 67 optimum: {rr.lap_time_s:.3f} s ({rr.status})")
        record(f"table2_{m}_optimum", {"lap": rr.lap_time_s, "design": rr.design,
                                       "status": rr.status})
        if m == "on-board":
            warm["eq67"] = rr
    rows, prev = [], warm["in-wheel"]  # Table III: in-wheel, mass to the unsprung, J = 0.5
    for mf, mr in ((11, 13), (15, 17), (19, 21), (23, 25)):
        d = {**TABLE2["in-wheel"], "unsprung_mass_front": mf, "unsprung_mass_rear": mr,
             "wheel_inertia": 0.5}
        r = problems["in-wheel"].solve(d, warm_start=prev)
        prev = r
        rows.append({"unsprung": [mf, mf, mr, mr], "lap": r.lap_time_s, "status": r.status})
        log(f"{label}: Table III {mf}/{mr} kg: {r.lap_time_s:.3f} s ({r.status})")
    record("table3", rows)
    rows, prev = [], warm["in-wheel"]  # Table IV: the unsprung rotational inertia
    for J in (0.5, 0.75, 1.0, 1.25):
        r = problems["in-wheel"].solve({**TABLE2["in-wheel"], "wheel_inertia": J},
                                       warm_start=prev)
        prev = r
        rows.append({"inertia": J, "lap": r.lap_time_s, "status": r.status})
        log(f"{label}: Table IV J = {J}: {r.lap_time_s:.3f} s ({r.status})")
    record("table4", rows)
    # the brake balance (not in the paper): free, from the on-board eq. 67 optimum
    if options.brakes == "physical":
        rb = problems["on-board"].refine(warm["eq67"].design, free=["brake_balance"],
                                         bounds=bounds(["brake_balance"]),
                                         warm_start=warm["eq67"])
        log(f"{label}: brake balance free: {rb.lap_time_s:.3f} s at "
            f"b_f = {rb.design['brake_balance']:.3f} ({rb.status})")
        record("brake_balance", {"lap": rb.lap_time_s, "design": rb.design, "status": rb.status,
                                 "default_lap": warm["eq67"].lap_time_s})
    # sections VI-A to VI-D (on-board): successive design vectors, each from the last optimum
    free_a = EQ67 + ["cog_to_front_axle"]
    ra = problems["on-board"].refine(warm["eq67"].design, free=free_a, bounds=bounds(free_a),
                                     warm_start=warm["eq67"])
    log(f"{label}: VI-A (+ l_f): {ra.lap_time_s:.3f} s, "
        f"l_f = {ra.design['cog_to_front_axle']:.3f} m ({ra.status})")
    record("VI-A", {"lap": ra.lap_time_s, "design": ra.design, "status": ra.status})
    axle = LapTimeProblem(apply_design(base, {"mounting": "on-board"}), TRACK,
                          design_variables=EQ70, spacing=SPACING, model_options=options)
    start = {f"{k}_{a}": ra.design[k] for k in ("cpsr", "base_speed_rpm", "gear_ratio")
             for a in ("front", "rear")}
    start["cog_to_front_axle"] = ra.design["cog_to_front_axle"]
    start["power_rear_kw"] = 82.5
    prev = axle.solve(start, warm_start=ra)
    log(f"{label}: VI-B start (VI-A design on the per-axle problem): {prev.lap_time_s:.3f} s")
    record("VI-B-start", prev.lap_time_s)
    design = dict(prev.design)
    for key, free in (("VI-B", EQ68), ("VI-C", EQ69), ("VI-D", EQ70)):
        r = axle.refine(design, free=free, bounds=bounds(free), warm_start=prev)
        log(f"{label}: {key} ({len(free)} variables): {r.lap_time_s:.3f} s ({r.status})")
        record(key, {"lap": r.lap_time_s, "design": r.design, "status": r.status})
        if r.success:
            prev, design = r, dict(r.design)


def _lap(entry):
    return entry["lap"] if isinstance(entry, dict) else entry


def _design_detail(key: str, d: dict) -> str:
    """The optimum's design variables that the paper reports for study ``key``."""
    if key == "VI-A":
        return f"l_f = {d['cog_to_front_axle']:.3f} m (paper 1.344)"
    if key == "VI-B":
        return f"P_r = {d['power_rear_kw']:.1f} kW (paper 120)"
    if key == "VI-C":
        return (f"k_atr f/r = {d['antiroll_scale_front']:.2f} / {d['antiroll_scale_rear']:.2f} "
                "(paper 0 / 10)")
    return (f"springs f/r = {d['spring_stiffness_front']:.3g} / "
            f"{d['spring_stiffness_rear']:.3g} N/m (paper 2.54e5 / 1e6)")


def findings(res: dict) -> dict:
    """Each finding of the paper as (holds, what was measured) for one model's results."""
    out = {}
    if "table2_on-board_optimum" in res and "table2_in-wheel_optimum" in res:
        a, b = _lap(res["table2_on-board_optimum"]), _lap(res["table2_in-wheel_optimum"])
        out["Table II: in-wheel as fast as on-board (paper: 0.19 s faster)"] = (
            b <= a + 0.05, f"on-board {a:.3f} s, in-wheel {b:.3f} s ({b - a:+.3f} s)")
    if "table3" in res:
        laps = [r["lap"] for r in res["table3"]]
        out["Table III: lap falls as mass moves to the unsprung masses"] = (
            all(y < x for x, y in zip(laps, laps[1:], strict=False)),
            " / ".join(f"{x:.3f}" for x in laps) + " s")
    if "table4" in res:
        laps = [r["lap"] for r in res["table4"]]
        out["Table IV: lap rises with the unsprung rotational inertia"] = (
            all(y > x for x, y in zip(laps, laps[1:], strict=False)),
            " / ".join(f"{x:.3f}" for x in laps) + " s")
    chain = [("VI-A", "table2_on-board_optimum", "VI-A: + mass centre l_f gains (paper 1.54 s)"),
             ("VI-B", "VI-B-start", "VI-B: two motor pairs gain (paper 0.42 s)"),
             ("VI-C", "VI-B", "VI-C: + anti-roll bars gain (paper 0.75 s)"),
             ("VI-D", "VI-C", "VI-D: + springs and dampers gain (paper 0.49 s)")]
    for key, before, text in chain:
        if key in res and before in res:
            gain = _lap(res[before]) - _lap(res[key])
            detail = _design_detail(key, res[key]["design"])
            out[text] = (gain > 0.01, f"gain {gain:.3f} s, {detail}")
    if "brake_balance" in res:
        r = res["brake_balance"]
        out["brake balance (ours): best b_f and its gain over 0.58"] = (
            None, f"b_f = {r['design']['brake_balance']:.3f}, "
                  f"gain {r['default_lap'] - r['lap']:.3f} s")
    return out


def _out(label: str) -> Path:
    return RESULTS / f"paper_findings_{label}.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", choices=["physical", "paper", "both"], default="both")
    parser.add_argument("--table", action="store_true", help="only print the table")
    args = parser.parse_args()
    for label in [] if args.table else (
            ["physical", "paper"] if args.model == "both" else [args.model]):
        results: dict = {}

        def record(key, value, results=results, label=label):
            results[key] = value
            RESULTS.mkdir(parents=True, exist_ok=True)
            tmp = _out(label).with_suffix(".tmp")
            tmp.write_text(json.dumps(results, indent=2))
            tmp.replace(_out(label))

        study(label, MODELS[label], record)
    results = {label: json.loads(_out(label).read_text()) if _out(label).exists() else {}
               for label in MODELS}
    table = {label: findings(results.get(label, {})) for label in MODELS}
    print(f"\n{TRACK}, Hermite-Simpson {SPACING:g} m")
    print("| finding | physical model | paper's eq. 35, ideal brakes | decided by |")
    print("|---|---|---|---|")
    for text in dict.fromkeys(k for f in table.values() for k in f):
        cells, verdicts = [], []
        for label in MODELS:
            missing = ("no balance: ideal brakes" if text.startswith("brake balance")
                       and label == "paper" else "not run")
            holds, measured = table[label].get(text, (None, missing))
            mark = {True: "holds", False: "does not hold", None: ""}[holds]
            cells.append(f"{mark}: {measured}" if mark else measured)
            verdicts.append(holds)
        decided = ("the force points and brakes" if None not in verdicts
                   and verdicts[0] != verdicts[1] else "neither (same under both)"
                   if None not in verdicts else "-")
        print(f"| {text} | {cells[0]} | {cells[1]} | {decided} |")


if __name__ == "__main__":
    main()

"""The paper's qualitative findings, reproduced (or not) on the default circuit.

Yu, Cheli, Castelli-Dezza (IEEE TVT 2018): Table II (in-wheel close to or better than on-board
motors at equal inertia), Table III (lap time falls as mass moves from sprung to unsprung at
fixed total mass and inertia), Table IV (lap time rises with the unsprung rotational inertia),
and the successive gains of sections VI-A to VI-D (adding l_f, two motor pairs, anti-roll bars,
springs and dampers to the design vector). Full 14-DOF minimum-lap-time solves on
``chicane-circuit`` (3.65 km, Hermite-Simpson, 20 m mesh); the design-vector studies use the
direct approach of the paper (design variables free in the NLP, ``LapTimeProblem.refine``),
each started from the previous optimum. Writes ``bench/results/paper_findings.json`` and prints
the table. Run: ``.venv/bin/python bench/paper_findings.py`` (about half an hour on one core).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fullmodel import LapTimeProblem, apply_design, load_vehicle  # noqa: E402
from fullmodel.vehicle import CATALOGUE  # noqa: E402

TRACK, SPACING = "chicane-circuit", 20.0
OUT = Path(__file__).resolve().parent / "results" / "paper_findings.json"
UNIFORM = ["base_speed_rpm", "cpsr", "gear_ratio", "cog_to_front_axle", "unsprung_mass_front",
           "unsprung_mass_rear", "wheel_inertia"]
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


def main() -> None:
    results = json.loads(OUT.read_text()) if OUT.exists() else {}

    def record(key, value):
        results[key] = value
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(json.dumps(results, indent=2))

    base = load_vehicle()
    problems = {m: LapTimeProblem(apply_design(base, {"mounting": m}), TRACK,
                                  design_variables=UNIFORM, spacing=SPACING)
                for m in ("on-board", "in-wheel")}
    warm = {}
    # Table II at the paper's designs, then each mounting's own eq. 67 optimum
    for m, design in TABLE2.items():
        r = problems[m].solve(design)
        warm[m] = r
        log(f"Table II {m} at the paper's design: {r.lap_time_s:.3f} s ({r.status})")
        record(f"table2_{m}", r.lap_time_s)
        rr = problems[m].refine(design, free=EQ67, bounds=bounds(EQ67), warm_start=r)
        log(f"Table II {m} eq. 67 optimum: {rr.lap_time_s:.3f} s at "
            f"{ {k: round(rr.design[k], 3) for k in EQ67} } ({rr.status})")
        record(f"table2_{m}_optimum", {"lap": rr.lap_time_s, "design": rr.design,
                                       "status": rr.status})
        if m == "on-board":
            warm["eq67"] = rr
    # Table III: in-wheel, Table II powertrain, mass moved to the unsprung masses, J = 0.5
    rows = []
    prev = warm["in-wheel"]
    for mf, mr in ((11, 13), (15, 17), (19, 21), (23, 25)):
        d = {**TABLE2["in-wheel"], "unsprung_mass_front": mf, "unsprung_mass_rear": mr,
             "wheel_inertia": 0.5}
        r = problems["in-wheel"].solve(d, warm_start=prev)
        prev = r
        rows.append({"unsprung": [mf, mf, mr, mr], "lap": r.lap_time_s, "status": r.status})
        log(f"Table III {mf}/{mr} kg: {r.lap_time_s:.3f} s ({r.status})")
    record("table3", rows)
    rows = []
    prev = warm["in-wheel"]
    for J in (0.5, 0.75, 1.0, 1.25):
        d = {**TABLE2["in-wheel"], "wheel_inertia": J}
        r = problems["in-wheel"].solve(d, warm_start=prev)
        prev = r
        rows.append({"inertia": J, "lap": r.lap_time_s, "status": r.status})
        log(f"Table IV J = {J}: {r.lap_time_s:.3f} s ({r.status})")
    record("table4", rows)
    # Sections VI-A to VI-D (on-board): successive design vectors, each from the last optimum
    ra = problems["on-board"].refine(warm["eq67"].design, free=EQ67 + ["cog_to_front_axle"],
                                     bounds=bounds(EQ67 + ["cog_to_front_axle"]),
                                     warm_start=warm["eq67"])
    log(f"VI-A (+ l_f): {ra.lap_time_s:.3f} s, l_f = {ra.design['cog_to_front_axle']:.3f} m")
    record("VI-A", {"lap": ra.lap_time_s, "design": ra.design, "status": ra.status})
    axle = LapTimeProblem(apply_design(base, {"mounting": "on-board"}), TRACK,
                          design_variables=EQ70, spacing=SPACING)
    start = {f"{k}_{a}": ra.design[k] for k in ("cpsr", "base_speed_rpm", "gear_ratio")
             for a in ("front", "rear")}
    start["cog_to_front_axle"] = ra.design["cog_to_front_axle"]
    start["power_rear_kw"] = 82.5
    prev = axle.solve(start, warm_start=ra)
    log(f"VI-B start (VI-A design on the per-axle problem): {prev.lap_time_s:.3f} s")
    design = dict(prev.design)
    for key, free in (("VI-B", EQ68), ("VI-C", EQ69), ("VI-D", EQ70)):
        r = axle.refine(design, free=free, bounds=bounds(free), warm_start=prev)
        log(f"{key} ({len(free)} variables): {r.lap_time_s:.3f} s ({r.status})")
        record(key, {"lap": r.lap_time_s, "design": r.design, "status": r.status})
        if r.success:
            prev, design = r, dict(r.design)
    log("done")


if __name__ == "__main__":
    main()

"""Which sampler reaches the best design in fewest lap-time solves? Real campaigns, measured.

Two lap-time campaign problems on a built-in real circuit (Norisring, the shortest), run as a
user runs them: ``campaigns.run_campaign`` with one worker, the paper's car, gradients
returned by every solve, 8 start-up designs (each sampler's default kind: scrambled Sobol for
the surrogate, random for GPSampler and TPE; ``--startup`` sets ``[sampler] startup``), no
refinement; ``--seeds`` sampler seeds x ``--solves`` solves x the samplers ``surrogate``
(chicane's), ``gp`` (Optuna's GPSampler) and ``tpe``:

* ``setup4``: front and rear anti-roll bars, mass centre, rear power (on-board motors);
* ``powertrain7``: the uniform motor variables (base speed, cpsr, gear ratio), rear power,
  mass centre, front anti-roll bar and brake balance (in-wheel motors).

Per problem, "best of all" is the fastest lap any run found; per run, the best lap after 10,
20 and 30 solves and the number of solves to reach best of all + 0.05, 0.01 and 0.005 s (when
never reached, counted as the run's own number of solves + 1 in the medians, so a median past
the budget reads as "not reached"; a run extended past the others' budget is counted on its
own). Medians over seeds with bootstrap 90% intervals
(2000 resamples of the seeds), and the ratio of the surrogate sampler's median to each
other's with its interval (seeds resampled within each sampler).

Each campaign is its own folder under
``bench/results/sampler_laps/<label>/<problem>-<sampler>-<seed>`` and is skipped when its
budget is spent (resumed otherwise), so the benchmark can span sessions; ``--table`` prints
what is done, with the wall time of each campaign. Each run's ``spec.toml``, ``laps.json`` and
``done`` (its wall seconds) are tracked by git (the campaign folder is not): the table and the
skip need only them, so a fresh checkout resumes where the last session stopped. ``--table
--label A --with B C`` puts the runs of labels B and C beside A's, each sampler and label a row
(an experimental arm against the same baselines), with one best of all over every row. Size: 2
problems x 3 samplers x 5 seeds x 30 solves = 900 solves; Hermite-Simpson at 40 m on Norisring
(58 nodes): a campaign of 30 solves takes 4-5 minutes on one core of a busy machine, so one
process per problem (``--problems setup4`` and ``--problems powertrain7`` side by side) is
about 65-75 minutes of both cores (at 30 m it was about 8 minutes a campaign, twice the
budget).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "bench" / "results" / "sampler_laps"

PROBLEMS = {
    "setup4": dict(mounting="on-board", design="""antiroll_scale_front = [0.0, 10.0]
antiroll_scale_rear = [0.0, 10.0]
cog_to_front_axle = [1.1, 1.9]
power_rear_kw = [40.0, 140.0]"""),
    "powertrain7": dict(mounting="in-wheel", design="""base_speed_rpm = [4000.0, 9000.0]
cpsr = [2.0, 6.0]
gear_ratio = [4.0, 12.0]
power_rear_kw = [40.0, 140.0]
cog_to_front_axle = [1.1, 1.9]
antiroll_scale_front = [0.0, 10.0]
brake_balance = [0.45, 0.75]"""),
}
SAMPLERS = ("surrogate", "gp", "tpe")
TOLERANCES = (0.05, 0.01, 0.005)
CHECKPOINTS = (10, 20, 30)

SPEC = """name = "{problem}-{sampler}-{seed}"
workers = 1

[vehicle]
preset = "yu2018-f3-electric"
fixed = {{ mounting = "{mounting}" }}

[track]
name = "{circuit}"

[design]
{design}

[budget]
solves = {solves}

[evaluator]
spacing = {spacing}
time_limit_s = 300

[sampler]
name = "{sampler}"
seed = {seed}
n_startup = 8{startup}

[refine]
top = 0
"""


def run(label: str, problem: str, sampler: str, seed: int, solves: int, circuit: str,
        spacing: float, startup: str | None = None) -> Path:
    from campaigns.campaign import run_campaign

    folder = OUT / label / f"{problem}-{sampler}-{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    spec = folder / "spec.toml"
    p = PROBLEMS[problem]
    spec.write_text(SPEC.format(problem=problem, sampler=sampler, seed=seed, solves=solves,
                                circuit=circuit, spacing=spacing, mounting=p["mounting"],
                                design=p["design"],
                                startup="" if startup is None or sampler == "tpe"
                                else f'\nstartup = "{startup}"'))
    if not (folder / "done").is_file():
        t0 = time.perf_counter()
        run_campaign(spec, root=folder / "campaign", workers=1, progress=False, refine=False)
        (folder / "laps.json").write_text(json.dumps(laps_of(folder)))
        (folder / "done").write_text(f"{time.perf_counter() - t0:.1f}\n")  # wall seconds
    return folder


def laps_of(folder: Path) -> list[float]:
    """The lap of every trial in trial order (NaN for a failed or infeasible one)."""
    from campaigns.campaign import load_study
    from campaigns.folder import CampaignFolder
    from campaigns.table import TARGET, trials_frame

    f = CampaignFolder.open(folder / "campaign")
    frame = trials_frame(load_study(f), f.spec).sort_values("trial")
    frame = frame[frame["refined_from"].isna()]
    lap = np.where(frame["feasible"].to_numpy(dtype=bool), frame[TARGET].to_numpy(float), np.nan)
    return [float(x) for x in lap]


def run_metrics(laps: list[float], best_all: float) -> dict:
    y = np.array(laps, dtype=float)
    y = np.where(np.isfinite(y), y, np.inf)
    running = np.minimum.accumulate(y) if len(y) else y
    out = {f"best@{c}": float(running[min(c, len(y)) - 1]) for c in CHECKPOINTS if len(y)}
    for tol in TOLERANCES:
        hit = np.flatnonzero(running <= best_all + tol + 1e-12)
        out[f"to+{tol}"] = int(hit[0]) + 1 if len(hit) else len(y) + 1  # its budget + 1
    return out


def _wall(folder: Path) -> float:
    try:
        return float((folder / "done").read_text() or 0.0)
    except (OSError, ValueError):
        return 0.0


def _boot_median(values: np.ndarray, rng, n: int = 2000) -> tuple[float, float, float]:
    values = np.asarray(values, dtype=float)
    idx = rng.integers(0, len(values), size=(n, len(values)))
    meds = np.median(values[idx], axis=1)
    return float(np.median(values)), float(np.quantile(meds, 0.05)), float(
        np.quantile(meds, 0.95))


def _boot_ratio(a: np.ndarray, b: np.ndarray, rng, n: int = 2000) -> tuple[float, float, float]:
    ia = rng.integers(0, len(a), size=(n, len(a)))
    ib = rng.integers(0, len(b), size=(n, len(b)))
    r = np.median(a[ia], axis=1) / np.median(b[ib], axis=1)
    return float(np.median(a) / np.median(b)), float(np.quantile(r, 0.05)), float(
        np.quantile(r, 0.95))


def _runs(labels: list[str], problem: str) -> dict[str, list]:
    """The laps of every finished run of ``problem`` under ``labels``, per row: the sampler,
    and with more than one label the sampler and its label (``"surrogate v6"``)."""
    runs: dict[str, list] = {}
    for label in labels:
        for s in SAMPLERS:
            row = s if len(labels) == 1 else f"{s} {label}"
            for folder in sorted((OUT / label).glob(f"{problem}-{s}-*")):
                if (folder / "laps.json").is_file():
                    runs.setdefault(row, []).append(json.loads((folder / "laps.json").read_text()))
    return runs


def table(label: str, also: tuple[str, ...] = ()) -> str:
    """The markdown table of ``label``'s runs, with those of the labels ``also`` as rows of
    their own (best of all over every row; ratios of each surrogate row to each other row)."""
    rng = np.random.default_rng(0)
    labels = [label, *also]
    lines = [f"sampler benchmark on lap-time campaigns ({', '.join(labels)}); medians over "
             "seeds [bootstrap 90%]", ""]
    for problem in PROBLEMS:
        runs = _runs(labels, problem)
        every = [x for rs in runs.values() for r in rs for x in r if np.isfinite(x)]
        if not every:
            continue
        best_all = min(every)
        wall = sum(_wall(f) for lb in labels for f in (OUT / lb).glob(f"{problem}-*"))
        lines += [f"### {problem}: best of all {best_all:.4f} s ({wall / 60:.0f} min of "
                  "campaigns)", "",
                  "| sampler | runs | failed solves | " + " | ".join(
                      f"best after {c}" for c in CHECKPOINTS) + " | " + " | ".join(
                      f"solves to +{t}" for t in TOLERANCES) + " |",
                  "|---" * (3 + len(CHECKPOINTS) + len(TOLERANCES)) + "|"]
        per = {}
        for s, rs in runs.items():
            m = [run_metrics(r, best_all) for r in rs]
            per[s] = m
            failed = sum(int(not np.isfinite(x)) for r in rs for x in r)
            cells = []
            for key in [f"best@{c}" for c in CHECKPOINTS] + [f"to+{t}" for t in TOLERANCES]:
                vals = np.array([x[key] for x in m if key in x], dtype=float)
                if not len(vals):
                    cells.append("-")
                    continue
                med, lo, hi = _boot_median(vals, rng)
                cells.append(f"{med:.3f} [{lo:.3f}, {hi:.3f}]" if key.startswith("best")
                             else f"{med:g} [{lo:g}, {hi:g}]")
            lines.append(f"| {s} | {len(rs)} | {failed} | " + " | ".join(cells) + " |")
        lines.append("")
        for mine in (r for r in per if r.startswith("surrogate")):
            for other in (r for r in per if not r.startswith("surrogate")):
                for t in TOLERANCES:
                    a = np.array([x[f"to+{t}"] for x in per[mine]], dtype=float)
                    b = np.array([x[f"to+{t}"] for x in per[other]], dtype=float)
                    r, lo, hi = _boot_ratio(a, b, rng)
                    lines.append(f"- solves to +{t} s, {mine} / {other}: {r:.2f} "
                                 f"[{lo:.2f}, {hi:.2f}]")
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    parser.add_argument("--samplers", nargs="+", default=list(SAMPLERS), choices=SAMPLERS)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--solves", type=int, default=30)
    parser.add_argument("--circuit", default="norisring")
    parser.add_argument("--spacing", type=float, default=40.0)
    parser.add_argument("--label", default="this")
    parser.add_argument("--table", action="store_true")
    parser.add_argument("--with", dest="also", nargs="*", default=[], metavar="LABEL",
                        help="the table also shows these labels' runs, each a row of its own")
    parser.add_argument("--startup", choices=("auto", "random", "sobol"), default=None,
                        help="the start-up designs of surrogate and gp ([sampler] startup; "
                             "default: the campaign default; TPE draws its own)")
    args = parser.parse_args()
    if not args.table:
        for seed in range(args.seeds):  # seeds outermost: a partial run covers every sampler
            for problem in args.problems:
                for sampler in args.samplers:
                    run(args.label, problem, sampler, seed, args.solves, args.circuit,
                        args.spacing, args.startup)
                    print(problem, sampler, seed, "done", flush=True)
    print(table(args.label, tuple(args.also)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

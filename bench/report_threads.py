"""The cost of a campaign report with torch on one thread against torch's default, alone and
beside busy processes (the load of a campaign's solver processes).

A campaign of ``--solves`` solves (random sampler, two design variables, the short built-in
track, two workers) is run once into a temporary folder. Then ``write_report`` runs in a fresh
process ``--repeats`` times in each mode, the modes alternating, with the saved surrogates
deleted before each run so that every report fits them again:

* ``one``: as shipped (``surrogates.one_torch_thread`` around the report's fits and queries);
* ``default``: the same code with ``torch.set_num_threads`` made a no-op in the child, so
  torch keeps its default (one thread per core).

With ``--load N`` N busy Python loops run beside the reports. Quote the medians, measured side
by side in one run.

Run: ``.venv/bin/python bench/report_threads.py --repeats 3 --load 0 2``
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE / "tests"))

from specs import TWO_VARIABLES, campaign_spec  # noqa: E402 - the one spec builder

REPORT = ("import sys; from campaigns.report import write_report; "
          "print(write_report(sys.argv[1], solve_preset=False))")
NO_PIN = "import torch; torch.set_num_threads = lambda n: None; "


def make_campaign(base: Path, solves: int) -> Path:
    spec = base / "rep.toml"
    spec.write_text(campaign_spec("rep", solves=solves, design=TWO_VARIABLES, seed=5,
                                  refine_top=0, evaluator={"time_limit_s": 120}))
    root = base / "camp"
    subprocess.run([sys.executable, "-m", "campaigns.cli", "campaign", "run", str(spec),
                    "--dir", str(root), "--workers", "2", "--no-refine"],
                   check=True, cwd=base, env=dict(os.environ, CHICANE_COMPILE="off"))
    return root


def report_s(root: Path, mode: str) -> float:
    shutil.rmtree(root / "surrogates", ignore_errors=True)
    code = (NO_PIN if mode == "default" else "") + REPORT
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code, str(root)], capture_output=True, text=True,
                         env=dict(os.environ, CHICANE_COMPILE="off"))
    dt = time.perf_counter() - t
    if out.returncode != 0:
        raise SystemExit(f"report failed ({mode}):\n{out.stderr[-2000:]}")
    return dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solves", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--load", type=int, nargs="+", default=[0, 2],
                    help="numbers of busy processes beside the reports")
    args = ap.parse_args()
    out = {}
    with tempfile.TemporaryDirectory(prefix="chicane-report-threads-") as tmp:
        root = make_campaign(Path(tmp), args.solves)
        for load in args.load:
            burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                       for _ in range(load)]
            runs = {"one": [], "default": []}
            try:
                for r in range(args.repeats):
                    for mode in (("one", "default") if r % 2 == 0 else ("default", "one")):
                        runs[mode].append(round(report_s(root, mode), 1))
                        print(f"load {load}, {mode}: {runs[mode][-1]} s", flush=True)
            finally:
                for p in burners:
                    p.kill()
            out[f"load {load}"] = {m: {"runs": v, "median_s": statistics.median(v)}
                                   for m, v in runs.items()}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

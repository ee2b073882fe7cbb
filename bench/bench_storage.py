"""Throughput of 1, 2 and 4 workers on one PostgreSQL campaign, and the per-trial overhead of
storage and sampling against the solve itself.

A worker's path from one solve to the next holds: reaping and the budget count, ask (sampling,
timed apart, and Optuna's storage calls), claiming the trial, writing the local artifact copy.
The database upload of the artifacts and the report of the outcome run in a reporting thread
beside the next solve; they are shown apart, and also added in ("all").

Tiny solves: chicane-short, 20 m mesh, design (gear_ratio, cpsr), warm starts (about 1-2 s a
solve, the first of each worker cold). Every worker appends a ledger line per trial with the
time spent reaping and counting the budget, asking (and, inside that, sampling), claiming the
trial, solving, storing the artifacts (local cache + database) and reporting the outcome; this
script adds them up.

    python bench/bench_storage.py [--workers 1 2 4] [--sampler tpe] [--solves-per-worker 8]
                                  [--url postgresql://...]   (default: a throwaway server)

Results: bench/results/storage_<sampler>.json and a Markdown table on stdout.
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))

from specs import TWO_VARIABLES, campaign_spec  # noqa: E402 - the one spec builder

# on the path from one solve to the next (the rest of ask is sampling, timed apart)
STORAGE_PARTS = ("reap_budget_s", "claim_s", "save_s")
# beside the next solve, in the reporting thread: the database upload and the report
BACKGROUND_PARTS = ("upload_s", "record_s")


def _server(url: str | None):
    import pgserver

    if url:
        return url, None
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    datadir = tempfile.mkdtemp(prefix="chicane-bench-pg-")
    return pgserver.start(datadir, port), datadir


def _database(server_url: str) -> str:
    import psycopg

    name = f"bench_{uuid.uuid4().hex[:10]}"
    with psycopg.connect(server_url, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    return server_url.rsplit("/", 1)[0] + "/" + name


def run_one(server_url: str, workers: int, solves: int, sampler: str, seed: int) -> dict:
    url = _database(server_url)
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "s.toml"
        spec.write_text(campaign_spec(
            "bench-storage", workers=workers, solves=solves, design=TWO_VARIABLES,
            sampler=sampler, seed=seed, n_startup=4, refine_top=0,
            evaluator={"time_limit_s": 300, "lease_s": 30}))
        root = Path(tmp) / "c"
        t0 = time.time()
        subprocess.run([sys.executable, "-m", "campaigns.cli", "campaign", "run", str(spec),
                        "--dir", str(root), "--storage", url, "--workers", str(workers),
                        "--no-refine"], check=True, stdout=subprocess.DEVNULL)
        wall = time.time() - t0
        lines = [json.loads(x) for p in (root / "logs").glob("ledger-*.jsonl")
                 for x in p.read_text().splitlines()]
    done = [x for x in lines if x["outcome"] == "complete"]
    times = sorted(x["time"] for x in done)
    # steady state: from the first report to the last (start-up and cold first solves out)
    span = times[-1] - times[0] if len(times) > 1 else float("nan")
    per = []
    for x in done:
        storage = sum(x[k] for k in STORAGE_PARTS) + (x["ask_s"] - x["sampling_s"])
        background = sum(x.get(k, 0.0) for k in BACKGROUND_PARTS)
        per.append({"storage_s": storage, "sampling_s": x["sampling_s"], "solve_s": x["solve_s"],
                    "background_s": background,
                    "overhead_pct": 100 * (storage + x["sampling_s"]) / x["solve_s"],
                    "all_storage_pct": 100 * (storage + background + x["sampling_s"])
                    / x["solve_s"]})
    med = {k: statistics.median(p[k] for p in per) for k in per[0]}
    return {"workers": workers, "sampler": sampler, "solves": len(done), "wall_s": wall,
            "throughput_per_min": 60 * (len(times) - 1) / span if span == span else None,
            "median": med,
            "p90_overhead_pct": sorted(p["overhead_pct"] for p in per)[int(0.9 * (len(per) - 1))],
            "median_storage_pct": statistics.median(100 * p["storage_s"] / p["solve_s"]
                                                    for p in per),
            "parts_median_s": {k: statistics.median(x[k] for x in done)
                               for k in STORAGE_PARTS + BACKGROUND_PARTS + ("ask_s",
                                                                            "sampling_s")}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--sampler", default="tpe")
    ap.add_argument("--solves-per-worker", type=int, default=8)
    ap.add_argument("--url", help="PostgreSQL server URL (default: a throwaway server)")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    import pgserver

    server, datadir = _server(args.url)
    rows = []
    try:
        for k in args.workers:
            row = run_one(server, k, args.solves_per_worker * k, args.sampler, args.seed)
            rows.append(row)
            print(json.dumps(row), flush=True)
    finally:
        if datadir:
            pgserver.stop(datadir, mode="immediate")
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / f"storage_{args.sampler}.json").write_text(json.dumps(rows, indent=2))
    print(f"\nsampler {args.sampler}; medians per completed trial; chicane-short 20 m, "
          f"PostgreSQL on loopback, {socket.gethostname()} (2 cores)\n")
    print("| workers | solves | throughput [solves/min] | solve [s] | storage between solves "
          "[s] | sampling [s] | (storage + sampling) / solve | p90 | reporting beside the "
          "next solve [s] | all storage + sampling / solve |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        m = r["median"]
        print(f"| {r['workers']} | {r['solves']} | {r['throughput_per_min']:.1f} | "
              f"{m['solve_s']:.2f} | {m['storage_s']:.3f} | {m['sampling_s']:.3f} | "
              f"{m['overhead_pct']:.1f}% | {r['p90_overhead_pct']:.1f}% | "
              f"{m['background_s']:.3f} | {m['all_storage_pct']:.1f}% |")
    print("\nstorage parts (median s): " + "; ".join(
        f"{r['workers']} workers: " + ", ".join(f"{k} {v:.3f}" for k, v in
                                                r["parts_median_s"].items()) for r in rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Surrogate speed on one core: what-if latency, batch screening, ensemble training time.

Goals (issue 5): one what-if query with uncertainty under 2 ms median; batch screening of at
least 1e5 designs per second; a 5-member ensemble trained on 300 points in under 30 s.
Run: ``.venv/bin/python bench/bench_surrogates.py``. Prints medians of repeated runs.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import pandas as pd
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from smooth_functions import FUNCTIONS, gradient, sample  # noqa: E402

import surrogates as S  # noqa: E402, N812


def make(name, n, seed, grads):
    fn, bounds = FUNCTIONS[name]
    box = S.DesignBox.from_bounds(bounds)
    X = sample(bounds, n, seed)
    df = pd.DataFrame(X, columns=box.names)
    df["y"] = fn(X)
    if grads:
        G = gradient(fn, X)
        for j, nm in enumerate(box.names):
            df[S.gradient_column("y", nm)] = G[:, j]
    return box, df


def main() -> None:
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    for grads in (False, True):
        times = []
        for seed in range(3):
            box, df = make("wing", 300, seed, grads)
            t = time.perf_counter()
            model = S.DeepEnsemble(box, target="y", seed=seed).fit(df)
            times.append(time.perf_counter() - t)
        runs = ", ".join(f"{t:.1f}" for t in times)
        print(f"train 5 members, 300 points, 10-D, gradients={grads}: "
              f"median {statistics.median(times):.1f} s (runs {runs})")
    box, df = make("wing", 100, 0, False)
    model = S.DeepEnsemble(box, target="y").fit(df)
    query = {n: float(df[n].iloc[0]) for n in box.names}
    for _ in range(50):
        model.predict(query)
    lat = []
    for _ in range(7):
        t = time.perf_counter()
        for _ in range(200):
            model.predict(query)
        lat.append((time.perf_counter() - t) / 200)
    print(f"what-if query (dict in, mean+std out): median {1e3 * statistics.median(lat):.3f} ms")
    fn, bounds = FUNCTIONS["wing"]
    X = sample(bounds, 200_000, 1)
    rates = []
    for _ in range(5):
        t = time.perf_counter()
        model.predict(X)
        rates.append(len(X) / (time.perf_counter() - t))
    print(f"batch screening of 2e5 designs (mean+std): median {statistics.median(rates):.3g} /s")
    clf_df = df.assign(feasible=df["Sw"] < 180)
    clf = S.FeasibilityClassifier(box).fit(clf_df)
    rates = []
    for _ in range(5):
        t = time.perf_counter()
        model.predict(X)
        clf.predict_proba(X)
        rates.append(len(X) / (time.perf_counter() - t))
    print(f"screening with feasibility probability: median {statistics.median(rates):.3g} /s")


if __name__ == "__main__":
    main()

"""Mesh study of the demo's track: the lap against the mesh spacing, to choose the demo's mesh.

``chicane-short`` (0.5 km, tightest radius 9.6 m) at the preset's default design with on-board
motors, Hermite-Simpson, cold solves at 20, 10, 7.5, 5, 3.5 and 2.5 m. The finest mesh is the
reference; the table gives each mesh's lap, its difference to the reference and the solve
time. The demo runs on the coarsest mesh within 0.2% of the reference.

Run: ``.venv/bin/python bench/mesh_short.py`` (about 10 minutes on one core). Writes
``bench/results/mesh_short.json``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import fullmodel as fm  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "mesh_short.json"
SPACINGS = (20.0, 10.0, 7.5, 5.0, 3.5, 2.5)


def main() -> None:
    car = fm.apply_design(fm.load_vehicle(), {"mounting": "on-board"})
    rows = []
    for h in SPACINGS:
        t0 = time.perf_counter()
        r = fm.LapTimeProblem(car, "chicane-short", spacing=h).solve()
        rows.append(dict(spacing=h, lap=r.lap_time_s, status=r.status, iterations=r.iterations,
                         nodes=r.n_nodes, seconds=time.perf_counter() - t0))
        print(rows[-1], flush=True)
    ref = rows[-1]["lap"]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(rows, indent=2))
    print(f"\nchicane-short, Hermite-Simpson; reference: {SPACINGS[-1]:g} m")
    print("| spacing | nodes | lap | vs reference | iterations | build + solve |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['spacing']:g} m | {r['nodes']} | {r['lap']:.3f} s | "
              f"{100 * (r['lap'] - ref) / ref:+.2f}% | {r['iterations']} | {r['seconds']:.0f} s |")


if __name__ == "__main__":
    main()

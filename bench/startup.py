"""Start-up time of the command line: this tree against another revision, in one run.

    python bench/startup.py --ref HEAD~3                  # chicane --help
    python bench/startup.py --ref HEAD~3 --folder DIR     # and chicane whatif DIR

The other revision is exported with ``git archive`` into a temporary folder; each command runs
``--runs`` times per tree, alternating between the trees (and the order swapped every other
round) so that a machine that gets busier or quieter affects both alike. Prints the median
wall time of each and their ratio (this tree / the other).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def export(ref: str, into: Path) -> Path:
    data = subprocess.run(["git", "archive", ref], cwd=ROOT, check=True,
                          capture_output=True).stdout
    tar = into / "ref.tar"
    tar.write_bytes(data)
    with tarfile.open(tar) as fh:
        fh.extractall(into / "tree", filter="data")
    return into / "tree"


def timed(tree: Path, args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "campaigns.cli", *args], cwd=tempfile.gettempdir(),
                   env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"}, capture_output=True)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", required=True, help="the revision to compare with")
    ap.add_argument("--folder", help="a campaign folder with surrogates, for chicane whatif")
    ap.add_argument("--runs", type=int, default=40)
    a = ap.parse_args()
    commands = [["--help"]] + ([["whatif", a.folder]] if a.folder else [])
    with tempfile.TemporaryDirectory() as tmp:
        other = export(a.ref, Path(tmp))
        for cmd in commands:
            here, there = [], []
            for i in range(a.runs):
                pair = [(ROOT, here), (other, there)]
                for tree, out in pair if i % 2 == 0 else pair[::-1]:
                    out.append(timed(tree, cmd))
            mh, mt = statistics.median(here), statistics.median(there)
            print(f"chicane {' '.join(cmd)}: this tree {1000 * mh:.0f} ms, {a.ref} "
                  f"{1000 * mt:.0f} ms (medians of {a.runs}); ratio {mh / mt:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

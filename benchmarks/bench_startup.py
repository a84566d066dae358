"""Startup and whole-command times, against a bare Python in the same run.

Targets: ``susopt --help`` within 0.3 s of ``python -c pass``; ``susopt
simulate configs/quarter_car.toml`` (warm compile cache) within 1.5 s wall.
Each command runs ``--repeat`` times (default 7) in a fresh process; the
median is reported. Run: ``python benchmarks/bench_startup.py``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUSOPT = [sys.executable, "-m", "susopt.cli"]


def wall(argv, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(argv, cwd=ROOT, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp()) / "qc"
    simulate = [*SUSOPT, "simulate", "configs/quarter_car.toml", "--out", str(out)]
    subprocess.run(simulate, cwd=ROOT, check=True, capture_output=True)  # warm the compile cache
    bare = wall([sys.executable, "-c", "pass"], args.repeat)
    rows = [("python -c pass", bare, None),
            ("python -c 'import susopt'", wall([sys.executable, "-c", "import susopt"], args.repeat), None),
            ("susopt --help", wall([*SUSOPT, "--help"], args.repeat), ("over bare python", 0.3)),
            ("susopt simulate configs/quarter_car.toml", wall(simulate, args.repeat), ("wall", 1.5))]
    shutil.rmtree(out.parent, ignore_errors=True)
    print(f"{'command':45s} {'median s':>9s} {'over bare':>10s}  target")
    for name, t, target in rows:
        goal = ""
        if target:
            what, limit = target
            value = t - bare if what == "over bare python" else t
            goal = f"{what} <= {limit} s: {'met' if value <= limit else 'NOT met'} ({value:.3f} s)"
        print(f"{name:45s} {t:9.3f} {t - bare:10.3f}  {goal}")


if __name__ == "__main__":
    main()

"""susopt tune on the shipped nonlinear corners: the whole command, and the
smoothed NLP against the NLP on the exact (kinked) model.

Problems (two variables over a 2 s bump, dt = 0.5 ms, RK4):

- ``bmw``: configs/bmw_e90_front_corner.toml (degressive damper table, both
  end stops, tyre lift-off, 10 cm bump at 10 m/s), Wk-weighted RMS body
  acceleration (ISO 2631-1) under suspension travel <= 0.11 m, the damper's
  rebound and compression scales in [0.3, 3];
- ``hmmwv``: configs/hmmwv_front_corner.toml (16-point progressive spring
  table, asymmetric damper, tabulated jounce and rebound bumpers, lift-off,
  15 cm bump), the same objective under travel <= 0.2 m, rebound and
  compression damping in [2000, 12000] and [1000, 8000] N s/m.

Timed: the whole ``susopt tune`` command (a subprocess: imports, model
build, coarse search, every IPOPT start through the smoothing homotopy,
exact re-simulation, figures, files); then in this process, after a warm-up,
``susopt.tune`` as it is (the smoothed NLP) and with the homotopy switched
off (the NLP on the exact model, the formulation before: IPOPT runs to its
iteration limit on the kinks). Each line gives the status of every start
and the tuned objective re-simulated on the exact model.

Run: ``python benchmarks/bench_tune_nonlinear.py`` (about five minutes;
``--quick`` skips the exact-model NLP).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import susopt
from susopt.jobs.tune import problem as tune_problem

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "bmw": ("bmw_e90_front_corner.toml", """
[tune]
objective = "rms_weighted_acceleration"
[tune.variables]
"damper.rebound_scale" = [0.3, 3.0]
"damper.compression_scale" = [0.3, 3.0]
[tune.constraints]
max_suspension_travel = 0.11
"""),
    "hmmwv": ("hmmwv_front_corner.toml", """
[tune]
objective = "rms_weighted_acceleration"
[tune.variables]
"damper.rebound" = [2000.0, 12000.0]
"damper.compression" = [1000.0, 8000.0]
[tune.constraints]
max_suspension_travel = 0.2
"""),
}


def _line(label, seconds, result) -> str:
    starts = ", ".join(f"{s['status']} ({s['iterations']} it)" for s in result.starts)
    objective = result.tuned[next(iter(result.objective["terms"]))]
    return (f"  {label:34s} {seconds:7.2f} s   {result.status:13s} objective {objective:.6f}   "
            + ", ".join(f"{k} = {v:.5g}" for k, v in result.variables.items()) + f"   starts: {starts}")


def main(quick: bool = False) -> None:
    folder = Path(tempfile.mkdtemp(prefix="bench_tune_nonlinear_"))
    for name, (base, table) in CASES.items():
        path = folder / f"{name}.toml"
        path.write_text(f'extends = "{ROOT / "configs" / base}"\n' + table)
        t0 = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "susopt.cli", "tune", str(path), "--out", str(folder / name)],
                             capture_output=True, text=True)
        whole = time.perf_counter() - t0
        print(f"{name}: susopt tune (whole command, exit {run.returncode}) {whole:.2f} s")
        print("  " + run.stderr.strip().splitlines()[-1])
        config = susopt.load(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            susopt.tune(config)  # warm-up (compile cache)
            t0 = time.perf_counter()
            smoothed = susopt.tune(config)
            print(_line("susopt.tune, smoothed NLP", time.perf_counter() - t0, smoothed))
            if not quick:
                kept = tune_problem.SMOOTHING
                tune_problem.SMOOTHING = ()  # the NLP on the exact model
                try:
                    t0 = time.perf_counter()
                    exact = susopt.tune(config)
                    print(_line("susopt.tune, NLP on the exact model", time.perf_counter() - t0, exact))
                finally:
                    tune_problem.SMOOTHING = kept


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)

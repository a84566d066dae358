"""Designs per second: a 10,000-design quarter-car sweep vs a loop of solve_ivp runs.

Quarter car (configs/quarter_car.toml: 5 s at 1 ms over the 5 cm bump), a Latin
hypercube of spring stiffness (8–60 kN/m) and damping (0.3–6 kN s/m), and the
held-out-size 100 × 100 grid of the same two, metrics peak_displacement,
settling_time and rms_acceleration.

- susopt, the whole command: ``python -m susopt.cli sweep CONFIG --workers N``
  in a fresh process (startup, config checks, kernel build from the warm
  compile cache, metrics, checkpoint parts, sensitivities, CSV, JSON and
  plots), the median of ``--cli-runs`` runs of each plan; the headline ratio
  is its designs per wall-clock second against SciPy. Also ``susopt.sweep``
  in this process (evaluation only), the kernel alone (metrics streamed, no
  contexts or Python per batch) and the figures of each plan
  (``result.plot()`` and the PNGs: wall and CPU time).
- SciPy: what a user writes without susopt: per design, ``solve_ivp`` RK45 with
  ``max_step = dt`` (to resolve the 0.2 s bump; as in bench_simulate.py),
  ``t_eval`` on the same 1 ms grid, the plain-Python right-hand side of
  ``benchmarks/scipy_baseline.py``, then the same ``susopt.metrics.registry`` functions. ``--scipy-runs`` designs are
  timed and the rate extrapolated.

Both run here in one process and the ratio is printed. The machine may be
shared: rates are noisy; run it twice. Run: ``python benchmarks/bench_sweep.py``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import scipy_baseline  # benchmarks/scipy_baseline.py

import susopt
from susopt.jobs.sweep import run as sweeps
from susopt.metrics import registry as metrics

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "quarter_car.toml"
SWEEP = """
[sweep]
method = "lhs"
samples = {n}
seed = 1
chunk = 2048
metrics = ["peak_displacement", "settling_time", "rms_acceleration"]
[sweep.variables]
spring_stiffness = {{ min = 8000.0, max = 60000.0 }}
damping = {{ min = 300.0, max = 6000.0 }}
"""


GRID = """
[sweep]
method = "grid"
chunk = 2048
metrics = ["peak_displacement", "settling_time", "rms_acceleration"]
[sweep.variables]
spring_stiffness = {{ min = 8000.0, max = 60000.0, points = {n} }}
damping = {{ min = 300.0, max = 6000.0, points = {n} }}
"""


def sweep_config(tmp: Path, n: int, extra: str = SWEEP, name: str = "bench_sweep"):
    path = tmp / f"{name}.toml"
    path.write_text(CONFIG.read_text() + textwrap.dedent(extra.format(n=n)))
    return susopt.load(path)


def figure_time(result, folder: Path, reps: int = 3):
    """Best (wall, CPU) seconds of ``result.plot()`` and writing its PNGs, and the figure names."""
    import matplotlib
    matplotlib.use("Agg")
    from susopt.jobs.sweep import figures
    folder.mkdir(exist_ok=True)
    best = (np.inf, np.inf)
    for _ in range(reps):
        w0, c0 = time.perf_counter(), time.process_time()
        figs = result.plot()
        for name, fig in figs.items():
            figures.save(fig, folder / f"{name}.png")
        best = min(best, (time.perf_counter() - w0, time.process_time() - c0))
    return best, list(figs)


def whole_command(config, tmp: Path, workers: int, runs: int):
    """Median and range (s) of ``runs`` whole ``susopt sweep`` commands in fresh processes."""
    cli = [sys.executable, "-m", "susopt.cli", "sweep", str(config.path), "--out", str(tmp / f"cli_{config.path.stem}"),
           "--workers", str(workers)]
    subprocess.run(cli, check=True, capture_output=True)  # warm the compile cache and the OS file cache
    walls = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cli, check=True, capture_output=True)
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)), min(walls), max(walls)


def scipy_metrics(config, t, k, c):
    """One design the SciPy way: RK45 (max_step = dt) + the susopt metric functions."""
    p = {**config.params, "spring_stiffness": k, "damping": c}
    sol = scipy_baseline.simulate(config, t, k, c)
    z = sol.y[0]
    acc = (-(p["spring_stiffness"] * (sol.y[0] - sol.y[2]) + p["damping"] * (sol.y[1] - sol.y[3]))
           / p["sprung_mass"])
    exc = config.excitation
    return [metrics.peak(z), metrics.settling_time(t, z, 0.0, exc.height, exc.start), metrics.rms(acc)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scipy-runs", type=int, default=200)
    ap.add_argument("--cli-runs", type=int, default=5, help="runs of the whole command (the median is reported)")
    ap.add_argument("--grid-points", type=int, default=100, help="points per axis of the grid plan")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        config = sweep_config(tmp, args.designs)
        t0 = time.perf_counter()
        kernel_sweep = sweeps.Sweep(config, threads=args.workers)  # builds + compiles (cached on disk)
        build = time.perf_counter() - t0
        kernel = kernel_sweep.kernel
        kernel.set_disturbance(kernel_sweep.disturbance, config.model.initial_state, kernel_sweep.dt)
        P = kernel_sweep.params(sweeps.section(config).plan.rows(0, kernel.capacity))
        C = kernel.streams.context(*kernel_sweep.contexts(P), config.band)
        kernel(P, C)
        reps = max(1, 10_000 // kernel.capacity)
        t0 = time.perf_counter()
        for _ in range(reps):
            kernel(P, C)
        kernel_rate = reps * kernel.capacity / (time.perf_counter() - t0)
        del kernel_sweep

        result = sweeps.sweep(config, workers=args.workers)
        frame = result.to_frame()
        grid = sweep_config(tmp, args.grid_points, GRID, "bench_sweep_grid")
        grid_result = sweeps.sweep(grid, workers=args.workers)
        figs = {"lhs": figure_time(result, tmp / "figs_lhs"), "grid": figure_time(grid_result, tmp / "figs_grid")}
        total, low, high = whole_command(config, tmp, args.workers, args.cli_runs)
        grid_total, grid_low, grid_high = whole_command(grid, tmp, args.workers, args.cli_runs)

        spec = sweeps.section(config)
        rows = spec.plan.rows(0, args.scipy_runs)
        t = config.simulation(compile=False).t
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            ref = np.array([scipy_metrics(config, t, k, c) for k, c in rows])
            scipy_time = time.perf_counter() - t0
    scipy_rate = args.scipy_runs / scipy_time
    ours = frame[spec.metrics[:3]].to_numpy()[:args.scipy_runs]  # the three SciPy computes
    ok = np.isfinite(ref) & np.isfinite(ours)
    diff = np.abs(ours - ref)[ok[:, 0]]
    print(f"quarter car, 5 s at 1 ms ({len(t) - 1} RK4 steps), {args.designs:,} designs, "
          f"{args.workers} worker thread(s), {kernel.lanes} designs per vector")
    print(f"susopt build + compile (once):       {build:8.2f} s")
    print(f"susopt kernel alone (streamed metrics): {kernel_rate:7,.0f} designs/s")
    print(f"susopt.sweep (kernel + metrics):        {result.rate:10,.0f} designs/s "
          f"({result.computed:,} designs in {result.elapsed:.2f} s)")
    n_grid = grid_result.points
    print(f"whole `susopt sweep` command, LHS:  {args.designs / total:10,.0f} designs/s "
          f"(median of {args.cli_runs}: {total:.2f} s wall incl. startup, checks, build, CSV, sensitivities, "
          f"plots; range {low:.2f}-{high:.2f} s)")
    print(f"whole `susopt sweep` command, grid: {n_grid / grid_total:10,.0f} designs/s "
          f"(median of {args.cli_runs}: {grid_total:.2f} s wall; range {grid_low:.2f}-{grid_high:.2f} s)")
    for plan, ((wall, cpu), names) in figs.items():
        print(f"figures of the {plan} sweep ({', '.join(names)}): {wall:.3f} s wall, {cpu:.3f} s CPU (best of 3)")
    print(f"scipy solve_ivp RK45 loop ({args.scipy_runs} runs, extrapolated): {scipy_rate:10.2f} designs/s "
          f"({args.designs / scipy_rate / 60:.1f} min for {args.designs:,})")
    print(f"speed-up, whole command: LHS {args.designs / total / scipy_rate:,.0f} x, grid "
          f"{n_grid / grid_total / scipy_rate:,.0f} x (target >= 1500 x); evaluation only: "
          f"{result.rate / scipy_rate:,.0f} x")
    if hasattr(os, "getloadavg"):
        print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    print("max |susopt - scipy| over the first designs: peak_displacement "
          f"{diff[:, 0].max():.2e} m, settling_time {np.nanmax(diff[:, 1]):.2e} s, "
          f"rms_acceleration {diff[:, 2].max():.2e} m/s² (RK45 tolerance-limited)")


if __name__ == "__main__":
    main()

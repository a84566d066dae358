"""Operating conditions in the kernel: sweeps with road variables against the same sweep on one road.

Quarter car (configs/quarter_car.toml: 5 s at 1 ms), Latin hypercubes of
spring stiffness (8–60 kN/m) and damping (0.3–6 kN s/m), metrics
peak_displacement, rms_acceleration (and settling_time on the bump), 2
worker threads:

- on the 5 cm bump: without road variables (one road for every design),
  with ``road.speed`` (4–30 m/s) and with ``road.height`` (2–8 cm) +
  ``road.length`` (1–3 m): every design on its own road inside the kernel;
- on an ISO 8608 class C road at 20 m/s: without road variables and with
  ``road.speed`` (5–30 m/s) + ``road.roughness`` (Gd(n0) 16e-6 … 256e-6 m³).

Each rate is the evaluation of the plan (``Sweep.evaluate``: kernel, contexts
and metrics), the fixed-road and road-variable sweeps interleaved
``--repeats`` times in this process (the same machine load on both sides);
the medians and the ratio are printed (target: >= 50 %). Then the whole
``susopt.sweep`` call of ``--conditions`` designs with ``road.speed``: the
plan, the conditions study (every design again at five speeds, for the best
design per speed and over the worst speed) and the sensitivities. Run:
``python benchmarks/bench_sweep_conditions.py``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

import susopt
from susopt.jobs.sweep import evaluate, spec as sweep_spec

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "quarter_car.toml"
ISO_ROAD = '[road]\nkind = "iso8608"\nclass = "C"\nspeed = 20.0\n\n'
SWEEP = """
[sweep]
method = "lhs"
samples = {n}
seed = 1
chunk = 4096
metrics = {metrics}
[sweep.variables]
spring_stiffness = {{ min = 8000.0, max = 60000.0 }}
damping = {{ min = 300.0, max = 6000.0 }}
{extra}
"""
CASES = {
    "bump, one road": ("bump", ""),
    "bump, road.speed": ("bump", '"road.speed" = { min = 4.0, max = 30.0 }'),
    "bump, road.height + road.length": ("bump", '"road.height" = { min = 0.02, max = 0.08 }\n'
                                                '"road.length" = { min = 1.0, max = 3.0 }'),
    "ISO 8608 C, one road": ("iso", ""),
    "ISO 8608 C, road.speed + road.roughness": ("iso", '"road.speed" = { min = 5.0, max = 30.0 }\n'
                                                      '"road.roughness" = { min = 16e-6, max = 256e-6 }'),
}
PAIRS = [("bump, road.speed", "bump, one road"), ("bump, road.height + road.length", "bump, one road"),
         ("ISO 8608 C, road.speed + road.roughness", "ISO 8608 C, one road")]


def config(tmp: Path, name: str, road: str, extra: str, n: int):
    text = CONFIG.read_text()
    metrics = '["peak_displacement", "rms_acceleration", "settling_time"]'
    if road == "iso":
        text = text.split("[road]")[0] + ISO_ROAD + "[simulation]" + text.split("[simulation]")[1]
        metrics = '["peak_displacement", "rms_acceleration"]'
    path = tmp / f"{name.replace(' ', '_').replace(',', '').replace('+', 'and')}.toml"
    path.write_text(text + textwrap.dedent(SWEEP.format(n=n, metrics=metrics, extra=extra)))
    return susopt.load(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=8192)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--conditions", type=int, default=2000, help="designs of the whole susopt.sweep with road.speed")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sweeps, rows = {}, {}
        for name, (road, extra) in CASES.items():
            cfg = config(tmp, name, road, extra, args.designs)
            sweeps[name] = evaluate.Sweep(cfg, threads=args.workers)  # builds (compiled kernels cached on disk)
            rows[name] = sweep_spec.section(cfg).plan.rows(0, args.designs)
            sweeps[name].evaluate(rows[name][:64])
        rates = {name: [] for name in CASES}
        for _ in range(args.repeats):
            for name, sweep in sweeps.items():
                t0 = time.perf_counter()
                sweep.evaluate(rows[name])
                rates[name].append(args.designs / (time.perf_counter() - t0))
        whole = config(tmp, "whole", "bump", CASES["bump, road.speed"][1], args.conditions)
        t0 = time.perf_counter()
        result = susopt.sweep(whole, workers=args.workers)
        total = time.perf_counter() - t0
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"quarter car, 5 s at 1 ms, {args.designs:,} LHS designs, {args.workers} worker threads, "
          f"{sweeps['bump, one road'].kernel.lanes} designs per vector, load average {load:.1f}")
    for name in CASES:
        print(f"  {name:42s} {np.median(rates[name]):9,.0f} designs/s (median of {args.repeats})")
    for varied, fixed in PAIRS:
        ratio = np.median(np.array(rates[varied]) / np.array(rates[fixed]))
        print(f"  {varied:42s} {100 * ratio:5.1f} % of the one-road rate (target >= 50 %)")
    study = result.conditions
    print(f"whole susopt.sweep, {args.conditions:,} designs with road.speed: {total:.2f} s "
          f"({args.conditions / total:,.0f} designs/s): plan {result.elapsed:.2f} s ({result.rate:,.0f}/s), "
          f"conditions study {study.elapsed:.2f} s ({len(study.designs):,} designs x {len(study.levels)} speeds)")


if __name__ == "__main__":
    main()

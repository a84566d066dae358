"""The work estimates of ``susopt.config.budget`` against measured runs.

Two parts:

1. ``--costs``: the per-operation costs of ``budget.COSTS`` measured on this
   machine (rollouts of every config's model on CasADi's VM and compiled, the
   growth of a rollout's graph with the horizon, road sampling, CSV writing);
2. (default) every command on the shipped configs and on longer variants of
   them, each in a fresh process with an empty compile cache, its result
   saved: the estimated seconds and bytes beside the measured wall time (of
   the call and the save; not the import) and peak resident memory.

The estimates are meant to tell a ten-second job from a thirty-minute one
(the budget refuses beyond 10 minutes by default); the ratio column says how
close they come. Run: ``python benchmarks/bench_budget.py [--costs]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

JOB = textwrap.dedent("""
    import json, resource, sys, tempfile, time, warnings
    from pathlib import Path
    warnings.simplefilter("ignore")
    import susopt
    from susopt.config import budget
    command, path = sys.argv[1], sys.argv[2]
    estimates = []
    real_check = budget.check
    def record(work, *args, **kwargs):
        estimates.append((work.seconds, work.nbytes))
        return real_check(work, *args, **kwargs)
    budget.check = record
    t0 = time.perf_counter()
    if command == "identify":
        from susopt.jobs.identify import identify
        result = identify(path)
    elif command == "export":
        result = susopt.export(path, sys.argv[3])
    else:
        result = getattr(susopt, command)(path)
    with tempfile.TemporaryDirectory() as out:
        result.save(Path(out) / "out")  # the command writes its files too (what the CLI does)
    wall = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"estimate": [sum(e[0] for e in estimates), max([e[1] for e in estimates] or [0])],
                      "wall": wall, "rss": rss}))
""")


def variant(name: str, replace: dict[str, str], folder: Path) -> Path:
    """A copy of configs/``name``.toml with text replacements (in the config's folder for relative data)."""
    text = (ROOT / "configs" / f"{name}.toml").read_text()
    for old, new in replace.items():
        assert old in text, (name, old)
        text = text.replace(old, new)
    path = folder / f"{name}_{abs(hash(tuple(replace.items()))) % 10**6}.toml"
    path.write_text(text.replace('"../tests/', f'"{ROOT}/tests/'))
    return path


def cases(folder: Path) -> list[tuple[str, Path, list[str]]]:
    configs = ROOT / "configs"
    long_qc = variant("quarter_car", {"t_end = 5.0 ": "t_end = 60.0 "}, folder)
    return [
        ("simulate", configs / "quarter_car.toml", []),
        ("simulate", configs / "full_car.toml", []),
        ("simulate", variant("quarter_car", {"t_end = 5.0 ": "t_end = 300.0 "}, folder), []),
        ("validate", configs / "quarter_car.toml", []),
        ("validate", long_qc, []),
        ("validate", configs / "bmw_e90_front_corner.toml", []),
        ("validate", configs / "half_car.toml", []),
        ("tune", configs / "quarter_car.toml", []),
        ("tune", configs / "tune_skyhook.toml", []),
        ("sweep", configs / "sweep_quarter_car.toml", []),
        ("sweep", variant("sweep_quarter_car", {"t_end = 5.0 ": "t_end = 50.0 "}, folder), []),
        ("control", configs / "control_quarter_car.toml", []),
        ("control", variant("control_quarter_car", {"t_end = 4.0 ": "t_end = 30.0 "}, folder), []),
        ("identify", configs / "identify_mr_damper.toml", []),
        ("export", configs / "control_mpc_kit.toml", ["mpc_no_preview"]),
    ]


def measure(folder: Path) -> None:
    print(f"{'command':9s} {'config':34s} {'estimate s':>10s} {'wall s':>8s} {'ratio':>6s} "
          f"{'est MB':>8s} {'peak MB':>8s}")
    for command, path, extra in cases(folder):
        with tempfile.TemporaryDirectory() as cache:
            proc = subprocess.run([sys.executable, "-c", JOB, command, str(path), *extra], cwd=ROOT,
                                  capture_output=True, text=True, check=False, env={**__import__("os").environ,
                                                                       "SUSOPT_CACHE": cache})
        if proc.returncode:
            print(f"{command:9s} {path.stem:34s} failed: {proc.stderr.strip().splitlines()[-1]}")
            continue
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        (est, nbytes), wall, rss = row["estimate"], row["wall"], row["rss"]
        print(f"{command:9s} {path.stem[:34]:34s} {est:10.1f} {wall:8.1f} {est / wall:6.2f} "
              f"{nbytes / 2**20:8.0f} {rss / 2**20:8.0f}")


def costs() -> None:
    """Per-operation costs of rollouts on this machine (compare ``budget.COSTS``)."""
    import resource
    import warnings
    warnings.simplefilter("ignore")
    import susopt
    from susopt.config import budget
    from susopt.sim.integrate import rollout, stage_times
    from susopt.sim.simulation import Simulation
    print(f"{'config':24s} {'ops':>6s} {'inputs':>6s} {'vm ns/op':>9s} {'C ns/op':>8s} "
          f"{'build us/input':>14s} {'graph B/step':>12s} {'road us/sample':>14s}")
    for name in ("sdof", "quarter_car", "half_car", "full_car", "bmw_e90_front_corner"):
        config = susopt.load(ROOT / "configs" / f"{name}.toml")
        step = budget.model_step(config.model, config.method)
        n = 50_000
        per = {}
        for compiled in (False, True):
            sim = Simulation(config.model, config.excitation, n * config.dt, config.dt, config.method,
                             compile=compiled, params=config.params)
            sim.run()
            t0 = time.perf_counter()
            sim.run()
            per[compiled] = (time.perf_counter() - t0) / n / (step.ops + step.out_ops)
        r0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        t0 = time.perf_counter()
        rollout(config.model, 200_000, config.method)
        build = time.perf_counter() - t0
        graph = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - r0) * 1024 / 200_000
        times = stage_times(sim.t[:-1], sim.dt).ravel()
        t0 = time.perf_counter()
        config.model.excitation_samples(config.excitation, times, config.params)
        road = (time.perf_counter() - t0) / (times.size * max(1, config.model.w.numel() // 2))
        print(f"{name:24s} {step.ops:6d} {step.inputs:6d} {per[False] * 1e9:9.1f} {per[True] * 1e9:8.2f} "
              f"{build / 200_000 / step.inputs * 1e6:14.2f} {graph:12.0f} {road * 1e6:14.3f}")
    import numpy as np
    import pandas as pd
    frame = pd.DataFrame(np.random.default_rng(0).normal(size=(200_000, 20)))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        frame.to_csv(Path(tmp) / "x.csv", index=False)
        print(f"csv: {(time.perf_counter() - t0) / frame.size * 1e6:.2f} us per value")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--costs", action="store_true", help="measure the per-operation costs instead")
    args = ap.parse_args()
    if args.costs:
        costs()
    else:
        with tempfile.TemporaryDirectory() as tmp:
            measure(Path(tmp))

"""Design under uncertainty: the cost of the Monte-Carlo check and of a robust tune.

1. Monte-Carlo check: 10,000 samples of the default quarter car
   (configs/quarter_car.toml: 5 s at 1 ms, RK4) with three uncertain
   parameters (sprung mass 10 %, damping 5 %, tyre stiffness uniform),
   evaluated with :func:`susopt.analysis.montecarlo.evaluate` (the batch
   kernel, built once per check, and the first-order moments) at two designs
   (baseline and tuned) on three metrics: what a tune under
   ``[tune.uncertainty]`` adds. Against what a user would otherwise write: a
   loop of :meth:`Simulation.run` (the compiled single rollout) with
   ``Trajectory.metrics``, timed on 200 samples and scaled to 2 × 10,000.
2. Robust tune: ``robust = "worst"`` with two uncertain parameters (sprung
   mass 10 %, the damping's own 5 % tolerance; five sigma points) and
   ``robust = "moments"`` (mean + 2 sigma, the sensitivity-augmented rollout)
   against the nominal tune of the same objective and box (rms acceleration,
   travel limit), the Monte-Carlo check left out of both (``samples = 2``: the
   tune's own cost). Each is timed after a warm-up (compile cache), best of two.

Run: ``python benchmarks/bench_uncertainty.py`` (about two minutes).
"""

from __future__ import annotations

import time
from pathlib import Path

import susopt
from susopt.analysis import montecarlo
from susopt.analysis.uncertainty import Population, Spread

ROOT = Path(__file__).resolve().parents[1]
TUNE = """
[tune]
objective = "rms_acceleration"
{robust}
[tune.variables]
spring_stiffness = [10000.0, 60000.0]
damping = [300.0, 6000.0]
[tune.constraints]
max_suspension_travel = 0.06
[tune.uncertainty]
sprung_mass = {{ std = "10%" }}
damping = {{ std = "5%" }}
samples = 2
"""


def best_of(fn, runs=2) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def monte_carlo(config) -> None:
    population = Population((Spread("sprung_mass", relative=0.1), Spread("damping", relative=0.05),
                             Spread("tire_stiffness", "uniform", low=170000.0, high=210000.0)))
    metrics = ("rms_acceleration", "max_suspension_travel", "max_tire_load_ratio")
    sim = config.simulation(compile=False)
    designs = {"baseline": {}, "tuned": {"spring_stiffness": 20000.0, "damping": 1500.0}}

    def check():
        montecarlo.evaluate(sim, config.params, designs, population, 10_000, 1, metrics,
                            {"max_suspension_travel": 0.05}, {}, config.band)

    check()  # warm-up: the kernel's compile cache
    kernel = best_of(check)
    single = config.simulation()
    rows = population.sample(config.params, 200, 1)
    t0 = time.perf_counter()
    for row in rows:
        single.run({**config.params, **dict(zip(population.names, row))}).metrics(config.band)
    loop = (time.perf_counter() - t0) / 200 * 20_000
    print(f"Monte-Carlo check, 10,000 samples x {sim.n_steps} steps at 2 designs: {kernel:.2f} s; loop of "
          f"Simulation.run {loop:.1f} s (scaled from 200): {loop / kernel:.0f}x")


def robust_tune() -> None:
    base = (ROOT / "configs/quarter_car.toml").read_text().split("# susopt tune:")[0]
    times = {}
    for name, robust in (("nominal", ""), ("worst", 'robust = "worst"'), ("moments", 'robust = "moments"')):
        path = Path("/tmp") / f"bench_uncertainty_{name}.toml"
        path.write_text(base + TUNE.format(robust=robust))
        susopt.tune(path)  # warm-up
        times[name] = best_of(lambda path=path: susopt.tune(path))
    for name in ("worst", "moments"):
        print(f"robust tune ({name}, 2 uncertain parameters) {times[name]:.2f} s, nominal {times['nominal']:.2f} s: "
              f"{times[name] / times['nominal']:.2f}x")


if __name__ == "__main__":
    monte_carlo(susopt.load(ROOT / "configs/quarter_car.toml"))
    robust_tune()

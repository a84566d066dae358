"""A pure peak tune converges: IPOPT ends in Solve_Succeeded from every start
(the epigraph has one smooth row per sample; the active set of rows grows
until the re-simulated peaks lie in it), on several cars, bumps and boxes,
and the result is no worse than a grid search of the plain metric."""

from __future__ import annotations

import numpy as np
import pytest

import susopt

QC = open("configs/quarter_car.toml").read().split("[tune]")[0]
SHORT = QC.replace("speed = 10.0", "speed = 20.0").replace("length = 2.0", "length = 0.5")
HALF = open("configs/half_car.toml").read()

CASES = {
    "quarter car, stiff box": (QC, {"spring_stiffness": [20000.0, 60000.0], "damping": [300.0, 6000.0]}, {}),
    "quarter car, tyre box": (QC, {"damping": [300.0, 6000.0], "tire_stiffness": [100000.0, 300000.0]}, {}),
    "short fast bump, travel limit": (SHORT, {"spring_stiffness": [10000.0, 60000.0], "damping": [300.0, 6000.0]},
                                      {"max_suspension_travel": 0.045}),
    "half car": (HALF, {"front_damping": [500.0, 6000.0], "rear_damping": [500.0, 6000.0]}, {}),
}


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if "tyre" in c or "short" in c else c for c in CASES])
def test_peak_tune_converges_from_every_start(tmp_path, case):
    text, box, limits = CASES[case]
    path = tmp_path / "case.toml"
    path.write_text(text)
    config = susopt.load(path)
    result = susopt.tune(config, spec={"objective": "peak_displacement", "variables": box,
                                       "constraints": limits, "samples": 9, "starts": 2})
    assert result.status == "optimal"
    assert all(s["status"] == "Solve_Succeeded" for s in result.starts), result.starts
    sim = config.simulation()
    names = list(box)
    best = np.inf
    for a in np.linspace(*box[names[0]], 9):
        for b in np.linspace(*box[names[1]], 9):
            m = sim.run({**config.params, names[0]: a, names[1]: b}).metrics()
            if all(m[k] <= v for k, v in limits.items()):
                best = min(best, m["peak_displacement"])
    assert result.tuned["peak_displacement"] <= best * (1 + 1e-9)

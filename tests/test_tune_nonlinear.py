"""Tuning the shipped nonlinear corners (tables, end stops, tyre lift-off):
the NLP on the smoothed twin (a homotopy in the kink rounding), every start
ending in IPOPT's optimal status, the reported design re-simulated on the
exact model and checked against a brute-force grid over the box; candidate
scoring through the sweep kernel equal to plain runs; ``[tune.solver]``; the
status vocabulary and exit 3."""

from __future__ import annotations

import json

import numpy as np
import pytest

import susopt
from susopt.config.schema import Table
from susopt.jobs.tune.problem import CONVERGED, ScenarioProblem, TuningProblem
from susopt.jobs.tune.run import STATUSES
from susopt.jobs.tune.spec import parse

DAMPER = {"damper.rebound_scale": [0.3, 3.0], "damper.compression_scale": [0.3, 3.0]}
BMW = "configs/bmw_e90_front_corner.toml"
HMMWV = "configs/hmmwv_front_corner.toml"
QUARTER = "configs/quarter_car.toml"
pytestmark = [pytest.mark.filterwarnings("ignore:the quarter_car model is nonlinear"),
              pytest.mark.filterwarnings("ignore:settling_time")]  # corners that do not settle in 2 s
BMW_WK = {"objective": "rms_weighted_acceleration", "variables": DAMPER,
          "constraints": {"max_suspension_travel": 0.11}}


def _problem(path, spec):
    """The tuning problem of ``spec`` (a [tune] table as a dict) on the config at ``path``."""
    config = susopt.load(path)
    sim = config.simulation()
    spec = parse(Table(spec, config.path, "tune"), config)
    kind = ScenarioProblem if spec.scenarios else TuningProblem
    return kind(sim, sim.param_dict(config.params), spec, config.band, config.path)


def _flat(metrics) -> dict:
    """metric -> value, scenario metrics as 'scenario.metric'."""
    return {f"{k}.{m}" if isinstance(v, dict) else k: x for k, v in metrics.items()
            for m, x in (v.items() if isinstance(v, dict) else [(None, v)])}


@pytest.mark.parametrize("path, spec", [
    (QUARTER, {"objective": {"peak_displacement": 1.0, "settling_time": 1.0},
               "variables": {"spring_stiffness": [10000.0, 60000.0], "damping": [300.0, 6000.0]},
               "constraints": {"max_suspension_travel": 0.06, "rms_weighted_acceleration": 2.0}}),
    (QUARTER, {"objective": "rms_acceleration", "variables": {"damping": [300.0, 6000.0], "road.height": [0.02, 0.08]},
               "constraints": {"max_tire_load_ratio": 1.0}}),
    (QUARTER, {"objective": "peak_acceleration", "variables": {"damping": [300.0, 6000.0]},
               "scenarios": [{"name": "light", "params": {"sprung_mass": 250.0}},
                             {"name": "fast", "road": {"speed": 20.0}}]}),
    (BMW, {**BMW_WK, "constraints": {"max_suspension_travel": 0.11, "max_bump_stop_force": 5000.0,
                                     "max_tire_load_ratio": 3.0}}),
    (HMMWV, {"objective": "peak_acceleration", "variables": {"damper.rebound": [2000.0, 12000.0]}}),
], ids=["linear", "road variable", "scenarios", "bmw corner", "hmmwv corner"])
def test_candidate_scoring_equals_plain_runs(path, spec):
    """The coarse search's batch scores (sweep kernel) are the metrics of one
    plain run per design, to 1e-12 (the sums' rounding differs only)."""
    problem = _problem(path, spec)
    Z = problem.candidates()
    batch = problem.evaluate_many(Z)
    for z, got in zip(Z, batch):
        want = _flat(problem.evaluate(problem.design(z))[0])
        got = _flat(got)
        assert got.keys() == want.keys()
        np.testing.assert_allclose([got[k] for k in want], list(want.values()), rtol=1e-12, atol=1e-12)


def _grid_best(path, spec, n):
    """(best objective, design) of a plain n × n grid over the box among the
    designs meeting every limit (the brute-force reference)."""
    config = susopt.load(path)
    sim = config.simulation()
    (a, (alo, ahi)), (b, (blo, bhi)) = spec["variables"].items()
    best = (np.inf, None)
    for x in np.linspace(alo, ahi, n):
        for y in np.linspace(blo, bhi, n):
            m = sim.run({**config.params, a: x, b: y}).metrics()
            if all(m[k] <= v for k, v in spec.get("constraints", {}).items()) and m[spec["objective"]] < best[0]:
                best = (m[spec["objective"]], (x, y))
    return best


def _check_against_grid(path, spec, n):
    """The tune ends optimal from every start, on the smoothed NLP; its design
    re-simulated on the exact model meets every limit (to 1e-9) and is no worse than
    the best grid design by more than 0.5 % (and not better than it by more
    than the grid's resolution allows: within 2 %)."""
    config = susopt.load(path)
    result = susopt.tune(config, spec=spec)
    assert result.status == "optimal" and result.solver_status in CONVERGED
    assert all(s["converged"] for s in result.starts), [s["status"] for s in result.starts]
    assert result.solver["smoothing"][-1] > 0 and "exact model" in result.solver["model"]
    again = config.simulation().run({**config.params, **result.variables}).metrics()
    for m, limit in spec.get("constraints", {}).items():
        # IPOPT's constraint tolerance (a polished design): within 1e-9, as tests/test_nonlinear.py
        assert again[m] <= limit * (1 + 1e-9) and result.constraints[m]["value"] == again[m]
    tuned = again[spec["objective"]]
    assert tuned == result.tuned[spec["objective"]]
    grid, _ = _grid_best(path, spec, n)
    assert tuned <= grid * (1 + 5e-3) and tuned >= grid * (1 - 2e-2), (tuned, grid)


def test_bmw_weighted_comfort_tune_converges_and_beats_the_grid():
    """The issue's case: Wk-weighted RMS comfort of the BMW E90 corner
    (degressive damper table, both stops, lift-off) over its 10 cm bump under
    travel <= 0.11 m, damper scales in [0.3, 3]: every start Solve_Succeeded
    (before the smoothed NLP: all at the iteration limit)."""
    _check_against_grid(BMW, BMW_WK, 13)


@pytest.mark.slow
@pytest.mark.parametrize("path, spec", [
    (BMW, {"objective": "peak_acceleration", "variables": DAMPER, "constraints": {"max_suspension_travel": 0.11}}),
    (BMW, {"objective": "max_suspension_travel", "variables": DAMPER,
           "constraints": {"rms_weighted_acceleration": 2.6}}),
    ("configs/bmw_e90_laden.toml", {"objective": "rms_weighted_acceleration", "variables": DAMPER,
                                    "constraints": {"max_suspension_travel": 0.115}}),
    (HMMWV, {"objective": "rms_weighted_acceleration",
             "variables": {"damper.rebound": [2000.0, 12000.0], "damper.compression": [1000.0, 8000.0]},
             "constraints": {"max_suspension_travel": 0.2}}),
], ids=["bmw peak", "bmw travel under comfort", "bmw laden", "hmmwv"])
def test_nonlinear_tunes_converge_and_beat_the_grid(path, spec):
    _check_against_grid(path, spec, 25)


def test_solver_iteration_limit_is_not_converged_exit_3(write_toml, run_cli, tmp_path):
    """[tune.solver] reaches IPOPT: one iteration per solve cannot converge;
    the design meets the limits, so the status is not_converged, exit 3,
    every file written, IPOPT's own status beside it."""
    text = open(QUARTER).read().split("[tune]")[0]
    path = write_toml(text + """
[tune]
objective = "peak_displacement"
starts = 1
[tune.variables]
damping = [300.0, 6000.0]
[tune.constraints]
max_suspension_travel = 0.2
[tune.solver]
max_iter = 1
""")
    code, _, err = run_cli("tune", path)
    assert code == 3 and "not_converged" in err and "Maximum_Iterations_Exceeded" in err
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["status"] == "not_converged" and result["solver_status"] == "Maximum_Iterations_Exceeded"
    assert result["starts"][0]["iterations"] == 1
    assert (tmp_path / "out" / "comparison.png").stat().st_size > 0
    # the report's status badge: amber (the limits hold, the solve stopped short), not red
    assert '<span class="badge warn">not_converged</span>' in (tmp_path / "out" / "report.html").read_text()


def test_limited_memory_hessian_finds_the_same_design():
    """hessian = "limited-memory" (IPOPT's L-BFGS) tunes to the exact Hessian's design."""
    spec = {"objective": "peak_displacement", "variables": {"damping": [500.0, 4000.0]}, "samples": 5,
            "starts": 1, "constraints": {"max_suspension_travel": 0.06}}
    config = susopt.load(QUARTER)
    exact = susopt.tune(config, spec=spec)
    lbfgs = susopt.tune(config, spec={**spec, "solver": {"hessian": "limited-memory", "tol": 1e-8}})
    assert exact.status == lbfgs.status == "optimal" and exact.status in STATUSES
    assert lbfgs.variables["damping"] == pytest.approx(exact.variables["damping"], rel=1e-5)


@pytest.mark.parametrize("solver, key, message", [
    ('hessian = "bfgs"', "tune.solver.hessian", "exact"),
    ("max_iter = 0", "tune.solver.max_iter", "between 1 and 100000"),
    ("tol = 0.0", "tune.solver.tol", "(0, 1)"),
    ("maxiter = 5", "tune.solver.maxiter", "unknown key"),
])
def test_bad_solver_table_exit_2(write_toml, run_cli, solver, key, message):
    text = open(QUARTER).read().split("[tune]")[0]
    path = write_toml(text + f"""
[tune]
objective = "peak_displacement"
[tune.variables]
damping = [300.0, 6000.0]
[tune.solver]
{solver}
""")
    code, _, err = run_cli("tune", path)
    assert code == 2 and key in err and message in err, err

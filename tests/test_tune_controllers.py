"""susopt tune of controller parameters (susopt.jobs.tune.closed_loop).

References are independent of the tuner: closed loops built here from
scratch (``susopt.controllers.skyhook``, ``MPC``, ``LQR``) and run with
:meth:`ClosedLoop.run`, measured with :meth:`ClosedLoopRun.metrics`; central finite
differences of those runs for the sensitivities; 60-point gain grids,
refined locally, for optimality.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import susopt
from susopt import cli
from susopt.controllers import LQR, MPC, ClosedLoop, skyhook
from susopt.jobs.tune import run as tuning, spec as tune_spec
from susopt.metrics.limits import Limit

SKYHOOK = "configs/tune_skyhook.toml"
GAIN = "controllers.skyhook.gain"
BOX = (500.0, 20000.0)


@pytest.fixture(scope="module")
def config():
    return susopt.load(SKYHOOK)


@pytest.fixture(scope="module")
def plain(config):
    """Metrics of an active skyhook of gain g built from scratch (no tuner code)."""
    ctrl = skyhook(semi_active=False, gain=3000.0, force_limit=2500.0)
    loop = ClosedLoop(ctrl, config.simulation(compile=False), config.params)

    def run(gain, trajectory=False):
        ctrl.set_parameters({"sky_gain": float(gain)})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = loop.run()
            return (result.metrics(config.band), result) if trajectory else result.metrics(config.band)
    return run


def _grid(plain, lo, hi, n, score):
    gains = np.linspace(lo, hi, n)
    values = np.array([score(plain(g)) for g in gains])
    return gains, values


def _refined(plain, gains, values, score, rounds=3):
    """The grid minimum refined by nested 11-point grids around it."""
    k = int(np.argmin(values))
    best, half = values[k], gains[1] - gains[0]
    centre = gains[k]
    for _ in range(rounds):
        g, v = _grid(plain, max(BOX[0], centre - half), min(BOX[1], centre + half), 11, score)
        k = int(np.argmin(v))
        if v[k] < best:
            best, centre = v[k], g[k]
        half = g[1] - g[0]
    return best


def _feasible_peak(limits):
    def score(m):
        ok = all(m[k] <= lim for k, lim in limits.items())
        return m["peak_displacement"] if ok else np.inf
    return score


# -- derivatives ----------------------------------------------------------------------

def test_closed_loop_sensitivities_match_finite_differences(config, plain):
    """The NLP's outputs and their first/second derivatives in the gain equal
    the plain closed loop and its central differences."""
    spec = tune_spec.section(config)
    ctrl = next(c for c in susopt.controllers.section(config) if c.name == "skyhook")
    from susopt.jobs.tune.closed_loop import ClosedLoopProblem
    problem = ClosedLoopProblem(config.simulation(compile=False), config.params, spec, config.band, "t", ctrl)
    base, traj = problem.evaluate(problem.params, full=True)
    problem.set_scales(base, [base])
    problem.set_fine([traj])
    nlp = problem.nlp
    rollout, lo, hi = nlp._rollout, *BOX
    gain, h = 4000.0, 2.0
    q = nlp._parameter_vector(None)
    q[nlp._idx] = lo
    Y, JY, HY = (np.array(a) for a in rollout(q + nlp.D[:, 0] * (gain - lo) / (hi - lo)))
    rows = [problem.model.output_names[i] for i in sorted({problem.model.output_index(o) for m in problem.metrics
            for o in problem.model.roles[{"peak_displacement": "displacement", "settling_time": "displacement",
                                           "max_force": "force"}[m]]})]
    y = lambda g: np.array([plain(g, trajectory=True)[1].trajectory.output(r) for r in rows])  # noqa: E731
    y0, yp, ym = y(gain), y(gain + h), y(gain - h)
    scale = hi - lo  # d/dz = (upper - lower) d/dgain
    assert np.abs(Y - y0).max() <= 1e-12 * np.abs(y0).max()
    d1 = scale * (yp - ym) / (2 * h)
    d2 = scale ** 2 * (yp - 2 * y0 + ym) / h ** 2
    for exact, fd in ((JY, d1), (HY, d2)):
        # central differences, h = 2 N s/m: O(h²) truncation (measured ~1e-7 relative, scaling as h²
        # from h = 1 to 4), round-off ~ eps·|y|/h² ~ 1e-12 for the second difference
        assert np.abs(exact - fd).max() <= 1e-5 * np.abs(exact).max()


# -- skyhook gain: CLI, optimality, constraints ---------------------------------------------

def test_cli_tunes_skyhook_gain_no_worse_than_grid(tmp_path, plain, capsys):
    """`susopt tune configs/tune_skyhook.toml`: exit 0, the outputs, the reported
    numbers equal an independent re-run, and the tuned gain beats a 60-point
    grid of the constrained problem without beating its refinement by > 0.5 %."""
    assert cli.main(["tune", SKYHOOK, "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    for key in ("status", "variables", "baseline", "tuned", "objective", "solver", "constraints", "starts"):
        assert key in result
    assert result["status"] == "optimal" and list(result["variables"]) == [GAIN]
    assert result["solver"]["name"] == "ipopt" and result["solver"]["controller"] == "skyhook"
    gain = result["variables"][GAIN]
    again = plain(gain)
    for key in ("peak_displacement", "settling_time", "max_force", "max_suspension_travel"):
        assert result["tuned"][key] == pytest.approx(again[key], rel=1e-12)
    assert result["baseline"]["peak_displacement"] == pytest.approx(plain(3000.0)["peak_displacement"], rel=1e-12)
    frame = pd.read_csv(tmp_path / "trajectory.csv")
    assert {"t", "baseline.body_displacement", "tuned.body_displacement", "tuned.force"} <= set(frame)
    assert np.abs(frame["tuned.force"]).max() == pytest.approx(again["max_force"], rel=1e-12)
    assert (tmp_path / "comparison.png").stat().st_size > 10000

    limits = {"settling_time": 1.0, "max_force": 1500.0}
    assert all(result["constraints"][k]["value"] <= v * (1 + 1e-6) for k, v in limits.items())
    score = _feasible_peak(limits)
    gains, values = _grid(plain, *BOX, 60, score)
    tuned = result["tuned"]["peak_displacement"]
    assert tuned <= values.min() * (1 + 1e-9)
    assert tuned >= _refined(plain, gains, values, score) * (1 - 0.005)
    assert result["tuned"]["settling_time"] == pytest.approx(1.0, abs=1e-6)  # the limit binds
    assert "controllers.skyhook.gain" in capsys.readouterr().err


def test_interior_optimum_of_weighted_objective(config, plain):
    """Peak + settling time (each / baseline): an interior optimum (the
    stiffer skyhook creeps back slower); no worse than the grid."""
    spec = dataclasses.replace(tune_spec.section(config), objective={"peak_displacement": 1.0, "settling_time": 1.0},
                               constraints={}, starts=1, samples=25)
    result = tuning.tune(config, spec=spec)
    base = plain(3000.0)

    def score(m):
        return m["peak_displacement"] / base["peak_displacement"] + m["settling_time"] / base["settling_time"]
    gains, values = _grid(plain, *BOX, 60, score)
    assert result.objective["tuned"] == pytest.approx(score(plain(result.variables[GAIN])), rel=1e-12)
    assert result.objective["tuned"] <= values.min() * (1 + 1e-9)
    assert result.objective["tuned"] >= _refined(plain, gains, values, score) * (1 - 0.005)
    assert BOX[0] + 100 < result.variables[GAIN] < BOX[1] - 100


def test_force_limit_constraint_feasible_on_resimulation(config, plain):
    spec = dataclasses.replace(tune_spec.section(config), constraints={"max_force": Limit(upper=800.0)}, starts=1, samples=25)
    result = tuning.tune(config, spec=spec)
    again = plain(result.variables[GAIN])
    assert result.feasible and result.status == "optimal"
    assert again["max_force"] <= 800.0 * (1 + 1e-6)
    assert again["max_force"] >= 800.0 * (1 - 1e-4)  # active: the peak falls with the gain
    assert result.tuned["peak_displacement"] == pytest.approx(again["peak_displacement"], rel=1e-12)


def test_infeasible_limit_exits_3_naming_the_constraint(tmp_path, capsys):
    text = Path(SKYHOOK).read_text().replace("max_force = 1500.0", "max_force = 50.0")
    text = text.replace('objective = "peak_displacement"', 'objective = "peak_displacement"\nstarts = 1')
    path = tmp_path / "infeasible.toml"
    path.write_text(text)
    assert cli.main(["tune", str(path), "--out", str(tmp_path / "out")]) == 3
    err = capsys.readouterr().err
    assert "tune.constraints.max_force" in err and "violated" in err
    assert json.loads((tmp_path / "out" / "result.json").read_text())["status"] == "infeasible"


# -- derivative-free: MPC and LQR weights -------------------------------------------------

def test_mpc_weights_outer_loop_improves():
    """Nelder–Mead over log-weights improves the objective over the config's
    weights, within its evaluation budget, feasible; the reported numbers are
    those of an MPC built from scratch with the tuned weights."""
    config = susopt.load("configs/tune_mpc.toml")
    result = tuning.tune(config)
    spec = tune_spec.section(config)
    assert result.solver["name"] == "nelder-mead"
    assert result.objective["tuned"] < 0.9 * result.objective["baseline"]
    assert 0 < result.solver["evaluations"] <= spec.max_evaluations * spec.starts
    assert all(0 < s["evaluations"] <= spec.max_evaluations for s in result.starts)
    assert result.solver["closed_loop_runs"] >= result.solver["evaluations"] + spec.samples
    assert result.feasible
    weights = {**susopt.controllers.section(config)[0].weights,
               **{k.rsplit(".", 1)[1]: v for k, v in result.variables.items()}}
    mpc = MPC(dt=0.01, horizon=15, weights=weights, force_limit=2500.0, travel_limit=0.08)
    run = ClosedLoop(mpc, config.simulation(compile=False), config.params).run()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        metrics = run.metrics(config.band)
    for key in ("peak_displacement", "rms_weighted_acceleration", "max_suspension_travel"):
        assert result.tuned[key] == pytest.approx(metrics[key], rel=1e-9)
    assert metrics["max_suspension_travel"] <= 0.06 * (1 + 1e-6)


def test_mpc_qp_rebuilt_only_when_weights_change():
    config = susopt.load("configs/tune_mpc.toml")
    from susopt.jobs.tune.closed_loop import ClosedLoopProblem
    ctrl = susopt.controllers.section(config)[0]
    problem = ClosedLoopProblem(config.simulation(compile=False), config.params, tune_spec.section(config), config.band,
                      "t", ctrl)
    tuned = problem.controller  # a copy: the config's controller keeps its weights
    first = tuned.solver
    problem.apply({})  # baseline weights: nothing rebuilt
    assert tuned.solver is first
    problem.apply({"controllers.mpc.weights.suspension_travel": 2.0e4})
    assert tuned.solver is not first and tuned.weights["suspension_travel"] == 2.0e4
    assert ctrl.weights["suspension_travel"] == 1.0e4


LQR_CONFIG = """
[model]
kind = "quarter_car"
[road]
kind = "bump"
height = 0.05
length = 2.0
speed = 10.0
start = 0.3
[simulation]
t_end = 2.0
[controllers.lqr]
force_limit = 2500.0
[controllers.lqr.weights]
body_acceleration = 1.0
suspension_travel = 1.0e4
tire_deflection = 1.0e5
force = 1.0e-6
[tune]
objective = "peak_displacement"
samples = 5
starts = 1
max_evaluations = 20
[tune.variables]
"controllers.lqr.weights.force" = [1.0e-8, 1.0e-4]
[tune.constraints]
max_force = 1200.0
"""


def test_lqr_weight_derivative_free(tmp_path):
    path = tmp_path / "lqr.toml"
    path.write_text(LQR_CONFIG)
    config = susopt.load(path)
    result = tuning.tune(config)
    assert result.solver["name"] == "nelder-mead" and result.feasible
    assert result.objective["tuned"] < result.objective["baseline"]
    r = result.variables["controllers.lqr.weights.force"]
    lqr = LQR(dt=0.01, weights={"body_acceleration": 1.0, "suspension_travel": 1.0e4, "tire_deflection": 1.0e5,
                                "force": r}, force_limit=2500.0)
    metrics = ClosedLoop(lqr, config.simulation(compile=False), config.params).run().metrics(config.band)
    assert result.tuned["peak_displacement"] == pytest.approx(metrics["peak_displacement"], rel=1e-12)
    assert metrics["max_force"] <= 1200.0 * (1 + 1e-6)


# -- config errors -----------------------------------------------------------------------

@pytest.mark.parametrize("old, new, message", [
    (GAIN, "controllers.skyhok.gain", "did you mean `skyhook`"),
    (GAIN, "controllers.skyhook.gian", "did you mean `gain`"),
    (GAIN, "controllers.skyhook", "controllers.<name>.<parameter>"),
    ('"controllers.skyhook.gain" = [500.0, 20000.0]', '"controllers.skyhook.gain" = [-1.0, 20000.0]', ">= 0"),
    ('"controllers.skyhook.gain" = [500.0, 20000.0]',
     '"controllers.skyhook.gain" = [500.0, 20000.0]\ndamping = [300.0, 6000.0]', "cannot be tuned together"),
    ("max_force = 1500.0", "max_forse = 1500.0", "did you mean `max_force`"),
])
def test_bad_controller_variables_are_one_line_errors(tmp_path, capsys, old, new, message):
    path = tmp_path / "bad.toml"
    text = Path(SKYHOOK).read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    assert cli.main(["tune", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert "tune.variables" in err or "tune.constraints" in err


def test_weight_names_of_lqr_get_did_you_mean(tmp_path, capsys):
    path = tmp_path / "lqr.toml"
    path.write_text(LQR_CONFIG.replace("weights.force", "weights.forse"))
    assert cli.main(["tune", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "did you mean `weights.force`" in err and len(err.splitlines()) == 1


def test_python_api_with_controller_objects(config, plain):
    """``susopt.tune(simulation=..., spec={...}, controllers=[...])`` without a
    config file; the caller's controller keeps its gain."""
    ctrl = skyhook("sky", semi_active=False, gain=3000.0, force_limit=2500.0)
    spec = {"objective": "peak_displacement", "samples": 9, "starts": 1,
            "variables": {"controllers.sky.gain": [500.0, 20000.0]}, "constraints": {"max_force": 800.0}}
    result = susopt.tune(simulation=config.simulation(), params=config.params, spec=spec, controllers=[ctrl])
    assert result.feasible and result.solver["controller"] == "sky"
    assert result.tuned["peak_displacement"] == pytest.approx(
        plain(result.variables["controllers.sky.gain"])["peak_displacement"], rel=1e-12)
    assert ctrl.sky_gain == 3000.0


def test_weights_of_every_mpc_term_are_tunable_and_rebuild_the_qp():
    """A force_rate weight (a term beyond the outputs and the force) is a
    tunable variable like the others; setting it rebuilds the QP."""
    from susopt.jobs.tune.closed_loop import ClosedLoopProblem, tunable
    config = susopt.load("configs/control_mpc_kit.toml")
    ctrl = {c.name: c for c in susopt.controllers.section(config)}["mpc_kalman"]
    names = tunable(ctrl)
    assert {"weights.force_rate", "weights.force", "weights.body_acceleration"} <= set(names)
    from susopt.config.schema import Table
    spec = tune_spec.parse(Table({"objective": "peak_displacement", "variables": {
        "controllers.mpc_kalman.weights.force_rate": [1e-11, 1e-7]}}, "t", "tune"), config)
    problem = ClosedLoopProblem(config.simulation(compile=False), config.params, spec, config.band, "t", ctrl)
    first = problem.controller.solver
    problem.apply({"controllers.mpc_kalman.weights.force_rate": 1e-8})
    assert problem.controller.solver is not first and problem.controller.weights["force_rate"] == 1e-8
    assert ctrl.weights["force_rate"] == 1e-9

"""susopt tune: exact derivatives, exact metric formulations, optimality
against brute-force grids, constraints, infeasibility (exit 3), outputs, Pareto.

References are independent of the NLP: central finite differences of the
plain rollout (derivatives), and 60 × 60 grids of the plain metric functions
over the compiled, ``map``-vectorised rollout (optimality), refined locally.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import susopt
from susopt.jobs.tune import problem as problem_mod, spec as tune_spec
from susopt.jobs.tune.problem import TuningProblem
from susopt.metrics import registry as metrics
from susopt.sim.compile import Evaluator, compiled
from susopt.sim.sensitivity import sensitivity_rollout

BOX = {"spring_stiffness": [10000.0, 60000.0], "damping": [300.0, 6000.0]}
SECOND = {"sprung_mass": 400.0, "unsprung_mass": 40.0, "spring_stiffness": 20000.0,
          "tire_stiffness": 210000.0}
"""Second parameter set: the quarter car of an optimal skyhook/groundhook study
(Shock and Vibration 2021, article 8084343)."""
SECOND_BOX = {"spring_stiffness": [15000.0, 60000.0], "damping": [500.0, 5000.0]}


@pytest.fixture(scope="module")
def config():
    return susopt.load("configs/quarter_car.toml")


@pytest.fixture(scope="module")
def sim(config):
    return config.simulation()


_MAPPED = {}
"""Compiled mapped rollouts by batch size (the quarter car's road does not depend on its parameters)."""


def _plain(sim, params, names, points):
    """Plain peak displacement and settling time at design ``points`` (n × 2),
    by the map-vectorised compiled rollout and the plain metric functions."""
    model, n = sim.model, len(points)
    if n not in _MAPPED:
        _MAPPED[n] = (Evaluator(compiled(sim.function.map(n))), np.tile(model.initial_state[:, None], (1, n)),
                      np.zeros((1, n * sim.n_steps)), np.tile(sim.disturbance(params), (1, n)),
                      np.full((1, n), sim.dt))
    F, X0, U, W, H = _MAPPED[n]
    P = np.array([model.param_vector({**params, **dict(zip(names, pt))}) for pt in points]).T
    _, Y = F(X0, U, W, P, H)
    y = Y[model.output_index("body_displacement")].reshape(n, -1)
    ctx = sim.context(params)
    ts = metrics.settling_time(sim.t, y, ctx.final[0], ctx.amplitude[0], ctx.onset)
    return {"peak_displacement": metrics.peak(y), "settling_time": np.where(np.isnan(ts), np.inf, ts)}


@pytest.fixture(scope="module")
def grids(sim, config):
    """60 × 60 grids of both metrics for the default and the second car."""
    out = {}
    for label, params, box in (("default", config.params, BOX), ("second", {**config.params, **SECOND}, SECOND_BOX)):
        names = list(box)
        a, b = (np.linspace(*box[n], 60) for n in names)
        values = {m: np.empty((60, 60)) for m in ("peak_displacement", "settling_time")}
        for i, x in enumerate(a):
            row = _plain(sim, params, names, np.column_stack([np.full(60, x), b]))
            for m in values:
                values[m][i] = row[m]
        out[label] = (params, box, a, b, values)
    return out


def _refined(sim, params, box, a, b, grid, metric):
    """The grid minimum refined by three nested 11 × 11 grids around it."""
    names = list(box)
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    centre, half = np.array([a[i], b[j]]), np.array([a[1] - a[0], b[1] - b[0]])
    best = grid[i, j]
    for _ in range(3):
        axes = [np.clip(np.linspace(c - h, c + h, 11), *box[n]) for c, h, n in zip(centre, half, names)]
        pts = np.array(np.meshgrid(*axes, indexing="ij")).reshape(2, -1).T
        values = _plain(sim, params, names, pts)[metric]
        k = int(np.argmin(values))
        best, centre, half = min(best, values[k]), pts[k], half / 5
    return best


@pytest.mark.parametrize("label", ["default", "second"])
@pytest.mark.parametrize("metric", ["peak_displacement", "settling_time"])
def test_tuned_beats_grid(sim, grids, label, metric):
    """No worse than the 60 × 60 grid, not more than 0.5 % better than its
    locally refined minimum (more would mean the NLP's model is wrong)."""
    params, box, a, b, values = grids[label]
    result = susopt.tune(simulation=sim, params=params, spec={"objective": metric, "variables": box})
    tuned = result.tuned[metric]
    refined = _refined(sim, params, box, a, b, values[metric], metric)
    assert tuned <= values[metric].min() * (1 + 1e-12)
    assert tuned >= refined * (1 - 0.005)
    again = sim.run({**params, **result.variables}).metrics()[metric]
    assert tuned == again  # reported numbers are the plain re-simulation
    assert result.solver["starts_run"] == 3 and result.solver["starts_converged"] >= 1


def test_nlp_objective_is_the_metric(sim, config):
    """At the NLP's solution its objective equals the plain metrics (weighted
    peak + settling time, exact on the grid) to round-off."""
    spec = tune_spec.parse(susopt.config.schema.Table({"objective": {"peak_displacement": 1.0, "settling_time": 1.0},
                                             "variables": BOX}, "<test>", "tune"), config)
    problem = TuningProblem(sim, config.params, spec, config.band)
    base, _ = problem.evaluate(problem.params)
    problem.set_scales(base, [base])
    z0 = np.array([0.2, 0.4])
    m0, traj0 = problem.evaluate(problem.design(z0))
    problem.set_fine([traj0])
    scaled = {k: w * problem.scales[k] for k, w in problem.weights.items()}
    res = problem.nlp.solve(z0, problem.params, scaled, {}, m0, problem_mod._lobe(traj0, config.band))
    m, _ = problem.evaluate(problem.design(res["z"]))
    assert res["objective"] == pytest.approx(problem.score(m)[0], rel=1e-8)


def test_sensitivity_rollout_matches_finite_differences(config):
    """Outputs, Jacobian and Hessian of the sensitivity rollout against the
    plain rollout and central differences (error O(δ²): 1e-6 relative)."""
    sim = susopt.Simulation(config.model, config.excitation, t_end=1.0, dt=1e-3)
    model = sim.model
    rows = [model.output_index(n) for n in ("body_displacement", "suspension_travel")]
    D = np.zeros((model.p.numel(), 2))
    D[[model.param_names.index("spring_stiffness"), model.param_names.index("damping")], [0, 1]] = [5e4, 5.7e3]
    F = sensitivity_rollout(model, sim.n_steps, 2, rows)
    p = model.param_vector({"spring_stiffness": 20000.0, "damping": 1500.0})
    args = (model.initial_state, np.zeros((1, sim.n_steps)), sim.disturbance())
    Y, JY, HY = (np.array(a) for a in F(*args, p, D, sim.dt))

    def y(q):
        return sim.run(dict(zip(model.param_names, q))).Y[rows]

    assert np.abs(Y - y(p)).max() == 0.0
    e = 1e-4
    for a in range(2):
        fd = (y(p + e * D[:, a]) - y(p - e * D[:, a])) / (2 * e)
        assert np.abs(JY[2 * a:2 * a + 2] - fd).max() <= 1e-6 * np.abs(fd).max()
        for b in range(2):
            fd2 = (y(p + e * D[:, a] + e * D[:, b]) - y(p + e * D[:, a] - e * D[:, b])
                   - y(p - e * D[:, a] + e * D[:, b]) + y(p - e * D[:, a] - e * D[:, b])) / (4 * e * e)
            c = a + 2 * b
            assert np.abs(HY[2 * c:2 * c + 2] - fd2).max() <= 1e-5 * np.abs(fd2).max()


def test_active_travel_constraint_is_feasible(sim, config):
    """min peak displacement with travel <= 45 mm (the unconstrained optimum
    has 52 mm): the limit is active and holds in the re-simulation."""
    result = susopt.tune(simulation=sim, params=config.params,
                         spec={"objective": "peak_displacement", "variables": BOX,
                               "constraints": {"max_suspension_travel": 0.045}})
    travel = sim.run({**config.params, **result.variables}).metrics()["max_suspension_travel"]
    assert result.feasible and result.status == "optimal"
    assert 0.045 * (1 - 1e-4) <= travel <= 0.045 * (1 + 1e-9)
    assert result.constraints["max_suspension_travel"]["value"] == travel
    free = susopt.tune(simulation=sim, params=config.params,
                       spec={"objective": "peak_displacement", "variables": BOX})
    assert free.tuned["max_suspension_travel"] > 0.05 and result.tuned["peak_displacement"] > free.tuned[
        "peak_displacement"]


def test_settling_time_limit(sim, config, grids):
    """min peak displacement with settling_time <= 1.5 s (2.16 s at the free
    optimum): feasible on re-simulation and no worse than the best grid
    design that meets the limit."""
    params, box, a, b, values = grids["default"]
    result = susopt.tune(simulation=sim, params=params,
                         spec={"objective": "peak_displacement", "variables": box,
                               "constraints": {"settling_time": 1.5}})
    again = sim.run({**params, **result.variables}).metrics()
    assert result.feasible and again["settling_time"] <= 1.5
    feasible = values["peak_displacement"][values["settling_time"] <= 1.5]
    assert again["peak_displacement"] <= feasible.min() * (1 + 1e-12)


@pytest.mark.filterwarnings("ignore:settling_time")  # grid designs that do not settle in 5 s
def test_weighted_comfort_under_travel_limit(sim, config):
    """ISO 2631 Wk-weighted RMS acceleration (the filter is linear: its
    expansion is exact) under travel <= 50 mm: interior optimum, the limit
    active, no worse than the best feasible design of a 15 × 15 grid."""
    result = susopt.tune(simulation=sim, params=config.params,
                         spec={"objective": "rms_weighted_acceleration", "variables": BOX,
                               "constraints": {"max_suspension_travel": 0.05}})
    again = sim.run({**config.params, **result.variables}).metrics()
    assert result.status == "optimal" and again["max_suspension_travel"] <= 0.05
    assert again["max_suspension_travel"] >= 0.05 * (1 - 1e-4)
    best = min(m["rms_weighted_acceleration"] for k in np.linspace(*BOX["spring_stiffness"], 15)
               for c in np.linspace(*BOX["damping"], 15)
               for m in [sim.run({**config.params, "spring_stiffness": k, "damping": c}).metrics()]
               if m["max_suspension_travel"] <= 0.05)
    assert again["rms_weighted_acceleration"] <= best


def test_infeasible_constraint_exits_3(write_toml, run_cli, tmp_path):
    """Travel below what any design in the box reaches (min 32 mm): exit 3,
    the message names the constraint, the best point is written."""
    text = open("configs/quarter_car.toml").read().split("[tune]")[0]
    path = write_toml(text + """
[tune]
objective = "peak_displacement"
[tune.variables]
spring_stiffness = [10000.0, 60000.0]
damping = [300.0, 6000.0]
[tune.constraints]
max_suspension_travel = 0.01
""")
    code, _, err = run_cli("tune", path)
    assert code == 3
    assert "max_suspension_travel" in err and "0.01" in err
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["status"] == "infeasible"
    assert not result["constraints"]["max_suspension_travel"]["satisfied"]
    assert result["constraints"]["max_suspension_travel"]["value"] > 0.03


def test_default_config_cli(run_cli, tmp_path, sim, config):
    """The shipped [tune] (comfort by the VDV plus body control by the
    settling time, under road-holding and travel limits): every start ends
    optimal, an interior optimum (not on a bound) with the tyre-load limit
    active, comfort better than the baseline in every comfort metric, outputs
    written, numbers those of a plain re-simulation."""
    code, _, err = run_cli("tune", "configs/quarter_car.toml")
    assert code == 0, err
    assert err.count("start ") == 3
    out = tmp_path / "out"
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "optimal"
    assert [s["status"] for s in result["starts"]] == ["Solve_Succeeded"] * 3
    for key in ("variables", "baseline", "tuned", "objective", "solver", "constraints"):
        assert key in result
    v = result["variables"]
    for name, (lo, hi) in BOX.items():
        assert lo * 1.01 < v[name] < hi * 0.99
    tuned = sim.run({**config.params, **v}).metrics(config.band)
    for metric, c in result["constraints"].items():
        assert c["satisfied"] and c["value"] == tuned[metric]
    tyre = result["constraints"]["min_tire_load_ratio"]
    assert tyre["lower_limit"] == 0.3 and tyre["value"] == pytest.approx(0.3, rel=1e-6)  # active
    assert result["objective"]["tuned"] < result["objective"]["baseline"]
    for metric in ("vdv_weighted_acceleration", "mtvv_weighted_acceleration", "rms_weighted_acceleration",
                   "peak_acceleration"):
        assert result["tuned"][metric] < 0.92 * result["baseline"][metric], metric
    frame = pd.read_csv(out / "trajectory.csv")
    assert {"t", "baseline.body_displacement", "tuned.body_displacement", "tuned.suspension_travel"} <= set(frame)
    assert np.abs(frame["tuned.body_displacement"].abs().max() - tuned["peak_displacement"]) < 1e-15
    assert (out / "comparison.png").stat().st_size > 10000


def test_pareto_front(run_cli, tmp_path, write_toml):
    """ε-constraint front of RMS acceleration against tyre load: the second
    metric falls along the front while the objective does not improve."""
    text = open("configs/quarter_car_pareto.toml").read().replace("points = 8", "points = 4")
    code, _, err = run_cli("tune", write_toml(text))
    assert code == 0, err
    front = pd.read_csv(tmp_path / "out" / "pareto.csv")
    assert len(front) == 4 and front["feasible"].all()
    assert np.all(np.diff(front["max_dynamic_tire_load_ratio"]) < 0)
    assert np.all(np.diff(front["rms_acceleration"]) > -1e-9)
    assert np.all(front["max_dynamic_tire_load_ratio"] <= front["epsilon"] * (1 + 1e-6))
    assert (tmp_path / "out" / "pareto.png").stat().st_size > 10000


@pytest.mark.parametrize("tune_text, key, message", [
    ('objective = "peak_displacment"', "tune.objective", "did you mean `peak_displacement`"),
    ('objective = { settling_tme = 1.0 }', "tune.objective.settling_tme", "did you mean `settling_time`"),
    ('objective = "peak_displacement"\n[tune.variables]\ndampng = [300.0, 6000.0]',
     "tune.variables.dampng", "did you mean `damping`"),
    ('objective = "peak_displacement"\n[tune.variables]\ndamping = [6000.0, 300.0]',
     "tune.variables.damping", "lower < upper"),
    ('objective = "peak_displacement"\n[tune.variables]\ndamping = [-10.0, 300.0]',
     "tune.variables.damping", ">= 0"),
    ('objective = "peak_displacement"\nstart = 2\n[tune.variables]\ndamping = [300.0, 6000.0]',
     "tune.start", "did you mean `starts`"),
    ('objective = "peak_displacement"\n[tune.variables]\ndamping = [300.0, 6000.0]\n'
     '[tune.constraints]\nmax_travel = 0.04', "tune.constraints.max_travel", "did you mean"),
    ('objective = "peak_displacement"\n[tune.variables]\ndamping = [300.0, 6000.0]\n'
     '[tune.pareto]\nmetric = "peak_displacement"', "tune.pareto.metric", "already in the objective"),
])
def test_bad_tune_table_exit_2(write_toml, run_cli, tune_text, key, message):
    text = open("configs/quarter_car.toml").read().split("[tune]")[0]
    code, _, err = run_cli("tune", write_toml(text + "[tune]\n" + tune_text + "\n"))
    assert code == 2
    assert key in err and message in err
    assert len(err.strip().splitlines()) == 1


def test_measure_matches_summary(sim, config):
    """The search's per-metric measurement is the summary's definition."""
    traj = sim.run({**config.params, "damping": 2500.0})
    full = traj.metrics(config.band, every=True)  # with the on-request metrics (MTVV)
    for metric in susopt.jobs.tune.nlp.available(config.model):
        assert problem_mod.measure(traj, metric, config.band) == full[metric]


def test_every_form_has_an_nlp_block_or_says_why_not():
    """Each metric form either names the tuner block of its reformulation or
    states in one line why it is not tunable (the parser's message)."""
    from susopt.jobs.tune import nlp
    from susopt.metrics.forms import FORMS
    for form in FORMS.values():
        if form.nlp is None:
            assert form.not_tunable and "\n" not in form.not_tunable, form.name
        else:
            assert form.nlp in nlp.BLOCKS, form.name
    assert "not tunable" in nlp.not_tunable("overshoot") and nlp.not_tunable("peak_displacement") is None
    tunable = {k for k, m in metrics.REGISTRY.items() if m.formula.nlp and m.formula.trajectory}
    assert set(nlp.METRICS) == tunable and set(nlp.STATIONARY) == set(metrics.keys_of("stationary"))

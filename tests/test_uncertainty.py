"""Design under uncertainty: parameter spreads, the Monte-Carlo check with the
batch kernel, robust tuning over covering points, the yield study of
``susopt sweep``; each checked against an independent reference (sample
moments against the declared spreads, the Wilson interval's closed form, a
plain loop of single simulations at the same samples, a brute-force grid of
the worst case over the same points), and the bad-input lines."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import susopt
from susopt.analysis import montecarlo
from susopt.analysis.uncertainty import Population, Spread, wilson
from susopt.errors import ConfigError

BASE = Path("configs/quarter_car.toml").read_text().split("# susopt tune:")[0].replace(
    "t_end = 5.0                  # s", "t_end = 2.0").replace("dt = 0.001                   # s", "dt = 0.002")
METRICS = ("rms_acceleration", "max_suspension_travel", "max_tire_load_ratio")


def _write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(BASE + text)
    return path


# -- populations --------------------------------------------------------------------------
def test_samples_follow_the_declared_spreads_and_correlation():
    """Sample means, standard deviations and correlation of 200,000 samples
    against the declared normal (absolute and percentage), correlated, and
    uniform spreads, within 5 standard errors of each estimate."""
    C = np.array([[1.0, 0.6, 0.0], [0.6, 1.0, 0.0], [0.0, 0.0, 1.0]])
    population = Population((Spread("a", std=2.0), Spread("b", relative=0.1), Spread("c", "uniform", low=1.0,
                                                                                           high=3.0)), C)
    n = 200_000
    X = population.sample({"a": 10.0, "b": 50.0}, n, seed=3)
    sd = np.array([2.0, 5.0, 2.0 / math.sqrt(12)])
    assert np.all(np.abs(X.mean(axis=0) - [10.0, 50.0, 2.0]) < 5 * sd / math.sqrt(n))
    assert np.all(np.abs(X.std(axis=0) / sd - 1) < 5 / math.sqrt(2 * n) * np.array([1, 1, 1.3]))
    r = np.corrcoef(X[:, 0], X[:, 1])[0, 1]
    assert abs(r - 0.6) < 5 * (1 - 0.36) / math.sqrt(n)
    assert X[:, 2].min() >= 1.0 and X[:, 2].max() <= 3.0
    assert np.allclose(population.covariance({"a": 10.0, "b": 50.0})[:2, :2], [[4.0, 6.0], [6.0, 25.0]])


def test_covering_points_lie_on_the_level_ellipsoid():
    """Sigma points: the centre and ±r on each axis; corners: 2^d points at
    radius r; r² the chi-square quantile (5.991 for 2 degrees of freedom at 0.95)."""
    population = Population((Spread("a", std=1.0), Spread("b", std=1.0)))
    xi, labels = population.points("sigma", 0.95)
    assert labels == ["centre", "+a", "-a", "+b", "-b"]
    assert np.allclose(np.linalg.norm(xi[1:], axis=1) ** 2, 5.991464547107979)
    xi, labels = population.points("corners", 0.95)
    assert len(xi) == 5 and np.allclose(np.abs(xi[1:]), math.sqrt(5.991464547107979 / 2))


@pytest.mark.parametrize("k, n", [(0, 20), (7, 20), (9977, 10000), (10000, 10000)])
def test_wilson_interval_against_its_closed_form(k, n):
    """Wilson (1927): (p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n), z = 1.959964."""
    z, p = 1.959963984540054, k / n
    centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    expected = ((centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n))
    assert np.allclose(wilson(k, n), expected, rtol=0, atol=1e-12)


# -- the Monte-Carlo kernel against single simulations ---------------------------------------
@pytest.mark.filterwarnings("ignore:settling_time")
def test_monte_carlo_matches_a_loop_of_single_simulations(tmp_path):
    """Every sample's metrics from the batch kernel equal a plain
    Simulation.run of the same parameter values (to 1e-9 relative), and the
    yield equals the loop's fraction within the limits."""
    config = susopt.load(_write(tmp_path, ""))
    population = Population((Spread("sprung_mass", relative=0.1), Spread("damping", std=80.0),
                             Spread("tire_stiffness", "uniform", low=170000.0, high=210000.0)))
    limits = {"max_suspension_travel": 0.05}
    mc = montecarlo.evaluate(config.simulation(compile=False), config.params, {"d": {}}, population, 48, 5,
                             METRICS, limits, {}, config.band)
    sim = config.simulation()
    loop = []
    for row in mc.parameters["d"]:
        run = sim.run({**config.params, **dict(zip(population.names, row))})
        values = run.metrics(config.band)
        loop.append([values[m] for m in METRICS])
    loop = np.array(loop)
    assert np.allclose(mc.values["d"], loop, rtol=1e-9, atol=0)
    assert mc.summary("d")["yield"] == np.mean(loop[:, 1] <= 0.05)
    assert 0 < mc.summary("d")["yield"] < 1  # the limit cuts the population


# -- the yield study -----------------------------------------------------------------------
YIELD = """
[sweep]
method = "monte_carlo"
metrics = ["rms_acceleration", "max_suspension_travel"]
[sweep.constraints]
max_suspension_travel = 0.05
[sweep.uncertainty]
sprung_mass = { std = "10%" }
damping = { std = 50.0 }
samples = 400
seed = 2
"""


def test_yield_study_writes_the_samples_and_the_yield(tmp_path):
    """sweep.csv one row per sample (parameters, then metrics), sweep.json
    the yield and its Wilson interval, equal to the table's own fraction."""
    path = _write(tmp_path, YIELD)
    result = susopt.sweep(path)
    out = result.save(tmp_path / "out")
    frame = result.to_frame()
    assert list(frame.columns) == ["sample", "sprung_mass", "damping", "rms_acceleration", "max_suspension_travel"]
    data = json.loads((out / "sweep.json").read_text())
    ok = int((frame["max_suspension_travel"] <= 0.05).sum())
    assert data["yield"] == ok / 400 and data["yield_ci95"] == list(wilson(ok, 400))
    assert {"sweep.csv", "sweep.json", "uncertainty.png"} <= set(result.files)
    assert abs(frame["sprung_mass"].std() / 30.0 - 1) < 0.15


@pytest.mark.parametrize("text, key, problem", [
    (YIELD.replace('samples = 400', 'samples = 400\nwheelbase = { std = 1.0 }'), "sweep.uncertainty.wheelbase",
     "unknown"),
    (YIELD.replace('damping = { std = 50.0 }', 'damping = { std = 50.0, range = [1.0, 2.0] }'),
     "sweep.uncertainty.damping", "one of std"),
    (YIELD.replace('{ std = "10%" }', '{ std = "-3%" }'), "sweep.uncertainty.sprung_mass.std", "> 0"),
    (YIELD.replace('{ std = "10%" }', '{ std = "90%" }'), "sweep.uncertainty", "inadmissible"),
    (YIELD.replace('method = "monte_carlo"', 'method = "monte_carlo"\nseed = 3'), "sweep.seed", "does not apply"),
    (YIELD.split("[sweep.uncertainty]")[0], "sweep.uncertainty", "needs [sweep.uncertainty]"),
    (YIELD.replace('method = "monte_carlo"', 'method = "grid"\n[sweep.variables]\ndamping = { values = [1.0e3] }'),
     "sweep.uncertainty", "applies to method"),
])
def test_bad_spreads_are_refused_with_their_key(tmp_path, text, key, problem):
    with pytest.raises(ConfigError) as err:
        susopt.sweep(_write(tmp_path, text))
    assert key in str(err.value) and problem in str(err.value), str(err.value)


def test_identified_estimates_errors_and_correlation_are_read(tmp_path):
    """from = "identified.json": the estimates as means, the robust standard
    errors as standard deviations, the correlation; a design variable among
    them is not sampled."""
    block = {"parameters": {"damping": {"value": 1100.0, "std_error": 40.0},
                            "spring_stiffness": {"value": 15000.0, "std_error": 300.0}},
             "correlation": {"damping": {"damping": 1.0, "spring_stiffness": -0.5},
                             "spring_stiffness": {"damping": -0.5, "spring_stiffness": 1.0}}}
    (tmp_path / "identified.json").write_text(json.dumps({"uncertainty": block}))
    text = YIELD.replace('damping = { std = 50.0 }', 'from = "identified.json"')
    spec = susopt.sweep.__globals__["section"](susopt.load(_write(tmp_path, text)))
    population = spec.uncertainty.population
    assert population.names == ("sprung_mass", "damping", "spring_stiffness")
    assert np.allclose(population.centre({"sprung_mass": 300.0}), [300.0, 1100.0, 15000.0])
    assert np.allclose(population.std({"sprung_mass": 300.0}), [30.0, 40.0, 300.0])
    assert population.correlation[1, 2] == -0.5 and population.correlation[0, 1] == 0.0
    tune = BASE + """
[tune]
objective = "rms_acceleration"
[tune.variables]
damping = [500.0, 3000.0]
[tune.uncertainty]
from = "identified.json"
samples = 100
"""
    (tmp_path / "t.toml").write_text(tune)
    from susopt.jobs.tune.spec import section
    names = section(susopt.load(tmp_path / "t.toml")).robust.uncertainty.names
    assert names == ("spring_stiffness",)


# -- robust tuning ---------------------------------------------------------------------------
ROBUST = """
[tune]
objective = "rms_acceleration"
robust = "worst"
samples = 12
starts = 1
[tune.variables]
damping = [500.0, 4000.0]
[tune.constraints]
max_suspension_travel = 0.05
[tune.uncertainty]
sprung_mass = { std = "10%" }
damping = { std = "5%" }
samples = 2000
seed = 4
"""


def _worst_on_points(sim, params, c, r):
    """Worst rms acceleration and travel over the sigma points at damping c
    (the damping's tolerance a relative 5 %, the mass 10 %): plain simulations."""
    m0 = params["sprung_mass"]
    points = [(m0, c), (m0 * (1 + 0.1 * r), c), (m0 * (1 - 0.1 * r), c), (m0, c * (1 + 0.05 * r)),
              (m0, c * (1 - 0.05 * r))]
    rms, travel = [], []
    for m, d in points:
        run = sim.run({**params, "sprung_mass": m, "damping": d})
        rms.append(np.sqrt(np.mean(run.output("body_acceleration") ** 2)))
        travel.append(np.abs(run.output("suspension_travel")).max())
    return max(rms), max(travel)


def test_robust_worst_matches_a_brute_force_grid_on_the_same_points(tmp_path):
    """The tuned design's worst objective over the sigma points is the
    minimum of a 141-point grid of the worst case over the same points
    (plain simulations), to the grid's resolution, and the travel limit
    holds at every point; the Monte-Carlo check reports both designs."""
    config = susopt.load(_write(tmp_path, ROBUST))
    result = susopt.tune(config)
    r = math.sqrt(5.991464547107979)
    sim = config.simulation()
    grid = np.linspace(500.0, 4000.0, 141)
    values = [_worst_on_points(sim, config.params, c, r) for c in grid]
    feasible = [(rms, c) for c, (rms, travel) in zip(grid, values) if travel <= 0.05]
    best_rms, best_c = min(feasible)
    tuned_rms, tuned_travel = _worst_on_points(sim, config.params, result.variables["damping"], r)
    assert tuned_travel <= 0.05 * (1 + 1e-6)
    assert tuned_rms <= best_rms * (1 + 1e-6)
    assert abs(result.variables["damping"] - best_c) <= grid[1] - grid[0]
    block = result.uncertainty
    points = block["points"]["points"]
    assert [p["label"] for p in points] == ["centre", "+sprung_mass", "-sprung_mass", "+damping", "-damping"]
    assert math.isclose(points[3]["parameters"]["damping"], result.variables["damping"] * (1 + 0.05 * r))
    assert math.isclose(max(p["tuned"]["rms_acceleration"] for p in points), tuned_rms, rel_tol=1e-9)
    for design in ("baseline", "tuned"):
        assert 0 <= block[design]["yield"] <= 1 and block[design]["samples"] == 2000
    out = result.save(tmp_path / "out")
    frame = result.samples.frame()
    assert {"sprung_mass", "baseline.damping", "tuned.damping", "tuned.max_suspension_travel"} <= set(frame.columns)
    assert (out / "uncertainty.csv").is_file() and (out / "uncertainty.png").is_file()


def test_an_unmet_chance_constraint_exits_3(tmp_path, capsys):
    """A worst-case tune over points of the 30 % ellipsoid holds the limit
    there only: far more than 1 % of the population exceeds it, and the
    Monte-Carlo check says the chance constraint is not met (exit 3), the
    files written all the same."""
    from susopt.cli import main
    text = ROBUST.replace('robust = "worst"', 'robust = "worst"\nlevel = 0.3').replace(
        "max_suspension_travel = 0.05", "max_suspension_travel = { max = 0.05, probability = 0.99 }")
    path = _write(tmp_path, text)
    code = main(["tune", str(path), "--out", str(tmp_path / "out")])
    assert code == 3
    data = json.loads((tmp_path / "out" / "result.json").read_text())
    check = data["uncertainty"]["tuned"]["chance_constraints"]["max_suspension_travel"]
    assert check["met"] is False and check["monte_carlo"] < 0.99
    assert "chance constraint" in capsys.readouterr().err


# -- moments ----------------------------------------------------------------------------------
MOMENTS = """
[tune]
objective = "rms_acceleration"
robust = "moments"
k = 2.0
samples = 12
starts = 1
[tune.variables]
damping = [500.0, 4000.0]
[tune.uncertainty]
sprung_mass = { std = "10%" }
damping = { std = "5%" }
samples = 4000
seed = 4
"""


def _rms_plus_k_sigma(sim, params, c, k=2.0):
    """rms + k sigma of the body acceleration at damping c, sigma to first order with
    central differences of plain simulations (mass 10 %, damping 5 % of c)."""
    def rms(p):
        return float(np.sqrt(np.mean(sim.run({**params, **p}).output("body_acceleration") ** 2)))

    m0, grad = params["sprung_mass"], []
    for name, x in (("sprung_mass", m0), ("damping", c)):
        h = 1e-5 * x
        grad.append((rms({"damping": c, name: x + h}) - rms({"damping": c, name: x - h})) / (2 * h))
    sd = np.array([0.1 * m0, 0.05 * c])
    return rms({"damping": c}) + k * math.sqrt(np.sum((np.array(grad) * sd) ** 2))


def test_robust_moments_matches_a_brute_force_grid_of_mean_plus_k_sigma(tmp_path):
    """robust = "moments": the tuned design minimises rms + 2 sigma (sigma to
    first order; the damping's own 5 % following the design) as a 141-point
    grid of the same quantity from central differences of plain simulations
    finds it: the tuned value is at most the grid's best, within one grid step."""
    config = susopt.load(_write(tmp_path, MOMENTS))
    result = susopt.tune(config)
    sim = config.simulation()
    grid = np.linspace(500.0, 4000.0, 141)
    values = [_rms_plus_k_sigma(sim, config.params, c) for c in grid]
    best = int(np.argmin(values))
    tuned = result.variables["damping"]
    term = result.uncertainty["moments"]["rms_acceleration@mean+2sigma"]
    assert term["tuned"] == pytest.approx(_rms_plus_k_sigma(sim, config.params, tuned), rel=1e-6)
    assert term["tuned"] <= values[best] * (1 + 1e-6)
    assert abs(tuned - grid[best]) <= grid[1] - grid[0]
    assert result.solver["formulation"].startswith("single shooting on first-order moments")


def test_a_chance_constraint_tuned_on_the_moments_is_met(tmp_path):
    """A chance constraint P(travel <= L) >= 0.99 tuned on mean + z sigma <= L
    (z = 2.326): its term sits on the limit, and the Monte-Carlo check of
    4,000 samples meets the probability."""
    text = MOMENTS.replace('robust = "moments"\nk = 2.0\n', "").replace(
        "[tune.uncertainty]", "[tune.constraints]\nmax_suspension_travel = { max = 0.049, probability = 0.99 }\n"
        "[tune.uncertainty]")
    result = susopt.tune(_write(tmp_path, text))
    term = result.uncertainty["moments"]["max_suspension_travel@p=0.99"]
    assert term["kappa"] == pytest.approx(2.3263478740408408, rel=1e-12)
    check = result.uncertainty["tuned"]["chance_constraints"]["max_suspension_travel"]
    assert check["met"] and check["monte_carlo"] >= 0.99 and result.feasible
    assert result.uncertainty["baseline"]["chance_constraints"]["max_suspension_travel"]["monte_carlo"] < 0.99


@pytest.mark.parametrize("text, key", [
    (ROBUST.replace("[tune.uncertainty]", "[tune.nothing]").split("[tune.nothing]")[0], "tune.robust"),
    (ROBUST.replace('damping = { std = "5%" }', "damping = { range = [900.0, 1100.0] }"),
     "tune.uncertainty.damping.range"),
    (ROBUST.replace('robust = "worst"', 'robust = "worst"\nobjective = "settling_time"').replace(
        'objective = "rms_acceleration"\n', ""), "tune.robust"),
    (ROBUST.replace('robust = "worst"', 'robust = "worst"\nk = 3.0'), "tune.k"),
    (MOMENTS.replace("k = 2.0", 'k = 2.0\nlevel = 0.9'), "tune.level"),
    (ROBUST.replace("max_suspension_travel = 0.05", "max_suspension_travel = { max = 0.05, probability = 1.5 }"),
     "tune.constraints.max_suspension_travel.probability"),
    (ROBUST.replace("max_suspension_travel = 0.05", "max_suspension_travel = { probability = 0.9 }"),
     "tune.constraints.max_suspension_travel.max"),
])
def test_bad_robust_tables_are_refused(tmp_path, text, key):
    with pytest.raises(ConfigError) as err:
        susopt.tune(_write(tmp_path, text))
    assert key in str(err.value), str(err.value)


@pytest.mark.filterwarnings("ignore::susopt.SusoptWarning")
def test_a_yield_study_samples_an_identification(tmp_path):
    """identify on a synthetic quarter-car rig record with AR(1) noise, then
    a yield study from = its identified.json: the population is the
    identified normal (estimates, robust standard errors, correlation), and
    the samples' correlation reproduces it."""
    import pandas as pd
    from identify_synthetic import ar1_noise, quarter_car_outputs, road
    truth = {"sprung_mass": 300.0, "unsprung_mass": 60.0, "spring_stiffness": 16000.0, "damping": 1000.0,
             "tire_stiffness": 190000.0, "tire_damping": 0.0}
    t = np.arange(3000) / 1000.0
    zr = road(t)
    y = quarter_car_outputs(truth, t, zr, ("body_acceleration", "suspension_travel"))
    rng = np.random.default_rng(5)
    pd.DataFrame({"t": t, "zr": zr, "acc": y[0] + ar1_noise(rng, t.size, 0.05, 0.9),
                  "travel": y[1] + ar1_noise(rng, t.size, 2e-4, 0.9)}).to_csv(tmp_path / "rig.csv", index=False)
    identified = susopt.identify({
        "model": {"kind": "quarter_car", "params": {"spring_stiffness": 12000.0, "damping": 1500.0}},
        "identify": {"data": str(tmp_path / "rig.csv"), "inputs": {"road": "zr"},
                     "outputs": {"body_acceleration": {"column": "acc", "weight": 20.0},
                                 "suspension_travel": {"column": "travel", "weight": 5000.0}},
                     "variables": {"spring_stiffness": [1e3, 1e5], "damping": [10.0, 1e4]}}})
    identified.save(tmp_path / "id")
    text = YIELD.replace('sprung_mass = { std = "10%" }\ndamping = { std = 50.0 }',
                         'from = "id/identified.json"').replace("samples = 400", "samples = 4000")
    result = susopt.sweep(_write(tmp_path, text))
    population = result.spec.uncertainty.population
    names = ("spring_stiffness", "damping")
    assert population.names == names
    estimates = identified.parameters
    assert np.allclose(population.centre({}), [estimates[n]["value"] for n in names], rtol=1e-12)
    assert np.allclose(population.std({}), [estimates[n]["std_error_robust"] for n in names], rtol=1e-12)
    frame = result.to_frame()
    r = np.corrcoef(frame["spring_stiffness"], frame["damping"])[0, 1]
    assert abs(r - population.correlation[0, 1]) < 5 * (1 - population.correlation[0, 1] ** 2) / math.sqrt(4000)


# -- first-order moments -------------------------------------------------------------------------
SMALL = Population((Spread("sprung_mass", relative=0.01), Spread("damping", relative=0.01),
                    Spread("tire_stiffness", std=1000.0)))


@pytest.mark.filterwarnings("ignore:settling_time")
def test_first_order_gradients_equal_central_differences(tmp_path):
    """The exact sensitivities (the sensitivity model's rollout) against central
    differences of plain simulations (relative step 1e-5: truncation about
    1e-10, round-off about 1e-9 of the metric), for an RMS and a peak metric."""
    from susopt.analysis import first_order
    config = susopt.load(_write(tmp_path, ""))
    sim = config.simulation()
    cov = SMALL.covariance(config.params)
    fo = first_order.moments(config.simulation(compile=False), SMALL, config.params, METRICS)
    for metric in ("rms_acceleration", "max_suspension_travel"):
        grad = []
        for name in SMALL.names:
            h = 1e-5 * config.params[name]
            up = sim.run({**config.params, name: config.params[name] + h}).metrics(config.band)[metric]
            down = sim.run({**config.params, name: config.params[name] - h}).metrics(config.band)[metric]
            grad.append((up - down) / (2 * h))
        grad = np.array(grad)
        assert fo[metric]["std"] == pytest.approx(math.sqrt(grad @ cov @ grad), rel=1e-5), metric
        assert fo[metric]["mean"] == pytest.approx(sim.run(config.params).metrics(config.band)[metric], rel=1e-12)


def test_first_order_std_matches_the_sample_std_for_a_small_spread(tmp_path):
    """For a 1 % spread the first-order sigma equals the sample sigma of
    10,000 Monte-Carlo samples within 4 % (the sample sigma's own standard
    error is 0.7 %; a peak's argmax moving adds second-order terms)."""
    config = susopt.load(_write(tmp_path, ""))
    mc = montecarlo.evaluate(config.simulation(compile=False), config.params, {"d": {}}, SMALL, 10_000, 1,
                             METRICS + ("settling_time",), {}, {}, config.band)
    stats = mc.summary("d")["metrics"]
    assert "first_order_std" not in stats["settling_time"]  # not smooth: no first-order moment
    for metric in METRICS:
        s = stats[metric]
        assert s["first_order_std"] == pytest.approx(s["std"], rel=0.04), metric
        assert s["first_order_mean"] == pytest.approx(s["mean"], rel=1e-3), metric


def test_robust_moments_of_a_stationary_metric_match_a_grid(tmp_path):
    """A stationary metric on the moments: sqrt(var) + 2 sigma with d var/dq by
    AD of the Lyapunov solution; the tuned design against a 141-point grid of
    the same quantity from central differences of
    susopt.analysis.stationary.metrics (the exact stationary RMS)."""
    from susopt.analysis import stationary
    road = '[road]\nkind = "iso8608"\nclass = "C"\nspeed = 20.0\n\n[simulation]\nt_end = 2.0\ndt = 0.002\n'
    text = BASE.split("[road]")[0] + road + MOMENTS.replace('"rms_acceleration"', '"stationary_rms_acceleration"')
    path = tmp_path / "iso.toml"
    path.write_text(text.replace("samples = 4000", "samples = 500"))
    config = susopt.load(path)
    result = susopt.tune(config)
    key = "stationary_rms_acceleration"

    def value(c):
        params = {**config.params, "damping": c}

        def rms(p):
            return stationary.metrics(config.model, {**params, **p}, config.excitation, [key])[key]

        m0, grad = params["sprung_mass"], []
        for name, x in (("sprung_mass", m0), ("damping", c)):
            h = 1e-5 * x
            grad.append((rms({name: x + h}) - rms({name: x - h})) / (2 * h))
        return rms({}) + 2 * math.sqrt((grad[0] * 0.1 * m0) ** 2 + (grad[1] * 0.05 * c) ** 2)

    grid = np.linspace(500.0, 4000.0, 141)
    values = [value(c) for c in grid]
    best = int(np.argmin(values))
    term = result.uncertainty["moments"][f"{key}@mean+2sigma"]
    assert term["tuned"] == pytest.approx(value(result.variables["damping"]), rel=1e-6)
    assert term["tuned"] <= values[best] * (1 + 1e-6)
    assert abs(result.variables["damping"] - grid[best]) <= grid[1] - grid[0]


def test_too_few_samples_for_a_chance_constraint_are_warned_about(tmp_path):
    """100 samples expect one failure at probability 0.99: the check cannot tell, and says so."""
    from susopt.errors import AccuracyWarning
    from susopt.jobs.tune.spec import section
    text = MOMENTS.replace("samples = 4000", "samples = 100").replace(
        "[tune.uncertainty]", "[tune.constraints]\nmax_suspension_travel = { max = 0.05, probability = 0.99 }\n"
        "[tune.uncertainty]")
    with pytest.warns(AccuracyWarning, match="expect 1 failures at probability 0.99"):
        section(susopt.load(_write(tmp_path, text)))

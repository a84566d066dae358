"""Shock comfort (VDV, MTVV, crest factor: ISO 2631-1 §6.2.1, §6.3), the signed tyre-load and
one-sided travel metrics, limits with a lower side, and the tuned element tables of a tune.

References: closed forms of a sinusoid, plain numpy loops written here, the model's own
tyre-force and travel outputs recomputed by hand, and re-simulation of ``tuned.toml``."""

from __future__ import annotations

import json
import warnings

import casadi as ca
import numpy as np
import pytest

import susopt
from susopt.config import load
from susopt.excitation import comfort
from susopt.metrics import forms, limits, registry as metrics
from susopt.models.base import GRAVITY as G

# -- the ISO 2631-1 shock measures against closed forms and a plain loop ------------------------

@pytest.mark.parametrize("amp, f0, T", [(0.7, 2.0, 10.0), (1.3, 5.0, 4.0)])
def test_vdv_mtvv_crest_of_a_sinusoid(amp, f0, T):
    """a = A sin(2π f t) over whole periods: ∫ a⁴ dt = 3 A⁴ T / 8, so VDV = A (3T/8)^(1/4); every
    full 1 s window of an integer-Hz sine has RMS A/√2 (the MTVV); crest factor √2. The sums
    are rectangle rules of periodic integrands over whole periods: exact up to round-off."""
    dt = 1e-3
    t = np.arange(0, T, dt)
    a = amp * np.sin(2 * np.pi * f0 * t)
    assert comfort.vdv(a, dt) == pytest.approx(amp * (3 * T / 8) ** 0.25, rel=1e-12)
    assert comfort.mtvv(a, dt) == pytest.approx(amp / np.sqrt(2), rel=1e-12)
    peak_sample = np.max(np.abs(a))  # the sampled peak: A within (2π f dt)²/8
    assert comfort.crest_factor(a) == pytest.approx(peak_sample / (amp / np.sqrt(2)), rel=1e-12)
    assert comfort.crest_factor(a) == pytest.approx(np.sqrt(2), rel=(2 * np.pi * f0 * dt) ** 2)


def test_running_rms_equals_a_plain_loop():
    """ISO 2631-1 eq. 2 with linear integration over the last τ = 1 s, the signal 0 before t = 0."""
    rng = np.random.default_rng(4)
    dt = 0.01
    a = rng.normal(size=(2, 437))
    n = round(1.0 / dt)
    loop = np.array([[np.sqrt(np.sum(row[max(0, k - n + 1):k + 1] ** 2) / n) for k in range(row.size)]
                     for row in a])
    np.testing.assert_allclose(comfort.running_rms(a, dt), loop, rtol=1e-12)
    np.testing.assert_allclose(comfort.mtvv(a, dt), loop.max(axis=1), rtol=1e-12)


def test_shock_label_replaces_the_rms_label_beyond_the_basic_method():
    """Crest factor above 9 (§6.2.1) or MTVV/a_w above 1.5 (§6.3.3): no RMS reaction, the VDV and MTVV named."""
    calm = {"rms_weighted_acceleration": 0.5, "crest_factor": 3.0, "mtvv_weighted_acceleration": 0.6,
            "vdv_weighted_acceleration": 1.0}
    assert comfort.labels(calm, 8.0)["comfort"] == comfort.comfort_label(0.5)
    for change in ({"crest_factor": 9.5}, {"mtvv_weighted_acceleration": 0.8}):
        label = comfort.labels({**calm, **change}, 8.0)["comfort"]
        assert label.startswith("not rated by the RMS") and "VDV 1 m/s^1.75" in label and "MTVV" in label


def test_the_nlp_forms_equal_the_numpy_definitions():
    """The tuner's smooth VDV row and its MTVV epigraph rows (CasADi) on a weighted signal."""
    rng = np.random.default_rng(7)
    dt = 0.005
    y = rng.normal(size=900)
    vdv = forms.get("vdv").smooth(ca.DM(y).T, dt)
    assert float(vdv) == pytest.approx(comfort.vdv(y, dt), rel=1e-13)
    for first in (0, 150):
        z = y.copy()
        z[:first] = 0.0  # the signal starts at `first`
        rows = np.array(forms.get("mtvv").running(ca.DM(z), dt, first)).ravel()
        assert rows.max() == pytest.approx(comfort.mtvv(z, dt), rel=1e-13)


# -- signed tyre-load ratios and one-sided travel --------------------------------------------

QC = """
[model]
kind = "quarter_car"
[model.params]
spring_stiffness = {k}
damping = 1200.0
[road]
kind = "bump"
height = {h}
length = 1.0
speed = 10.0
start = 0.2
[simulation]
t_end = 2.5
dt = 0.001
"""


@pytest.mark.parametrize("h", [0.02, 0.1])
def test_tyre_load_and_travel_metrics_from_the_outputs(write_toml, h):
    """min/max of (static + dynamic)/static tyre load, the deepest compression and extension,
    from the model's own outputs; the lift-off flag is min_tire_load_ratio <= 0."""
    config = load(write_toml(QC.format(k=25000.0, h=h).replace("length = 1.0", "length = 2.0")))
    traj = config.simulation().run(config.params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = traj.metrics(config.band, every=True)
    p = config.params
    static = (p["sprung_mass"] + p["unsprung_mass"]) * G
    ratio = 1 + traj.output("dynamic_tire_load_ratio")
    dynamic = traj.output("tire_force") if "tire_force" in config.model.output_names else None
    if dynamic is not None:
        np.testing.assert_allclose(ratio, 1 + dynamic / static, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(traj.output("tire_load_ratio"), ratio, rtol=1e-12, atol=1e-12)
    assert m["min_tire_load_ratio"] == pytest.approx(ratio.min(), rel=1e-14)
    assert m["max_tire_load_ratio"] == pytest.approx(ratio.max(), rel=1e-14)
    travel = traj.output("suspension_travel")
    assert m["max_compression_travel"] == max(0.0, -travel.min())
    assert m["max_extension_travel"] == max(0.0, travel.max())
    assert m["max_suspension_travel"] == max(m["max_compression_travel"], m["max_extension_travel"])
    assert metrics.wheel_lift_off(m) == (ratio.min() <= 0)
    assert (ratio.min() <= 0) == (h > 0.05)  # the high bump throws the (linear) wheel off


def test_sweep_records_the_on_request_metrics_as_single_runs(write_toml):
    """MTVV (a window of n squares in the kernel) and the crest factor, listed, equal single runs."""
    from susopt.jobs.sweep import evaluate, spec as sweep_spec
    keys = ["mtvv_weighted_acceleration", "crest_factor", "vdv_weighted_acceleration", "min_tire_load_ratio",
            "max_tire_load_ratio", "max_compression_travel", "max_extension_travel"]
    text = QC.format(k=25000.0, h=0.08) + ('\n[sweep]\nmethod = "lhs"\nsamples = 9\nseed = 2\n'
                                           f"metrics = {json.dumps(keys)}\n[sweep.variables]\n"
                                           "damping = { min = 300.0, max = 5000.0 }\n")
    config = load(write_toml(text))
    spec = sweep_spec.section(config)
    assert spec.metrics == keys
    rows = spec.plan.rows(0, spec.plan.size)
    values = evaluate.Sweep(config, threads=1).evaluate(rows)
    sim = config.simulation()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for row, got in zip(rows, values):
            traj = sim.run({**config.params, **dict(zip(spec.plan.names, row))})
            ref = [metrics.measure(traj, k) for k in keys]
            np.testing.assert_allclose(got, ref, rtol=1e-11, atol=1e-13)


# -- limits ------------------------------------------------------------------------------------

def test_limit_tables_parse_hold_and_rank():
    assert limits.parse(0.04) == limits.Limit(upper=0.04)
    both = limits.parse({"min": 0.2, "max": 0.9})
    assert both.holds(0.5) and not both.holds(0.1) and not both.holds(1.0) and not both.holds(float("nan"))
    assert limits.parse({"min": 0.2}).excess(0.1) == pytest.approx(0.5)  # (0.2 − 0.1) / 0.2
    assert limits.parse({"min": 0.0}).excess(-0.1) == pytest.approx(0.1)  # in the metric's unit at 0
    assert limits.Limit(upper=2.0).excess(3.0) == pytest.approx(0.5)
    assert limits.Limit(upper=2.0).excess(float("nan")) == float("inf")  # NaN never meets a limit
    for bad, fragment in [({"min": 1.0, "max": 0.5}, "min < max"), ({"mni": 1.0}, "unknown key"),
                          (-1.0, "> 0"), ({}, "min and/or max"), ("x", "upper limit")]:
        with pytest.raises(ValueError, match=fragment):
            limits.parse(bad)


@pytest.mark.parametrize("entry, fragment", [
    ("min_tire_load_ratio = 0.5", "limit it from below"),
    ("max_suspension_travel = { min = 0.01 }", "choice between samples"),
    ("min_tire_load_ratio = { min = 0.2, mx = 1.0 }", "unknown key")])
def test_limits_the_tuner_cannot_hold_are_refused(write_toml, entry, fragment):
    text = QC.format(k=25000.0, h=0.05) + ('[tune]\nobjective = "rms_weighted_acceleration"\n[tune.variables]\n'
                                           f"damping = [500.0, 4000.0]\n[tune.constraints]\n{entry}\n")
    with pytest.raises(susopt.errors.ConfigError) as err:
        susopt.tune(write_toml(text))
    assert fragment in err.value.problem and err.value.key.startswith("tune.constraints.")


def test_a_minimum_is_no_objective(write_toml):
    text = QC.format(k=25000.0, h=0.05) + '[tune]\nobjective = "min_tire_load_ratio"\n[tune.variables]\n' \
        "damping = [500.0, 4000.0]\n"
    with pytest.raises(susopt.errors.ConfigError, match="limit it from below"):
        susopt.tune(write_toml(text))


@pytest.mark.parametrize("objective, limit", [("mtvv_weighted_acceleration", ""),
                                              ("peak_displacement", "min_tire_load_ratio = { min = 0.6 }")])
def test_tuned_damping_matches_a_grid(write_toml, objective, limit):
    """The MTVV (epigraph over running windows) minimised in the damping, and the body peak under
    min_tire_load_ratio >= 0.6 (an exact lower bound, active: firmer damping lowers the peak and
    the tyre load): optimal, the limit held on re-simulation, within 0.5 % of the best of 221
    grid designs within the limit and no worse than the grid design next to it."""
    text = QC.format(k=25000.0, h=0.05).replace("length = 1.0", "length = 3.0") + (
        f'[tune]\nobjective = "{objective}"\nsamples = 9\nstarts = 1\n[tune.variables]\n'
        f"damping = [300.0, 5000.0]\n[tune.constraints]\n{limit}\n")
    config = load(write_toml(text))
    result = susopt.tune(config)
    assert result.status == "optimal"
    sim = config.simulation()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        grid = np.array([[metrics.measure(traj, objective), metrics.measure(traj, "min_tire_load_ratio")]
                         for traj in (sim.run({**config.params, "damping": c}) for c in np.linspace(300.0, 5000.0, 221))])
        traj = sim.run({**config.params, **result.variables})
    tuned = metrics.measure(traj, objective)
    assert tuned == pytest.approx(result.tuned[objective], rel=1e-12)
    feasible = grid[grid[:, 1] >= 0.6, 0] if limit else grid[:, 0]
    assert tuned <= feasible.min() * (1 + 0.005)
    if limit:
        ratio = metrics.measure(traj, "min_tire_load_ratio")
        assert ratio == pytest.approx(0.6, rel=1e-6)  # active, held to the solver's tolerance


# -- tuned elements: tuned.toml and elements.png ------------------------------------------------

CORNER = """
[model]
kind = "quarter_car"
[model.params]
sprung_mass = 300.0
unsprung_mass = 40.0
tire_stiffness = 200000.0
spring_stiffness = 30000.0
[model.damper]
kind = "table"
velocity = [-1.0, -0.3, 0.0, 0.3, 1.0]
force = [-1500.0, -700.0, 0.0, 1200.0, 2600.0]
[road]
kind = "bump"
height = 0.04
length = 2.0
speed = 8.0
start = 0.2
[simulation]
t_end = 1.5
dt = 0.001
[tune]
objective = "rms_weighted_acceleration"
samples = 9
starts = 1
[tune.variables]
"damper.rebound_scale" = [0.3, 3.0]
"damper.compression_scale" = [0.3, 3.0]
[tune.constraints]
min_tire_load_ratio = { min = 0.3 }
"""


def test_a_tune_of_damper_scales_writes_a_runnable_tuned_toml(write_toml, tmp_path):
    """tuned.toml holds the tuned damper as a table (scales folded in, no scale parameters left);
    simulated as it is, it gives the tuned metrics; elements.png is written."""
    result = susopt.tune(write_toml(CORNER))
    assert result.status == "optimal"
    out = result.save(tmp_path / "tuned_out")
    assert {"tuned.toml", "elements.png"} <= {p.name for p in out.iterdir()}
    tuned = load(out / "tuned.toml")
    damper = tuned.source.data["model"]["damper"]
    scale = {s: result.variables[f"damper.{s}_scale"] for s in ("rebound", "compression")}
    assert damper["velocity"] == [-1.0, -0.3, 0.0, 0.3, 1.0]
    np.testing.assert_allclose(damper["force"], [-1500.0 * scale["compression"], -700.0 * scale["compression"], 0.0,
                                                 1200.0 * scale["rebound"], 2600.0 * scale["rebound"]], rtol=1e-15)
    assert all(v == 1.0 for k, v in tuned.params.items() if k.startswith("damper.") and k.endswith("_scale"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        again = tuned.simulation().run(tuned.params).metrics(tuned.band, every=True)
    for key in ("rms_weighted_acceleration", "min_tire_load_ratio", "peak_acceleration"):
        assert again[key] == pytest.approx(result.tuned[key], rel=1e-9), key


# -- one lift-off flag in every command ----------------------------------------------------------

AIRBORNE = """
[model]
kind = "quarter_car"
[model.params]
spring_stiffness = 25000.0
damping = 1500.0
[model.tire]
lift_off = true
[road]
kind = "bump"
height = 0.12
length = 1.0
speed = 10.0
start = 0.2
[simulation]
t_end = 1.5
dt = 0.0005
[controllers.passive]
kind = "passive"
[sweep]
method = "grid"
[sweep.variables]
damping = { values = [1500.0, 1600.0] }
[tune]
objective = "rms_weighted_acceleration"
samples = 4
starts = 1
[tune.variables]
damping = [1400.0, 1600.0]
"""


def test_lift_off_flag_time_and_minimum_agree_in_every_command(write_toml):
    """With lift-off modelled the tyre force is exactly 0 while airborne: min_tire_load_ratio is 0,
    tire_lift_off_time > 0, and simulate, sweep, tune and control all flag it."""
    path = write_toml(AIRBORNE)
    with pytest.warns(susopt.errors.PhysicsWarning, match="leaves the road"):
        sim = susopt.simulate(path)
    assert sim.metrics["min_tire_load_ratio"] == 0.0 and sim.metrics["tire_lift_off_time"] > 0
    assert sim.report["wheel_lift_off"] is True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sweep = susopt.sweep(path, workers=1)
        tuned = susopt.tune(path)
        control = susopt.control(path)
    frame = sweep.to_frame()
    assert frame["wheel_lift_off"].all() and (frame["min_tire_load_ratio"] == 0.0).all()
    assert frame.loc[0, "tire_lift_off_time"] == sim.metrics["tire_lift_off_time"]
    assert tuned.as_dict()["wheel_lift_off"] == {"baseline": True, "tuned": True}
    assert tuned.tuned["tire_lift_off_time"] > 0
    assert control.summary()["wheel_lift_off"] == {"passive": True}
    assert control.summary()["controllers"]["passive"]["tire_lift_off_time"] == sim.metrics["tire_lift_off_time"]


def test_a_yield_study_counts_a_lower_limit(write_toml, tmp_path):
    """method = "monte_carlo" with min_tire_load_ratio = { min = 0.3 }: the yield is the fraction of
    samples at or above the lower limit (and within the upper one), as sweep.json says."""
    text = QC.format(k=25000.0, h=0.05).replace("length = 1.0", "length = 2.0") + """
[sweep]
method = "monte_carlo"
metrics = ["min_tire_load_ratio", "max_suspension_travel"]
[sweep.constraints]
min_tire_load_ratio = { min = 0.3 }
max_suspension_travel = 0.08
[sweep.uncertainty]
damping = { std = 200.0 }
samples = 200
seed = 4
"""
    result = susopt.sweep(write_toml(text))
    out = result.save(tmp_path / "yield_out")
    frame = result.to_frame()
    ok = ((frame["min_tire_load_ratio"] >= 0.3) & (frame["max_suspension_travel"] <= 0.08)).to_numpy()
    data = json.loads((out / "sweep.json").read_text())
    assert data["yield"] == ok.mean() and 0 < ok.mean() < 1
    assert data["constraints"]["min_tire_load_ratio"] == {"min": 0.3}

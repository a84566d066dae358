"""``susopt sweep``: values equal single simulations, workers and Dask agree,
interrupted sweeps resume to every point exactly once, changed configs are not
mixed, sensitivities match closed forms.

The kernel is compiled once per model and output set (cached on disk), so
only a cold cache pays the C compilation (about 15 s per kernel).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import susopt
from susopt.config import load
from susopt.errors import ConfigError
from susopt.jobs.sweep import checkpoint, evaluate, figures, run as S, spec as sweep_spec
from susopt.kernels import simd
from susopt.models import build

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

QC = """
[model]
kind = "quarter_car"
[model.params]
tire_damping = 50.0
[road]
kind = "{road}"
height = 0.05
start = 0.2
[simulation]
t_end = {t_end}
dt = 0.001
"""

SDOF_STEP = """
[model]
kind = "sdof"
axes = ["x", "y"]
[model.params]
mass = 1.5
damping = [4.0, 6.0]
stiffness = [20.0, 30.0]
[forcing]
kind = "step"
amplitude = 2.0
start = 0.1
[simulation]
t_end = 8.0
dt = 0.001
"""


def sweep_table(method="lhs", variables="", extra=""):
    return f'\n[sweep]\nmethod = "{method}"\n{extra}\n[sweep.variables]\n{variables}\n'


QC_VARS = """spring_stiffness = { min = 8000.0, max = 60000.0 }
damping = { min = 200.0, max = 6000.0 }
sprung_mass = { min = 200.0, max = 400.0 }
tire_damping = { min = 0.0, max = 300.0 }
"""


def reference(config, rows, names, keys):
    sim = config.simulation()
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for r in rows:
            m = sim.run({**config.params, **dict(zip(names, r))}).metrics(config.band)
            out.append([m[k] for k in keys])
    return np.array(out)


def assert_same(values, ref, tol=1e-12):
    assert values.shape == ref.shape
    assert np.array_equal(np.isnan(values), np.isnan(ref))
    ok = ~np.isnan(ref)
    err = np.abs(values[ok] - ref[ok]) / np.maximum(1.0, np.abs(ref[ok]))
    assert err.max() <= tol, err.max()


@pytest.mark.parametrize("road", ["bump", "three_bump", "step"])
def test_quarter_car_values_equal_single_simulations(write_toml, road):
    text = QC.format(road=road, t_end=3.0) + sweep_table("lhs", QC_VARS, "samples = 150\nseed = 3")
    config = load(write_toml(text))
    spec = S.section(config)
    assert spec.metrics == sweep_spec.available_metrics(config.model, config.excitation)
    rows = spec.plan.rows(0, spec.plan.size)
    values = evaluate.Sweep(config, threads=2).evaluate(rows)
    pick = np.r_[0:5, 60:64, 140:150]  # first, mid and last lane groups (incl. the padded batch)
    assert_same(values[pick], reference(config, rows[pick], spec.plan.names, spec.metrics))


def test_sdof_two_axes_step_values_equal_single_simulations(write_toml):
    variables = ('damping_x = { values = [0.5, 2.0, 6.0, 11.0, 25.0] }\n'
                 'stiffness_y = { min = 10.0, max = 60.0, points = 7, spacing = "log" }\n')
    config = load(write_toml(SDOF_STEP + sweep_table("grid", variables)))
    spec = S.section(config)
    assert "overshoot" in spec.metrics
    rows = spec.plan.rows(0, spec.plan.size)
    values = evaluate.Sweep(config, threads=1).evaluate(rows)
    assert_same(values, reference(config, rows, spec.plan.names, spec.metrics))


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_sdof_free_response_values(write_toml, method):
    text = f"""
    [model]
    kind = "sdof"
    [model.initial]
    displacement = 0.1
    [simulation]
    t_end = 12.0
    dt = 0.001
    method = "{method}"
    [sweep]
    method = "oat"
    [sweep.variables]
    damping = {{ min = 0.5, max = 30.0, points = 9 }}
    stiffness = {{ values = [5.0, 20.0, 80.0] }}
    """
    config = load(write_toml(text))
    spec = S.section(config)
    rows = spec.plan.rows(0, spec.plan.size)
    values = evaluate.Sweep(config, threads=2).evaluate(rows)
    assert_same(values, reference(config, rows, spec.plan.names, spec.metrics))


@pytest.mark.parametrize("compiler", ["native", "scalar", "vm"])
def test_few_designs_one_thread_native_scalar_and_vm(write_toml, monkeypatch, compiler):
    """Three designs (one padded vector), N = 2003 steps, one thread: the vector
    C kernel, CasADi's scalar C (an operation without a vector form) and
    CasADi's VM (no compiler) all equal single simulations."""
    if compiler == "vm":
        monkeypatch.setenv("SUSOPT_NO_COMPILE", "1")
    if compiler == "scalar":
        def unsupported(*args, **kwargs):
            raise simd.Unsupported("operation 99 of sweep_step has no vector form")
        monkeypatch.setattr(simd, "loop", unsupported)
    text = """
    [model]
    kind = "sdof"
    [model.initial]
    displacement = 0.1
    [simulation]
    t_end = 2.003
    dt = 0.001
    [sweep]
    method = "grid"
    [sweep.variables]
    damping = { values = [1.0, 8.0, 30.0] }
    """
    config = load(write_toml(text))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", susopt.PerformanceWarning)
        sweep = evaluate.Sweep(config, threads=1)
    assert sweep.kernel.n_steps == 2003 and sweep.kernel.lanes == (simd.LANES if compiler == "native" else 1)
    assert any("scalar code (operation 99" in str(w.message) for w in caught) == (compiler == "scalar")
    rows = S.section(config).plan.rows(0, 3)
    assert_same(sweep.evaluate(rows), reference(config, rows, ["damping"], S.section(config).metrics))


def test_batched_context_equals_simulation_context(write_toml):
    config = load(write_toml(SDOF_STEP + sweep_table("lhs", "damping_y = { min = 1.0, max = 9.0 }\n"
                                                     "stiffness_x = { min = 5.0, max = 50.0 }", "samples = 20")))
    sweep = evaluate.Sweep(config, threads=1)
    rows = S.section(config).plan.rows(0, 20)
    P = sweep.params(np.vstack([rows, np.repeat(rows[-1:], sweep.capacity - 20, axis=0)]))
    final, amplitude = sweep.contexts(P)
    sim = config.simulation(compile=False)
    for i in range(20):
        ctx = sim.context(dict(zip(config.model.param_names, P[i])))
        np.testing.assert_allclose(final[i], ctx.final, rtol=1e-15, atol=0)
        np.testing.assert_allclose(amplitude[i], ctx.amplitude, rtol=1e-15, atol=0)


@pytest.mark.parametrize("kind,options,excitation", [
    ("quarter_car", {}, "bump"), ("quarter_car", {}, "step"), ("sdof", {}, "none"),
    ("sdof", {"axes": ("x", "y", "z")}, "step")])
def test_available_metrics_are_the_summary_keys(kind, options, excitation):
    """The sweep offers exactly the metrics a single run reports."""
    from susopt import Simulation
    from susopt.excitation import roads
    model = build(kind, **options)
    exc = roads.make(excitation, **({} if excitation == "none" else {"height": 0.05 if kind != "sdof" else 2.0}))
    traj = Simulation(model, exc, 2.0, 1e-3, compile=False).run()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert list(traj.metrics()) == sweep_spec.available_metrics(model, exc)


BAD = [
    ("variables-unknown", 'dampng = { min = 1.0, max = 2.0 }', "", "sweep.variables.dampng",
     "did you mean `damping`?"),
    ("metric-unknown", 'damping = { min = 1.0, max = 2.0 }', 'metrics = ["peak_displacment"]', "sweep.metrics",
     "did you mean `peak_displacement`?"),
    ("metric-model", 'damping = { min = 1.0, max = 2.0 }', 'metrics = ["overshoot"]', "sweep.metrics",
     "not available for the quarter_car model with a bump excitation"),
    ("sobol-power", 'damping = { min = 1.0, max = 2.0 }', 'method = "sobol"\nsamples = 100', "sweep.samples",
     "power of two"),
    ("max-min", 'damping = { min = 2.0, max = 1.0 }', "", "sweep.variables.damping.max", "greater than min"),
    ("points-missing", 'damping = { min = 1.0, max = 2.0 }', 'method = "grid"', "sweep.variables.damping.points",
     "missing"),
    ("lhs-values", 'damping = { values = [1.0, 2.0] }', "", "sweep.variables.damping.min", "missing"),
    ("negative", 'sprung_mass = { min = -1.0, max = 2.0 }', "", "sweep.variables.sprung_mass.min", "> 0"),
    ("sweep-key", 'damping = { min = 1.0, max = 2.0 }', "chunks = 3", "sweep.chunks", "did you mean `chunk`?"),
    ("method", 'damping = { min = 1.0, max = 2.0 }', 'method = "gird"', "sweep.method", "did you mean `grid`?"),
]


@pytest.mark.parametrize("case,variables,extra,key,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_sweep_tables_name_the_key(write_toml, case, variables, extra, key, fragment):
    method = "" if "method" in extra else 'method = "lhs"\n'
    text = QC.format(road="bump", t_end=1.0) + f"\n[sweep]\n{method}{extra}\n[sweep.variables]\n{variables}\n"
    with pytest.raises(ConfigError) as err:
        S.section(load(write_toml(text)))
    assert err.value.key == key and fragment in err.value.problem, str(err.value)


def test_cli_without_sweep_table_exits_2(write_toml, run_cli):
    code, _, err = run_cli("sweep", write_toml(QC.format(road="bump", t_end=1.0)))
    assert code == 2 and "sweep: missing table" in err and len(err.strip().splitlines()) == 1


GRID = """spring_stiffness = { min = 10000.0, max = 50000.0, points = 9 }
damping = { values = [400.0, 800.0, 1600.0, 3200.0, 6400.0] }
"""


def test_cli_workers_and_outputs(write_toml, run_cli, tmp_path):
    path = write_toml(QC.format(road="bump", t_end=2.0) + sweep_table("grid", GRID, "chunk = 16"))
    code, out, err = run_cli("sweep", path, "--workers", "2")
    assert code == 0, err
    first = (tmp_path / "out" / "sweep.csv").read_bytes()
    files = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"sweep.csv", "sensitivity.csv", "sweep.json", "heatmap.png", "tornado.png"} <= files
    assert checkpoint.CHECKPOINT not in files and "best peak_displacement" in out and "designs/s" in err
    frame = pd.read_csv(tmp_path / "out" / "sweep.csv")
    config = load(path)
    spec = S.section(config)
    assert list(frame.columns) == spec.plan.names + spec.metrics + ["wheel_lift_off"] and len(frame) == 45
    np.testing.assert_array_equal(frame[spec.plan.names].to_numpy(), spec.plan.rows(0, 45))
    assert (frame["wheel_lift_off"] == (frame["min_tire_load_ratio"] <= 0)).all()
    code, _, err = run_cli("sweep", path, "--workers", "1")
    assert code == 0, err
    assert (tmp_path / "out" / "sweep.csv").read_bytes() == first


def test_dask_cluster_gives_the_same_table(write_toml, tmp_path):
    import distributed  # the test extra installs dask[distributed]
    config = load(write_toml(QC.format(road="bump", t_end=2.0) + sweep_table("grid", GRID, "chunk = 8")))
    local = S.sweep(config, workers=1)
    local.save(tmp_path / "local")
    # a scheduler and two workers on 127.0.0.1 over TCP (in-process workers: fast to start; the
    # config still travels as text and each task goes through the scheduler)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        remote = S.sweep(config, scheduler=cluster.scheduler_address)
    remote.save(tmp_path / "dask")
    assert remote.computed == 45
    assert (tmp_path / "dask" / "sweep.csv").read_bytes() == (tmp_path / "local" / "sweep.csv").read_bytes()
    pd.testing.assert_frame_equal(remote.sensitivity, local.sensitivity)


BIG = QC.format(road="bump", t_end=1.0) + sweep_table(
    "grid", "spring_stiffness = { min = 8000.0, max = 60000.0, points = 100 }\n"
            "damping = { min = 300.0, max = 6000.0, points = 120 }\n", "chunk = 256")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_interrupted_sweep_resumes_every_point_once(write_toml, tmp_path, sig):
    path = write_toml(BIG)
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # SIGINT back to its default in the child: a background parent may ignore it, and Python then
    # installs no KeyboardInterrupt handler
    proc = subprocess.Popen([sys.executable, "-m", "susopt.cli", "sweep", str(path), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    parts = out / checkpoint.CHECKPOINT
    deadline = time.time() + 60
    while time.time() < deadline and len(list(parts.glob("part_*.npy"))) < 2:
        time.sleep(0.005)
    proc.send_signal(sig)
    code = proc.wait(30)
    finished = len(list(parts.glob("part_*.npy")))
    assert not (out / "sweep.csv").exists(), "the sweep finished before it could be interrupted"
    assert 2 <= finished < 47 and code == (-9 if sig == signal.SIGKILL else 130)
    if sig == signal.SIGINT:
        assert "rerun the same command to resume" in proc.stderr.read().decode()
    result = S.sweep(load(path), workers=2, checkpoint=parts)
    assert result.resumed_chunks >= finished - 1 and result.computed == 12000 - 256 * result.resumed_chunks
    frame = result.to_frame()
    fresh = S.sweep(load(path), workers=2)
    assert result.nan == fresh.nan and sum(result.nan.values()) <= 12000 * len(result.nan)
    np.testing.assert_array_equal(result.table, fresh.table)
    spec = S.section(load(path))
    np.testing.assert_array_equal(frame[spec.plan.names].to_numpy(), spec.plan.rows(0, 12000))
    rows = [0, 5000, 11999]
    assert_same(frame[spec.metrics].to_numpy()[rows], reference(load(path), spec.plan.rows(0, 12000)[rows],
                                                               spec.plan.names, spec.metrics))


def test_changed_config_is_not_mixed(write_toml, tmp_path):
    out = tmp_path / "run"
    path = write_toml(QC.format(road="bump", t_end=1.0) + sweep_table("grid", GRID, "chunk = 8"))
    config = load(path)
    parts = out / checkpoint.CHECKPOINT
    parts.mkdir(parents=True)
    (parts / "manifest.json").write_text('{"config_hash": "0000", "points": 45, "chunks": 6}')
    np.save(parts / "part_000000.npy", np.zeros((8, len(S.section(config).metrics))))
    with pytest.warns(susopt.ResumeWarning, match="config changed"):
        result = S.sweep(config, workers=1, checkpoint=parts)
    assert result.resumed_chunks == 0 and len(result.to_frame()) == 45
    again = S.sweep(config, workers=1, checkpoint=parts)  # every chunk kept: nothing to compute
    assert again.computed == 0 and again.resumed_chunks == 6
    np.testing.assert_array_equal(again.table, result.table)


def test_sensitivity_matches_closed_form_sdof_step(write_toml):
    """Peak of an underdamped step response: y_max = (F/k)(1 + exp(-ζπ/√(1-ζ²))),
    ζ = c / (2 √(k m)); its log-derivatives in c and k, against central differences."""
    text = """
    [model]
    kind = "sdof"
    [model.params]
    mass = 1.5
    damping = 2.0
    stiffness = 20.0
    [forcing]
    kind = "step"
    amplitude = 1.0
    [simulation]
    t_end = 10.0
    dt = 0.0005
    [sweep]
    method = "oat"
    metrics = ["peak_displacement", "overshoot"]
    sensitivity_step = 0.005
    [sweep.variables]
    damping = { values = [2.0] }
    stiffness = { values = [20.0] }
    """
    config = load(write_toml(text))
    sweep = evaluate.Sweep(config, threads=1)
    sens = pd.DataFrame(S.sensitivity(sweep.spec, sweep.evaluate)).set_index(["parameter", "metric"])["sensitivity"]
    m, c, k = 1.5, 2.0, 20.0
    zeta = c / (2 * np.sqrt(k * m))
    g = zeta * np.pi / np.sqrt(1 - zeta ** 2)
    dg_dlnzeta = np.pi * zeta / (1 - zeta ** 2) ** 1.5
    os_ = np.exp(-g)
    # ln y = -ln k + ln(1 + e^-g); d ln ζ / d ln c = 1, d ln ζ / d ln k = -1/2
    dlny_dlnzeta = -os_ * dg_dlnzeta * 1.0 / (1 + os_)
    assert sens["damping", "peak_displacement"] == pytest.approx(dlny_dlnzeta, abs=2e-3)
    assert sens["stiffness", "peak_displacement"] == pytest.approx(-1 - 0.5 * dlny_dlnzeta, abs=2e-3)
    # overshoot = 100 e^-g: d ln / d ln c = -dg/dlnζ
    assert sens["damping", "overshoot"] == pytest.approx(-dg_dlnzeta, abs=5e-3)
    assert sens["stiffness", "overshoot"] == pytest.approx(0.5 * dg_dlnzeta, abs=5e-3)


def test_sobol_method_on_quarter_car(write_toml, tmp_path):
    variables = "spring_stiffness = { min = 10000.0, max = 40000.0 }\ndamping = { min = 500.0, max = 4000.0 }\n"
    config = load(write_toml(QC.format(road="bump", t_end=2.0) + sweep_table(
        "sobol", variables, 'samples = 128\nmetrics = ["peak_displacement", "rms_acceleration"]')))
    result = S.sweep(config, workers=2)
    result.save(tmp_path / "sobol")
    assert result.points == 128 * 4
    table = pd.read_csv(tmp_path / "sobol" / "sobol.csv")
    assert list(table.columns) == ["metric", "parameter", "S1", "S1_conf", "ST", "ST_conf"] and len(table) == 6
    assert ((table["ST"] > -0.05) & (table["ST"] < 1.1) & (table["S1_conf"] > 0)).all()
    assert (tmp_path / "sobol" / "sobol.png").exists() and (tmp_path / "sobol" / "scatter.png").exists()


def test_progress_line(capsys):
    from susopt.cli import ProgressBar
    bar = ProgressBar("sweep", "designs")
    bar(200, 1000)
    bar(500, 1000)
    bar.close()
    line = capsys.readouterr().err
    assert "500/1,000 designs" in line and "/s ETA" in line and "50.0%" in line


def test_large_sweeps_plot_a_subsample_but_find_the_true_best(write_toml, tmp_path, monkeypatch):
    config = load(write_toml(QC.format(road="bump", t_end=1.0) + sweep_table("grid", GRID, "chunk = 8")))
    full = S.sweep(config, workers=1)
    monkeypatch.setattr(figures, "PLOT_ROWS", 12)
    keep, axes = figures.plot_rows(S.section(config), 45)
    assert len(keep) == 9 and [len(a) for a in axes] == [3, 3]  # strides 3 and 2 of the 9 x 5 grid
    small = S.sweep(config, workers=1)
    small.save(tmp_path / "small")
    np.testing.assert_equal(small.best, full.best)
    assert (tmp_path / "small" / "heatmap.png").exists()


@pytest.mark.slow
def test_studies_reproduce_the_regimes():
    """studies/sweep_sdof.py and studies/sweep_quarter_car.py (about 30 s)."""
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    for name in ("sweep_sdof", "sweep_quarter_car"):
        subprocess.run([sys.executable, str(root / "studies" / f"{name}.py")], check=True, capture_output=True)
    sdof = pd.read_csv(root / "results" / "studies" / "sweep_sdof" / "study.csv")
    under = sdof[sdof["zeta"] < 1]
    assert (under["step_overshoot"] - under["closed_form_overshoot"]).abs().max() < 0.01  # %-points
    fastest = sdof.loc[sdof["free_settling_x_omega_n"].idxmin()]
    assert 0.6 < fastest["zeta"] < 1.0  # just below critical damping
    qc = pd.read_csv(root / "results" / "studies" / "sweep_quarter_car" / "study.csv")
    settled = qc["settling_time"].dropna()
    assert settled.max() / settled.min() > 10 and qc["settling_time"].isna().any()
    bins = pd.cut(qc["body_damping_ratio"], [0, 0.1, 0.2, 0.3, 0.5, 1.0, 3.0])
    median = qc.groupby(bins, observed=True)["settling_time"].median().to_numpy()
    assert (np.diff(median) < 0).all()  # settling time falls as the body damping ratio rises
    assert qc[qc["body_damping_ratio"] < 0.1]["settling_time"].isna().mean() > 0.5  # ζ < 0.1: not settled


def test_parameters_that_move_the_road_input_are_refused(write_toml):
    """The half car's rear wheel sees the road delayed by wheelbase / speed."""
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "configs" / "half_car.toml").read_text()
    text += sweep_table("lhs", "front_axle_distance = { min = 1.0, max = 1.4 }", "samples = 4")
    with pytest.raises(ConfigError) as err:
        S.section(load(write_toml(text)))
    assert err.value.key == "sweep.variables.front_axle_distance" and "road input" in err.value.problem


def test_api_writes_nothing_and_save_writes_the_cli_files(write_toml, tmp_path, monkeypatch, run_cli):
    path = write_toml(QC.format(road="bump", t_end=1.0) + sweep_table("grid", GRID, "chunk = 8"))
    monkeypatch.chdir(tmp_path)
    before = set(tmp_path.rglob("*"))
    result = S.sweep(path, workers=1)
    assert set(tmp_path.rglob("*")) == before  # nothing written
    figs = result.plot()
    assert set(figs) == {"heatmap", "tornado"} and all(hasattr(f, "savefig") for f in figs.values())
    result.save(tmp_path / "api")
    code, _, err = run_cli("sweep", path, "--workers", "1")
    assert code == 0, err
    api, cli = tmp_path / "api", tmp_path / "out"
    assert sorted(p.name for p in api.iterdir()) == sorted(p.name for p in cli.iterdir())
    for name in ("sweep.csv", "sensitivity.csv"):
        assert (api / name).read_bytes() == (cli / name).read_bytes()
    frame = pd.read_csv(api / "sweep.csv")
    pd.testing.assert_frame_equal(result.to_frame(), frame)
    summary = json.loads((api / "sweep.json").read_text())
    assert set(result.columns) <= set(summary["units"]) and summary["units"]["damping"] == "N s/m"


def test_constraints_bound_the_best_design(write_toml):
    text = QC.format(road="bump", t_end=1.0) + sweep_table(
        "grid", GRID, 'metrics = ["peak_displacement", "max_suspension_travel"]\n'
        '[sweep.constraints]\nmax_suspension_travel = 0.045')
    result = S.sweep(load(write_toml(text)), workers=1)
    frame = result.to_frame()
    ok = frame[frame["max_suspension_travel"] <= 0.045]
    assert 0 < len(ok) < len(frame) and (frame["feasible"] == (frame["max_suspension_travel"] <= 0.045)).all()
    assert result.best["peak_displacement"] == ok["peak_displacement"].min()
    assert result.best["peak_displacement"] > frame["peak_displacement"].min()  # the limit binds
    assert result.summary()["feasible_designs"] == len(ok)
    assert result.summary()["lift_off_designs"] == int(frame["wheel_lift_off"].sum())


def test_nan_counts_are_per_design_without_padding(write_toml):
    """3 designs in a 64-lane batch, settling never reached within 0.3 s."""
    text = QC.format(road="step", t_end=0.3) + sweep_table("grid", "damping = { values = [300.0, 400.0, 500.0] }")
    result = S.sweep(load(write_toml(text)), workers=2)
    assert result.points == 3 and result.nan["settling_time"] == 3 and result.nan["peak_displacement"] == 0


@pytest.mark.parametrize("variables,extra,key,fragment", [
    ("damping = { min = 300.0, max = 6000.0, points = 1000000000000 }", 'method = "grid"',
     "sweep.variables.damping.points", "memory and work budgets"),
    (("damping = { min = 300.0, max = 6000.0, points = 1000000 }\n"
     "spring_stiffness = { min = 1e4, max = 5e4, points = 1000000 }"), 'method = "grid"',
     "sweep.variables.damping.points", "beyond the sweep's budget"),
    ("damping = { min = 300.0, max = 6000.0 }", 'method = "lhs"\nsamples = 500000000', "sweep.samples", "beyond the sweep's budget"),
    ("tire_stiffness = { min = 1e5, max = 1e9 }", 'method = "lhs"\nsamples = 20', "sweep.variables.tire_stiffness",
     "stability limit"),
    ("damping = { min = 300.0, max = 6000.0 }\ntire_stiffness = { min = 1e5, max = 1e9 }", 'method = "lhs"\nsamples = 20',
     "sweep.variables.tire_stiffness", "tire_stiffness = "),
])
def test_huge_or_unstable_plans_are_refused_before_computing(write_toml, run_cli, monkeypatch, variables, extra,
                                                             key, fragment):
    path = write_toml(QC.format(road="bump", t_end=1.0) + f"\n[sweep]\n{extra}\n[sweep.variables]\n{variables}\n")
    with pytest.raises(ConfigError) as err:
        S.section(load(path))
    assert err.value.key == key and fragment in err.value.problem, str(err.value)

    def no_work(*args, **kwargs):
        raise AssertionError("the sweep started computing")

    monkeypatch.setattr(evaluate.Sweep, "__init__", no_work)
    code, _, stderr = run_cli("sweep", path)
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and key in stderr


def test_scheduler_without_dask_is_one_line(write_toml, run_cli, monkeypatch):
    monkeypatch.setattr(S, "dask_available", lambda: False)
    path = write_toml(QC.format(road="bump", t_end=1.0) + sweep_table("grid", GRID))
    code, _, err = run_cli("sweep", path, "--scheduler", "tcp://127.0.0.1:1")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "dask" in err


SCENARIOS = """
aggregate = "{aggregate}"
[[sweep.scenarios]]
name = "driver_only"
params = {{ sprung_mass = 250.0 }}
road = {{ speed = 10.0 }}
[[sweep.scenarios]]
name = "laden_fast"
weight = 3.0
params = {{ sprung_mass = 400.0 }}
road = {{ speed = 20.0, height = 0.04 }}
"""


@pytest.mark.parametrize("aggregate", ["worst", "mean"])
def test_scenarios_give_one_column_set_each_and_the_aggregate(write_toml, aggregate):
    base = QC.format(road="bump", t_end=1.5)
    vars_ = "damping = { values = [500.0, 1500.0, 4000.0] }\nspring_stiffness = { values = [15000.0, 40000.0] }"
    text = base + '\n[sweep]\nmethod = "grid"\nmetrics = ["peak_displacement", "max_suspension_travel"]\n' + \
        SCENARIOS.format(aggregate=aggregate) + "[sweep.constraints]\nmax_suspension_travel = 0.05\n" + \
        f"[sweep.variables]\n{vars_}\n"
    result = S.sweep(load(write_toml(text)), workers=1)
    frame = result.to_frame()
    metrics = ["peak_displacement", "max_suspension_travel", "min_tire_load_ratio"]
    per = {}
    for name, mass, road in [("driver_only", 250.0, "speed = 10.0"), ("laden_fast", 400.0, "speed = 20.0\nheight = 0.04")]:
        single = base.replace("tire_damping = 50.0", f"tire_damping = 50.0\nsprung_mass = {mass}").replace(
            "height = 0.05", "height = 0.05\n" + road if "height" not in road else road)
        alone = S.sweep(load(write_toml(single + sweep_table("grid", vars_, 'metrics = ["peak_displacement", '
                                                                         '"max_suspension_travel"]'), name=name)))
        per[name] = alone.to_frame()[metrics].to_numpy()
        np.testing.assert_array_equal(frame[[f"{name}.{m}" for m in metrics]].to_numpy(), per[name])
    expect = (np.maximum(per["driver_only"], per["laden_fast"]) if aggregate == "worst"
              else 0.25 * per["driver_only"] + 0.75 * per["laden_fast"])
    if aggregate == "worst":  # the worst of a minimum is the smallest
        expect[:, 2] = np.minimum(per["driver_only"][:, 2], per["laden_fast"][:, 2])
    np.testing.assert_allclose(frame[metrics].to_numpy(), expect, rtol=1e-15)
    travel = np.maximum(per["driver_only"][:, 1], per["laden_fast"][:, 1])
    np.testing.assert_array_equal(frame["feasible"], travel <= 0.05)  # the limit holds in every scenario
    assert result.summary()["scenarios"][1]["weight"] == 3.0


@pytest.mark.parametrize("scenarios,key,fragment", [
    ('[[sweep.scenarios]]\nname = "a"\nparams = { sprung_mas = 250.0 }', "sweep.scenarios[0].params.sprung_mas",
     "did you mean `sprung_mass`?"),
    ('[[sweep.scenarios]]\nname = "a"\nroad = { sped = 5.0 }', "sweep.scenarios[0].road.sped", "did you mean `speed`?"),
    ('[[sweep.scenarios]]\nname = "a"\n[[sweep.scenarios]]\nname = "a"', "sweep.scenarios[1].name", "duplicate"),
    ('[[sweep.scenarios]]\nname = "a"\nweight = -1.0', "sweep.scenarios[0].weight", ">= 0"),
    ('aggregate = "worse"\n[[sweep.scenarios]]\nname = "a"', "sweep.aggregate", "did you mean `worst`?"),
    ('[[sweep.scenarios]]\nname = "a"\nroad = { speed = 1e6 }', "sweep.scenarios[0].road.speed", "150"),
])
def test_bad_scenarios_name_the_key(write_toml, run_cli, scenarios, key, fragment):
    path = write_toml(QC.format(road="bump", t_end=1.0) + f'\n[sweep]\nmethod = "grid"\n{scenarios}\n'
                      "[sweep.variables]\ndamping = { values = [500.0, 1000.0] }\n")
    with pytest.raises(ConfigError) as err:
        S.section(load(path))
    assert err.value.key == key and fragment in err.value.problem, str(err.value)
    code, _, stderr = run_cli("sweep", path)
    assert code == 2 and len(stderr.strip().splitlines()) == 1


def test_road_speed_as_a_variable_equals_single_simulations(write_toml):
    """The column is named as the key; each design sees its own bump duration."""
    text = QC.format(road="bump", t_end=1.5) + sweep_table(
        "grid", "road.speed = { values = [5.0, 10.0, 20.0] }\ndamping = { values = [800.0, 3000.0] }",
        'metrics = ["peak_displacement", "settling_time", "rms_acceleration"]')
    config = load(write_toml(text))
    result = S.sweep(config, workers=1)
    frame = result.to_frame()
    assert list(frame.columns[:2]) == ["road.speed", "damping"] and result.units["road.speed"] == "m/s"
    for (speed, c), got in zip(frame[["road.speed", "damping"]].to_numpy(), frame[S.section(config).metrics].to_numpy()):
        case = sweep_spec.with_road(config, ["road.speed"], [speed])
        ref = reference(case, [[c]], ["damping"], S.section(config).metrics)[0]
        assert_same(got[None], ref[None])
    assert frame.groupby("road.speed")["peak_displacement"].nunique().eq(2).all()


def road_reference(config, rows, names, keys):
    """Single simulations of designs ``rows`` of the variables ``names``, each
    on its own road (the ``road.*`` values set on the config's road)."""
    roads = [i for i, n in enumerate(names) if n.startswith(sweep_spec.ROAD)]
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a step between grid points: the same first-order step for both
        for r in rows:
            case = sweep_spec.with_road(config, [names[i] for i in roads], [r[i] for i in roads])
            params = {n: x for i, (n, x) in enumerate(zip(names, r)) if i not in roads}
            out.append(reference(case, [list(params.values())], list(params), keys)[0])
    return np.array(out)


ROADS = {
    "step": ("height = 0.05\nstart = 0.2", ('"road.height" = { min = -0.04, max = 0.08 }\n'
             '"road.start" = { min = 0.1, max = 0.4 }')),
    "bump": ("height = 0.05\nstart = 0.2", ('"road.speed" = { min = 4.0, max = 30.0 }\n'
             '"road.height" = { min = 0.01, max = 0.08 }\n"road.length" = { min = 1.0, max = 3.0 }')),
    "three_bump": ("height = 0.05\nstart = 0.2", ('"road.speed" = { min = 5.0, max = 20.0 }\n'
                   '"road.gap" = { min = 0.0, max = 3.0 }\n"road.start" = { min = 0.0, max = 0.3 }')),
    "sine": ("height = 0.03\nstart = 0.2", ('"road.frequency" = { min = 0.5, max = 6.0 }\n'
             '"road.height" = { min = 0.01, max = 0.04 }\n"road.start" = { min = 0.0, max = 0.4 }')),
    "iso8608": ("distance = 1000.0\nstart = 0.1", ('"road.speed" = { min = 5.0, max = 30.0 }\n'
                '"road.roughness" = { min = 16e-6, max = 1000e-6 }\n"road.start" = { min = 0.0, max = 0.3 }')),
}
"""Road kind -> ([road] keys, [sweep.variables] over several of its keys at once)."""


def road_sweep(write_toml, base, kind, variables, samples, extra=""):
    """(config, spec, rows, kernel values) of an LHS sweep of ``base`` (a config
    without [road]) on a ``kind`` road over damping-like ``variables`` and the road keys."""
    keys, road_vars = ROADS[kind]
    text = base + f'[road]\nkind = "{kind}"\n{keys}\n[simulation]\nt_end = 1.5\ndt = 0.001\n'
    config = load(write_toml(text + sweep_table("lhs", variables + road_vars, f"samples = {samples}\n{extra}")))
    spec = S.section(config)
    rows = spec.plan.rows(0, spec.plan.size)
    return config, spec, rows, evaluate.Sweep(config, threads=2).evaluate(rows)


QC_MODEL = "[model]\nkind = \"quarter_car\"\n[model.params]\ntire_damping = 50.0\n"


@pytest.mark.parametrize("kind", list(ROADS))
def test_every_road_kind_per_design_equals_single_simulations(write_toml, kind):
    """Several road keys at once (and a model parameter), every design on its
    own road inside the kernel: every time-domain metric equals a single
    simulation of that design on that road."""
    metrics = [m for m in ('"peak_displacement"', '"settling_time"', '"rms_acceleration"', '"max_tire_load_ratio"',
                           '"rms_weighted_acceleration"', '"overshoot"') if kind == "step" or m != '"overshoot"']
    if kind == "iso8608":
        metrics.remove('"settling_time"')
    config, spec, rows, values = road_sweep(write_toml, QC_MODEL, kind, "damping = { min = 500.0, max = 4000.0 }\n",
                                            13, f"metrics = [{', '.join(metrics)}]")
    assert evaluate.Sweep(config, spec=spec).road is not None
    assert_same(values, road_reference(config, rows, spec.plan.names, spec.metrics))


@pytest.mark.parametrize("model,kind,extra", [
    ("half_car", "bump", ""), ("full_car", "iso8608", 'tracks = "independent"'),
    ("full_car", "sine", '"road.speed" = { min = 4.0, max = 25.0 }')])
def test_wheelbase_delay_follows_each_design_speed(write_toml, model, kind, extra):
    """Half and full car: the rear wheels see the road (a + b)/speed later,
    with each design's own speed (the ISO road on independent left and right
    tracks); every time-domain metric equals a single simulation."""
    keys, variables = ROADS[kind]
    if kind == "iso8608":
        keys += "\n" + extra
    else:
        variables += "\n" + extra
    text = (CONFIGS / f"{model}.toml").read_text().split("[road]")[0] + \
        f'[road]\nkind = "{kind}"\n{keys}\n[simulation]\nt_end = 1.5\ndt = 0.001\n'
    base = load(write_toml(text))
    metrics = [m for m in sweep_spec.available_metrics(base.model, base.excitation) if not sweep_spec.is_stationary(m)]
    config = load(write_toml(text + sweep_table("lhs", "front_damping = { min = 500.0, max = 4000.0 }\n" + variables,
                                                f"samples = 6\nmetrics = {json.dumps(metrics)}")))
    spec = S.section(config)
    rows = spec.plan.rows(0, spec.plan.size)
    values = evaluate.Sweep(config, threads=2).evaluate(rows)
    assert_same(values, road_reference(config, rows, spec.plan.names, spec.metrics))


def test_road_variables_in_every_scenario(write_toml):
    """Scenarios change the mass and the road's other keys; the road
    variables vary on top of each scenario's road. Every scenario column
    equals single simulations on that scenario's road at the design's values."""
    text = QC.format(road="bump", t_end=1.5) + sweep_table(
        "lhs", 'damping = { min = 500.0, max = 4000.0 }\n"road.speed" = { min = 4.0, max = 25.0 }\n'
        '"road.length" = { min = 1.0, max = 3.0 }',
        'samples = 9\nmetrics = ["peak_displacement", "settling_time", "rms_acceleration"]\n'
        '[[sweep.scenarios]]\nname = "light"\nparams = { sprung_mass = 250.0 }\nroad = { height = 0.03 }\n'
        '[[sweep.scenarios]]\nname = "laden"\nparams = { sprung_mass = 420.0 }\nroad = { start = 0.35 }\n')
    config = load(write_toml(text))
    result = S.sweep(config, workers=2)
    frame, spec = result.to_frame(), S.section(config)
    rows = frame[spec.plan.names].to_numpy()
    for scenario in spec.scenarios:
        got = frame[[f"{scenario.name}.{m}" for m in spec.metrics]].to_numpy()
        assert_same(got, road_reference(scenario.config, rows, spec.plan.names, spec.metrics))


@pytest.mark.parametrize("compiler", ["scalar", "vm"])
def test_road_variables_without_the_vector_kernel(write_toml, monkeypatch, compiler):
    """CasADi's scalar C and its VM take each design's road from
    ``susopt.excitation.roads`` (the half car's delay included): the same values."""
    if compiler == "vm":
        monkeypatch.setenv("SUSOPT_NO_COMPILE", "1")
    else:
        def unsupported(*args, **kwargs):
            raise simd.Unsupported("operation 99 of sweep_step has no vector form")
        monkeypatch.setattr(simd, "loop", unsupported)
    text = (CONFIGS / "half_car.toml").read_text().split("[road]")[0] + BUMP_3S.format(dt=0.001, method="rk4")
    config = load(write_toml(text.replace("t_end = 3.0", "t_end = 1.0") + sweep_table(
        "lhs", '"road.speed" = { min = 4.0, max = 25.0 }\n"road.height" = { min = 0.01, max = 0.06 }',
        'samples = 3\nmetrics = ["peak_displacement", "rms_acceleration", "max_suspension_travel"]')))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", susopt.PerformanceWarning)
        sweep = evaluate.Sweep(config, threads=1)
    assert sweep.kernel.lanes == 1
    spec = S.section(config)
    rows = spec.plan.rows(0, 3)
    assert_same(sweep.evaluate(rows), road_reference(config, rows, spec.plan.names, spec.metrics))


def test_kernel_sine_and_cosine_are_within_two_ulp():
    """The kernel's branch-free ``vsincos`` (Cody–Waite reduction, Taylor
    series) against numpy's sin and cos: at most 2 ulp where |value| > 1e-3
    and 2.3e-16 absolute, for |x| up to 10^7."""
    import ctypes

    from susopt.kernels import conditions
    from susopt.sim.compile import shared_library
    source = simd.PRELUDE.format(bytes=8 * simd.LANES, lanes=simd.LANES) + conditions.VECTOR_MATH + """
void test_sincos(long n, const double *x, double *s, double *c) {
  for (long i = 0; i < n; i += L) { vd sn, cs; vsincos(load(x + i), &sn, &cs); store(s + i, sn); store(c + i, cs); }
}
"""
    library = shared_library("test_sincos", source, ("-march=native",))
    if library is None:
        pytest.skip("no C compiler")
    fn = ctypes.CDLL(str(library)).test_sincos
    double_p = ctypes.POINTER(ctypes.c_double)
    fn.argtypes = [ctypes.c_long, double_p, double_p, double_p]
    rng = np.random.default_rng(0)
    for high in (np.pi / 4, 10.0, 1e3, 1e7):
        x = rng.uniform(-high, high, 200_000)
        s, c = np.empty_like(x), np.empty_like(x)
        fn(len(x), *(a.ctypes.data_as(double_p) for a in (x, s, c)))
        for got, ref in ((s, np.sin(x)), (c, np.cos(x))):
            assert np.abs(got - ref).max() <= 2.3e-16
            big = np.abs(ref) > 1e-3
            assert (np.abs(got - ref)[big] / np.spacing(np.abs(ref[big]))).max() <= 2.0


@pytest.mark.parametrize("road,variable,fragment", [
    ("step", "road.length = { values = [1.0, 2.0] }", "cannot vary on the step road"),
    ("bump", "road.sped = { values = [1.0, 2.0] }", "cannot vary on the bump road"),
    ("bump", "road.speed = { values = [10.0, 2000.0] }", "150"),
    ("bump", "road.speed = { values = [10.0, 140.0] }\nroad.length = { values = [0.1, 2.0] }", "samples across the bump"),
])
def test_road_variables_that_cannot_vary_name_the_key(write_toml, road, variable, fragment):
    config = load(write_toml(QC.format(road=road, t_end=1.0) + sweep_table("grid", variable)))
    with pytest.raises(ConfigError) as err:
        S.section(config)
    assert err.value.key.startswith("sweep.variables.road.") and fragment in err.value.problem, str(err.value)


ISO = """
[model]
kind = "quarter_car"
[road]
kind = "iso8608"
class = "C"
speed = 20.0
[simulation]
t_end = 2.0
dt = 0.001
"""


def test_stationary_metrics_sweep_with_road_speed(write_toml):
    """Stationary metrics need no kernel; each design (and its speed) equals a
    single ``susopt.analysis.stationary.metrics`` call."""
    from susopt.analysis import stationary
    keys = ["stationary_rms_acceleration", "stationary_rms_suspension_travel", "stationary_rms_tire_load_ratio"]
    text = ISO + sweep_table("lhs", "damping = { min = 500.0, max = 5000.0 }\n\"road.speed\" = { min = 5.0, max = 40.0 }",
                             f'samples = 200\nmetrics = {keys}\nbest = "stationary_rms_acceleration"')
    config = load(write_toml(text))
    result = S.sweep(config)
    assert result.lanes is None and result.units["stationary_rms_acceleration"] == "m/s²"
    frame = result.to_frame()
    for c, v, *got in frame[["damping", "road.speed", *keys]].to_numpy()[::40]:
        road = sweep_spec.with_road(config, ["road.speed"], [v]).excitation
        ref = stationary.metrics(config.model, {**config.params, "damping": c}, road, keys)
        np.testing.assert_allclose(got, [ref[k] for k in keys], rtol=1e-12)


def test_stationary_and_time_metrics_together(write_toml):
    keys = ["stationary_rms_acceleration", "rms_acceleration"]
    config = load(write_toml(ISO + sweep_table("grid", "damping = { values = [800.0, 2000.0, 4000.0] }",
                                               f"metrics = {keys}")))
    frame = S.sweep(config, workers=1).to_frame()
    assert list(frame.columns) == ["damping", *keys, "min_tire_load_ratio", "wheel_lift_off"]
    # a 2 s seeded road against the exact stationary value: the same order of magnitude
    ratio = frame["rms_acceleration"] / frame["stationary_rms_acceleration"]
    assert ((ratio > 0.3) & (ratio < 3)).all()


def test_stationary_metric_off_an_iso_road_is_refused(write_toml):
    config = load(write_toml(QC.format(road="bump", t_end=1.0) + sweep_table(
        "grid", "damping = { values = [800.0, 2000.0] }", 'metrics = ["stationary_rms_acceleration"]')))
    with pytest.raises(ConfigError) as err:
        S.section(config)
    assert err.value.key == "sweep.metrics" and "stationary_rms_acceleration" in err.value.problem


def test_iso_roughness_is_a_road_variable(write_toml):
    """``road.roughness`` (Gd(n0), m^3) scales the road: RMS responses grow with
    its square root, the stationary ones equal susopt.analysis.stationary per design."""
    import dataclasses

    import susopt
    from susopt.analysis import stationary
    path = write_toml("""
        [model]
        kind = "quarter_car"
        [road]
        kind = "iso8608"
        speed = 20.0
        distance = 1000.0
        [simulation]
        t_end = 2.0
        [sweep]
        method = "grid"
        metrics = ["rms_acceleration", "stationary_rms_acceleration"]
        [sweep.variables]
        "road.roughness" = { values = [64e-6, 256e-6] }
    """)
    frame = susopt.sweep(path).to_frame()
    ratio = frame["rms_acceleration"].iloc[1] / frame["rms_acceleration"].iloc[0]
    assert abs(ratio - 2.0) < 1e-9
    config = load(path)
    for gd, value in zip(frame["road.roughness"], frame["stationary_rms_acceleration"]):
        road = dataclasses.replace(config.excitation, gd0=gd)
        expected = stationary.metrics(config.model, config.params, road, ["stationary_rms_acceleration"])
        assert abs(value / expected["stationary_rms_acceleration"] - 1) < 1e-12


NONLINEAR_CORNER = """
[model]
kind = "quarter_car"
[model.spring]
kind = "table"
compression = [-0.08, 0.0, 0.05, 0.09]
force = [1400.0, 2943.0, 4100.0, 5600.0]
[model.damper]
kind = "table"
velocity = [-1.0, -0.1, 0.0, 0.1, 1.0]
force = [-1500.0, -500.0, 0.0, 1400.0, 3200.0]
[model.bump_stop]
compression = [0.02, 0.035, 0.05, 0.07]
force = [0.0, 400.0, 2000.0, 9000.0]
[model.tire]
lift_off = true
[road]
kind = "bump"
height = 0.08
length = 1.0
speed = 10.0
start = 0.2
[simulation]
t_end = 2.0
dt = 0.001
method = "{method}"
"""


def sweep_every_metric(write_toml, text: str, variables: str, samples: int):
    """(keys, kernel values, single-simulation reference) of an LHS sweep of
    ``text`` over ``variables`` recording every time-domain metric it has."""
    base = load(write_toml(text))
    keys = sweep_spec.available_metrics(base.model, base.excitation)
    config = load(write_toml(text + sweep_table("lhs", variables, f"samples = {samples}\nmetrics = {json.dumps(keys)}")))
    spec = S.section(config)
    rows = spec.plan.rows(0, spec.plan.size)
    values = evaluate.Sweep(config, threads=2).evaluate(rows)
    return keys, values, reference(config, rows, spec.plan.names, spec.metrics)


BUMP_3S = """
[road]
kind = "bump"
height = 0.05
length = 2.0
speed = 10.0
start = 0.2
[simulation]
t_end = 3.0
dt = {dt}
method = "{method}"
"""


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_nonlinear_sweep_equals_single_simulations(write_toml, method):
    """Tables, bump stop and tyre lift-off (the wheel leaves the road on this
    8 cm bump): every time-domain metric of the sweep kernel equals a single
    simulation of the same design, the static equilibrium recomputed per design."""
    keys, values, ref = sweep_every_metric(
        write_toml, NONLINEAR_CORNER.format(method=method),
        "damper.rebound_scale = { min = 0.3, max = 3.0 }\nsprung_mass = { min = 200.0, max = 400.0 }", 11)
    assert {"tire_lift_off_time", "max_bump_stop_force", "rms_weighted_acceleration"} <= set(keys)
    assert (ref[:, keys.index("tire_lift_off_time")] > 0).any()
    assert_same(values, ref)


def test_full_car_sweep_equals_single_simulations(write_toml):
    """Four corners and a seat: the worst corner of each role, the seat's Wk-weighted RMS."""
    text = (CONFIGS / "full_car.toml").read_text().split("[road]")[0] + BUMP_3S.format(dt=0.001, method="rk4")
    keys, values, ref = sweep_every_metric(
        write_toml, text, "front_damping = { min = 500.0, max = 4000.0 }\n"
        "seat_stiffness = { min = 20000.0, max = 80000.0 }", 9)
    assert "seat_rms_weighted_acceleration" in keys and "max_suspension_travel" in keys
    assert_same(values, ref)


def test_half_car_euler_sweep_equals_single_simulations(write_toml):
    """Pitch and two axles, Euler steps: every time-domain metric equals a single simulation."""
    text = (CONFIGS / "half_car.toml").read_text().split("[road]")[0] + BUMP_3S.format(dt=0.0005, method="euler")
    _, values, ref = sweep_every_metric(
        write_toml, text, "rear_damping = { min = 500.0, max = 4000.0 }\n"
        "pitch_inertia = { min = 1000.0, max = 3000.0 }", 9)
    assert_same(values, ref)


CONDITION_GRID = QC.format(road="bump", t_end=1.5) + sweep_table(
    "grid", '"road.speed" = { values = [5.0, 12.0, 25.0] }\n'
    'damping = { min = 400.0, max = 5000.0, points = 5, spacing = "log" }\n'
    'spring_stiffness = { values = [12000.0, 30000.0] }',
    'metrics = ["peak_displacement", "rms_acceleration", "max_suspension_travel"]\n'
    '[sweep.constraints]\nmax_suspension_travel = 0.065')


def brute_force(frame, metric, limit_metric, limit, designs, condition):
    """(best design per condition value, best design over the worst condition) from the table."""
    ok = frame[limit_metric] <= limit
    per = {c: tuple(g[ok[g.index]].sort_values(metric).iloc[0][designs]) for c, g in frame.groupby(condition)}
    grouped = frame.assign(ok=ok).groupby(designs)
    worst = grouped[metric].max()[grouped["ok"].all()]
    return per, worst.idxmin(), worst.min()


def test_grid_conditions_best_per_condition_and_over_the_worst(write_toml, run_cli):
    """road.speed is an operating condition: the best design of each speed
    and the design whose worst speed is best, as a brute force over the table
    finds them; ``best`` is the latter (not the lowest speed's)."""
    path = write_toml(CONDITION_GRID)
    result = S.sweep(path, workers=2)
    frame, study = result.to_frame(), result.conditions
    designs = ["damping", "spring_stiffness"]
    per, robust, value = brute_force(frame, "peak_displacement", "max_suspension_travel", 0.065, designs,
                                     "road.speed")
    assert study.source == "plan" and study.variables == ["road.speed"] and len(study.per_condition) == 3
    for entry in study.per_condition:
        design = entry["best"]["design"]
        assert (design["damping"], design["spring_stiffness"]) == per[entry["condition"]["road.speed"]]
    assert (result.best["damping"], result.best["spring_stiffness"]) == robust
    assert result.best["peak_displacement"] == value
    worst_rows = frame[(frame.damping == robust[0]) & (frame.spring_stiffness == robust[1])]
    assert result.best["road.speed"] == worst_rows.loc[worst_rows.peak_displacement.idxmax(), "road.speed"]
    lowest = frame[frame.max_suspension_travel <= 0.065].sort_values("peak_displacement").iloc[0]
    assert lowest["road.speed"] == 25.0 and (lowest["damping"], lowest["spring_stiffness"]) != robust  # the easy speed
    summary = result.summary()
    assert summary["best_over"] == "worst condition" and len(summary["best_per_condition"]) == 3
    assert summary["conditions"]["levels"] == {"road.speed": [5.0, 12.0, 25.0]}
    assert set(result.plot()) == {"heatmap", "conditions", "tornado"}
    code, out, _ = run_cli("sweep", path, "--workers", "1")
    assert code == 0 and "over the worst condition" in out and "best per condition: road.speed = 5:" in out


def test_lhs_conditions_evaluate_every_design_at_the_levels(write_toml):
    """An LHS plan does not repeat a design at another speed: every design is
    evaluated again at five speeds from min to max, and the bests follow from
    those values (here checked against the evaluator on the same rows)."""
    text = QC.format(road="bump", t_end=1.5) + sweep_table(
        "lhs", '"road.speed" = { min = 5.0, max = 25.0 }\ndamping = { min = 400.0, max = 5000.0 }',
        'samples = 24\nmetrics = ["peak_displacement", "settling_time"]')
    config = load(write_toml(text))
    result = S.sweep(config, workers=2)
    study = result.conditions
    np.testing.assert_array_equal(study.levels[:, 0], np.linspace(5.0, 25.0, 5))
    assert study.source == "evaluated" and len(study.designs) == 24
    rows = np.column_stack([np.tile(study.levels[:, 0], 24), np.repeat(study.designs[:, 0], 5)])
    values = evaluate.Sweep(config, threads=1).evaluate(rows).reshape(24, 5, -1)
    np.testing.assert_array_equal(study.values[0], values)
    j = S.section(config).metrics.index("peak_displacement")
    for c, entry in enumerate(study.per_condition):
        assert entry["best"]["design"]["damping"] == study.designs[np.nanargmin(values[:, c, j]), 0]
    worst = values[:, :, j].max(axis=1)
    assert result.best["damping"] == study.designs[np.argmin(worst), 0]
    assert result.best["peak_displacement"] == worst.min()
    assert result.best["road.speed"] == study.levels[np.argmax(values[np.argmin(worst), :, j]), 0]


def test_scenarios_are_conditions_too(write_toml):
    """With scenarios the conditions are scenario × speed: one best per pair;
    over the worst condition the scenario aggregate (worst) then the worst speed.
    Without road variables the best is the aggregate's, as before, and each
    scenario has its own best."""
    scenarios = ('[[sweep.scenarios]]\nname = "light"\nparams = { sprung_mass = 250.0 }\n'
                 '[[sweep.scenarios]]\nname = "laden"\nparams = { sprung_mass = 420.0 }\n')
    result = S.sweep(write_toml(CONDITION_GRID + scenarios), workers=2)
    study = result.conditions
    assert [e["condition"] for e in study.per_condition[:2]] == [{"scenario": "light", "road.speed": 5.0},
                                                                 {"scenario": "light", "road.speed": 12.0}]
    assert len(study.per_condition) == 6
    frame = result.to_frame()
    designs = ["damping", "spring_stiffness"]
    ok = frame[["light.max_suspension_travel", "laden.max_suspension_travel"]].max(axis=1) <= 0.065
    grouped = frame.assign(ok=ok).groupby(designs)
    worst = grouped["peak_displacement"].max()[grouped["ok"].all()]
    assert (result.best["damping"], result.best["spring_stiffness"]) == worst.idxmin()
    plain = S.sweep(write_toml(QC.format(road="bump", t_end=1.0) + sweep_table(
        "grid", "damping = { values = [500.0, 1500.0, 4000.0] }", 'metrics = ["peak_displacement"]\n' + scenarios),
        name="plain"), workers=1)
    table = plain.to_frame()
    assert plain.best["damping"] == table.loc[table.peak_displacement.idxmin(), "damping"]
    assert "light.peak_displacement" in plain.best and plain.conditions.variables == []
    for entry, name in zip(plain.conditions.per_condition, ("light", "laden")):
        assert entry["best"]["design"]["damping"] == table.loc[table[f"{name}.peak_displacement"].idxmin(), "damping"]
    assert "best_per_condition" in plain.summary()

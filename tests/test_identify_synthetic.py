"""susopt identify recovers known parameters from synthetic records with noise,
and its standard errors match the scatter over noise seeds and an independent
Gauss-Newton with finite differences."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from identify_synthetic import quarter_car_outputs, road, spencer_force, stroke, voltage

import susopt
from susopt.jobs.identify.rollout import Rollout
from susopt.jobs.identify.systems import build
from susopt.models.dampers import SPENCER

TRUTH = {q.name: q.default for q in SPENCER} | {"f0": -100.0}


def _spencer_record(path, seed, sigma=5.0, fs=2000.0, duration=0.4):
    t = np.arange(0.0, duration, 1 / fs)
    x, v = stroke(t)
    F = spencer_force(TRUTH, t) + np.random.default_rng(seed).normal(0.0, sigma, t.size)
    pd.DataFrame({"t": t, "x_cm": 100 * x, "v_cm": 100 * v, "volt": voltage(t), "F": F}).to_csv(path, index=False)
    return path


def _spencer_tables(path, variables):
    return {"model": {"kind": "mr_damper", "params": {"f0": -100.0}},
            "identify": {"data": str(path), "time": "t",
                         "inputs": {"displacement": {"column": "x_cm", "scale": 0.01},
                                    "velocity": {"column": "v_cm", "scale": 0.01}, "voltage": "volt"},
                         "outputs": {"force": {"column": "F"}}, "variables": variables}}


SPENCER_VARIABLES = {"c0a": [10.0, 1e5], "c1a": [100.0, 1e6], "alpha_a": [-1e6, 1e6],
                     "alpha_b": [-1e6, 1e6], "eta": [1.0, 1e4], "f0": [-1e3, 1e3]}


def test_rollout_matches_radau_and_stays_stable(tmp_path):
    """The substepped RK4 rollout agrees with Radau at tight tolerance, also
    for a Bouc-Wen shape 30 times stiffer than the paper's (more substeps)."""
    t = np.arange(0.0, 0.15, 1 / 2000.0)
    x, v = stroke(t)
    system = build("mr_damper")
    D = np.vstack([x, v, voltage(t)])
    for scale in (1.0, 30.0):
        P = dict(TRUTH, gamma=TRUTH["gamma"] * scale, beta=TRUTH["beta"] * scale)
        ro = Rollout(system, t, D)
        _, Y, _ = ro.run([P[n] for n in system.param_names], system.initial_state(D[:, 0], None), False)
        ref = spencer_force(P, t)
        assert ro.finite
        assert np.sqrt(np.mean((Y[0] - ref) ** 2)) < 0.5  # N, on forces of ~1 kN
    assert ro.substeps > 1


def test_spencer_recovered_within_three_standard_errors(tmp_path):
    result = susopt.identify(_spencer_tables(_spencer_record(tmp_path / "rig.csv", seed=1), SPENCER_VARIABLES))
    assert result.converged
    for name, est in result.parameters.items():
        assert abs(est["value"] - TRUTH[name]) < 3 * est["std_error"], (name, est, TRUTH[name])
        lo, hi = est["ci95"]
        assert lo < est["value"] < hi
    assert 4.0 < result.fit["force"]["rmse"] < 6.0  # the noise, sigma = 5 N
    assert result.estimator["sigma2"] == pytest.approx(25.0, rel=0.15)
    assert result.fit["force"]["whiteness"]["white"]


def _quarter_car_record(path, seed, truth, n=4000, fs=1000.0, sigma=(0.05, 2e-4)):
    t = np.arange(n) / fs
    zr = road(t)
    y = quarter_car_outputs(truth, t, zr, ("body_acceleration", "suspension_travel"))
    rng = np.random.default_rng(seed)
    frame = pd.DataFrame({"t": t, "zr": zr, "acc": y[0] + rng.normal(0, sigma[0], n),
                          "travel_mm": 1e3 * (y[1] + rng.normal(0, sigma[1], n))})
    frame.to_csv(path, index=False)
    return path, t, zr, frame


QC_TRUTH = {"sprung_mass": 300.0, "unsprung_mass": 60.0, "spring_stiffness": 16000.0, "damping": 1000.0,
            "tire_stiffness": 190000.0, "tire_damping": 0.0}
QC_VARIABLES = {"spring_stiffness": [1e3, 1e5], "damping": [10.0, 1e4], "tire_stiffness": [1e4, 1e6]}
QC_START = {"spring_stiffness": 12000.0, "damping": 1500.0, "tire_stiffness": 150000.0}


def _qc_tables(path, sigma=(0.05, 2e-4)):
    return {"model": {"kind": "quarter_car", "params": QC_START},
            "identify": {"data": str(path), "inputs": {"road": "zr"},
                         "outputs": {"body_acceleration": {"column": "acc", "weight": 1 / sigma[0]},
                                     "suspension_travel": {"column": "travel_mm", "scale": 1e-3,
                                                           "weight": 1 / sigma[1]}},
                         "variables": QC_VARIABLES}}


def _gauss_newton_fd(t, zr, frame, sigma=(0.05, 2e-4), iterations=8):
    """Independent Gauss-Newton: lsim simulations, central finite differences."""
    names = list(QC_VARIABLES)
    meas = np.vstack([frame["acc"], 1e-3 * frame["travel_mm"]])
    w = 1 / np.array(sigma)[:, None]

    def res(q):
        y = quarter_car_outputs({**QC_TRUTH, **dict(zip(names, q))}, t, zr, ("body_acceleration", "suspension_travel"))
        return (w * (y - meas)).ravel()

    q = np.array([QC_START[n] for n in names])
    for _ in range(iterations):
        r = res(q)
        J = np.column_stack([(res(q + e) - res(q - e)) / (2 * e[i]) for i, e in enumerate(np.diag(1e-5 * q))])
        q = q + np.linalg.lstsq(J, -r, rcond=None)[0]
    r = res(q)
    J = np.column_stack([(res(q + e) - res(q - e)) / (2 * e[i]) for i, e in enumerate(np.diag(1e-5 * q))])
    s2 = (r @ r) / (r.size - len(q))
    return q, np.sqrt(np.diag(s2 * np.linalg.inv(J.T @ J)))


def test_quarter_car_rig_matches_truth_and_independent_gauss_newton(tmp_path):
    path, t, zr, frame = _quarter_car_record(tmp_path / "qc.csv", seed=3, truth=QC_TRUTH)
    result = susopt.identify(_qc_tables(path))
    assert result.converged
    q_gn, se_gn = _gauss_newton_fd(t, zr, frame)
    for i, name in enumerate(QC_VARIABLES):
        est = result.parameters[name]
        assert abs(est["value"] - QC_TRUTH[name]) < 3 * est["std_error"]
        assert abs(est["value"] / QC_TRUTH[name] - 1) < 0.01
        assert est["value"] == pytest.approx(q_gn[i], rel=1e-4)
        assert est["std_error"] == pytest.approx(se_gn[i], rel=0.02)


def test_standard_errors_match_the_scatter_over_noise_seeds(tmp_path):
    """Over 10 noise seeds the z-scores (estimate - truth)/std_error have an RMS near 1."""
    z = []
    for seed in range(10):
        path, *_ = _quarter_car_record(tmp_path / f"qc{seed}.csv", seed=100 + seed, truth=QC_TRUTH, n=1500)
        result = susopt.identify(_qc_tables(path))
        z.append([(p["value"] - QC_TRUTH[n]) / p["std_error"] for n, p in result.parameters.items()])
    z = np.array(z)
    assert np.all(np.abs(z) < 4)
    rms = np.sqrt(np.mean(z ** 2, axis=0))
    assert np.all((rms > 0.5) & (rms < 1.6)), rms  # chi-square(10) 99 % band: 0.52..1.56


def test_multiple_shooting_reaches_the_single_shooting_estimate(tmp_path):
    """From a poor start (damping 5x, stiffness 0.5x) the 8-segment multiple
    shooting estimate, polished by single shooting, is the truth's neighbourhood
    and equals single shooting's from a good start."""
    path, *_ = _quarter_car_record(tmp_path / "qc.csv", seed=7, truth=QC_TRUTH, n=3000)
    tables = _qc_tables(path)
    single = susopt.identify(tables)
    tables["model"]["params"] = {"spring_stiffness": 8000.0, "damping": 5000.0, "tire_stiffness": 100000.0}
    tables["identify"]["segments"] = 8
    multiple = susopt.identify(tables)
    assert multiple.converged and "multiple shooting (8 segments)" in multiple.estimator["message"]
    for name, est in multiple.parameters.items():
        assert est["value"] == pytest.approx(single.parameters[name]["value"], rel=1e-6)
        assert est["std_error"] == pytest.approx(single.parameters[name]["std_error"], rel=1e-4)

"""Standard errors that allow for autocorrelated residuals (the HAC sandwich of
susopt.jobs.identify.uncertainty) against independent references: the kernel
quadratic form written out as an n x n matrix, Andrews' bandwidth at a known
AR(1) coefficient, the exact covariance of the estimate under AR(1) noise of
known phi, and the coverage of the 95 % intervals over many noise seeds."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from identify_synthetic import ar1_noise, ar1_times, quarter_car_outputs, road

import susopt
from susopt.errors import AccuracyWarning
from susopt.jobs.identify.uncertainty import andrews_bandwidth, hac_covariance

QC_TRUTH = {"sprung_mass": 300.0, "unsprung_mass": 60.0, "spring_stiffness": 16000.0, "damping": 1000.0,
            "tire_stiffness": 190000.0, "tire_damping": 0.0}
QC_VARIABLES = {"spring_stiffness": [1e3, 1e5], "damping": [10.0, 1e4], "tire_stiffness": [1e4, 1e6]}
QC_START = {"spring_stiffness": 12000.0, "damping": 1500.0, "tire_stiffness": 150000.0}
SIGMA = (0.05, 2e-4)  # body acceleration m/s^2, suspension travel m
OUTPUTS = ("body_acceleration", "suspension_travel")


@pytest.mark.parametrize("prewhitened", [False, True])
def test_sandwich_equals_the_kernel_quadratic_form_written_out(prewhitened):
    """(J^T J)^-1 Omega (J^T J)^-1 N/(N-p) with Omega = R E^T K E R^T, the Bartlett
    kernel K_ts = max(0, 1 - |t - s|/S) formed as a full matrix over the sample
    times, E the scores s_t = sum_o J_(o,t) r_(o,t) (prewhitened: e_t = s_t - A s_(t-1),
    A from the normal equations, R = (I - A)^-1), against the lag-sum implementation."""
    rng = np.random.default_rng(4)
    T, p, bandwidth = 300, 3, 17.5
    base = np.column_stack([np.sin(np.arange(T) / 9.0), np.cos(np.arange(T) / 23.0), np.ones(T)])
    J = np.vstack([base, 0.5 * base[::-1]]) * [1.0, 1e3, 1e-4] + 0.1 * rng.normal(size=(2 * T, p))
    r = np.concatenate([ar1_noise(rng, T, 1.0, 0.8), ar1_noise(rng, T, 2.0, 0.5)])
    cov, used = hac_covariance(J, r, 2, bandwidth, prewhitened=prewhitened)
    S = (J * r[:, None])[:T] + (J * r[:, None])[T:]  # the two outputs of one sample time together
    R = np.eye(p)
    if prewhitened:
        A = (S[1:].T @ S[:-1]) @ np.linalg.inv(S[:-1].T @ S[:-1])
        col = np.linalg.norm(J, axis=0)  # the adjustment looks at A for the column-equilibrated J
        assert np.linalg.svd(A * col[None, :] / col[:, None], compute_uv=False)[0] < 0.97  # none here
        S, R = S[1:] - S[:-1] @ A.T, np.linalg.inv(np.eye(p) - A)
    t = np.arange(S.shape[0])
    K = np.maximum(0.0, 1.0 - np.abs(t[:, None] - t[None, :]) / bandwidth)
    bread = np.linalg.inv(J.T @ J)
    meat = R @ S.T @ K @ S @ R.T * (2 * T) / (2 * T - p)
    assert used == bandwidth
    np.testing.assert_allclose(cov, bread @ meat @ bread, rtol=1e-9)


@pytest.mark.parametrize("phi", [0.5, 0.9])
def test_andrews_bandwidth_at_a_known_ar1_coefficient(phi):
    """On a long AR(1) score the plug-in approaches 1.1447 (alpha T)^(1/3),
    alpha = 4 phi^2 / ((1 - phi)^2 (1 + phi)^2) (Andrews 1991, eq. 6.4, one component)."""
    T = 200_000
    rng = np.random.default_rng(1)
    S = np.column_stack([ar1_noise(rng, T, 1.0, phi), 1e6 * ar1_noise(rng, T, 1.0, phi)])
    alpha = 4 * phi ** 2 / ((1 - phi) ** 2 * (1 + phi) ** 2)
    assert andrews_bandwidth(S) == pytest.approx(1.1447 * (alpha * T) ** (1 / 3), rel=0.03)


def test_coverage_of_a_linear_regression_with_ar1_errors():
    """400 seeds of y = X b + e, e AR(1) with phi = 0.9: the robust 95 % intervals
    cover the true coefficients about 95 % of the time, the white-noise ones about
    37 % (their standard errors are sqrt((1 - phi)/(1 + phi)) = 0.23 of the true
    ones for slowly varying regressors). Without prewhitening the kernel's bias
    shows (about 90 %)."""
    T, phi = 2000, 0.9
    t = np.arange(T) / 1000.0
    X = np.column_stack([np.sin(2 * np.pi * 0.7 * t), np.sin(2 * np.pi * 4.1 * t + 1.0), np.ones(T)])
    b = np.array([1.0, 2.0, 0.5])
    rng = np.random.default_rng(0)
    naive, robust, plain = [], [], []
    for _ in range(400):
        y = X @ b + ar1_noise(rng, T, 0.1, phi)
        est = np.linalg.lstsq(X, y, rcond=None)[0]
        r = X @ est - y
        se_naive = np.sqrt(np.diag(r @ r / (T - 3) * np.linalg.inv(X.T @ X)))
        se_robust = np.sqrt(np.diag(hac_covariance(X, r, 1)[0]))
        se_plain = np.sqrt(np.diag(hac_covariance(X, r, 1, prewhitened=False)[0]))
        naive.append(np.abs(est - b) < 1.96 * se_naive)
        robust.append(np.abs(est - b) < 1.96 * se_robust)
        plain.append(np.abs(est - b) < 1.96 * se_plain)
    # 1,200 intervals: the binomial standard error of a 95 % coverage is 0.6 %, of 37 % 1.4 %
    assert 0.925 < np.mean(robust) < 0.97, np.mean(robust, axis=0)
    assert 0.85 < np.mean(plain) < np.mean(robust), np.mean(plain, axis=0)
    assert np.mean(naive) < 0.5, np.mean(naive, axis=0)


def _record(path, seed, phi, n):
    t = np.arange(n) / 1000.0
    zr = road(t)
    y = quarter_car_outputs(QC_TRUTH, t, zr, OUTPUTS)
    rng = np.random.default_rng(seed)
    pd.DataFrame({"t": t, "zr": zr, "acc": y[0] + ar1_noise(rng, n, SIGMA[0], phi),
                  "travel": y[1] + ar1_noise(rng, n, SIGMA[1], phi)}).to_csv(path, index=False)
    return t, zr


def _tables(path):
    return {"model": {"kind": "quarter_car", "params": QC_START},
            "identify": {"data": str(path), "inputs": {"road": "zr"},
                         "outputs": {"body_acceleration": {"column": "acc", "weight": 1 / SIGMA[0]},
                                     "suspension_travel": {"column": "travel", "weight": 1 / SIGMA[1]}},
                         "variables": QC_VARIABLES}}


def _exact_ar1_std_errors(values, t, zr, phi):
    """sqrt diag of (J^T J)^-1 J^T Sigma J (J^T J)^-1, Sigma the AR(1) correlation of the
    weighted noise (phi^|i-j| per output), J by central differences on lsim."""
    names = list(QC_VARIABLES)
    q = np.array([values[n] for n in names])
    w = 1 / np.array(SIGMA)[:, None]

    def outputs(x):
        return w * quarter_car_outputs({**QC_TRUTH, **dict(zip(names, x))}, t, zr, OUTPUTS)

    steps = 1e-5 * q
    J = np.stack([(outputs(q + e) - outputs(q - e)) / (2 * h) for e, h in zip(np.diag(steps), steps)], axis=-1)
    A = sum(J[o].T @ J[o] for o in range(2))
    B = sum(J[o].T @ ar1_times(phi, J[o]) for o in range(2))
    bread = np.linalg.inv(A)
    return np.sqrt(np.diag(bread @ B @ bread)), np.sqrt(np.diag(bread))


def test_identify_robust_errors_match_the_exact_ar1_covariance(tmp_path):
    """A quarter-car rig record with AR(1) noise (phi = 0.9, known): std_error_robust
    within 25 % of the exact standard errors (the HAC estimate's own scatter is
    about 10 % at this bandwidth), the white-noise std_error far below them; the
    coloured residuals are warned about; identified.json carries the block that
    [tune.uncertainty] from = reads."""
    phi = 0.9
    t, zr = _record(tmp_path / "qc.csv", seed=5, phi=phi, n=3000)
    with pytest.warns(AccuracyWarning, match=r"residuals are not white .*Ljung-Box p = .* at 20 lags"):
        result = susopt.identify(_tables(tmp_path / "qc.csv"))
    assert result.converged
    values = {n: p["value"] for n, p in result.parameters.items()}
    exact, _ = _exact_ar1_std_errors(values, t, zr, phi)
    for i, name in enumerate(QC_VARIABLES):
        est = result.parameters[name]
        assert est["std_error_robust"] == pytest.approx(exact[i], rel=0.25), (name, est, exact[i])
        assert est["std_error"] < 0.5 * exact[i]
        lo, hi = est["ci95_robust"]
        assert hi - lo == pytest.approx(2 * 1.96 * est["std_error_robust"], rel=1e-3)
    out = result.save(tmp_path / "out")
    block = json.loads((out / "identified.json").read_text())["uncertainty"]
    assert block["method"].startswith("Newey-West (1987) HAC sandwich") and block["residuals_white"] is False
    names = list(QC_VARIABLES)
    se = np.array([block["parameters"][n]["std_error"] for n in names])
    corr = np.array([[block["correlation"][a][b] for b in names] for a in names])
    cov = np.array([[block["covariance"][a][b] for b in names] for a in names])
    np.testing.assert_allclose(cov, corr * np.outer(se, se), rtol=1e-12)
    np.testing.assert_allclose(np.diag(corr), 1.0, rtol=1e-12)
    assert se == pytest.approx([result.parameters[n]["std_error_robust"] for n in names], rel=1e-12)
    assert [block["parameters"][n]["value"] for n in names] == [values[n] for n in names]


def test_identify_robust_errors_equal_the_white_ones_on_white_noise(tmp_path):
    """With white noise (phi = 0) the sandwich agrees with s^2 (J^T J)^-1 (within 12 %)."""
    _record(tmp_path / "qc.csv", seed=6, phi=0.0, n=3000)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)  # white residuals: no notice (Ljung-Box p = 0.87 and 0.68 for this seed)
        result = susopt.identify(_tables(tmp_path / "qc.csv"))
    for est in result.parameters.values():
        assert est["std_error_robust"] == pytest.approx(est["std_error"], rel=0.12)


@pytest.mark.slow
@pytest.mark.parametrize("phi", [0.0, 0.9])
def test_coverage_over_200_noise_seeds(tmp_path, phi):
    """200 quarter-car records with AR(1) noise of known phi: the robust 95 % intervals
    cover the truth near 95 % of the time; with phi = 0.9 the white-noise ones far
    less (their standard errors are about a third of the true ones)."""
    naive, robust = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)
        for seed in range(200):
            _record(tmp_path / "qc.csv", seed=1000 + seed, phi=phi, n=1500)
            result = susopt.identify(_tables(tmp_path / "qc.csv"))
            assert result.converged
            for name, est in result.parameters.items():
                error = abs(est["value"] - QC_TRUTH[name])
                naive.append(error <= est["ci95"][1] - est["value"])
                robust.append(error <= est["ci95_robust"][1] - est["value"])
    print(f"phi = {phi}: coverage white-noise {np.mean(naive):.3f}, robust {np.mean(robust):.3f} (600 intervals)")
    # measured: phi = 0: 0.960 white-noise, 0.955 robust; phi = 0.9: 0.385 and 0.937 (0.888 without prewhitening)
    assert 0.92 < np.mean(robust) < 0.98
    if phi == 0.0:
        assert 0.92 < np.mean(naive) < 0.98
    else:
        assert np.mean(naive) < 0.5

"""Standard errors that allow for autocorrelated residuals: a HAC sandwich.

The white-noise covariance s^2 (J^T J)^-1 (:func:`.lsq.covariance`) assumes
independent residuals. Model error makes the residuals of real records
strongly correlated in time (lag-1 autocorrelation 0.95 on the MR damper
record), and each sample then carries less information than the formula
counts: the standard errors are too small. The sandwich

    Cov = (J^T J)^-1  Omega  (J^T J)^-1,    Omega = N/(N - p) sum_{|l| < S} k(l/S) Gamma_l,

with Gamma_l = sum_t s_t s_(t-l)^T the autocovariances of the scores
s_t = sum_outputs J_(o,t)^T r_(o,t) (one p-vector per sample time, the
outputs of one time together) and the Bartlett kernel k(x) = 1 - |x|, is the
heteroskedasticity-and-autocorrelation-consistent (HAC) estimator of Newey &
West (1987), "A simple, positive semi-definite, heteroskedasticity and
autocorrelation consistent covariance matrix", Econometrica 55(3), 703-708.
N/(N - p) is the small-sample factor of the white-noise s^2.

The bandwidth S (in samples) is Andrews' (1991) automatic plug-in for the
Bartlett kernel ("Heteroskedasticity and autocorrelation consistent
covariance matrix estimation", Econometrica 59(3), 817-858, eqs. 5.3 and
6.4): an AR(1) fitted to each score component a (coefficient rho_a,
innovation variance sigma_a^2),

    alpha(1) = sum_a w_a 4 rho_a^2 sigma_a^4 / ((1 - rho_a)^6 (1 + rho_a)^2)
               / sum_a w_a sigma_a^4 / (1 - rho_a)^4,      S = 1.1447 (alpha(1) T)^(1/3),

T the number of sample times, with weights w_a = sigma_a^-4 so that S does not
depend on the parameters' units. S is kept below T / 2.

Before the kernel sum the scores are prewhitened by a VAR(1), s_t = A s_(t-1) + e_t
(least squares on the scores of the column-equilibrated J, so that the
adjustment does not depend on the parameters' units: singular values of A above
:data:`PREWHITEN_LIMIT` set to it),
the kernel estimate taken of e_t (its bandwidth from e_t) and recoloured,
Omega = (I - A)^-1 Omega_e (I - A)^-T: Andrews & Monahan (1992), "An improved
heteroskedasticity and autocorrelation consistent covariance matrix
estimator", Econometrica 60(4), 953-966. On strongly persistent residuals this
removes most of the kernel's downward bias: over 200 synthetic quarter-car
records with AR(1) noise of phi = 0.9 (1,500 samples) the 95 % intervals cover
the truth 94 % of the time with prewhitening, 89 % without it
(tests/test_identify_uncertainty.py).
"""

from __future__ import annotations

import numpy as np

METHOD = ("Newey-West (1987) HAC sandwich on the exact Jacobian: Bartlett kernel, VAR(1) prewhitening "
          "(Andrews & Monahan 1992), Andrews (1991) AR(1) plug-in bandwidth")
"""The method named in identified.json."""

RHO_LIMIT = 0.99
"""|rho_a| of the bandwidth's AR(1) fits is clipped here (the formula diverges at 1)."""

PREWHITEN_LIMIT = 0.97
"""Largest singular value of the prewhitening VAR(1) matrix (Andrews & Monahan 1992)."""


def scores(J: np.ndarray, r: np.ndarray, n_outputs: int) -> np.ndarray:
    """The score series s_t = sum_o J_(o,t)^T r_(o,t) (T x p) of residuals ``r``
    and Jacobian ``J`` stacked output by output (row o*T + t)."""
    T = r.size // n_outputs
    return np.einsum("otp,ot->tp", J.reshape(n_outputs, T, -1), r.reshape(n_outputs, T))


def andrews_bandwidth(S: np.ndarray) -> float:
    """Andrews' (1991) AR(1) plug-in bandwidth of the Bartlett kernel for the
    score series ``S`` (T x p), in samples, at most T / 2 (module docstring)."""
    T = S.shape[0]
    num = den = 0.0
    for a in range(S.shape[1]):
        x, y = S[:-1, a], S[1:, a]
        xx = float(x @ x)
        if xx == 0.0:
            continue
        rho = float(np.clip((x @ y) / xx, -RHO_LIMIT, RHO_LIMIT))
        innovation = y - rho * x
        if float(innovation @ innovation) == 0.0:
            continue
        # with w_a = sigma_a^-4 the innovation variances cancel
        num += 4 * rho ** 2 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        den += 1 / (1 - rho) ** 4
    if den == 0.0:
        return 1.0
    return float(min(max(1.1447 * (num / den * T) ** (1 / 3), 1.0), T / 2))


def long_run_covariance(S: np.ndarray, bandwidth: float) -> np.ndarray:
    """sum over |l| < bandwidth of (1 - |l|/bandwidth) Gamma_l (p x p), Gamma_l = sum_t s_t s_(t-l)^T."""
    omega = S.T @ S
    for lag in range(1, int(np.ceil(bandwidth))):
        weight = 1.0 - lag / bandwidth
        gamma = S[lag:].T @ S[:-lag]
        omega += weight * (gamma + gamma.T)
    return omega


def prewhiten(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, E): the VAR(1) s_t = A s_(t-1) + e_t of the scores ``S`` (T x p) by least
    squares, singular values of A above :data:`PREWHITEN_LIMIT` set to it, and the
    prewhitened series E (T-1 x p)."""
    A = np.linalg.lstsq(S[:-1], S[1:], rcond=None)[0].T
    U, sv, Vt = np.linalg.svd(A)
    if sv[0] > PREWHITEN_LIMIT:
        A = (U * np.minimum(sv, PREWHITEN_LIMIT)) @ Vt
    return A, S[1:] - S[:-1] @ A.T


def hac_covariance(J_theta: np.ndarray, r: np.ndarray, n_outputs: int, bandwidth: float | None = None,
                   prewhitened: bool = True):
    """(Cov, bandwidth): the HAC sandwich of the module docstring for the
    residuals ``r`` and their Jacobian ``J_theta`` (dr/dtheta, N x p, stacked
    output by output). ``bandwidth`` (samples) defaults to Andrews' plug-in;
    ``prewhitened=False`` takes the kernel sum of the scores themselves.
    The inverse of J^T J goes through the SVD of the column-equilibrated J as
    in :func:`.lsq.covariance`; parameters in a null direction get an infinite variance."""
    N, p = J_theta.shape
    col = np.linalg.norm(J_theta, axis=0)
    col = np.where(col > 0, col, 1.0)
    Je = J_theta / col
    _, sv, Vt = np.linalg.svd(Je, full_matrices=False)
    keep = sv > sv[0] * 1e-10
    bread = (Vt[keep].T / sv[keep] ** 2) @ Vt[keep]  # (Je^T Je)^+
    S = scores(Je, r, n_outputs)
    A, E = prewhiten(S) if prewhitened and S.shape[0] > 2 * p + 2 else (np.zeros((p, p)), S)
    if bandwidth is None:
        bandwidth = andrews_bandwidth(E)
    recolour = np.linalg.inv(np.eye(p) - A)
    meat = recolour @ long_run_covariance(E, bandwidth) @ recolour.T * N / max(N - p, 1)
    cov = (bread @ meat @ bread) / np.outer(col, col)
    null = Vt[~keep]
    if null.size:
        involved = np.any(np.abs(null) > 1e-6, axis=0)
        cov[np.ix_(involved, involved)] = np.inf
    return cov, bandwidth

"""Bounded weighted least squares by Levenberg-Marquardt on exact Jacobians.

The problem is min_q sum_i r_i(q)^2, r = w (y_sim(q) - y_meas) stacked over
the outputs and samples (w = 1/sigma per output). Each estimated parameter
theta is optimised in a scaled coordinate phi: phi = ln(theta) when its lower
bound is > 0, else phi = theta / s with s the larger magnitude of its bounds;
the box is kept by projecting the step onto it, and a parameter at a bound
whose gradient points out of the box is held for that step (active set).

The step solves min ||J d + r||^2 + lambda ||D d||^2 with Marquardt's scaling
D^2 = running max of diag(J^T J) (More 1978, "The Levenberg-Marquardt
algorithm: implementation and theory"), through a least-squares solve of the
stacked system (no normal equations); lambda follows Nielsen's gain-ratio rule
(Madsen, Nielsen & Tingleff 2004, "Methods for non-linear least squares
problems"). Converged when an accepted step changes the cost by less than
``ftol`` (relative) or phi by less than ``xtol`` (relative), or the
projected gradient is below ``gtol``, or no step reduces the cost after the
estimator has moved (or from a start that is a minimum to ``ftol``: a fit that
never moved from a point that is not one is not converged).

Why hand-written: measured against ``scipy.optimize.least_squares(method="trf",
x_scale="jac")`` given the same exact Jacobian, residuals, scaled coordinates
and box (``benchmarks/bench_identify_lsq.py``, 2026-12-18, 2 cores shared, load
5.2-5.7, one run), both reach the same sum of squares on every problem, and this
one needs fewer iterations where the problem is hard: 81 against 112 on the
paper's 13 Spencer parameters (a null direction; 28.8 s against 62-71 s of
CPU), 11 against 16 on the shipped excerpt (1.5 s against 1.9-2.2 s), 15
against 19 on the full-record config (9.7 s against 10.9-11.5 s). On the linear
quarter car (6 against 5 iterations, 0.3 s against 0.2-0.3 s) least_squares
is as fast or slightly faster, not enough to justify a second solver with its
own stopping rules, simulation-failure handling and multiple shooting.

Covariance (Bard 1974, "Nonlinear parameter estimation"; Seber & Wild 1989,
"Nonlinear regression", ch. 2): with J = dr/dtheta at the estimate,
Cov = s^2 (J^T J)^-1, s^2 = SSR / (n - p) (the reduced chi-square: for
unit weights the residual variance; for weights 1/sigma it is close to 1
when the sigmas are right). With ``covariance = "absolute"`` s^2 = 1 (the
weights are taken as exact 1/sigma). ci95 = theta +- t_(0.975, n-p) se.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EstimatedParameter:
    """An estimated parameter with its box [lower, upper] (SI)."""

    name: str
    lower: float
    upper: float

    @property
    def log(self) -> bool:
        return self.lower > 0

    @property
    def scale(self) -> float:
        return max(abs(self.lower), abs(self.upper))

    def to_phi(self, theta):
        return np.log(theta) if self.log else theta / self.scale

    def to_theta(self, phi):
        return np.exp(phi) if self.log else phi * self.scale

    def dtheta(self, phi):
        """d theta / d phi."""
        return np.exp(phi) if self.log else self.scale


@dataclass
class LMResult:
    phi: np.ndarray
    ssr: float
    iterations: int
    evaluations: int
    status: str
    converged: bool
    history: list = field(default_factory=list)


def levenberg_marquardt(fun, phi0, lower, upper, max_iter=100, ftol=1e-8, xtol=1e-8, gtol=1e-10,
                        on_accept=None) -> LMResult:
    """Minimise ||r(phi)||^2 in the box [lower, upper].

    ``fun(phi) -> (r, J)``, or None where the model cannot be simulated (a
    diverging or non-finite simulation: such a trial point is rejected like
    a step that increases the cost). Trial points are evaluated with their
    Jacobian, which an accepted step reuses; ``on_accept(phi)`` is called at
    the start point and at every accepted point.
    """
    phi = np.clip(np.asarray(phi0, float), lower, upper)
    out = fun(phi)
    evaluations = 1
    if out is None:
        return LMResult(phi, np.inf, 0, evaluations, "the model cannot be simulated at the start point", False)
    r, J = out
    with np.errstate(over="ignore", invalid="ignore"):
        ssr = float(r @ r)
        finite = np.isfinite(ssr) and np.all(np.isfinite(J)) and np.isfinite(np.sum(J * J))
    if not finite:
        return LMResult(phi, np.inf, 0, evaluations, "the residuals or their Jacobian overflow at the start point "
                        f"(sum of squares {ssr:g}): check the data's magnitude and scale", False)
    if on_accept:
        on_accept(phi)
    D2 = np.maximum(np.sum(J * J, axis=0), 1e-300)
    lam, nu = 1e-3, 2.0
    history = [ssr]
    status, converged = f"maximum iterations ({max_iter}) reached", False
    for _ in range(max_iter):
        g = J.T @ r
        free = ~(((phi <= lower) & (g > 0)) | ((phi >= upper) & (g < 0)))
        if np.max(np.abs(g[free]) / np.sqrt(D2[free]), initial=0.0) <= gtol * max(np.sqrt(ssr), 1e-300):
            status, converged = "converged: projected gradient below gtol", True
            break
        accepted = False
        if len(history) == 1:
            stationary = _stationary(r, J[:, free], ssr, ftol)
        while lam < 1e16:
            A = np.vstack([J[:, free], np.diag(np.sqrt(lam * D2[free]))])
            d = np.zeros_like(phi)
            d[free] = np.linalg.lstsq(A, np.concatenate([-r, np.zeros(free.sum())]), rcond=None)[0]
            trial = np.clip(phi + d, lower, upper)
            step = trial - phi
            predicted = ssr - float(np.sum((r + J @ step) ** 2))
            out = fun(trial)
            evaluations += 1
            with np.errstate(over="ignore", invalid="ignore"):
                ssr_new = float(out[0] @ out[0]) if out is not None and np.all(np.isfinite(out[1])) else np.inf
            gain = (ssr - ssr_new) / predicted if predicted > 0 else -1.0
            if gain > 1e-4:
                accepted = True
                break
            lam *= nu
            nu *= 2.0
        if not accepted:
            if len(history) > 1 or stationary:
                status, converged = "converged: no step reduces the cost (local minimum)", True
            else:  # a fit that never moved from a point that is not a minimum
                status = ("no step from the start point reduces the cost, although the Gauss-Newton step predicts "
                          "a reduction (the trial points do not simulate, or the Jacobian is not accurate there)")
            break
        lam *= max(1 / 3, 1 - (2 * gain - 1) ** 3)
        nu = 2.0
        small_f = (ssr - ssr_new) <= ftol * ssr
        small_x = np.linalg.norm(step) <= xtol * (np.linalg.norm(phi) + xtol)
        phi, (r, J), ssr = trial, out, ssr_new
        if on_accept:
            on_accept(phi)
        D2 = np.maximum(D2, np.sum(J * J, axis=0))
        history.append(ssr)
        if small_f or small_x:
            status = "converged: relative change of the cost below ftol" if small_f else \
                "converged: relative step below xtol"
            converged = True
            break
    return LMResult(phi, ssr, len(history) - 1, evaluations, status, converged, history)


def _stationary(r, J, ssr, ftol) -> bool:
    """Whether the full Gauss-Newton step predicts a relative reduction of the
    cost below ``ftol`` (the point is a minimum to the requested tolerance)."""
    if J.shape[1] == 0:
        return True
    d = np.linalg.lstsq(J, -r, rcond=None)[0]
    return ssr - float(np.sum((r + J @ d) ** 2)) <= ftol * ssr


def covariance(J_theta: np.ndarray, ssr: float, absolute: bool = False):
    """(Cov, s^2, null): Cov = s^2 (J^T J)^-1 (see the module docstring) through
    the SVD of J. Directions with a singular value below 1e-10 of the largest
    are not determined by the data at all (``null``: one unit vector per row);
    the variance of every parameter they involve is infinite."""
    n, p = J_theta.shape
    s2 = 1.0 if absolute else ssr / max(n - p, 1)
    col = np.linalg.norm(J_theta, axis=0)
    col = np.where(col > 0, col, 1.0)
    _, sv, Vt = np.linalg.svd(J_theta / col, full_matrices=False)  # column-equilibrated
    keep = sv > sv[0] * 1e-10
    Vk = Vt[keep] / sv[keep, None]
    cov = (Vk.T @ Vk) / np.outer(col, col)
    null = Vt[~keep]
    if null.size:
        involved = np.any(np.abs(null) > 1e-6, axis=0)
        cov[np.ix_(involved, involved)] = np.inf
    return s2 * cov, s2, null

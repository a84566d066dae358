"""The identification problem: residuals and exact Jacobians of one record,
single or multiple shooting, and the statistics of a fit.

Multiple shooting (Bock 1983, "Recent advances in parameter identification
techniques for ODE"; here in its penalty form): the record is cut into
``segments`` pieces of equal length; the state at the start of every piece
but the first is an extra unknown, and the mismatch between the end of one
piece and the start of the next enters the residual as
rho (x_end - s) / x_scale, with x_scale the standard deviation of each state
in a simulation at the initial guess and rho = ``continuity_weight`` times
the RMS of the weighted measurements times sqrt(samples per piece). The
pieces keep a long or lightly damped record from being dominated by the
response to early errors; the estimate is then polished by single shooting,
whose Jacobian gives the covariance.
"""

from __future__ import annotations

import numpy as np

from .data import Channel, Record
from .lsq import EstimatedParameter
from .rollout import MAX_SUBSTEPS, Rollout
from .systems import System


def input_matrix(system: System, record: Record) -> np.ndarray:
    """Inputs in the system's order (n_d x n); absent optional inputs are zero."""
    n = record.t.size
    return np.vstack([record.inputs.get(name, np.zeros(n)) for name in system.inputs])


class IdentificationProblem:
    """Weighted residuals of ``outputs`` on ``record`` as functions of the
    scaled estimated parameters (and the shooting states)."""

    def __init__(self, system: System, record: Record, outputs: list[Channel], params: dict[str, float],
                 variables: list[EstimatedParameter], segments: int = 1, continuity_weight: float = 1.0):
        self.system, self.record, self.variables = system, record, variables
        self.base = np.array([params[n] for n in system.param_names])
        self.index = np.array([system.param_names.index(v.name) for v in variables], dtype=int)
        self.D = input_matrix(system, record)
        self.out_index = [system.output_names.index(c.name) for c in outputs]
        self.weights = np.array([c.weight for c in outputs])
        self.measured = np.vstack([record.outputs[c.name] for c in outputs])
        self.full = Rollout(system, record.t, self.D, self.index, self.out_index)
        self.x0 = system.initial_state(self.D[:, 0], self.full.R[:, 0])
        n = record.t.size
        self.segments = max(1, min(int(segments), (n - 1) // 2))
        edges = np.linspace(0, n - 1, self.segments + 1).round().astype(int)
        self.pieces = [(a, b, Rollout(system, record.t[a:b + 1], self.D[:, a:b + 1], self.index, self.out_index))
                       for a, b in zip(edges[:-1], edges[1:])]
        self.nx = system.x.numel()
        self.n_shoot = self.nx * (self.segments - 1)
        self.x_scale = np.ones(self.nx)
        self.rho, self.continuity_weight = 1.0, continuity_weight

    # -- parameters ---------------------------------------------------------
    @property
    def lower(self):
        return np.array([v.to_phi(v.lower) for v in self.variables])

    @property
    def upper(self):
        return np.array([v.to_phi(v.upper) for v in self.variables])

    def theta(self, phi) -> np.ndarray:
        """Full parameter vector (model order) for the scaled estimates ``phi``."""
        p = self.base.copy()
        p[self.index] = [v.to_theta(f) for v, f in zip(self.variables, phi)]
        return p

    def phi(self, values: dict[str, float]) -> np.ndarray:
        return np.array([v.to_phi(values[v.name]) for v in self.variables])

    def dtheta(self, phi) -> np.ndarray:
        return np.array([v.dtheta(f) for v, f in zip(self.variables, phi)])

    def accept(self, phi):
        """The estimator accepted ``phi``: allow trial points 4 times its substeps."""
        for ro in [self.full] + [piece[2] for piece in self.pieces]:
            ro.limit = min(4 * max(ro.substeps, 2), MAX_SUBSTEPS)

    def release(self):
        """Lift the substep limit (a new start point)."""
        for ro in [self.full] + [piece[2] for piece in self.pieces]:
            ro.limit = MAX_SUBSTEPS

    # -- single shooting -----------------------------------------------------
    def simulate(self, theta, sensitivities=False):
        """States and fitted outputs on the record, their sensitivities to the estimated parameters."""
        X, Y, dY = self.full.run(theta, self.x0, sensitivities)
        return X, Y, dY, self.full.finite

    def residual_single(self, phi, jacobian=True):
        theta = self.theta(phi)
        _, Y, dY, finite = self.simulate(theta, jacobian)
        if not finite:
            return None
        m = self.record.mask
        r = (self.weights[:, None] * (Y[:, m] - self.measured[:, m])).ravel()
        if not jacobian:
            return r, None
        J = (self.weights[:, None, None] * dY[:, m]).reshape(r.size, -1)
        return r, J * self.dtheta(phi)

    # -- multiple shooting ---------------------------------------------------
    def shooting_start(self, phi) -> np.ndarray:
        """Shooting states from a single-shooting run at ``phi`` (scaled by x_scale)."""
        X, _, _, finite = self.simulate(self.theta(phi))
        if not finite:
            X = np.tile(self.x0[:, None], (1, self.record.t.size))
        self.x_scale = np.maximum(np.std(X, axis=1), 1e-12 * (1 + np.abs(X).max(axis=1)))
        self.x_scale = np.where(self.x_scale > 0, self.x_scale, 1.0)
        per_piece = self.record.t.size / self.segments
        y = self.weights[:, None] * self.measured
        self.rho = self.continuity_weight * np.sqrt(np.mean(y ** 2)) * np.sqrt(per_piece)
        starts = [X[:, a] / self.x_scale for a, _, _ in self.pieces[1:]]
        return np.concatenate(starts) if starts else np.zeros(0)

    def residual_multiple(self, z, jacobian=True):
        n_p = len(self.variables)
        phi, s = z[:n_p], z[n_p:].reshape(-1, self.nx)
        theta = self.theta(phi)
        dth = self.dtheta(phi)
        m = self.record.mask
        rows, jacs = [], []
        n_z = z.size
        for j, (a, b, ro) in enumerate(self.pieces):
            last = j == len(self.pieces) - 1
            x0 = self.x0 if j == 0 else s[j - 1] * self.x_scale
            X, Y, dY = ro.run(theta, x0, jacobian, initial=True)
            if not ro.finite:
                return None
            keep = m[a:b + 1].copy()
            if not last:
                keep[-1] = False  # that sample belongs to the next piece
            r = (self.weights[:, None] * (Y[:, keep] - self.measured[:, a:b + 1][:, keep])).ravel()
            rows.append(r)
            if jacobian:
                J = np.zeros((r.size, n_z))
                dYo = self.weights[:, None, None] * dY[:, keep]  # columns: parameters, then x0
                J[:, :n_p] = dYo[:, :, :n_p].reshape(r.size, -1) * dth
                if j > 0:
                    cols = slice(n_p + (j - 1) * self.nx, n_p + j * self.nx)
                    J[:, cols] = dYo[:, :, n_p:].reshape(r.size, -1) * self.x_scale
                jacs.append(J)
            if not last:
                c = self.rho * (X[:, -1] - s[j] * self.x_scale) / self.x_scale
                rows.append(c)
                if jacobian:
                    Jc = np.zeros((self.nx, n_z))  # from the end-state sensitivities
                    Sx = ro.last_state_sensitivity
                    Jc[:, :n_p] = self.rho * (Sx[:, :n_p] * dth) / self.x_scale[:, None]
                    if j > 0:
                        cols = slice(n_p + (j - 1) * self.nx, n_p + j * self.nx)
                        Jc[:, cols] = self.rho * Sx[:, n_p:] * self.x_scale / self.x_scale[:, None]
                    nxt = slice(n_p + j * self.nx, n_p + (j + 1) * self.nx)
                    Jc[:, nxt] -= self.rho * np.eye(self.nx)
                    jacs.append(Jc)
        r = np.concatenate(rows)
        return (r, np.vstack(jacs)) if jacobian else (r, None)


# -- statistics -----------------------------------------------------------------
WHITENESS_LEVEL = 0.05
"""Level of the Ljung-Box test: residuals are white when its p-value is above this."""


def fit_statistics(measured: np.ndarray, simulated: np.ndarray) -> dict:
    """rmse, nrmse = rmse / std(measured), r2 = 1 - SSR/SST, bias = mean(sim - meas),
    max_abs_error, std_measured (in the output's unit). Values whose squares
    overflow give infinite statistics (never a warning): the caller refuses them."""
    with np.errstate(over="ignore", invalid="ignore"):
        e = simulated - measured
        rmse = float(np.sqrt(np.mean(e ** 2)))
        sd = float(np.std(measured))
        sst = float(np.sum((measured - measured.mean()) ** 2))
        return {"rmse": rmse, "nrmse": rmse / sd if sd > 0 else float("nan"),
                "r2": 1.0 - float(np.sum(e ** 2)) / sst if sst > 0 else float("nan"),
                "bias": float(np.mean(e)), "max_abs_error": float(np.max(np.abs(e))), "std_measured": sd,
                "samples": int(e.size)}


def whiteness(residual: np.ndarray, lags: int = 20) -> dict:
    """Residual autocorrelation at lags 1..L and the Ljung-Box test (Ljung & Box 1978,
    "On a measure of lack of fit in time series models", Biometrika 65(2)).

    ``white`` is true when the Ljung-Box p-value is above :data:`WHITENESS_LEVEL`; the 95 % band
    of a white sequence is +-1.96/sqrt(n). Model error makes the residuals of
    real records coloured, and the standard errors then optimistic."""
    from scipy import stats
    with np.errstate(over="ignore", invalid="ignore"):
        e = residual - residual.mean()
        denom = float(e @ e)
    n = e.size
    lags = int(min(lags, n // 4))
    if lags < 1 or denom == 0 or not np.isfinite(denom):
        return {"lags": 0, "white": None}
    rho = np.array([float(e[:-k] @ e[k:]) / denom for k in range(1, lags + 1)])
    q = n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, lags + 1)))
    band = 1.96 / np.sqrt(n)
    return {"lags": lags, "autocorrelation_lag1": float(rho[0]), "max_abs_autocorrelation": float(np.max(np.abs(rho))),
            "band95": float(band), "fraction_outside_band": float(np.mean(np.abs(rho) > band)),
            "ljung_box_q": float(q), "ljung_box_p": float(stats.chi2.sf(q, lags)),
            "white": bool(stats.chi2.sf(q, lags) > WHITENESS_LEVEL)}

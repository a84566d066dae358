"""Linear building blocks for LQR and MPC: weighted performance outputs,
exact discretisation, Riccati solutions.

Performance outputs ``z = Cz x + Dz u + Ez w`` are picked from the model's
outputs by weight keys (``[controllers.<name>.weights]``, docs/configuration.md):

- ``body_acceleration`` → ``roles["acceleration"]`` (m/s²),
- ``suspension_travel`` → ``roles["travel"]`` (m),
- ``body_displacement`` → ``roles["displacement"]`` (m),
- ``tire_load`` → ``roles["tire_load_ratio"]`` (-),
- ``force`` → the actuator inputs (N),
- any other key (e.g. ``tire_deflection``): the output of that name, else
  every output named ``key_*`` or ``*_key`` (one per corner:
  ``tire_deflection_front``, …).

The stage cost is ``zᵀ Qz z + uᵀ R u`` with ``Qz``, ``R`` diagonal from the
weights; in terms of the state it is ``xᵀQx + 2xᵀSu + uᵀ(R + DzᵀQzDz)u``.

Discretisation at the controller sample time T is exact for an input held
over the sample (zero-order hold) and a disturbance that varies linearly
between samples (first-order hold):
``x_{k+1} = Ad x_k + Bd u_k + L0 w_k + L1 w_{k+1}``, from one matrix
exponential of the augmented system.

The Riccati solvers are written here (matrix sign function for the CARE,
structured doubling for the DARE) so that the tests can check them against
SciPy's Schur-based ``solve_continuous_are`` / ``solve_discrete_are``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy.linalg import expm

ALIASES = {"body_acceleration": "acceleration", "suspension_travel": "travel",
           "body_displacement": "displacement", "tire_load": "tire_load_ratio"}


def output_names(model, key: str) -> tuple[str, ...]:
    """Model outputs a weight (or constraint) key refers to; KeyError if none."""
    if key in ALIASES and ALIASES[key] in model.roles:
        return tuple(model.roles[ALIASES[key]])
    if key in model.output_names:
        return (key,)
    names = tuple(n for n in model.output_names if n.startswith(key + "_") or n.endswith("_" + key))
    if names:
        return names
    valid = sorted({*ALIASES, "force", *model.output_names})
    raise KeyError(f"{key!r} is no output of {model.kind}; valid: {', '.join(valid)}")


@dataclass
class Performance:
    """Weighted outputs ``z = Cz x + Dz u + Ez w`` with weights ``qz`` and
    input weights ``r`` (per N²); ``names`` labels the rows of z."""

    names: tuple[str, ...]
    Cz: np.ndarray
    Dz: np.ndarray
    Ez: np.ndarray
    qz: np.ndarray
    r: np.ndarray

    def lq(self):
        """State-space weights (Q, R, S) of the stage cost zᵀQz z + uᵀ R u."""
        Qz = np.diag(self.qz)
        return (self.Cz.T @ Qz @ self.Cz, np.diag(self.r) + self.Dz.T @ Qz @ self.Dz,
                self.Cz.T @ Qz @ self.Dz)


def select(model, ss: Mapping[str, np.ndarray], keys) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """Rows (names, C, D, E) of the outputs the keys refer to."""
    names = tuple(n for k in keys for n in output_names(model, k))
    idx = [model.output_index(n) for n in names]
    return names, ss["C"][idx], ss["D"][idx], ss["E"][idx]


def performance(model, ss: Mapping[str, np.ndarray], weights: Mapping[str, float]) -> Performance:
    """The weighted outputs of ``weights`` (key → weight, see module doc)."""
    keys = [k for k in weights if k != "force"]
    names, C, D, E = select(model, ss, keys)
    qz = np.array([weights[k] for k in keys for _ in output_names(model, k)], dtype=float)
    r = np.full(ss["B"].shape[1], float(weights.get("force", 0.0)))
    return Performance(names, C, D, E, qz, r)


def discretise(A, B, L, T: float):
    """(Ad, Bd, L0, L1): ZOH for u, first-order hold for w over the sample time T (s)."""
    nx, nu, nw = A.shape[0], B.shape[1], L.shape[1]
    n = nx + nu + 2 * nw
    M = np.zeros((n, n))
    M[:nx, :nx], M[:nx, nx:nx + nu], M[:nx, nx + nu:nx + nu + nw] = A, B, L
    M[nx + nu:nx + nu + nw, nx + nu + nw:] = np.eye(nw)  # d/dt w = slope
    E = expm(M * T)
    Ad, Bd = E[:nx, :nx], E[:nx, nx:nx + nu]
    Gw, Gs = E[:nx, nx + nu:nx + nu + nw], E[:nx, nx + nu + nw:]
    # w(t) = w_k + s t, s = (w_{k+1} - w_k)/T  →  Gw w_k + Gs (w_{k+1} - w_k)/T
    return Ad, Bd, Gw - Gs / T, Gs / T


def care(A, B, Q, R, S=None, tol: float = 1e-13, max_iter: int = 100) -> np.ndarray:
    """Stabilising solution P of AᵀP + PA − (PB + S)R⁻¹(BᵀP + Sᵀ) + Q = 0.

    Matrix sign function of the Hamiltonian with determinant scaling
    (Roberts 1971; Byers 1987); P solves [W12; W22 + I] P = −[W11 + I; W21].
    """
    n = A.shape[0]
    S = np.zeros(B.shape) if S is None else S
    Ri = np.linalg.inv(R)
    Ab, Qb, G = A - B @ Ri @ S.T, Q - S @ Ri @ S.T, B @ Ri @ B.T
    Z = np.block([[Ab, -G], [-Qb, -Ab.T]])
    for _ in range(max_iter):
        Zi = np.linalg.inv(Z)
        c = abs(np.linalg.det(Z)) ** (1.0 / (2 * n))
        Zn = 0.5 * (Z / c + c * Zi)
        done = np.linalg.norm(Zn - Z, 1) <= tol * np.linalg.norm(Zn, 1)
        Z = Zn
        if done:
            break
    else:
        raise RuntimeError("care: sign iteration did not converge")
    W11, W12, W21, W22 = Z[:n, :n], Z[:n, n:], Z[n:, :n], Z[n:, n:]
    I = np.eye(n)
    P = np.linalg.lstsq(np.vstack([W12, W22 + I]), -np.vstack([W11 + I, W21]), rcond=None)[0]
    return 0.5 * (P + P.T)


def dare(A, B, Q, R, S=None, tol: float = 1e-14, max_iter: int = 100) -> np.ndarray:
    """Stabilising solution P of P = AᵀPA − (AᵀPB + S)(R + BᵀPB)⁻¹(BᵀPA + Sᵀ) + Q.

    Structured doubling algorithm (Chu, Fan, Lin & Wang 2004) on the
    cross-term-free form Ā = A − BR⁻¹Sᵀ, Q̄ = Q − SR⁻¹Sᵀ, G = BR⁻¹Bᵀ.
    """
    n = A.shape[0]
    S = np.zeros(B.shape) if S is None else S
    Ri = np.linalg.inv(R)
    Ak, Hk, Gk = A - B @ Ri @ S.T, Q - S @ Ri @ S.T, B @ Ri @ B.T
    I = np.eye(n)
    for _ in range(max_iter):
        W = I + Gk @ Hk
        AW = Ak @ np.linalg.inv(W)  # A_k (I + G_k H_k)^-1
        Hn = Hk + Ak.T @ Hk @ np.linalg.solve(W, Ak)
        Gk, Ak = Gk + AW @ Gk @ Ak.T, AW @ Ak
        done = np.linalg.norm(Hn - Hk, 1) <= tol * np.linalg.norm(Hn, 1)
        Hk = Hn
        if done:
            return 0.5 * (Hk + Hk.T)
    raise RuntimeError("dare: doubling did not converge")


def lqr_gain(A, B, Q, R, S=None, discrete: bool = True):
    """(K, P): u = −K x minimises Σ (or ∫) xᵀQx + 2xᵀSu + uᵀRu."""
    S = np.zeros(B.shape) if S is None else S
    if discrete:
        P = dare(A, B, Q, R, S)
        return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T), P
    P = care(A, B, Q, R, S)
    return np.linalg.solve(R, B.T @ P + S.T), P

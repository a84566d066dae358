"""Linear building blocks for LQR and MPC: weighted performance outputs,
exact discretisation, Riccati solutions.

Performance outputs ``z = Cz x + Dz u + Ez w`` are picked from the model's
outputs by weight keys (``[controllers.<name>.weights]``, docs/configuration.md):

- ``body_acceleration`` → ``roles["acceleration"]`` (m/s²),
- ``suspension_travel`` → ``roles["travel"]`` (m),
- ``body_displacement`` → ``roles["displacement"]`` (m),
- ``tire_load`` → ``roles["dynamic_tire_load_ratio"]`` (-: dynamic tyre
  force / static load; the signed total ratio ``tire_load_ratio`` is 1 at rest),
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

The Riccati equations are solved by SciPy's Schur-based
``scipy.linalg.solve_continuous_are`` / ``solve_discrete_are`` (cross term S
passed as ``s``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

ALIASES = {"body_acceleration": "acceleration", "suspension_travel": "travel",
           "body_displacement": "displacement", "tire_load": "dynamic_tire_load_ratio"}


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
    from scipy.linalg import expm
    E = expm(M * T)
    Ad, Bd = E[:nx, :nx], E[:nx, nx:nx + nu]
    Gw, Gs = E[:nx, nx + nu:nx + nu + nw], E[:nx, nx + nu + nw:]
    # w(t) = w_k + s t, s = (w_{k+1} - w_k)/T  →  Gw w_k + Gs (w_{k+1} - w_k)/T
    return Ad, Bd, Gw - Gs / T, Gs / T


def lqr_gain(A, B, Q, R, S=None, discrete: bool = True):
    """(K, P): u = −K x minimises Σ (or ∫) xᵀQx + 2xᵀSu + uᵀRu."""
    from scipy.linalg import solve_continuous_are, solve_discrete_are
    S = np.zeros(B.shape) if S is None else S
    if discrete:
        P = solve_discrete_are(A, B, Q, R, s=S)
        return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T), 0.5 * (P + P.T)
    P = solve_continuous_are(A, B, Q, R, s=S)
    return np.linalg.solve(R, B.T @ P + S.T), 0.5 * (P + P.T)


@dataclass
class DiscretePlant:
    """The model's state space sampled at ``dt`` (s), with named signals:
    ``x_{k+1} = A x_k + B u_k + L0 w_k + L1 w_{k+1}``,
    ``y_k = C x_k + D u_k + E w_k`` (every model output; ZOH on the force u,
    first-order hold on the road w, :func:`discretise`). Linear models are
    exact; a nonlinear model is linearised by its ``state_space`` (at the
    static equilibrium)."""

    A: np.ndarray
    B: np.ndarray
    L0: np.ndarray
    L1: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    disturbances: tuple[str, ...]
    outputs: tuple[str, ...]
    dt: float

    @classmethod
    def of(cls, model, params: Mapping[str, float], dt: float) -> "DiscretePlant":
        ss = model.state_space(dict(params))
        Ad, Bd, L0, L1 = discretise(ss["A"], ss["B"], ss["L"], dt)
        return cls(Ad, Bd, L0, L1, ss["C"], ss["D"], ss["E"], tuple(model.states), tuple(model.inputs),
                   tuple(model.disturbances), tuple(model.output_names), float(dt))

    def rows(self, names) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C, D, E) rows of the outputs ``names``."""
        idx = [self.outputs.index(n) for n in names]
        return self.C[idx], self.D[idx], self.E[idx]

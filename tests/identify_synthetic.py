"""Synthetic rig records with known truth for the identify tests, simulated
independently of susopt's rollout (SciPy's Radau at tight tolerance, or the
exact first-order-hold discretisation of scipy.signal.lsim)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

# stroke x(t) = sum a sin(2 pi f t + phase), m; voltage v(t) smooth between 0 and 2.25 V
STROKE = ((0.004, 1.7, 0.0), (0.002, 4.3, 1.0), (0.0008, 11.0, 2.0))


def stroke(t):
    x = sum(a * np.sin(2 * np.pi * f * t + ph) for a, f, ph in STROKE)
    v = sum(a * 2 * np.pi * f * np.cos(2 * np.pi * f * t + ph) for a, f, ph in STROKE)
    return x, v


def voltage(t):
    return 1.125 * (1 - np.cos(2 * np.pi * 0.9 * t))


def spencer_force(P: dict, t: np.ndarray) -> np.ndarray:
    """Spencer et al. (1997) force (N) on the synthetic stroke, by Radau (rtol 1e-9)."""
    def rhs(s, q):
        z, y, u = q
        x, xd = stroke(s)
        c0, c1 = P["c0a"] + P["c0b"] * u, P["c1a"] + P["c1b"] * u
        alpha = P["alpha_a"] + P["alpha_b"] * u
        yd = (alpha * z + c0 * xd + P["k0"] * (x - y)) / (c0 + c1)
        r = xd - yd
        zd = -P["gamma"] * abs(r) * z * abs(z) ** (P["n"] - 1) - P["beta"] * r * abs(z) ** P["n"] + P["A"] * r
        return [zd, yd, -P["eta"] * (u - voltage(s))]

    x0, _ = stroke(t[0])
    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0, x0, voltage(t[0])], method="Radau", t_eval=t,
                    rtol=1e-9, atol=1e-12)
    z, y, u = sol.y
    x, xd = stroke(t)
    c0, c1 = P["c0a"] + P["c0b"] * u, P["c1a"] + P["c1b"] * u
    yd = ((P["alpha_a"] + P["alpha_b"] * u) * z + c0 * xd + P["k0"] * (x - y)) / (c0 + c1)
    return c1 * yd + P["k1"] * (x - P["x0"]) + P["f0"]


def road(t):
    """Rig road displacement (m): a sum of sines 0.7-14 Hz."""
    return sum(a * np.sin(2 * np.pi * f * t + ph) for a, f, ph in
               ((0.01, 0.7, 0.0), (0.006, 1.9, 0.5), (0.003, 4.1, 1.3), (0.002, 9.0, 2.2), (0.001, 14.0, 0.3)))


def quarter_car_outputs(values: dict, t: np.ndarray, zr: np.ndarray, outputs) -> np.ndarray:
    """Quarter-car outputs driven by the sampled road, linear between samples
    (exact first-order-hold solution, scipy.signal.lsim), rows in ``outputs`` order."""
    from scipy.signal import lsim

    import susopt.models as models
    model = models.build("quarter_car")
    ss = model.state_space(values)
    B = ss["L"][:, [0]]  # road displacement column (no tyre damping: the road velocity has no effect)
    idx = [model.output_index(o) for o in outputs]
    C, D = ss["C"][idx], ss["E"][idx][:, [0]]
    _, y, _ = lsim((ss["A"], B, C, D), zr, t, interp=True)
    return np.atleast_2d(y.T)


def ar1_noise(rng, n: int, sigma: float, phi: float) -> np.ndarray:
    """Stationary AR(1) noise e_k = phi e_(k-1) + sqrt(1 - phi^2) sigma eps_k (marginal std sigma)."""
    e = np.empty(n)
    e[0] = rng.normal(0.0, sigma)
    innovations = rng.normal(0.0, sigma * np.sqrt(1 - phi ** 2), n)
    for k in range(1, n):
        e[k] = phi * e[k - 1] + innovations[k]
    return e


def ar1_times(phi: float, M: np.ndarray) -> np.ndarray:
    """T M for the AR(1) correlation matrix T_ij = phi^|i-j| (n x n, never formed), M n x p:
    the forward and the backward exponential sums less the diagonal counted twice."""
    from scipy.signal import lfilter
    forward = lfilter([1.0], [1.0, -phi], M, axis=0)
    backward = lfilter([1.0], [1.0, -phi], M[::-1], axis=0)[::-1]
    return forward + backward - M

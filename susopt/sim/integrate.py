"""Fixed-step integrators as CasADi Functions, and their stability limits.

One step of RK4 (or explicit Euler) is a Function
``step(x, u, w, p, h) -> x_next`` with the actuator input ``u`` held over the
step (zero-order hold) and the disturbance sampled at the stage times:
``w`` stacks w(t), w(t + h/2) and w(t + h) (the left limit at t + h). :func:`rollout` rolls the step
over a horizon with ``mapaccum`` (one Function, no Python loop per step) and
evaluates the model outputs on the whole grid; simulation, NLPs, sweeps and
the MPC plant all call that same Function.

Measured records (identification) are integrated between their samples with
the disturbance interpolated linearly: :func:`interpolated_step` is the same
step over a fraction of one sample interval, and :func:`substepped` composes
M of them into one interval (the first-order sensitivities of that scheme are
:func:`susopt.sim.sensitivity.first_order_step`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..models.base import Model

METHODS = ("rk4", "euler")
LABELS = {"rk4": "RK4", "euler": "explicit Euler"}
"""How each method is named in messages and figures."""
ORDER = {"rk4": 4, "euler": 1}
_STABILITY_POLYNOMIAL = {  # R(z) coefficients, lowest power first
    "rk4": np.array([1.0, 1.0, 1 / 2, 1 / 6, 1 / 24]),
    "euler": np.array([1.0, 1.0]),
}


def step_function(model: Model, method: str = "rk4", outputs: bool = False) -> ca.Function:
    """One integration step ``(x, u, w[3 n_w], p, h) -> x_next``; with
    ``outputs``, ``-> (x_next, y)``, y the outputs at the start of the step
    (``model.h`` at w(t_k)), evaluated with the first stage's right-hand side
    (one expression graph: the forces are computed once for both)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")
    nw = model.w.numel()
    x, u, p = model.x, model.u, model.p
    w = ca.SX.sym("w", 3 * nw)
    h = ca.SX.sym("h")
    w0, wm, w1 = w[:nw], w[nw:2 * nw], w[2 * nw:]
    f = model.f
    if outputs:  # the outputs share the right-hand side's nodes
        k1, y = ca.Function("f_h", [model.x, model.u, model.w, model.p],
                            [model.rhs, ca.vertcat(*model.outputs.values())])(x, u, w0, p)
    else:
        k1 = f(x, u, w0, p)
    if method == "euler":
        x_next = x + h * k1
    else:
        k2 = f(x + h / 2 * k1, u, wm, p)
        k3 = f(x + h / 2 * k2, u, wm, p)
        k4 = f(x + h * k3, u, w1, p)
        x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if outputs:
        return ca.Function(f"{method}_step_outputs", [x, u, w, p, h], [x_next, y], ["x", "u", "w", "p", "h"],
                           ["x_next", "y"])
    return ca.Function(f"{method}_step", [x, u, w, p, h], [x_next], ["x", "u", "w", "p", "h"], ["x_next"])


def interpolated_step(model: Model, method: str = "rk4") -> ca.Function:
    """One :func:`step_function` step inside a sample interval,
    ``(x, u, w0, w1, s, ds, H, p) -> x_next``.

    Over the interval of length ``H`` (s) the disturbance goes linearly from
    ``w0`` (its value at the start) to ``w1`` (the left limit at the end), and
    ``u`` is held; the step goes from s·H to (s + ds)·H (``s``, ``ds``:
    fractions of the interval), its stage samples are the interpolant at s,
    s + ds/2 and s + ds. A rate that is the slope of an interpolated input
    (a road velocity) is piecewise constant: give it as w0 = w1 = the slope.
    """
    nw = model.w.numel()
    x, u, p = model.x, model.u, model.p
    w0, w1 = ca.SX.sym("w0", nw), ca.SX.sym("w1", nw)
    s, ds, H = ca.SX.sym("s"), ca.SX.sym("ds"), ca.SX.sym("H")

    def at(fraction):
        return w0 + fraction * (w1 - w0)

    x_next = step_function(model, method)(x, u, ca.vertcat(at(s), at(s + ds / 2), at(s + ds)), p, ds * H)
    return ca.Function(f"{method}_interpolated_step", [x, u, w0, w1, s, ds, H, p], [x_next],
                       ["x", "u", "w0", "w1", "s", "ds", "H", "p"], ["x_next"])


def substepped(step: ca.Function, substeps: int, carried: int = 1) -> ca.Function:
    """One sample interval in ``substeps`` equal steps of an interpolated step.

    ``step`` is ``(c_1..c_k, u, w0, w1, s, ds, H, p) -> (c_1'..c_k')`` with
    k = ``carried`` quantities carried from step to step (the state, and its
    sensitivities for :func:`susopt.sim.sensitivity.first_order_step`), like
    :func:`interpolated_step`; the result is ``(c_1..c_k, u, w0, w1, H, p) ->
    (c_1..c_k)`` at the end of the interval, the M steps at s = j/M, ds = 1/M
    composed by ``mapaccum``.
    """
    m = int(substeps)
    carry = [ca.MX.sym(f"c{i}", step.sparsity_in(i)) for i in range(carried)]
    u, w0, w1, H, p = (ca.MX.sym(step.name_in(i), step.sparsity_in(i)) for i in (carried, carried + 1,
                                                                                  carried + 2, carried + 5,
                                                                                  carried + 6))
    inner = step.mapaccum("substeps", m, list(range(carried)), list(range(carried)))
    ends = inner(*carry, ca.repmat(u, 1, m), ca.repmat(w0, 1, m), ca.repmat(w1, 1, m), ca.DM(np.arange(m) / m).T,
                 ca.DM.ones(1, m) / m, ca.repmat(H, 1, m), ca.repmat(p, 1, m))
    ends = [ends] if carried == 1 else ends
    last = [e[:, (m - 1) * c.size2():] for e, c in zip(ends, carry)]
    return ca.Function(f"{step.name()}_{m}", [*carry, u, w0, w1, H, p], last)


def rollout(model: Model, n_steps: int, method: str = "rk4") -> ca.Function:
    """Horizon rollout ``(x0, U, W, p, h) -> (X, Y)``.

    ``U`` is ``n_u × N`` (held over each step). ``W`` is ``3 n_w × N``: column
    k stacks the disturbance at the stage times of step k, w(t_k),
    w(t_k + h/2) and the left limit w(t_(k+1)⁻) (see :func:`stage_times`), so
    a step in the road exactly on a grid point is integrated exactly. ``X`` is
    ``n_x × (N + 1)`` including x0 and ``Y`` is ``n_y × (N + 1)``, the outputs
    at the grid times (the last sample uses the last input and w(t_N⁻)).
    """
    n = int(n_steps)
    nx, nu, nw, npar = model.x.numel(), model.u.numel(), model.w.numel(), model.p.numel()
    step = step_function(model, method).mapaccum("steps", n)
    x0, p, h = ca.MX.sym("x0", nx), ca.MX.sym("p", npar), ca.MX.sym("h")
    U, W = ca.MX.sym("U", nu, n), ca.MX.sym("W", 3 * nw, n)
    X = ca.horzcat(x0, step(x0, U, W, ca.repmat(p, 1, n), ca.repmat(h, 1, n)))
    U_grid = ca.horzcat(U, U[:, n - 1]) if nu else ca.MX(0, n + 1)
    W_grid = ca.horzcat(W[:nw, :], W[2 * nw:, n - 1])
    Y = model.h.map(n + 1)(X, U_grid, W_grid, ca.repmat(p, 1, n + 1))
    return ca.Function(f"{model.kind}_{method}_rollout_{n}", [x0, U, W, p, h],
                       [ca.densify(X), ca.densify(Y)], ["x0", "U", "W", "p", "h"], ["X", "Y"])


def stage_times(t0, h: float) -> np.ndarray:
    """Disturbance sample times of steps starting at ``t0`` (array, s): shape
    ``(3, len(t0))``, rows t0, t0 + h/2 and the left limit of t0 + h (the
    largest float below it), so that a jump at a grid point belongs to the
    step that starts there."""
    t0 = np.atleast_1d(np.asarray(t0, dtype=float))
    return np.vstack([t0, t0 + 0.5 * h, np.nextafter(t0 + h, -np.inf)])


def stage_samples(samples: np.ndarray) -> np.ndarray:
    """Disturbance samples at :func:`stage_times` (``n_w × 3N``, the three
    rows flattened in C order) stacked per step into ``3 n_w × N``."""
    nw = samples.shape[0]
    return samples.reshape(nw, 3, -1).transpose(1, 0, 2).reshape(3 * nw, -1)


def amplification(z, method: str = "rk4"):
    """The method's stability function R(z) at z = h λ (complex array): a mode of
    eigenvalue λ grows by |R(h λ)| per step (RK4: 1 + z + z²/2 + z³/6 + z⁴/24; Euler: 1 + z)."""
    return np.polyval(_STABILITY_POLYNOMIAL[method][::-1], np.asarray(z))


def stability_limit(eigenvalues, method: str = "rk4") -> float:
    """Largest stable step (s) for the eigenvalues of the linearised model.

    For each eigenvalue λ with Re λ < 0 (or on the imaginary axis), the
    largest h with |R(h λ)| <= 1 along the ray, R being the method's stability
    polynomial (RK4: 1 + z + z²/2 + z³/6 + z⁴/24; Euler: 1 + z). Zero and
    unstable eigenvalues impose no limit (the model itself does not decay).
    Returns 0.0 when no step is stable (Euler on an undamped mode).
    """
    coeff = _STABILITY_POLYNOMIAL[method]
    limit = np.inf
    for lam in np.asarray(eigenvalues, dtype=complex):
        mag = abs(lam)
        if mag == 0 or lam.real > 1e-12 * mag:
            continue
        z = lam / mag
        c = coeff * z ** np.arange(len(coeff))  # R(r z) = sum c_k r^k
        poly = np.convolve(c, np.conj(c)).real  # |R(r z)|^2, lowest power first
        poly[0] -= 1.0
        poly[abs(poly) < 1e-12] = 0.0  # r = 0 is a multiple root: divide it out
        roots = np.roots(np.trim_zeros(poly, "f")[::-1])
        positive = roots[(abs(roots.imag) < 1e-9 * (1 + abs(roots))) & (roots.real > 1e-9)].real
        limit = min(limit, positive.min() / mag if positive.size else 0.0)
    return float(limit)

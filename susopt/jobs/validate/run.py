"""Validation of the fixed-step integrators over a ladder of time steps.

The reference is the closed form (SDOF, free or step forcing) or a
tight-tolerance variable-step solution (SciPy DOP853, rtol 1e-12, restarted at
every non-smooth point of the excitation) of the same model. For each method
and step the error is the max abs difference of the primary displacement on
the grid (m). The observed order is the least-squares slope of log(error)
against log(dt) over the asymptotic range: the longest run of at least
:data:`MIN_RUN` consecutive halvings whose local orders log2(e(dt)/e(dt/2))
agree within :data:`SETTLED`, whose errors lie above the round-off floor, and
after which no finer step has an error more than :data:`REGROWTH` times the
run's finest (a round-off plateau stays flat; an error that grows again when
dt halves is not asymptotic). When no run qualifies, the ladder is not in the
asymptotic range: the order is NaN and the result says why (``asymptotic``
false, ``order_note``, the ``local_orders`` beside it).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from ...analysis import analytic
from ...config import budget, load
from ...errors import ConfigError, SolverError
from ...sim.integrate import LABELS, METHODS, ORDER, stability_limit
from ...sim.simulation import Simulation
from .result import ValidateResult

LEVELS = 8
"""Most time steps in the ladder (each half the previous)."""

MIN_LEVELS = 5
"""Fewest time steps in the ladder."""

MAX_REFERENCE_STEPS = 200_000
"""The ladder stops before its finest step would need more steps than this
over the horizon (unless it would then be shorter than MIN_LEVELS)."""

MIN_STEPS = 20
"""Fewest steps of the coarsest dt of the ladder over the horizon: the ladder's
coarsest step is at most t_end / MIN_STEPS, and a config whose own dt gives
fewer steps is refused (``simulation.t_end``)."""

SETTLED = 0.15
"""Largest difference of consecutive local orders within the asymptotic range."""

MIN_RUN = 2
"""Fewest halvings (MIN_RUN + 1 steps) of an asymptotic range."""

REGROWTH = 2.0
"""Largest ratio of an error at a finer step (above the round-off floor) to the
finest error of an asymptotic range."""

REFERENCE_RTOL = 1e-12


def on_grid(times, dt: float) -> bool:
    """True when every time in ``times`` is a whole number of steps ``dt``."""
    return all(abs(t / dt - round(t / dt)) < 1e-9 for t in times)


def ladder(config, levels: int = LEVELS) -> np.ndarray:
    """Time steps dt0/2^j, dt0 = config.dt · 2^m with the largest m <= 4 that
    keeps both methods well inside their stability limits (half the limit),
    resolves the excitation (20 samples per feature) and keeps the
    excitation's non-smooth points on the grid (off the grid, the jump costs
    any one-step method its order) with at least :data:`MIN_STEPS` steps over
    the horizon; ``levels`` of them at most, fewer when the
    finest would exceed :data:`MAX_REFERENCE_STEPS` steps (never fewer than
    :data:`MIN_LEVELS`). Raises :class:`ConfigError` (``simulation.t_end``)
    when the config's own dt gives fewer than :data:`MIN_STEPS` steps."""
    if config.t_end / config.dt < MIN_STEPS - 1e-9:
        raise ConfigError(config.path, "simulation.t_end", f"susopt validate needs at least {MIN_STEPS} steps of "
                          f"dt over the horizon to measure an order: t_end = {config.t_end:g} s is "
                          f"{config.t_end / config.dt:.3g} steps of dt = {config.dt:g} s")
    eigs = config.model.eigenvalues(config.params)
    limit = min(0.5 * min(stability_limit(eigs, m) for m in METHODS), config.t_end / MIN_STEPS)
    feature = config.excitation.feature_time
    if feature is not None:
        limit = min(limit, feature / 20)
    dt0 = config.dt
    for _ in range(4):
        if 2 * dt0 > limit or not on_grid(config.excitation.breakpoints, 2 * dt0):
            break
        dt0 *= 2
    fit = int(np.floor(np.log2(MAX_REFERENCE_STEPS * dt0 / config.t_end))) + 1
    return dt0 / 2.0 ** np.arange(max(min(levels, fit), MIN_LEVELS))


def reference(config, t: np.ndarray) -> tuple[np.ndarray, str, float]:
    """Primary displacement(s) of the reference solution at ``t``, its name
    and an estimate of its own error (m): the closed form (SDOF), the exact
    exponential integrator for linear models (:func:`exponential`), else a
    tight-tolerance variable-step solution (:func:`variable_step`)."""
    model, p, exc = config.model, config.params, config.excitation
    names = model.roles["displacement"]
    if model.kind == "sdof" and exc.kind in ("none", "step"):
        rows = []
        for i, name in enumerate(names):
            sfx = name[len("displacement"):]
            m, c, k = (p[f"{q}{sfx}"] for q in ("mass", "damping", "stiffness"))
            x0, v0 = model.initial_state[2 * i], model.initial_state[2 * i + 1]
            force = exc.height if exc.kind == "step" else 0.0
            rows.append(analytic.step_response(t, m, c, k, force, exc.start, x0, v0))
        y = np.vstack(rows)
        return y, "closed form", 10 * np.finfo(float).eps * np.sqrt(len(t)) * np.abs(y).max()
    if is_linear(model) and on_grid(exc.breakpoints, t[1] - t[0]):
        ss, idx = model.state_space(p), [model.output_index(n) for n in names]
        W = model.excitation_samples(exc, t, p)
        y, y_coarse = (ss["C"][idx] @ exponential(model, p, exc, t, nodes) + ss["E"][idx] @ W
                       for nodes in (GAUSS_NODES, GAUSS_NODES // 2))
        estimate = max(float(np.abs(y - y_coarse).max()), 10 * np.finfo(float).eps * np.sqrt(len(t))
                       * np.abs(y).max())
        return y, f"exact exponential, {GAUSS_NODES}-point Gauss-Legendre forcing", estimate
    states = variable_step(model, p, exc, t)
    y = _outputs(model, p, exc, t, states)[[model.output_index(n) for n in names]]
    return y, f"DOP853 rtol={REFERENCE_RTOL:g}", REFERENCE_RTOL * np.abs(y).max()


GAUSS_NODES = 6
"""Quadrature nodes per step of the exponential reference (exact for forcing
polynomial of degree 11 over a step)."""


def is_linear(model) -> bool:
    """True when dx/dt and the outputs are affine in the states, inputs and disturbances."""
    import casadi as ca
    z = ca.vertcat(model.x, model.u, model.w)
    return not ca.depends_on(ca.jacobian(ca.vertcat(model.rhs, *model.outputs.values()), z), z)


def exponential(model, params, excitation, t: np.ndarray, nodes: int, block: int = 20_000) -> np.ndarray:
    """States on the uniform grid ``t`` of the linear model dx/dt = A x + L w(t):

        x_(k+1) = e^(Ah) x_k + ∫_0^h e^(A(h−s)) L w(t_k + s) ds,

    the homogeneous part exact (matrix exponential), the forcing integral by
    ``nodes``-point Gauss–Legendre quadrature (exact for inputs polynomial of
    degree 2·nodes − 1 over the step; jumps of the excitation lie on the grid)."""
    from scipy.linalg import expm
    ss = model.state_space(params)
    A, L = ss["A"], ss["L"]
    h = float(t[1] - t[0])
    c, weight = np.polynomial.legendre.leggauss(nodes)
    c, weight = 0.5 * (c + 1), 0.5 * weight
    phi = expm(A * h)
    gains = np.stack([h * wq * expm(A * h * (1 - cq)) @ L for cq, wq in zip(c, weight)])  # G × n × n_w
    n_steps = len(t) - 1
    forcing = np.empty((A.shape[0], n_steps))
    for k0 in range(0, n_steps, block):
        k1 = min(k0 + block, n_steps)
        times = (t[k0:k1, None] + c * h).ravel()
        W = model.excitation_samples(excitation, times, params).reshape(L.shape[1], k1 - k0, nodes)
        forcing[:, k0:k1] = np.einsum("gij,jkg->ik", gains, W)
    return _recursion(phi, forcing, model.initial_state)


def _recursion(phi: np.ndarray, forcing: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x_0 = x0, x_(k+1) = phi x_k + forcing[:, k], for every k.

    In the eigenbasis of phi each mode is a scalar first-order recursion,
    run by ``scipy.signal.lfilter`` in C (a Python loop over 10^6 steps costs
    minutes); a loop is kept for an ill-conditioned eigenbasis."""
    from scipy.signal import lfilter
    lam, V = np.linalg.eig(phi)
    states = np.empty((phi.shape[0], forcing.shape[1] + 1))
    if np.linalg.cond(V) < 1e6:
        z0, g = np.linalg.solve(V, x0), np.linalg.solve(V, forcing)
        z = np.empty((lam.size, forcing.shape[1] + 1), dtype=complex)
        for i, li in enumerate(lam):
            z[i, 0] = z0[i]
            z[i, 1:] = lfilter([1.0], [1.0, -li], g[i], zi=[li * z0[i]])[0]
        states[:] = (V @ z).real
        return states
    states[:, 0] = x = x0
    for k in range(forcing.shape[1]):
        x = phi @ x + forcing[:, k]
        states[:, k + 1] = x
    return states


def variable_step(model, params, excitation, t: np.ndarray) -> np.ndarray:
    """States at ``t`` by SciPy's DOP853 (rtol :data:`REFERENCE_RTOL`),
    restarted at every non-smooth point of the excitation and, for nonlinear
    models, at every kink of their force elements (``model.kinks``: table
    points, damper zero and knee velocities, tyre lift-off), located as
    terminal events; after each restart a step of :data:`KINK_SKIP` s is taken
    without events (the kink just crossed is still at zero)."""
    pvec = model.param_vector(params)
    u0 = np.zeros(model.u.numel())

    def rhs(time, x):
        w = model.excitation_samples(excitation, np.array([time]), params)[:, 0]
        return np.array(model.f(x, u0, w, pvec)).ravel()

    kinks = model.kinks

    def kink_values(time, x):
        w = model.excitation_samples(excitation, np.array([time]), params)[:, 0]
        return np.array(kinks(x, u0, w, pvec)).ravel()

    def event(j):
        def g(time, x):
            return kink_values(time, x)[j]
        g.terminal = True
        return g

    cuts = [b for b in excitation.breakpoints if 0 < b < t[-1]]
    edges = [0.0, *cuts, t[-1]]
    x = model.initial_state
    states = np.empty((len(model.states), len(t)))
    scale = max(abs(excitation.height), np.abs(x).max(), 1e-3)
    opts = dict(method="DOP853", rtol=REFERENCE_RTOL, atol=REFERENCE_RTOL * scale * 1e-2, dense_output=True)
    for a, b in zip(edges[:-1], edges[1:]):
        t0 = a
        while t0 < b:
            events = []
            if kinks is not None:
                live = np.flatnonzero(kink_values(t0, x))  # kinks exactly at zero (rest) are not events
                events = [event(int(j)) for j in live]
            sol = solve_ivp(rhs, (t0, b), x, events=events or None, **opts)
            if not sol.success:
                raise SolverError(f"reference solver failed: {sol.message}", sol.message)
            t1 = sol.t[-1]
            sel = (t >= t0) & (t <= t1)
            if sel.any():
                states[:, sel] = sol.sol(t[sel])
            x, t0 = sol.y[:, -1], t1
            if kinks is not None and t0 < b:
                skip = solve_ivp(rhs, (t0, min(t0 + KINK_SKIP, b)), x, **opts)
                sel = (t > t0) & (t <= skip.t[-1])
                if sel.any():
                    states[:, sel] = skip.sol(t[sel])
                x, t0 = skip.y[:, -1], skip.t[-1]
    return states


KINK_SKIP = 1e-9
"""Event-free step (s) after a kink of a nonlinear model's right-hand side."""


def _outputs(model, params, excitation, t, states) -> np.ndarray:
    """Every output on the grid ``t`` from the states (no actuator force)."""
    pvec = model.param_vector(params)
    W = model.excitation_samples(excitation, t, params)
    return np.array(model.h.map(len(t))(states, np.zeros((model.u.numel(), len(t))), W,
                                        np.tile(pvec[:, None], (1, len(t)))))


def local_orders(dts, errors) -> np.ndarray:
    """log(e(dt_j)/e(dt_j+1)) / log(dt_j/dt_j+1) of consecutive steps (NaN where an error is 0)."""
    dts, errors = np.asarray(dts), np.asarray(errors)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(errors[:-1] / errors[1:]) / np.log(dts[:-1] / dts[1:])


def observed_order(dts, errors, floor: float) -> tuple[float, list[int]]:
    """Slope of log(error) vs log(dt) over the asymptotic range (module doc)
    and the indices of its steps: the longest run of at least :data:`MIN_RUN`
    halvings with settled local orders (> 0.5, consecutive ones within
    :data:`SETTLED`) between errors above ``floor``, no finer step above
    ``floor`` with an error over :data:`REGROWTH` times the run's finest (ties
    go to larger dt); (NaN, []) when the ladder is not in the asymptotic range."""
    dts, errors = np.asarray(dts), np.asarray(errors)
    good = errors > floor
    local = local_orders(dts, errors)
    usable = good[:-1] & good[1:] & (local > 0.5)
    best: list[int] = []
    for i in np.nonzero(usable)[0]:
        j = i
        while j + 1 < len(local) and usable[j + 1] and abs(local[j + 1] - local[j]) < SETTLED:
            j += 1
        points = list(range(i, j + 2))
        finer = errors[j + 2:][good[j + 2:]]
        if len(points) > MIN_RUN and not (finer > REGROWTH * errors[j + 1]).any() and len(points) > len(best):
            best = points
    if not best:
        return float("nan"), best
    slope = np.polyfit(np.log(dts[best]), np.log(errors[best]), 1)[0]
    return float(slope), best


def order_note(dts, errors, floor: float) -> str:
    """Why the ladder ``dts`` (errors ``errors``) is not in the asymptotic range."""
    above = int(np.argmin(np.asarray(errors) > floor)) if min(errors) <= floor else len(errors)
    if above <= MIN_RUN:
        return (f"{above} of its {len(errors)} steps give an error above the round-off floor ({floor:.2g} m), too "
                "few to measure an order (a longer t_end gives more)")
    local = ", ".join(f"{p:.3g}" for p in local_orders(dts, errors))
    return f"the error does not fall as one power of dt (local orders per halving: {local})"


def run(config, levels: int = LEVELS, progress=None) -> dict:
    """Errors of RK4 and Euler on the ladder and their observed orders.

    For models of more than four states every run of the ladder integrates
    the same number of steps as the finest one (its horizon is longer; only
    the first ``t_end`` is compared), so one compiled rollout per method
    serves every dt; smaller models run on CasADi's virtual machine. ``progress``
    receives one line per finished run."""
    say = progress or (lambda line: None)
    dts = ladder(config, levels)
    budget.check(budget.validate(config, dts, is_linear(config.model) and on_grid(config.excitation.breakpoints, dts[-1])),
                 config.path, "simulation.t_end", "use a shorter t_end (the ladder's finest step is fixed by dt)")
    rows, summary = [], {}
    t_fine = dts[-1] * np.arange(int(np.ceil(config.t_end / dts[-1] - 1e-9)) + 1)
    say(f"reference on {t_fine.size - 1:,} steps of {dts[-1]:.4g} s")
    y_ref_fine, ref_name, ref_error = reference(config, t_fine)
    say(f"reference: {ref_name} (its own error about {ref_error:.2g} m)")
    n_fine = t_fine.size - 1
    compiled = len(config.model.states) > 4  # small models: the VM beats a compile per method
    for method in METHODS:
        errors = []
        for dt in dts:
            stride = int(round(dt / dts[-1]))
            horizon = n_fine * dt if compiled else config.t_end
            sim = Simulation(config.model, config.excitation, horizon, dt, method, compile=compiled)
            n = int(np.ceil(config.t_end / dt - 1e-9)) + 1
            y_ref = y_ref_fine[:, ::stride][:, :n]
            traj = sim.run(config.params)
            err = float(np.abs(traj.output(config.model.roles["displacement"])[..., :n] - y_ref).max())
            errors.append(err)
            rows.append({"method": method, "dt": dt, "max_abs_error": err})
            say(f"{LABELS[method]} dt = {dt:.4g} s: max |error| = {err:.3e} m")
        order, used = observed_order(dts, errors, 10 * ref_error)
        summary[method] = {"observed_order": order, "expected_order": ORDER[method], "asymptotic": bool(used),
                           "order_note": "" if used else order_note(dts, errors, 10 * ref_error),
                           "local_orders": [float(p) for p in local_orders(dts, errors)],
                           "fit_dt": [float(dts[i]) for i in used],
                           "errors": {f"{dt:.6g}": e for dt, e in zip(dts, errors)}}
        at = [e for dt, e in zip(dts, errors) if abs(dt / config.dt - 1) < 1e-9]
        summary[method]["error_at_dt"] = at[0] if at else None
        if config.model.kinks is not None:
            summary[method]["slope_all"] = _slope_all(dts, errors, 10 * ref_error)
    return {"reference": ref_name, "reference_error": ref_error, "model": config.model.kind,
            "excitation": config.excitation.kind,
            "t_end": config.t_end, "dt": [float(d) for d in dts], "methods": summary,
            "breakpoints_on_grid": on_grid(config.excitation.breakpoints, config.dt),
            "table": pd.DataFrame(rows)}


def _slope_all(dts, errors, floor: float) -> float:
    """Least-squares slope of log(error) against log(dt) over every step whose
    error lies above ``floor``: the honest order of a model with kinks, whose
    error ratios between halvings scatter (a step straddling a kink of the
    right-hand side has a local error of second order in dt)."""
    dts, errors = np.asarray(dts), np.asarray(errors)
    keep = errors > floor
    return float(np.polyfit(np.log(dts[keep]), np.log(errors[keep]), 1)[0]) if keep.sum() >= 2 else float("nan")


def validate(config, levels: int = LEVELS, progress=None) -> ValidateResult:
    """RK4 and Euler of ``config`` (a path, a dict of tables or a Config)
    against the reference over a ladder of ``levels`` time steps."""
    return ValidateResult(run(load(config), levels, progress))

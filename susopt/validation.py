"""Validation of the fixed-step integrators over a ladder of time steps.

The reference is the closed form (SDOF, free or step forcing) or a
tight-tolerance variable-step solution (SciPy DOP853, rtol 1e-12, restarted at
every non-smooth point of the excitation) of the same model. For each method
and step the error is the max abs difference of the primary displacement on
the grid (m). The observed order is the least-squares slope of log(error)
against log(dt) over the asymptotic range: the longest run of consecutive
halvings whose local orders log2(e(dt)/e(dt/2)) agree within 0.15 and whose
errors lie above the round-off floor.
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from . import analytic, io
from .integrate import METHODS, ORDER, stability_limit

LEVELS = 8
"""Number of time steps in the ladder (each half the previous)."""

REFERENCE_RTOL = 1e-12
LABELS = {"rk4": "RK4", "euler": "Euler"}


def on_grid(times, dt: float) -> bool:
    """True when every time in ``times`` is a whole number of steps ``dt``."""
    return all(abs(t / dt - round(t / dt)) < 1e-9 for t in times)


def ladder(config, levels: int = LEVELS) -> np.ndarray:
    """Time steps dt0/2^j, dt0 = config.dt · 2^m with the largest m <= 4 that
    keeps both methods well inside their stability limits (half the limit),
    resolves the excitation (20 samples per feature) and keeps the
    excitation's non-smooth points on the grid (off the grid, the jump costs
    any one-step method its order)."""
    eigs = config.model.eigenvalues(config.params)
    limit = 0.5 * min(stability_limit(eigs, m) for m in METHODS)
    feature = config.excitation.feature_time
    if feature is not None:
        limit = min(limit, feature / 20)
    dt0 = config.dt
    for _ in range(4):
        if 2 * dt0 > limit or not on_grid(config.excitation.breakpoints, 2 * dt0):
            break
        dt0 *= 2
    return dt0 / 2.0 ** np.arange(levels)


def reference(config, t: np.ndarray) -> tuple[np.ndarray, str]:
    """Primary displacement(s) of the reference solution at ``t``, and its name."""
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
        return np.vstack(rows), "closed form"
    pvec = model.param_vector(p)
    u0 = np.zeros(model.u.numel())
    def rhs(time, x):
        w = model.excitation_samples(exc, np.array([time]), p)[:, 0]
        return np.array(model.f(x, u0, w, pvec)).ravel()
    cuts = [b for b in exc.breakpoints if 0 < b < t[-1]]
    edges = [0.0, *cuts, t[-1]]
    x = model.initial_state
    states = np.empty((len(model.states), len(t)))
    scale = max(abs(exc.height), np.abs(x).max(), 1e-3)
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (t >= a) & (t <= b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=REFERENCE_RTOL,
                        atol=REFERENCE_RTOL * scale * 1e-2, t_eval=t[sel], dense_output=False)
        if not sol.success:
            raise RuntimeError(f"reference solver failed: {sol.message}")
        states[:, sel] = sol.y
        end = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=REFERENCE_RTOL,
                        atol=REFERENCE_RTOL * scale * 1e-2, t_eval=[b]) if sol.t[-1] != b else sol
        x = end.y[:, -1]
    idx = [model.output_index(n) for n in names]
    W = model.excitation_samples(exc, t, p)
    y = np.array(model.h.map(len(t))(states, np.zeros((model.u.numel(), len(t))), W,
                                     np.tile(pvec[:, None], (1, len(t)))))
    return y[idx], f"DOP853 rtol={REFERENCE_RTOL:g}"


def observed_order(dts, errors, floor: float) -> tuple[float, list[int]]:
    """Slope of log(error) vs log(dt) over the asymptotic range (see module
    doc): the longest run of halvings with settled local orders (> 0.5, within
    0.15 of each other) between errors above ``floor``; ties go to larger dt."""
    dts, errors = np.asarray(dts), np.asarray(errors)
    good = errors > floor
    with np.errstate(divide="ignore", invalid="ignore"):
        local = np.log(errors[:-1] / errors[1:]) / np.log(dts[:-1] / dts[1:])
    usable = good[:-1] & good[1:] & (local > 0.5)
    best: list[int] = []
    for i in np.nonzero(usable)[0]:
        j = i
        while j + 1 < len(local) and usable[j + 1] and abs(local[j + 1] - local[j]) < 0.15:
            j += 1
        points = list(range(i, j + 2))
        if len(points) > len(best):
            best = points
    if len(best) < 2:
        return float("nan"), best
    slope = np.polyfit(np.log(dts[best]), np.log(errors[best]), 1)[0]
    return float(slope), best


def run(config, levels: int = LEVELS) -> dict:
    """Errors of RK4 and Euler on the ladder and their observed orders."""
    dts = ladder(config, levels)
    rows, summary = [], {}
    t_fine = dts[-1] * np.arange(int(np.ceil(config.t_end / dts[-1] - 1e-9)) + 1)
    y_ref_fine, ref_name = reference(config, t_fine)
    scale = np.abs(y_ref_fine).max()
    for method in METHODS:
        errors = []
        for dt in dts:
            sim = config.simulation(method=method, dt=dt, compile=False)
            stride = int(round(dt / dts[-1]))
            y_ref = y_ref_fine[:, ::stride][:, :len(sim.t)]
            traj = sim.run(config.params)
            err = float(np.abs(traj.output(config.model.roles["displacement"]) - y_ref).max())
            errors.append(err)
            rows.append({"method": method, "dt": dt, "max_abs_error": err})
        floor = max(100 * np.finfo(float).eps * np.sqrt(len(t_fine)),
                    0.0 if ref_name == "closed form" else 10 * REFERENCE_RTOL) * max(scale, 1e-300)
        order, used = observed_order(dts, errors, floor)
        summary[method] = {"observed_order": order, "expected_order": ORDER[method],
                           "fit_dt": [float(dts[i]) for i in used],
                           "errors": {f"{dt:.6g}": e for dt, e in zip(dts, errors)}}
    return {"reference": ref_name, "model": config.model.kind, "excitation": config.excitation.kind,
            "t_end": config.t_end, "dt": [float(d) for d in dts], "methods": summary,
            "breakpoints_on_grid": on_grid(config.excitation.breakpoints, config.dt),
            "table": pd.DataFrame(rows)}


def plot(result: dict):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    table = result["table"]
    styles = {"rk4": ("tab:blue", "o"), "euler": ("tab:red", "s")}
    for method, info in result["methods"].items():
        sel = table[table.method == method]
        color, marker = styles[method]
        ax.loglog(sel.dt, sel.max_abs_error, marker=marker, color=color,
                  label=f"{LABELS[method]} (observed order {info['observed_order']:.2f})")
        if info["fit_dt"]:
            dt0 = info["fit_dt"][0]
            e0 = float(sel[np.isclose(sel.dt, dt0)].max_abs_error.iloc[0])
            d = np.array([info["fit_dt"][0], info["fit_dt"][-1]])
            ax.loglog(d, 3 * e0 * (d / dt0) ** info["expected_order"], "--", color=color, alpha=0.6,
                      lw=1, label=f"slope {info['expected_order']} (guide)")
    ax.set_xlabel("time step dt [s]")
    ax.set_ylabel("max |error| of displacement [m]")
    ax.set_title(f"{result['model']}: error against the {result['reference']} reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig


def cli(config, out, args) -> int:
    result = run(config)
    io.write_csv(result["table"], out / "validation.csv")
    io.write_json({k: v for k, v in result.items() if k != "table"}, out / "validation.json")
    io.save_figure(plot(result), out / "validation.png")
    for method, info in result["methods"].items():
        print(f"{method}: observed order {info['observed_order']:.3f} "
              f"(expected {info['expected_order']}), reference: {result['reference']}")
    print(f"wrote {out}/validation.csv, validation.json, validation.png", file=sys.stderr)
    return 0

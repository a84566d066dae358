"""``identify(config)``: estimate, then the statistics of the estimate."""

from __future__ import annotations

import time
import warnings

import numpy as np

from ...errors import AccuracyWarning, SolverError
from .figures import output_unit
from .lsq import covariance, levenberg_marquardt
from .params import bingham_equivalent
from .problem import WHITENESS_LEVEL, IdentificationProblem, fit_statistics, whiteness
from .result import IdentifyResult
from .spec import IdentifyConfig, load
from .uncertainty import METHOD, hac_covariance

CORRELATION_LIMIT = 0.95
"""|correlation| above which a pair of estimates is reported as poorly identified."""


def _starts(problem: IdentificationProblem, phi0: np.ndarray, count: int, seed: int) -> list[np.ndarray]:
    """The initial values, then ``count - 1`` Latin-hypercube points of the scaled box."""
    starts = [phi0]
    if count > 1:
        from scipy.stats import qmc
        unit = qmc.LatinHypercube(d=phi0.size, seed=seed).random(count - 1)
        starts += list(problem.lower + unit * (problem.upper - problem.lower))
    return starts


def _estimate(problem: IdentificationProblem, phi0, options):
    lm = dict(max_iter=options["max_iterations"], ftol=options["ftol"], xtol=options["xtol"],
              on_accept=problem.accept)
    problem.release()
    if problem.segments == 1:
        return levenberg_marquardt(problem.residual_single, phi0, problem.lower, problem.upper, **lm)
    z0 = np.concatenate([phi0, problem.shooting_start(phi0)])
    inf = np.full(problem.n_shoot, np.inf)
    ms = levenberg_marquardt(problem.residual_multiple, z0, np.concatenate([problem.lower, -inf]),
                             np.concatenate([problem.upper, inf]), **lm)
    problem.release()
    polished = levenberg_marquardt(problem.residual_single, ms.phi[:phi0.size], problem.lower, problem.upper, **lm)
    polished.iterations += ms.iterations
    polished.evaluations += ms.evaluations
    if not np.isfinite(polished.ssr):
        ms.phi = ms.phi[:phi0.size]
        ms.status, ms.converged = "multiple shooting only: " + ms.status, False
        return ms
    polished.status = f"multiple shooting ({problem.segments} segments), then single shooting: {polished.status}"
    return polished


def poorly_identified(names, correlation, values, variables, std_error, null) -> list[dict]:
    """Exactly unidentifiable combinations (null directions of the Jacobian),
    pairs with |rho| > CORRELATION_LIMIT, estimates at a bound, and estimates
    whose standard error exceeds their magnitude; each with a hint."""
    out = []
    for v in null:
        involved = [n for n, c in zip(names, v) if abs(c) > 1e-6]
        out.append({"parameters": involved, "null_direction": dict(zip(names, map(float, v))),
                    "hint": "the output does not change along this combination of " + ", ".join(involved)
                            + " (a symmetry of the model, e.g. the Bouc-Wen scaling z -> c z with alpha -> "
                              "alpha/c, A -> c A, gamma, beta -> gamma/c^(n-1), beta/c^(n-1)): fix one of them"})
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            rho = correlation[i, j]
            if np.isfinite(rho) and abs(rho) > CORRELATION_LIMIT and np.isfinite(std_error[[i, j]]).all():
                out.append({"parameters": [names[i], names[j]], "correlation": float(rho),
                            "hint": f"the record determines mainly a combination of {names[i]} and {names[j]}: "
                                    "fix one of them (e.g. at its default) or use a record that excites them "
                                    "differently"})
    for v in variables:
        value = values[v.name]
        tol = 1e-9 * max(abs(v.lower), abs(v.upper), 1.0)
        side = "lower" if value <= v.lower + tol else "upper" if value >= v.upper - tol else None
        if side:
            out.append({"parameter": v.name, "at_bound": side, "value": value,
                        "hint": f"{v.name} sits on its {side} bound: widen the bound if it is not physical, "
                                "or fix it there; its standard error is then not meaningful"})
    on_bound = {item["parameter"] for item in out if "at_bound" in item}
    for name, se in zip(names, std_error):
        if name not in on_bound and np.isfinite(se) and se > abs(values[name]):
            out.append({"parameter": name, "relative_std_error": float(se / abs(values[name]))
                        if values[name] and np.isfinite(se) else None,
                        "hint": f"{name} is not determined by this record (standard error above its value)"})
    return out


def _simulated(problem: IdentificationProblem, theta) -> np.ndarray:
    """Fitted outputs simulated on the problem's record (n_outputs x n)."""
    return problem.simulate(theta)[1]


def identify(config) -> IdentifyResult:
    """Estimate the ``[identify.variables]`` of ``config`` (a path, a dict of
    tables or an :class:`IdentifyConfig`) from its record; nothing is written
    (``result.save(out)`` writes the files). ``result.converged`` is False when
    the estimator did not converge (the CLI then exits 3 after writing the
    files); a statistic that is not finite (an overflow, a diverging
    simulation) raises :class:`~susopt.errors.SolverError` naming it. Warns
    (:class:`~susopt.errors.AccuracyWarning`, one line) when the residuals are
    not white: ``std_error`` is then optimistic, ``std_error_robust`` allows for it."""
    cfg = config if isinstance(config, IdentifyConfig) else load(config)
    opts = cfg.options
    began = time.perf_counter()
    problem = IdentificationProblem(cfg.system, cfg.record, cfg.outputs, cfg.params, cfg.variables, opts["segments"],
                      opts["continuity_weight"])
    runs = [_estimate(problem, phi0, opts) for phi0 in _starts(problem, problem.phi(cfg.params), opts["starts"],
                                                                 opts["seed"])]
    best = min(runs, key=lambda r: r.ssr if np.isfinite(r.ssr) else np.inf)
    problem.release()
    theta = problem.theta(best.phi)
    values = dict(zip(cfg.system.param_names, map(float, theta)))
    names = [v.name for v in cfg.variables]
    spread = _spread(problem, best.phi, cfg)
    parameters = _parameters(names, values, spread)

    fit_sim, integration = _fit_simulation(problem, theta, cfg)
    fit = {}
    for k, c in enumerate(cfg.outputs):
        meas, sim = cfg.record.outputs[c.name][cfg.record.mask], fit_sim[k][cfg.record.mask]
        fit[c.name] = fit_statistics(meas, sim)
        with np.errstate(over="ignore", invalid="ignore"):
            fit[c.name]["whiteness"] = whiteness(sim - meas, opts["lags"])
    validation, val_sim = _validation(cfg, values, theta, problem.full.substeps)
    problems = meaningless(cfg, spread, fit, validation, names)
    if problems:
        raise SolverError(f"identify: the fit means nothing: {'; '.join(problems)}; nothing is written", best.status)

    damper = _damper_table(cfg, problem, theta, values) if cfg.system.damper else None
    wall = time.perf_counter() - began
    converged = best.converged
    status = "optimal" if converged else "not_converged"  # the status words of every command
    estimator = {"method": "Levenberg-Marquardt, exact forward-sensitivity Jacobian", "message": best.status,
                 "iterations": best.iterations, "evaluations": sum(r.evaluations for r in runs),
                 "starts": [{"ssr": r.ssr, "iterations": r.iterations, "converged": r.converged} for r in runs],
                 "segments": problem.segments, "ssr": spread["ssr"], "sigma2": spread["s2"],
                 "residuals": spread["n"], "estimated": len(names), "covariance": cfg.covariance,
                 "integration": integration}
    uncertainty = _uncertainty_block(names, values, spread, fit, opts["lags"])
    warn_if_coloured(fit, parameters)
    return IdentifyResult(cfg, status, converged, values, parameters, names, spread["cov"], spread["corr"],
                          poorly_identified(names, spread["corr"], values, cfg.variables, spread["se"],
                                            spread["null"]), fit, validation,
                          wall, estimator, fit_sim, val_sim, damper, spread["cov_robust"], spread["corr_robust"],
                          uncertainty)


def _parameters(names, values, spread) -> dict:
    """name -> value, std_error and ci95 (white noise), std_error_robust and ci95_robust (HAC)."""
    out = {}
    for n, se, robust in zip(names, spread["se"], spread["se_robust"]):
        v, half, half_robust = values[n], spread["t"] * se, spread["t"] * robust
        out[n] = {"value": v, "std_error": float(se), "ci95": [v - half, v + half],
                  "std_error_robust": float(robust), "ci95_robust": [v - half_robust, v + half_robust]}
    return out


def _correlation(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(standard errors, correlation) of a covariance (NaN where a variance is infinite or zero)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        se = np.sqrt(np.diag(cov))
        return se, cov / np.outer(se, se)


def _spread(problem: IdentificationProblem, phi, cfg: IdentifyConfig) -> dict:
    """The residuals at the estimate and the spread of the estimate: the
    white-noise covariance (:func:`.lsq.covariance`) and the HAC sandwich
    (:func:`.uncertainty.hac_covariance`), their standard errors and correlations."""
    p = len(cfg.variables)
    n_res = int(problem.record.mask.sum()) * len(cfg.outputs)
    out = problem.residual_single(phi)
    nan = np.full((p, p), np.nan)
    spread = {"n": n_res, "ssr": float("nan"), "s2": float("nan"), "cov": nan, "cov_robust": nan,
              "null": np.zeros((0, p)), "bandwidth": float("nan")}
    if out is not None:
        r, J_phi = out
        J_theta = J_phi / problem.dtheta(phi)
        with np.errstate(over="ignore", invalid="ignore"):
            spread["ssr"] = float(r @ r)
        if np.isfinite(spread["ssr"]) and np.all(np.isfinite(J_theta)):
            spread["cov"], spread["s2"], spread["null"] = covariance(J_theta, spread["ssr"], cfg.covariance == "absolute")
            spread["cov_robust"], spread["bandwidth"] = hac_covariance(J_theta, r, len(cfg.outputs))
    spread["se"], spread["corr"] = _correlation(spread["cov"])
    spread["se_robust"], spread["corr_robust"] = _correlation(spread["cov_robust"])
    from scipy import stats
    spread["t"] = float(stats.t.ppf(0.975, max(n_res - p, 1)))
    return spread


def _fit_simulation(problem: IdentificationProblem, theta, cfg: IdentifyConfig):
    """The fitted outputs at the estimate and the integration check (twice the substeps)."""
    substeps = problem.full.substeps
    fit_sim = _simulated(problem, theta)
    _, Y2, _ = problem.full.run(theta, problem.x0, sensitivities=False, substeps=2 * substeps)
    with np.errstate(over="ignore", invalid="ignore"):
        change = {c.name: float(np.sqrt(np.mean((Y2[k] - fit_sim[k]) ** 2))) for k, c in enumerate(cfg.outputs)}
    problem.full.substeps = substeps
    return fit_sim, {"substeps": substeps, "rms_change_with_twice_the_substeps": change}


def _validation(cfg: IdentifyConfig, values: dict, theta, substeps: int):
    """Statistics and simulated outputs on the validation record (None, None without one)."""
    if cfg.validation is None:
        return None, None
    vp = IdentificationProblem(cfg.system, cfg.validation, cfg.outputs, values, cfg.variables)
    vp.full.substeps = substeps
    val_sim = _simulated(vp, theta)
    vm = cfg.validation.mask
    return {c.name: fit_statistics(cfg.validation.outputs[c.name][vm], val_sim[k][vm])
            for k, c in enumerate(cfg.outputs)}, val_sim


FINITE_STATISTICS = ("rmse", "bias", "max_abs_error", "std_measured")
"""Statistics of a fit that are finite for any meaningful fit (r2 and nrmse are
undefined, NaN, for a constant measured output)."""

OVERFLOW = 1e150
"""Magnitude (in the output's SI unit, times its weight) whose square is near float64's limit."""


def meaningless(cfg: IdentifyConfig, spread: dict, fit: dict, validation: dict | None, names) -> list[str]:
    """Why the statistics of an estimate mean nothing (empty when they do):
    a sum of squares, a fit or validation statistic that is not finite (an
    overflow, a simulation that diverges), a standard error that is NaN
    outside the null directions of the Jacobian."""
    if not np.isfinite(spread["ssr"]):
        peaks = {c.name: float(np.max(np.abs(c.weight * cfg.record.outputs[c.name]))) for c in cfg.outputs}
        huge = [f"{n} reaches {v:.3g} {output_unit(n)}" for n, v in peaks.items() if not v < OVERFLOW]
        cause = (f"the squares overflow (the measured {', '.join(huge)}; check the column and its scale)" if huge
                 else "the model cannot be simulated at the estimate")
        return [f"the sum of squared residuals is {spread['ssr']:g}: {cause}"]
    reasons = []
    for part, stats in (("fit", fit), ("validation", validation or {})):
        for output, s in stats.items():
            bad = [k for k in FINITE_STATISTICS if not np.isfinite(s[k])]
            if bad:
                reasons.append(f"{part} {output}: {', '.join(f'{k} = {s[k]:g}' for k in bad)} (the simulation "
                               "diverges or the values overflow)")
    null = spread["null"]
    in_null = np.any(np.abs(null) > 1e-6, axis=0) if null.size else np.zeros(len(names), bool)
    nan_se = [n for n, se, z in zip(names, spread["se"], in_null) if np.isnan(se) and not z]
    if nan_se:
        reasons.append(f"the standard errors of {', '.join(nan_se)} are not finite (nor is the Jacobian)")
    return reasons


def _uncertainty_block(names, values, spread, fit, lags) -> dict:
    """The ``uncertainty`` block of identified.json, read by ``from = "identified.json"``
    (docs/identify.md): estimates, robust standard errors, their correlation and covariance."""
    white = [s["whiteness"].get("white") for s in fit.values()]
    return {"method": METHOD, "bandwidth": spread["bandwidth"],
            "whiteness_test": f"Ljung-Box at {lags} lags, level {WHITENESS_LEVEL:g}",
            "residuals_white": all(white) if None not in white else None,
            "parameters": {n: {"value": values[n], "std_error": float(s)} for n, s in zip(names, spread["se_robust"])},
            "correlation": _named(names, spread["corr_robust"]), "covariance": _named(names, spread["cov_robust"]),
            "std_error_white_noise": dict(zip(names, map(float, spread["se"])))}


def _named(names, matrix) -> dict:
    """A matrix as named rows: {row name: {column name: value}}."""
    return {a: {b: float(matrix[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}


def warn_if_coloured(fit: dict, parameters: dict) -> None:
    """One AccuracyWarning line when the residuals of a fitted output are not white."""
    coloured = {name: s["whiteness"] for name, s in fit.items() if s["whiteness"].get("white") is False}
    if not coloured:
        return
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = max((p["std_error_robust"] / p["std_error"] for p in parameters.values()
                     if np.isfinite(p["std_error_robust"] / p["std_error"])), default=float("nan"))
    tests = "; ".join(f"{name}: Ljung-Box p = {w['ljung_box_p']:.2g} at {w['lags']} lags, lag-1 autocorrelation "
                      f"{w['autocorrelation_lag1']:.2f}" for name, w in coloured.items())
    warnings.warn(f"identify: the residuals are not white ({tests}; level {WHITENESS_LEVEL:g}): std_error assumes "
                  f"white residuals and is optimistic; std_error_robust allows for the correlation (up to "
                  f"{ratio:.3g} times larger here)", AccuracyWarning, stacklevel=3)


def _damper_table(cfg: IdentifyConfig, problem: IdentificationProblem, theta, values) -> dict:
    """The [damper] table of params.toml (see :mod:`susopt.jobs.identify.params`)."""
    D = problem.D
    names = cfg.system.inputs
    measured = any(c.name == "velocity" for c in cfg.inputs)
    velocity = D[names.index("velocity")] if measured else problem.full.R[names.index("displacement")]
    X, Y, _ = problem.full.run(theta, problem.x0, sensitivities=False)
    voltage = X[cfg.system.states.index("u")]
    i_max = float(np.max(D[names.index("voltage")]))
    if cfg.system.kind == "bingham":
        table = {k: values[k] for k in ("c0_a", "c0_b", "fc_a", "fc_b", "v_ref", "eta")}
        return {**table, "i_max": i_max, "source": "the identified Bingham model"}
    eq = bingham_equivalent(velocity, voltage, Y[0])
    return {**{k: eq[k] for k in ("c0_a", "c0_b", "fc_a", "fc_b", "v_ref")}, "eta": values["eta"],
            "i_max": i_max, "source": f"Bingham equivalent of the identified Spencer model, "
                                      f"RMSE {eq['rmse']:.1f} N against it on the fit record"}

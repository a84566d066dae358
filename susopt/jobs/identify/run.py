"""``identify(config)``: estimate, then the statistics of the estimate."""

from __future__ import annotations

import time

import numpy as np

from .lsq import covariance, levenberg_marquardt
from .params import bingham_equivalent
from .problem import IdentificationProblem, fit_statistics, whiteness
from .result import IdentifyResult
from .spec import IdentifyConfig, load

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
    the estimator did not converge (the CLI then exits 3)."""
    cfg = config if isinstance(config, IdentifyConfig) else load(config)
    opts = cfg.options
    began = time.perf_counter()
    problem = IdentificationProblem(cfg.system, cfg.record, cfg.outputs, cfg.params, cfg.variables, opts["segments"],
                      opts["continuity_weight"])
    runs = [_estimate(problem, phi0, opts) for phi0 in _starts(problem, problem.phi(cfg.params), opts["starts"],
                                                                 opts["seed"])]
    best = min(runs, key=lambda r: r.ssr)
    problem.release()
    theta = problem.theta(best.phi)
    values = dict(zip(cfg.system.param_names, map(float, theta)))
    out = problem.residual_single(best.phi)
    names = [v.name for v in cfg.variables]
    n_res = int(problem.record.mask.sum()) * len(cfg.outputs)
    if out is not None:
        r, J_phi = out
        ssr = float(r @ r)
        cov, s2, null = covariance(J_phi / problem.dtheta(best.phi), ssr, cfg.covariance == "absolute")
    else:
        ssr, s2 = float("nan"), float("nan")
        cov, null = np.full((len(names),) * 2, np.nan), np.zeros((0, len(names)))
    with np.errstate(invalid="ignore", divide="ignore"):
        se = np.sqrt(np.diag(cov))
        corr = cov / np.outer(se, se)
    from scipy import stats
    tq = float(stats.t.ppf(0.975, max(n_res - len(names), 1)))
    parameters = {n: {"value": values[n], "std_error": float(s), "ci95": [values[n] - tq * s, values[n] + tq * s]}
                  for n, s in zip(names, se)}

    substeps = problem.full.substeps
    fit_sim = _simulated(problem, theta)
    _, Y2, _ = problem.full.run(theta, problem.x0, sensitivities=False, substeps=2 * substeps)
    integration = {"substeps": substeps, "rms_change_with_twice_the_substeps":
                   {c.name: float(np.sqrt(np.mean((Y2[k] - fit_sim[k]) ** 2))) for k, c in enumerate(cfg.outputs)}}
    problem.full.substeps = substeps
    mask = cfg.record.mask
    fit = {}
    for k, c in enumerate(cfg.outputs):
        meas = cfg.record.outputs[c.name][mask]
        fit[c.name] = fit_statistics(meas, fit_sim[k][mask])
        fit[c.name]["whiteness"] = whiteness(fit_sim[k][mask] - meas, opts["lags"])

    validation, val_sim = None, None
    if cfg.validation is not None:
        vp = IdentificationProblem(cfg.system, cfg.validation, cfg.outputs, values, cfg.variables)
        vp.full.substeps = substeps
        val_sim = _simulated(vp, theta)
        vm = cfg.validation.mask
        validation = {c.name: fit_statistics(cfg.validation.outputs[c.name][vm], val_sim[k][vm])
                      for k, c in enumerate(cfg.outputs)}

    damper = None
    if cfg.system.damper:
        damper = _damper_table(cfg, problem, theta, values)
    wall = time.perf_counter() - began
    status = "optimal" if best.converged else "not_converged"  # the status words of every command
    estimator = {"method": "Levenberg-Marquardt, exact forward-sensitivity Jacobian", "message": best.status,
                 "iterations": best.iterations, "evaluations": sum(r.evaluations for r in runs),
                 "starts": [{"ssr": r.ssr, "iterations": r.iterations, "converged": r.converged} for r in runs],
                 "segments": problem.segments, "ssr": ssr, "sigma2": s2, "residuals": n_res,
                 "estimated": len(names), "covariance": cfg.covariance, "integration": integration}
    return IdentifyResult(cfg, status, best.converged, values, parameters, names, cov, corr,
                          poorly_identified(names, corr, values, cfg.variables, se, null), fit, validation,
                          wall, estimator, fit_sim, val_sim, damper)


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

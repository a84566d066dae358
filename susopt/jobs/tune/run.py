"""``susopt tune``: design of model parameters (stiffness, damping, …) with IPOPT.

The ``[tune]`` table (docs/tune.md) names the objective (one metric, or a
weighted sum whose terms are each divided by their baseline value), the design
variables with their bounds, upper limits on metrics, optionally a Pareto
front and design scenarios. :func:`tune` runs the global search:

1. the baseline (the config's parameters) is simulated and measured;
2. ``samples`` candidate designs (a coarse grid, or a Latin hypercube beyond
   three variables) are simulated with the compiled rollout and ranked with
   the plain metric functions (feasible first, then by objective);
3. IPOPT (:class:`susopt.jobs.tune.problem.TuningProblem` on :class:`susopt.jobs.tune.nlp.TuningNLP`,
   built once) runs from the best ``starts`` distinct candidates; a
   settling-time objective is solved lobe by lobe (see
   :func:`susopt.jobs.tune.problem._lobe`) until the last band crossing stops moving to
   an earlier lobe;
4. every result is re-simulated with :meth:`Simulation.run` and measured with
   :meth:`Trajectory.metrics`: only those numbers are reported and compared.

``result.json`` holds the status, the tuned variables, baseline and tuned
metrics, objective values, solver statistics, the constraints with their
limits and achieved values, the scenarios and a ``units`` map.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import PhysicsWarning
from ...metrics import registry as _metrics
from ...metrics.limits import Limit
from ...models import elements
from . import nlp as _nlp, robust as _robust
from .problem import CONVERGED, FEASIBILITY, ScenarioProblem, TuningProblem
from .result import TuneResult, tuned_tables
from .spec import Spec, parse, road_table, section


def _as_config(config, simulation, params, band, controllers):
    """The :class:`susopt.config.load.Config` to tune: ``config`` itself, loaded
    from a path, or the real config object of ``simulation`` and ``params``."""
    import dataclasses

    from ...config.load import Config, load
    if config is not None:
        config = config if isinstance(config, Config) else load(config)
        if controllers is not None:  # a copy: the caller's config keeps its controllers
            config = dataclasses.replace(config, sections={**config.sections, "controllers": list(controllers)})
        return config
    if simulation is None:
        raise TypeError("tune() needs a config, or a simulation with spec")
    model = simulation.model
    return Config(Path("<api>"), "api", model, simulation.param_dict(params), simulation.excitation,
                  float(simulation.t[-1]), simulation.dt, simulation.method,
                  0.02 if band is None else band, sections={"controllers": list(controllers or [])})


def tune(config=None, *, simulation=None, params=None, spec: Spec | dict | None = None,
         band: float | None = None, progress=None, controllers=None) -> TuneResult:
    """Tune the design variables of ``config`` (a :class:`susopt.config.load.Config`,
    or a path to its TOML file) by its ``[tune]`` table; or of ``simulation``
    with ``params`` (overrides of ``simulation.params``) and ``spec`` (a :class:`Spec` or
    a dict shaped like the ``[tune]`` table, which also overrides the
    config's). Controller variables (``controllers.<name>.<param>``, see
    :mod:`susopt.jobs.tune.closed_loop`) refer to the config's ``[controllers]``, or
    to ``controllers`` (a list of :class:`susopt.controllers.Controller`).

    ``progress``: a callable receiving one line per start (the CLI prints
    them on stderr). Returns a :class:`TuneResult`; the reported metrics come
    from re-simulations with the plain metric functions only. Writes nothing.
    """
    t_start = time.perf_counter()
    config, spec, problem = _problem(config, simulation, params, spec, band, controllers)
    say = progress or (lambda line: None)
    search = _search(problem, spec, say, t_start)
    records, results = _local_runs(problem, search, say)
    best = min(range(len(results)), key=lambda k: problem.rank(results[k][1]))
    z, _, _ = results[best]
    tuned, tuned_traj = problem.evaluate(problem.design(z), full=True)
    elements.warn_left_tables(tuned_traj, "tuned design")
    _warn_lift_off(problem.summary(tuned), _metrics.LIFT_OFF in spec.constraints)
    value, excess = problem.score(tuned)
    feasible = excess <= FEASIBILITY

    pareto = _pareto(problem, z, tuned, search.Z, search.evaluated, say) if spec.pareto and feasible else None
    status = status_of(feasible, records[best]["converged"])
    variables = {k: problem.design(z)[k] for k in problem.names}
    base_metrics, base_traj = search.baseline
    uncertainty, samples = _uncertainty(problem, spec, z, base_metrics, tuned)
    chance = (uncertainty or {}).get("tuned", {}).get("chance_constraints", {})
    status = "infeasible" if not all(c["met"] for c in chance.values()) else status
    return TuneResult(
        status=status, solver_status=records[best]["status"], variables=variables,
        baseline=problem.summary(base_metrics), tuned=problem.summary(tuned),
        objective={"baseline": problem.score(base_metrics)[0], "tuned": value,
                   "terms": {m: {"weight": w, "scale": problem.scales[m]} for m, w in spec.objective.items()}},
        solver={"name": problem.SOLVER, "formulation": problem.FORMULATION,
                "status": records[best]["status"], "iterations": sum(r["iterations"] for r in records),
                "best_start": best + 1, "starts_run": len(records),
                "starts_converged": sum(r["converged"] for r in records), "candidates": len(search.Z),
                "search_time": search.time, "wall_time": time.perf_counter() - t_start,
                **({"smoothing": list(problem.smoothing), "model": _nlp_model(problem, records[best])}
                   if problem.smoothing else {}),
                **(_controller_summary(problem, records) if spec.controller else {})},
        constraints=_constraints(problem, tuned), starts=records, pareto=pareto,
        units=_units(config, spec, variables, problem.summary(tuned)),
        scenarios=_scenario_report(problem, base_metrics, tuned) if spec.scenarios else None,
        tuned_config=(tuned_tables(config.source, problem.design(z), variables, f"{config.name}_tuned")
                      if config.source is not None else None),
        trajectories=({f"{c.name}: {k}": traj[c.name] for c in spec.scenarios
                       for k, traj in (("baseline", base_traj), ("tuned", tuned_traj))} if spec.scenarios
                      else {"baseline": problem.nominal(base_traj), "tuned": problem.nominal(tuned_traj)}),
        figure_options=_figure_options(config, spec), uncertainty=uncertainty, samples=samples)


def _uncertainty(problem, spec, z, baseline, tuned):
    """(block, samples): the ``uncertainty`` block of result.json and the
    Monte-Carlo samples (:func:`susopt.jobs.tune.robust.check`), or (None,
    None) without ``[tune.uncertainty]``; robust = "worst" adds its covering
    points, the moments' problem its terms."""
    if spec.robust is None:
        return None, None
    block, samples = _robust.check(problem, spec, problem.params, problem.design(z))
    if isinstance(problem, _robust.PointsProblem):
        block["points"] = problem.points_report(problem.design(z), baseline, tuned)
    if hasattr(problem, "terms_report"):
        block["moments"] = problem.terms_report(baseline, tuned)
    return block, samples


def _warn_lift_off(tuned: dict, limited: bool) -> None:
    """A notice when the tuned design lifts a wheel off the road
    (:func:`susopt.metrics.registry.wheel_lift_off`); ``limited``: the tune
    already limits ``min_tire_load_ratio`` (else the notice says how)."""
    if _metrics.wheel_lift_off(tuned):
        hint = "" if limited else ("; limit it from below in [tune.constraints], e.g. "
                                   "min_tire_load_ratio = { min = 0.2 }")
        warnings.warn(f"the tuned design lifts a wheel off the road (min_tire_load_ratio = "
                      f"{tuned[_metrics.LIFT_OFF]:.3g}){hint}", PhysicsWarning, stacklevel=3)


STATUSES = ("optimal", "infeasible", "not_converged")
"""``status`` of a tune (result.json, the CLI line, :attr:`TuneResult.status`):
``optimal``: the reported design's local solve converged (its last NLP in
IPOPT's optimal status, :data:`susopt.jobs.tune.problem.CONVERGED`) and its
re-simulation meets every limit; ``infeasible``: it misses a limit;
``not_converged``: it meets them but its solve did not converge (e.g. the
iteration limit). ``solver_status`` keeps the solver's own words."""


def status_of(feasible: bool, converged: bool) -> str:
    """The :data:`STATUSES` entry of a design: feasible or not, its solve converged or not."""
    return STATUSES[1] if not feasible else (STATUSES[0] if converged else STATUSES[2])


def _nlp_model(problem, record) -> str:
    """What the reported design's last solve saw: the exact model (the
    smoothed optimum polished there) or the smoothed twin."""
    if record.get("homotopy") and record["homotopy"][-1].get("kept"):
        return "exact model (the smoothed NLP's optimum polished on the exact model's NLP)"
    return (f"smoothed NLP (kinks rounded, the last smoothing {problem.smoothing[-1]:g}; the exact model's NLP "
            "does not converge there); every reported number re-simulated on the exact model")


def _problem(config, simulation, params, spec, band, controllers):
    """(config, spec, problem): the config to tune (:func:`_as_config`), its
    parsed ``[tune]`` spec (or ``spec``) and the problem it poses: over a
    controller's parameters, over scenarios, or over model parameters."""
    from ...config.schema import Table
    config = _as_config(config, simulation, params, band, controllers)
    simulation = simulation or config.simulation()
    params = simulation.param_dict(config.params if params is None else params)
    band = config.band if band is None else band
    file = config.path
    spec = spec if spec is not None else section(config)
    if isinstance(spec, dict):
        spec = parse(Table(spec, file, "tune"), config)
    if spec.controller:
        from . import closed_loop as control_tuning
        ctrl = next(c for c in control_tuning.controllers_of(config) if c.name == spec.controller)
        return config, spec, control_tuning.ClosedLoopProblem(simulation, params, spec, band, file, ctrl)
    robust = _robust.problem(simulation, params, spec, band, file)
    if robust is not None:
        return config, spec, robust
    if spec.scenarios:
        return config, spec, ScenarioProblem(simulation, params, spec, band, file)
    return config, spec, TuningProblem(simulation, params, spec, band, file)


@dataclass(frozen=True)
class Search:
    """The global search's outcome: the baseline (metrics, trajectory), the
    scaled candidates ``Z`` and their metrics ``evaluated``, the indices of
    the ``chosen`` starts with their runs (metrics, trajectory), and its
    wall ``time`` (s, since the call began)."""

    baseline: tuple
    Z: np.ndarray
    evaluated: list
    chosen: list
    runs: dict
    time: float


def _search(problem, spec, say, t_start: float) -> Search:
    """Baseline, candidates ranked with the plain metrics (feasible first),
    the metric scales, and the best ``spec.starts`` candidates at least half
    a grid spacing apart (each coordinate), whose responses set the NLP's
    fine samples."""
    baseline = problem.evaluate(problem.params, full=True)
    Z = problem.candidates()
    evaluated = problem.evaluate_many(Z)  # metrics only, through the sweep kernel
    problem.set_scales(baseline[0], evaluated)
    order = sorted(range(len(Z)), key=lambda i: problem.rank(evaluated[i]))
    chosen = []
    spacing = 0.5 / max(1, round(len(Z) ** (1 / len(problem.names))) - 1)
    for i in order:
        if all(np.abs(Z[i] - Z[j]).max() > spacing for j in chosen):
            chosen.append(i)
        if len(chosen) == spec.starts:
            break
    runs = {i: problem.evaluate(problem.design(Z[i])) for i in chosen}
    problem.set_fine([runs[i][1] for i in chosen])
    elapsed = time.perf_counter() - t_start
    say(f"searched {len(Z)} candidate designs in {elapsed:.2f} s; {problem.SOLVER} from the best {len(chosen)}")
    return Search(baseline, Z, evaluated, chosen, runs, elapsed)


def _local_runs(problem, search: Search, say):
    """(records, results): the local solve from each chosen start, its
    ``starts`` record of result.json and its (z, metrics, trajectory)."""
    records, results = [], []
    for n, i in enumerate(search.chosen, 1):
        t0 = time.perf_counter()
        (z, m, traj), stats = problem.solve(search.Z[i], *search.runs[i], problem.weights, problem.spec.constraints,
                                            known=[r[0] for r in results])
        value, excess = problem.score(m)
        start = {k: problem.design(search.Z[i])[k] for k in problem.names}
        record = {"start": start, "variables": {k: problem.design(z)[k] for k in problem.names},
                  "objective": value, "max_violation": excess, "status": stats["status"],
                  "converged": stats["status"] in CONVERGED, "iterations": stats["iterations"],
                  "runs": stats["runs"], **{k: stats[k] for k in ("evaluations", "homotopy") if k in stats},
                  "wall_time": time.perf_counter() - t0}
        records.append(record)
        results.append((z, m, traj))
        say(f"start {n}/{len(search.chosen)}: " + ", ".join(f"{k}={v:.6g}" for k, v in start.items())
            + f" -> objective {value:.6g}" + (f", violation {excess:.3g}" if excess > FEASIBILITY else "")
            + f" ({stats['status']}, {stats['iterations']} iterations, {record['wall_time']:.2f} s)")
    return records, results


def _constraints(problem, metrics) -> dict:
    """Metric -> limit (``limit`` upper, ``lower_limit``), achieved value and
    whether it holds; over scenarios, in the scenario closest to (or furthest
    beyond) its limit, named."""
    cases = problem.case_limits(problem.spec.constraints) if problem.spec.scenarios else {None: problem.spec.constraints}
    out = {}
    for m in dict.fromkeys(k for lims in cases.values() for k in lims):  # the config's order, every run
        rows = [(metrics[c][m] if c is not None else metrics[m], lims[m], c) for c, lims in cases.items() if m in lims]
        value, limit, case = max(rows, key=lambda r: r[1].excess(r[0]))
        out[m] = {**limit.report(value, FEASIBILITY), **({"scenario": case} if case is not None else {})}
    return out


def _scenario_report(problem, baseline, tuned) -> dict:
    """``scenarios`` of result.json: per scenario its weight, overrides, road,
    re-simulated baseline and tuned metrics, objective and limits."""
    base_j, tuned_j = problem.scenario_objectives(baseline), problem.scenario_objectives(tuned)
    limits = problem.case_limits(problem.spec.constraints)
    return {c.name: {"weight": c.weight, "params": c.params, "road": road_table(c.excitation),
                     "baseline": baseline[c.name], "tuned": tuned[c.name],
                     "objective": {"baseline": base_j[c.name], "tuned": tuned_j[c.name]},
                     "constraints": {m: lim.report(tuned[c.name][m], FEASIBILITY)
                                     for m, lim in limits[c.name].items()}}
            for c in problem.spec.scenarios}


def _controller_summary(problem, records) -> dict:
    """Extra ``solver`` entries of a controller problem: the controller, and
    the closed-loop runs (candidates, local evaluations, re-simulations)."""
    out = {"controller": problem.controller.name, "controller_kind": problem.controller.kind,
           "closed_loop_runs": problem.evaluations}
    if any("evaluations" in r for r in records):
        out["evaluations"] = sum(r.get("evaluations", 0) for r in records)
    return out


def _unit(config, name: str) -> str:
    """Unit of a design variable (model or controller parameter), for labels."""
    from . import closed_loop as control_tuning
    if name.startswith(control_tuning.PREFIX):
        return control_tuning.unit(config, name)
    if name in _nlp.ROAD:
        return "m"
    return config.model.param(name).unit


def _units(config, spec, variables, metrics) -> dict:
    """The ``units`` map of result.json: design variables, metrics, the
    objective (the metric's unit for a single term, else unit-free) and times."""
    units = {k: _unit(config, k) for k in variables}
    units.update({m: _metrics.unit(m) for m in metrics})
    units["objective"] = _metrics.unit(next(iter(spec.objective))) if len(spec.objective) == 1 else "–"
    units.update(wall_time="s", search_time="s", limit="unit of its metric", value="unit of its metric")
    return units


def _figure_options(config, spec) -> dict:
    """What the figures need besides the numbers: the objective terms, the
    limits, the front's metric and, in closed loop, the actuator's force limit."""
    options = {"objective": dict(spec.objective), "limits": dict(spec.constraints), "aggregate": spec.aggregate,
               "scenario_limits": {c.name: {**spec.constraints, **c.constraints} for c in spec.scenarios},
               "pareto": spec.pareto[0] if spec.pareto else None, "force_limit": None}
    if spec.controller:
        from .closed_loop import controllers_of
        ctrl = next(c for c in controllers_of(config) if c.name == spec.controller)
        options["force_limit"] = getattr(ctrl.actuator, "limit", np.inf)
    return options


def _pareto(problem: TuningProblem, z_opt, tuned, candidates, evaluated, say) -> list:
    """ε-constraint front: minimise the objective subject to the constraints
    and ``metric <= ε``, for ε evenly spaced from the tuned design's value
    (the first point: the tuned design itself) down to the metric's own
    constrained minimum (the last point: the best of IPOPT runs from the
    tuned design and from the best ``starts`` candidates for the metric),
    each interior point warm-started from the previous one; every point is
    re-simulated."""
    metric, points = problem.spec.pareto
    limits = problem.spec.constraints
    alone = {metric: 1.0 / problem.scales[metric]}
    m, traj = problem.evaluate(problem.design(z_opt))
    order = sorted(range(len(candidates)), key=lambda i: problem.rank(evaluated[i], alone, limits))
    runs = [problem.solve(z_opt, m, traj, alone, limits)[0]]
    for i in order[:problem.spec.starts]:
        runs.append(problem.solve(candidates[i], *problem.evaluate(problem.design(candidates[i])), alone, limits,
                                  known=[r[0] for r in runs])[0])
    z_lo, m_lo, _ = min(runs, key=lambda r: problem.rank(r[1], alone, limits))
    front, z, status = [], z_opt, "tuned design"
    targets = np.linspace(tuned[metric], m_lo[metric], points)
    for k, eps in enumerate(targets):
        target = {**limits, metric: Limit(upper=float(eps))}
        if k == points - 1:
            z, m, status = z_lo, m_lo, "minimum of " + metric
        elif k > 0:
            (z, m, traj), stats = problem.solve(z, m, traj, problem.weights, target)
            status = stats["status"]
        value, excess = problem.score(m, limits=target)
        front.append({"epsilon": float(eps), metric: m[metric], "objective": value,
                      **{key: m[key] for key in problem.spec.objective},
                      **{key: problem.design(z)[key] for key in problem.names},
                      "feasible": bool(excess <= FEASIBILITY), "status": status})
    say(f"pareto: {points} points of objective against {metric} "
        f"({front[-1][metric]:.6g} to {front[0][metric]:.6g})")
    return front

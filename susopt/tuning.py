"""``susopt tune``: design of model parameters (stiffness, damping, …) with IPOPT.

The ``[tune]`` table (DESIGN.md) names the objective (one metric, or a
weighted sum whose terms are each divided by their baseline value), the design
variables with their bounds, upper limits on metrics and optionally a Pareto
front. :func:`tune` runs the global search:

1. the baseline (the config's parameters) is simulated and measured;
2. ``samples`` candidate designs (a coarse grid, or a Latin hypercube beyond
   three variables) are simulated with the compiled rollout and ranked with
   the plain metric functions (feasible first, then by objective);
3. IPOPT (:class:`susopt.problem.Problem` on :class:`susopt.nlp.TuningNLP`, built once) runs from the best
   ``starts`` distinct candidates; a settling-time objective is solved lobe by
   lobe (see :func:`susopt.problem._lobe`) until the last band crossing stops moving to an
   earlier lobe;
4. every result is re-simulated with :meth:`Simulation.run` and measured with
   :meth:`Trajectory.metrics`: only those numbers are reported and compared.

``result.json`` holds the status, the tuned variables, baseline and tuned
metrics, objective values, solver statistics and the constraints with their
limits and achieved values.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics as _metrics
from . import nlp as _nlp
from .schema import hint
from .errors import ConfigError, SolverError

from .problem import CONVERGED, FEASIBILITY, Problem


@dataclass(frozen=True)
class Spec:
    """A validated ``[tune]`` table.

    ``objective``: metric -> weight; ``variables``: parameter -> (lower,
    upper) in model units; ``constraints``: metric -> upper limit (metric
    units); ``pareto``: (metric, points) or None; ``starts``: IPOPT runs;
    ``samples``: candidate designs of the coarse search. Controller tuning
    (:mod:`susopt.control_tuning`): ``controller`` names the controller whose
    parameters ``controller_variables`` (full name -> Variable) are tuned;
    ``max_evaluations`` bounds its derivative-free outer loop per start.
    """

    objective: dict
    variables: dict
    constraints: dict = field(default_factory=dict)
    pareto: tuple | None = None
    starts: int = 3
    samples: int = 49
    controller: str | None = None
    controller_variables: dict = field(default_factory=dict)
    max_evaluations: int = 60



def section(config) -> Spec:
    """The parsed ``[tune]`` table of ``config`` (required)."""
    return config.section("tune", parse, "susopt tune")


def parse(table, config) -> Spec:
    """Validate the ``[tune]`` table (a :class:`susopt.config.Table`) of ``config``."""
    from . import control_tuning
    model = config.model
    metrics = _nlp.available(model)
    if any(str(k).startswith(control_tuning.PREFIX) for k in (table.data.get("variables") or {})):
        metrics = (*metrics, *control_tuning.EXTRA_METRICS)  # closed loop: actuator force too

    def metric_key(tbl, key, name):
        from .metrics import STATIONARY
        if name not in metrics:
            raise tbl.error(key, f"unknown metric {name!r}{hint(name, metrics)}")
        if name == _nlp.SETTLING and len(model.roles["displacement"]) != 1:
            raise tbl.error(key, "settling_time can be tuned for a single primary displacement only")
        if name == _nlp.SETTLING and config.excitation.kind in STATIONARY:
            raise tbl.error(key, f"a {config.excitation.kind} road is stationary: it has no settling time")

    if "objective" not in table:
        raise table.error("objective", "missing (required): a metric name or a table of weights")
    if isinstance(table.data["objective"], str):
        name = table.get("objective", kind="str")
        metric_key(table, "objective", name)
        objective = {name: 1.0}
    else:
        sub = table.table("objective")
        objective = {}
        for name in sub.data:
            metric_key(sub, name, name)
            objective[name] = sub.get(name, check=lambda v: None if v > 0 else f"weight must be > 0, got {v!r}")
        if not objective:
            raise table.error("objective", "needs at least one metric")

    sub = table.table("variables", required=True)
    variables = {}
    for name in sub.data:
        if name.startswith(control_tuning.PREFIX):
            continue  # controller parameters: below
        if name not in model.param_names:
            raise sub.error(name, f"unknown {model.kind} parameter{hint(name, model.param_names)}")
        bounds = sub.get(name, kind="list[float]")
        if len(bounds) != 2 or not bounds[0] < bounds[1]:
            raise sub.error(name, f"must be [lower, upper] with lower < upper, got {bounds!r}")
        for value in bounds:
            problem = model.param(name).check(value)
            if problem:
                raise sub.error(name, f"bound {value!r}: {problem}")
        variables[name] = tuple(bounds)
    controller, extra, controller_variables = control_tuning.parse_variables(sub, config)
    if not variables and not extra:
        raise table.error("variables", "needs at least one parameter = [lower, upper]")
    _check_disturbance(sub, config, variables)
    variables.update(extra)

    sub = table.table("constraints")
    constraints = {}
    for name in sub.data:
        metric_key(sub, name, name)
        constraints[name] = sub.get(name, check=lambda v: None if v > 0 else f"upper limit must be > 0, got {v!r}")

    pareto = None
    if "pareto" in table:
        sub = table.table("pareto")
        metric = sub.get("metric", kind="str", choices=metrics)
        if metric in objective:
            raise sub.error("metric", f"{metric} is already in the objective; a front needs a second metric")
        metric_key(sub, "metric", metric)
        points = sub.get("points", 9, "int", check=lambda v: None if 2 <= v <= 200 else
                         f"must be between 2 and 200, got {v!r}")
        sub.finish()
        pareto = (metric, points)
    starts = table.get("starts", 3, "int", check=lambda v: None if 1 <= v <= 50 else
                       f"must be between 1 and 50, got {v!r}")
    samples = table.get("samples", 49, "int", check=lambda v: None if starts <= v <= 100000 else
                        f"must be between starts ({starts}) and 100000, got {v!r}")
    evaluations = table.get("max_evaluations", 60, "int", check=lambda v: None if 2 <= v <= 100000 else
                            f"must be between 2 and 100000, got {v!r}") if controller else 60
    table.finish()
    return Spec(objective, variables, constraints, pareto, starts, samples, controller, controller_variables,
                evaluations)


def _check_disturbance(sub, config, variables):
    """Design variables may not move the road input (e.g. a wheelbase delay):
    the NLP holds the disturbance fixed."""
    model = config.model
    times = np.linspace(0.0, config.t_end, 257)
    ref = model.excitation_samples(config.excitation, times, model.param_dict(config.params))
    for name, bounds in variables.items():
        for value in bounds:
            other = model.excitation_samples(config.excitation, times,
                                             model.param_dict({**config.params, name: value}))
            if not np.allclose(ref, other, rtol=0, atol=1e-12):
                raise sub.error(name, "changes the road input (wheelbase delay); it cannot be a design variable")


# -- the search -----------------------------------------------------------------

@dataclass
class TuneResult:
    """Everything ``result.json`` reports (:meth:`as_dict`), plus the baseline
    and tuned trajectories, the per-start records and the Pareto front."""

    status: str
    variables: dict
    baseline: dict
    tuned: dict
    objective: dict
    solver: dict
    constraints: dict
    starts: list
    pareto: list | None
    trajectories: dict = field(repr=False, default_factory=dict)

    @property
    def feasible(self) -> bool:
        return all(c["satisfied"] for c in self.constraints.values())

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("status", "variables", "baseline", "tuned", "objective",
                                             "solver", "constraints", "starts")}
        if self.pareto is not None:
            out["pareto"] = self.pareto
        return out


def tune(config=None, *, simulation=None, params=None, spec: Spec | dict | None = None,
         band: float | None = None, progress=None, controllers=None) -> TuneResult:
    """Tune the design variables of ``config`` (a :class:`susopt.config.Config`
    with a ``[tune]`` table), or of ``simulation`` with ``params`` and ``spec``
    (a :class:`Spec` or a dict shaped like the ``[tune]`` table).
    Controller variables (``controllers.<name>.<param>``, see
    :mod:`susopt.control_tuning`) refer to the config's ``[controllers]``, or
    to ``controllers`` (a list of :class:`susopt.controllers.Controller`).

    ``progress``: a callable receiving one line per start (the CLI prints
    them on stderr). Returns a :class:`TuneResult`; the reported metrics come
    from re-simulations with the plain metric functions only.
    """
    from .schema import Table
    t_start = time.perf_counter()
    if config is not None:
        simulation = simulation or config.simulation()
        params = config.params if params is None else params
        band = config.band if band is None else band
        spec = spec if spec is not None else section(config)
        file = config.path
    else:
        file = "<api>"
        band = 0.02 if band is None else band
    if isinstance(spec, dict):
        shim = type("Shim", (), {"model": simulation.model, "params": simulation.model.param_dict(params),
                                 "excitation": simulation.excitation, "dt": simulation.dt,
                                 "t_end": simulation.t[-1], "path": getattr(config, "path", file),
                                 "sections": {"controllers": controllers if controllers is not None else
                                              (_controllers_of(config) if config is not None else [])}})()
        spec = parse(Table(spec, file, "tune"), shim)
    if spec.controller:
        from . import control_tuning
        pool = controllers if controllers is not None else control_tuning.controllers_of(config)
        ctrl = next(c for c in pool if c.name == spec.controller)
        problem = control_tuning.Problem(simulation, params, spec, band, file, ctrl)
    else:
        problem = Problem(simulation, params, spec, band, file)
    say = progress or (lambda line: None)

    base_metrics, base_traj = problem.evaluate(problem.params, full=True)
    Z = problem.candidates()
    evaluated = [problem.evaluate(problem.design(z)) for z in Z]
    problem.set_scales(base_metrics, [m for m, _ in evaluated])
    order = sorted(range(len(Z)), key=lambda i: problem.rank(evaluated[i][0]))
    chosen = []
    spacing = 0.5 / max(1, round(len(Z) ** (1 / len(problem.names))) - 1)
    for i in order:
        if all(np.abs(Z[i] - Z[j]).max() > spacing for j in chosen):
            chosen.append(i)
        if len(chosen) == spec.starts:
            break
    problem.set_fine([evaluated[i][1] for i in chosen])
    t_search = time.perf_counter() - t_start
    say(f"searched {len(Z)} candidate designs in {t_search:.2f} s; {problem.SOLVER} from the best {len(chosen)}")

    records, results = [], []
    for n, i in enumerate(chosen, 1):
        t0 = time.perf_counter()
        (z, m, traj), stats = problem.solve(Z[i], *evaluated[i], problem.weights, spec.constraints,
                                            known=[r[0] for r in results])
        value, excess = problem.score(m)
        converged = stats["status"] in CONVERGED
        start = {k: problem.design(Z[i])[k] for k in problem.names}
        record = {"start": start, "variables": {k: problem.design(z)[k] for k in problem.names},
                  "objective": value, "max_violation": excess, "status": stats["status"],
                  "converged": converged, "iterations": stats["iterations"], "runs": stats["runs"],
                  **({"evaluations": stats["evaluations"]} if "evaluations" in stats else {}),
                  "wall_time": time.perf_counter() - t0}
        records.append(record)
        results.append((z, m, traj))
        say(f"start {n}/{len(chosen)}: " + ", ".join(f"{k}={v:.6g}" for k, v in start.items())
            + f" -> objective {value:.6g}" + (f", violation {excess:.3g}" if excess > FEASIBILITY else "")
            + f" ({stats['status']}, {stats['iterations']} iterations, {record['wall_time']:.2f} s)")
    best = min(range(len(results)), key=lambda k: problem.rank(results[k][1]))
    z, _, _ = results[best]
    tuned, tuned_traj = problem.evaluate(problem.design(z), full=True)
    value, excess = problem.score(tuned)
    feasible = excess <= FEASIBILITY

    pareto = _pareto(problem, z, tuned, Z, evaluated, say) if spec.pareto and feasible else None
    constraints = {m: {"limit": lim, "value": tuned[m], "satisfied": bool(tuned[m] <= lim * (1 + FEASIBILITY))}
                   for m, lim in spec.constraints.items()}
    status = "optimal" if feasible and records[best]["converged"] else ("feasible" if feasible else "infeasible")
    return TuneResult(
        status=status,
        variables={k: problem.design(z)[k] for k in problem.names},
        baseline=base_metrics, tuned=tuned,
        objective={"baseline": problem.score(base_metrics)[0], "tuned": value,
                   "terms": {m: {"weight": w, "scale": problem.scales[m]} for m, w in spec.objective.items()}},
        solver={"name": problem.SOLVER, "formulation": problem.FORMULATION,
                "status": records[best]["status"], "iterations": sum(r["iterations"] for r in records),
                "best_start": best + 1, "starts_run": len(records),
                "starts_converged": sum(r["converged"] for r in records), "candidates": len(Z),
                "search_time": t_search, "wall_time": time.perf_counter() - t_start,
                **(_controller_summary(problem, records) if spec.controller else {})},
        constraints=constraints, starts=records, pareto=pareto,
        trajectories={"baseline": base_traj, "tuned": tuned_traj})


def _controllers_of(config):
    from .control_tuning import controllers_of
    return controllers_of(config)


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
    from . import control_tuning
    if name.startswith(control_tuning.PREFIX):
        return control_tuning.unit(config, name)
    return config.model.param(name).unit


def _pareto(problem: Problem, z_opt, tuned, candidates, evaluated, say) -> list:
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
    order = sorted(range(len(candidates)), key=lambda i: problem.rank(evaluated[i][0], alone, limits))
    runs = [problem.solve(z_opt, m, traj, alone, limits)[0]]
    for i in order[:problem.spec.starts]:
        runs.append(problem.solve(candidates[i], *evaluated[i], alone, limits, known=[r[0] for r in runs])[0])
    z_lo, m_lo, _ = min(runs, key=lambda r: problem.rank(r[1], alone, limits))
    front, z, status = [], z_opt, "tuned design"
    targets = np.linspace(tuned[metric], m_lo[metric], points)
    for k, eps in enumerate(targets):
        target = {**limits, metric: float(eps)}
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


# -- command line ------------------------------------------------------------------

def cli(config, out, args) -> int:
    """``susopt tune CONFIG``: result.json, trajectory.csv, comparison.png
    (and pareto.csv/.png); exit 3 when no start satisfies the constraints."""
    import pandas as pd

    from . import io, plots
    result = tune(config, progress=lambda line: print(f"susopt tune: {line}", file=sys.stderr))
    out = Path(out)
    io.write_json(result.as_dict(), out / "result.json")
    base, tuned = (result.trajectories[k].frame() for k in ("baseline", "tuned"))
    frame = pd.concat([base[["t"]], base.drop(columns="t").add_prefix("baseline_"),
                       tuned.drop(columns="t").add_prefix("tuned_")], axis=1)
    io.write_csv(frame, out / "trajectory.csv")
    title = ", ".join(f"{k} = {v:.5g} {_unit(config, k)}".rstrip() for k, v in result.variables.items())
    spec = section(config)
    if spec.controller:  # closed loop: with the actuator force
        from .control_tuning import comparison_figure, controllers_of
        ctrl = next(c for c in controllers_of(config) if c.name == spec.controller)
        figure = comparison_figure(result.trajectories, f"tuned: {title}", getattr(ctrl.actuator, "limit", np.inf))
    else:
        figure = plots.response(result.trajectories, title=f"tuned: {title}")
    io.save_figure(figure, out / "comparison.png")
    if result.pareto:
        metric = spec.pareto[0]
        io.write_csv(pd.DataFrame(result.pareto), out / "pareto.csv")
        io.save_figure(_pareto_figure(result.pareto, metric, spec.objective),
                       out / "pareto.png")
    if not result.feasible:
        broken = [f"{m} = {c['value']:.6g} > limit {c['limit']:.6g} (tune.constraints.{m})"
                  for m, c in result.constraints.items() if not c["satisfied"]]
        raise SolverError("no start satisfies the constraints; best design found: "
                          + ", ".join(f"{k} = {v:.6g}" for k, v in result.variables.items())
                          + "; violated: " + "; ".join(broken) + f"; written to {out}", "infeasible")
    print(f"susopt tune: {result.status}: " + ", ".join(f"{k} = {v:.6g}" for k, v in result.variables.items())
          + f"; objective {result.objective['baseline']:.6g} -> {result.objective['tuned']:.6g}; "
          f"wrote {out}", file=sys.stderr)
    return 0


def _pareto_figure(front, metric, objective):
    """The front: the objective (a single metric in its units, else the
    weighted sum) against the ε-constrained metric."""
    import matplotlib.pyplot as plt

    from .plots import pretty
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    x = [p[metric] for p in front]
    if len(objective) == 1:
        (name,) = objective
        y, label = [p[name] for p in front], f"{pretty(name)} [{_metrics.unit(name)}]"
    else:
        y, label = [p["objective"] for p in front], "objective: weighted sum of metric / baseline [–]"
    ax.plot(x, y, "o-", lw=1.4)
    ax.set_xlabel(f"{pretty(metric)} [{_metrics.unit(metric)}]")
    ax.set_ylabel(label)
    ax.set_title("Pareto front (ε-constraint)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig

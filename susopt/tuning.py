"""``susopt tune``: design of model parameters (stiffness, damping, …) with IPOPT.

The ``[tune]`` table (docs/tune.md) names the objective (one metric, or a
weighted sum whose terms are each divided by their baseline value), the design
variables with their bounds, upper limits on metrics, optionally a Pareto
front and design scenarios. :func:`tune` runs the global search:

1. the baseline (the config's parameters) is simulated and measured;
2. ``samples`` candidate designs (a coarse grid, or a Latin hypercube beyond
   three variables) are simulated with the compiled rollout and ranked with
   the plain metric functions (feasible first, then by objective);
3. IPOPT (:class:`susopt.problem.Problem` on :class:`susopt.nlp.TuningNLP`,
   built once) runs from the best ``starts`` distinct candidates; a
   settling-time objective is solved lobe by lobe (see
   :func:`susopt.problem._lobe`) until the last band crossing stops moving to
   an earlier lobe;
4. every result is re-simulated with :meth:`Simulation.run` and measured with
   :meth:`Trajectory.metrics`: only those numbers are reported and compared.

``result.json`` holds the status, the tuned variables, baseline and tuned
metrics, objective values, solver statistics, the constraints with their
limits and achieved values, the scenarios and a ``units`` map.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics as _metrics
from . import nlp as _nlp
from .schema import hint, join_dotted
from .errors import SolverError

from .problem import CONVERGED, FEASIBILITY, Problem, ScenarioProblem
from .results import Result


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
    ``scenarios``: :class:`Scenario` entries (empty: the config's one case),
    their objectives combined by ``aggregate`` ("worst" or "mean").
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
    scenarios: tuple = ()
    aggregate: str = "mean"


@dataclass(frozen=True)
class Scenario:
    """One design case of ``[[tune.scenarios]]``: ``params`` overrides the
    model parameters, ``excitation`` is the config's road with the
    scenario's ``road`` overrides; ``weight`` counts in a mean; the
    ``[tune.constraints]`` limits hold in every scenario, ``constraints``
    (optional) overrides some of them in this one."""

    name: str
    weight: float = 1.0
    params: dict = field(default_factory=dict)
    excitation: object = None
    constraints: dict = field(default_factory=dict)


AGGREGATES = ("worst", "mean")
"""``[tune] aggregate``: minimise the largest scenario objective, or their weighted mean."""
MAX_SCENARIOS = 16
"""Most scenarios of one tune (each adds a rollout to the NLP)."""


def section(config) -> Spec:
    """The parsed ``[tune]`` table of ``config`` (required)."""
    return config.section("tune", parse, "susopt tune")


def parse(table, config) -> Spec:
    """Validate the ``[tune]`` table (a :class:`susopt.schema.Table`) of ``config``."""
    from . import control_tuning
    from .schema import Table
    model = config.model
    metrics = _nlp.available(model)
    if any(str(k).startswith(control_tuning.PREFIX) for k in (table.data.get("variables") or {})):
        metrics = (*metrics, *control_tuning.EXTRA_METRICS)  # closed loop: actuator force too

    def metric_key(tbl, key, name):
        from .metrics import STATIONARY
        if name in _nlp.STATIONARY:
            problem = _stationary_problem(config, name)
            if problem:
                raise tbl.error(key, problem)
            return
        if name not in metrics:
            raise tbl.error(key, f"unknown metric {name!r}{hint(name, (*metrics, *_nlp.STATIONARY))}")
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
    if isinstance(sub.data.get("road"), dict):  # road.height = [...] unquoted: a TOML dotted key
        flat = {k: v for k, v in sub.data.items() if k != "road"}
        sub = Table({**flat, **{f"road.{k}": v for k, v in sub.data["road"].items()}}, sub.file, sub.path)
    sub.data = join_dotted(sub.data, model.param_names)  # damper.rebound_scale = [..]
    variables = {}
    for name in sub.data:
        if name.startswith(control_tuning.PREFIX):
            continue  # controller parameters: below
        if name.startswith("road."):
            variables[name] = _road_variable(sub, config, name)
            continue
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
    model_variables = {k: v for k, v in variables.items() if k in model.param_names}
    _check_disturbance(sub, config, model_variables)
    _check_box(sub, config, model_variables)
    variables.update(extra)
    aggregate = table.get("aggregate", "mean", "str", choices=AGGREGATES)
    scenarios = _scenarios(table, config, variables, metric_key)
    if scenarios and controller:
        raise table.error("scenarios", "scenarios are not supported with controller variables")
    if any(k in _nlp.ROAD for k in variables) and (scenarios or _nlp.SETTLING in objective or
                                                    _nlp.SETTLING in table.data.get("constraints", {})):
        raise table.error("variables", "a road key as a design variable cannot be combined with scenarios "
                          "or settling time (the settling band scales with the road height)")
    if scenarios and any(m == _nlp.SETTLING for m in (*objective, *table.data.get("constraints", {}))):
        raise table.error("scenarios", "settling_time cannot be tuned over scenarios (its lobe-by-lobe "
                          "search is per response); use peak or RMS metrics")

    sub = table.table("constraints")
    constraints = {}
    for name in sub.data:
        metric_key(sub, name, name)
        constraints[name] = sub.get(name, check=lambda v: None if v > 0 else f"upper limit must be > 0, got {v!r}")

    pareto = None
    if "pareto" in table:
        if scenarios:
            raise table.error("pareto", "a Pareto front over scenarios is not supported; tune one scenario")
        sub = table.table("pareto")
        metric = sub.get("metric", kind="str")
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
    steps = samples * round(config.t_end / config.dt)
    if steps > SEARCH_STEPS:
        raise table.error("samples", f"{samples} candidate designs x {round(config.t_end / config.dt)} time "
                          f"steps = {steps:.3g} integration steps, beyond the search budget of "
                          f"{SEARCH_STEPS:.3g}; use samples <= {max(starts, SEARCH_STEPS // round(config.t_end / config.dt))}")
    evaluations = table.get("max_evaluations", 60, "int", check=lambda v: None if 2 <= v <= 100000 else
                            f"must be between 2 and 100000, got {v!r}") if controller else 60
    table.finish()
    return Spec(objective, variables, constraints, pareto, starts, samples, controller, controller_variables,
                evaluations, scenarios, aggregate)


def _stationary_problem(config, name: str) -> str | None:
    """Why the stationary metric ``name`` cannot be tuned on ``config``
    (needs an ISO 8608 road and a linear model with the metric's role), or None."""
    if config.excitation.kind != "iso8608":
        return (f"{name} is a stationary random-road metric: it needs [road] kind = \"iso8608\" "
                f"(the road is {config.excitation.kind!r})")
    from . import stationary
    try:
        if name not in stationary.available(config.model, config.params):
            return f"{name} is not defined for the {config.model.kind} model (no output of its role)"
        stationary.variance_function(config.model, config.excitation, [name])
    except stationary.StationaryError as exc:
        return str(exc)
    return None


ROAD_VARIABLES = {
    "road.speed": "cannot be a tune variable: the sampled road input moves across the time grid with the "
                  "speed (no exact derivative on the grid); sweep it or use [[tune.scenarios]] speeds",
    "road.length": "cannot be a tune variable: the bump's start and end move across the time grid with the "
                   "length (no exact derivative on the grid); sweep it or use [[tune.scenarios]] lengths",
}
"""Why these road keys are refused as design variables."""


def _road_variable(sub, config, name: str) -> tuple:
    """Bounds of a road key as a design variable (``road.height``: the sampled
    road input is linear in it, so its derivatives are exact)."""
    from . import roads
    if name not in _nlp.ROAD:
        raise sub.error(name, ROAD_VARIABLES.get(name, f"unknown road design variable"
                                                      f"{hint(name, [*_nlp.ROAD, *ROAD_VARIABLES])}"))
    kind = config.excitation.kind
    if config.model.kind == "sdof" or kind not in roads.ROAD_SCHEMAS or "height" not in roads.ROAD_SCHEMAS[kind].names:
        raise sub.error(name, f"the {kind!r} {'forcing' if config.model.kind == 'sdof' else 'road'} has no "
                        "road height to vary")
    bounds = sub.get(name, kind="list[float]")
    if len(bounds) != 2 or not bounds[0] < bounds[1]:
        raise sub.error(name, f"must be [lower, upper] with lower < upper, got {bounds!r}")
    check = roads.ROAD_SCHEMAS[kind].key("height").check
    for value in bounds:
        problem = check(value) if check else None
        if problem:
            raise sub.error(name, f"bound {value!r}: {problem}")
    return tuple(bounds)


def _road_table(excitation) -> dict:
    """The ``[road]`` keys of ``excitation`` (the config's road, for overrides)."""
    import dataclasses
    values = dataclasses.asdict(excitation)
    names = {"road_class": "class", "tracks_mode": "tracks"}
    return {names.get(k, k): v for k, v in values.items()}


def _scenarios(table, config, variables, metric_key) -> tuple:
    """The ``[[tune.scenarios]]`` array: each scenario's overrides validated
    against the model and the road schemas, its road built, its integrator
    step checked over the design box."""
    from . import roads
    from .config import _excitation, check_step
    from .schema import Table
    table.used.add("scenarios")
    raw = table.data.get("scenarios")
    if raw is None:
        return ()
    if not isinstance(raw, list) or not raw or not all(isinstance(x, dict) for x in raw):
        raise table.error("scenarios", "must be an array of tables ([[tune.scenarios]] with name, weight, "
                          "params, road)")
    if len(raw) > MAX_SCENARIOS:
        raise table.error("scenarios", f"{len(raw)} scenarios, at most {MAX_SCENARIOS} are accepted")
    model, out = config.model, []
    road_key = "forcing" if model.kind == "sdof" else "road"
    schemas = roads.FORCING_SCHEMAS if model.kind == "sdof" else roads.ROAD_SCHEMAS
    for i, item in enumerate(raw):
        sub = Table(item, table.file, f"{table.key('scenarios')}[{i}]")
        name = sub.get("name", kind="str", check=lambda v: None if v.strip() else "must not be empty")
        if any(sc.name == name for sc in out):
            raise sub.error("name", f"duplicate scenario name {name!r}")
        weight = sub.get("weight", 1.0, check=lambda v: None if 0 <= v < np.inf else f"must be >= 0, got {v!r}")
        ptab, params = sub.table("params"), {}
        for key in ptab.data:
            if key not in model.param_names:
                raise ptab.error(key, f"unknown {model.kind} parameter{hint(key, model.param_names)}")
            if key in variables:
                raise ptab.error(key, "is a design variable; a scenario cannot fix it")
            value = ptab.get(key)
            problem = model.param(key).check(value)
            if problem:
                raise ptab.error(key, problem)
            params[key] = value
        overrides = sub.table(road_key).data
        base = _road_table(config.excitation)
        kind = overrides.get("kind", base["kind"])
        if isinstance(kind, str) and kind in schemas:
            base = {k: v for k, v in base.items() if k in schemas[kind].names and k != "kind"}
        else:
            base = {}
        excitation = _excitation(Table({"kind": kind, **base, **overrides}, table.file, sub.key(road_key)), schemas)
        ctab, limits = sub.table("constraints"), {}
        for key in ctab.data:
            metric_key(ctab, key, key)
            limits[key] = ctab.get(key, check=lambda v: None if v > 0 else f"upper limit must be > 0, got {v!r}")
        sub.finish()
        full = {**config.params, **params}
        check_step(table.file, model, model.param_dict(full), excitation, config.dt, config.method, sub.key("params"))
        case = type(config)(config.path, config.name, model, model.param_dict(full), excitation, config.t_end,
                            config.dt, config.method, config.band)
        _check_box(Table(table.data.get("variables", {}), table.file, table.key("variables")), case,
                   {k: v for k, v in variables.items() if k in model.param_names}, f" in scenario {name!r}")
        out.append(Scenario(name, weight, params, excitation, limits))
    if not sum(sc.weight for sc in out) > 0:
        raise table.error("scenarios", "the scenario weights must not all be 0")
    return tuple(out)


SEARCH_STEPS = 200_000_000
"""Budget of the coarse search: candidate designs x time steps (about 3 minutes
of plain simulation of a quarter car at 1 µs per step)."""

BOX_INTERIOR = 8
"""Interior points (seeded Latin hypercube) checked besides the box corners."""


def box_points(n: int) -> np.ndarray:
    """Scaled points of the design box [0, 1]^n whose stability is checked:
    every corner (beyond eight variables, 256 corners picked by a seeded Latin
    hypercube) and :data:`BOX_INTERIOR` interior points. The fastest modes of
    a box of masses, stiffnesses and dampings lie at its corners."""
    from scipy.stats import qmc
    corners = np.array(np.meshgrid(*[[0.0, 1.0]] * n, indexing="ij")).reshape(n, -1).T
    if len(corners) > 256:
        corners = np.round(qmc.LatinHypercube(d=n, seed=1).random(256))
    return np.vstack([corners, qmc.LatinHypercube(d=n, seed=0).random(BOX_INTERIOR)])


def _check_box(sub, config, variables, where: str = ""):
    """The integrator must be stable over the whole box, not only at the
    nominal point: a corner beyond the step's stability limit (e.g. a 1e9 N/m
    tyre at dt = 1 ms) would make the search and IPOPT chase NaN. Checked at
    the box corners and interior points before anything is computed; the
    message names the variable whose bound alone breaks the limit (else the
    corner) and the limit."""
    from .integrate import stability_limit
    if not variables:
        return
    model, names = config.model, list(variables)
    lower, upper = (np.array([variables[n][k] for n in names]) for k in (0, 1))
    label = {"rk4": "RK4", "euler": "explicit Euler"}[config.method]

    def limit(values):
        return stability_limit(model.eigenvalues(model.param_dict({**config.params, **values})), config.method)

    worst = None
    for z in box_points(len(names)):
        values = dict(zip(names, lower + (upper - lower) * z))
        h = limit(values)
        if config.dt > h and (worst is None or h < worst[0]):
            worst = (h, values)
    if worst is None:
        return
    nominal = {n: float(np.clip(config.params[n], *variables[n])) for n in names}
    for name in names:
        for value in variables[name]:
            h = limit({**nominal, name: value})
            if config.dt > h:
                unit = model.param(name).unit
                raise sub.error(name, f"at {name} = {value:g} {unit}{where} {label} is unstable at dt = {config.dt:g} s "
                                f"(stability limit {h:.4g} s); narrow the bound or use simulation.dt < {h:.4g} s")
    h, values = worst
    at = ", ".join(f"{k} = {v:g} {model.param(k).unit}" for k, v in values.items())
    raise sub.error(names[0], f"at {at}{where} {label} is unstable at dt = {config.dt:g} s (stability limit "
                    f"{h:.4g} s); narrow the box or use simulation.dt < {h:.4g} s")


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


# -- the result -----------------------------------------------------------------

@dataclass
class TuneResult(Result):
    """What :func:`tune` returns: the numbers of ``result.json`` as attributes
    (:meth:`as_dict`), the baseline and tuned trajectories, the per-start
    records and the Pareto front. Nothing is written until :meth:`save`."""

    status: str
    variables: dict
    baseline: dict
    tuned: dict
    objective: dict
    solver: dict
    constraints: dict
    starts: list
    pareto: list | None
    units: dict = field(default_factory=dict)
    scenarios: dict | None = None
    trajectories: dict = field(repr=False, default_factory=dict)
    figure_options: dict = field(repr=False, default_factory=dict)

    @property
    def feasible(self) -> bool:
        return all(c["satisfied"] for c in self.constraints.values())

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("status", "variables", "baseline", "tuned", "objective",
                                             "solver", "constraints", "starts")}
        if self.pareto is not None:
            out["pareto"] = self.pareto
        if self.scenarios is not None:
            out["aggregate"] = self.figure_options["aggregate"]
            out["scenarios"] = self.scenarios
        out["units"] = self.units
        return out

    def to_frame(self):
        """Baseline and tuned trajectories side by side (``trajectory.csv``):
        column ``t``, then ``baseline.<column>`` and ``tuned.<column>`` (with
        scenarios ``<scenario>.baseline.<column>``, ``<scenario>.tuned.<column>``;
        the qualifier-dot scheme of every command's tables)."""
        import pandas as pd
        frames = {label.replace(": ", "."): traj.frame() for label, traj in self.trajectories.items()}
        first = next(iter(frames.values()))
        return pd.concat([first[["t"]], *(f.drop(columns="t").add_prefix(f"{label}.") for label, f in frames.items())],
                         axis=1)

    def pareto_frame(self):
        """The Pareto front (``pareto.csv``), or None without a front."""
        import pandas as pd
        return None if self.pareto is None else pd.DataFrame(self.pareto)

    def plot(self) -> dict:
        """Figures (not saved): ``comparison`` and, with a front, ``pareto``."""
        figures = {"comparison": comparison_figure(self)}
        if self.pareto:
            figures["pareto"] = pareto_figure(self)
        return figures

    command = "tune"

    def _write(self, folder) -> None:
        """result.json, trajectory.csv (and pareto.csv); the figures: comparison.png (pareto.png)."""
        folder.json("result.json", self.as_dict())
        folder.csv("trajectory.csv", self.to_frame())
        if self.pareto:
            folder.csv("pareto.csv", self.pareto_frame())


# -- the search -----------------------------------------------------------------

def _as_config(config, simulation, params, band, controllers):
    """The :class:`susopt.config.Config` to tune: ``config`` itself, loaded
    from a path, or the real config object of ``simulation`` and ``params``."""
    import dataclasses

    from .config import Config, load
    if config is not None:
        config = config if isinstance(config, Config) else load(config)
        if controllers is not None:  # a copy: the caller's config keeps its controllers
            config = dataclasses.replace(config, sections={**config.sections, "controllers": list(controllers)})
        return config
    if simulation is None:
        raise TypeError("tune() needs a config, or a simulation with spec")
    model = simulation.model
    return Config(Path("<api>"), "api", model, model.param_dict(params), simulation.excitation,
                  float(simulation.t[-1]), simulation.dt, simulation.method,
                  0.02 if band is None else band, sections={"controllers": list(controllers or [])})


def tune(config=None, *, simulation=None, params=None, spec: Spec | dict | None = None,
         band: float | None = None, progress=None, controllers=None) -> TuneResult:
    """Tune the design variables of ``config`` (a :class:`susopt.config.Config`,
    or a path to its TOML file) by its ``[tune]`` table; or of ``simulation``
    with ``params`` (model parameter values) and ``spec`` (a :class:`Spec` or
    a dict shaped like the ``[tune]`` table, which also overrides the
    config's). Controller variables (``controllers.<name>.<param>``, see
    :mod:`susopt.control_tuning`) refer to the config's ``[controllers]``, or
    to ``controllers`` (a list of :class:`susopt.controllers.Controller`).

    ``progress``: a callable receiving one line per start (the CLI prints
    them on stderr). Returns a :class:`TuneResult`; the reported metrics come
    from re-simulations with the plain metric functions only. Writes nothing.
    """
    from .schema import Table
    t_start = time.perf_counter()
    config = _as_config(config, simulation, params, band, controllers)
    simulation = simulation or config.simulation()
    params = config.params if params is None else params
    band = config.band if band is None else band
    file = config.path
    spec = spec if spec is not None else section(config)
    if isinstance(spec, dict):
        spec = parse(Table(spec, file, "tune"), config)
    if spec.controller:
        from . import control_tuning
        ctrl = next(c for c in control_tuning.controllers_of(config) if c.name == spec.controller)
        problem = control_tuning.Problem(simulation, params, spec, band, file, ctrl)
    elif spec.scenarios:
        problem = ScenarioProblem(simulation, params, spec, band, file)
    else:
        problem = Problem(simulation, params, spec, band, file)
    say = progress or (lambda line: None)

    base_metrics, base_traj = problem.evaluate(problem.params, full=True)
    Z = problem.candidates()
    evaluated = [problem.evaluate(problem.design(z))[0] for z in Z]  # metrics only: bounded memory
    problem.set_scales(base_metrics, evaluated)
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
    t_search = time.perf_counter() - t_start
    say(f"searched {len(Z)} candidate designs in {t_search:.2f} s; {problem.SOLVER} from the best {len(chosen)}")

    records, results = [], []
    for n, i in enumerate(chosen, 1):
        t0 = time.perf_counter()
        (z, m, traj), stats = problem.solve(Z[i], *runs[i], problem.weights, spec.constraints,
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
    constraints = _constraints(problem, tuned)
    status = "optimal" if feasible and records[best]["converged"] else ("feasible" if feasible else "infeasible")
    variables = {k: problem.design(z)[k] for k in problem.names}
    return TuneResult(
        status=status, variables=variables, baseline=problem.summary(base_metrics), tuned=problem.summary(tuned),
        objective={"baseline": problem.score(base_metrics)[0], "tuned": value,
                   "terms": {m: {"weight": w, "scale": problem.scales[m]} for m, w in spec.objective.items()}},
        solver={"name": problem.SOLVER, "formulation": problem.FORMULATION,
                "status": records[best]["status"], "iterations": sum(r["iterations"] for r in records),
                "best_start": best + 1, "starts_run": len(records),
                "starts_converged": sum(r["converged"] for r in records), "candidates": len(Z),
                "search_time": t_search, "wall_time": time.perf_counter() - t_start,
                **(_controller_summary(problem, records) if spec.controller else {})},
        constraints=constraints, starts=records, pareto=pareto,
        units=_units(config, spec, variables, problem.summary(tuned)),
        scenarios=_scenario_report(problem, base_metrics, tuned) if spec.scenarios else None,
        trajectories=({f"{c.name}: {k}": traj[c.name] for c in spec.scenarios
                       for k, traj in (("baseline", base_traj), ("tuned", tuned_traj))} if spec.scenarios
                      else {"baseline": base_traj, "tuned": tuned_traj}),
        figure_options=_figure_options(config, spec))


def _constraints(problem, metrics) -> dict:
    """Metric -> limit, achieved value and whether it holds; over scenarios,
    in the scenario closest to (or furthest beyond) its limit, named."""
    cases = problem.case_limits(problem.spec.constraints) if problem.spec.scenarios else {None: problem.spec.constraints}
    out = {}
    for m in {k for lims in cases.values() for k in lims}:
        rows = [(metrics[c][m] if c is not None else metrics[m], lims[m], c) for c, lims in cases.items() if m in lims]
        value, limit, case = max(rows, key=lambda r: r[0] / r[1])
        out[m] = {"limit": limit, "value": value, "satisfied": bool(value <= limit * (1 + FEASIBILITY)),
                  **({"scenario": case} if case is not None else {})}
    return out


def _scenario_report(problem, baseline, tuned) -> dict:
    """``scenarios`` of result.json: per scenario its weight, overrides, road,
    re-simulated baseline and tuned metrics, objective and limits."""
    base_j, tuned_j = problem.scenario_objectives(baseline), problem.scenario_objectives(tuned)
    limits = problem.case_limits(problem.spec.constraints)
    return {c.name: {"weight": c.weight, "params": c.params, "road": _road_table(c.excitation),
                     "baseline": baseline[c.name], "tuned": tuned[c.name],
                     "objective": {"baseline": base_j[c.name], "tuned": tuned_j[c.name]},
                     "constraints": {m: {"limit": lim, "value": tuned[c.name][m],
                                         "satisfied": bool(tuned[c.name][m] <= lim * (1 + FEASIBILITY))}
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
    from . import control_tuning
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
        from .control_tuning import controllers_of
        ctrl = next(c for c in controllers_of(config) if c.name == spec.controller)
        options["force_limit"] = getattr(ctrl.actuator, "limit", np.inf)
    return options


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
    order = sorted(range(len(candidates)), key=lambda i: problem.rank(evaluated[i], alone, limits))
    runs = [problem.solve(z_opt, m, traj, alone, limits)[0]]
    for i in order[:problem.spec.starts]:
        runs.append(problem.solve(candidates[i], *problem.evaluate(problem.design(candidates[i])), alone, limits,
                                  known=[r[0] for r in runs])[0])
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


# -- figures -----------------------------------------------------------------------

def _title(result) -> str:
    """Tuned variables, the objective baseline -> tuned and each limited metric."""
    def number(key, value):
        unit = result.units.get(key, "")
        return f"{value:.4g} {unit}".rstrip() if unit not in ("–", "") else f"{value:.4g}"

    design = ", ".join(f"{k} = {number(k, v)}" for k, v in result.variables.items())
    what = (f"objective ({result.figure_options['aggregate']} of {len(result.scenarios)} scenarios)"
            if result.scenarios else "objective")
    parts = [f"{what} {result.objective['baseline']:.4g} → {result.objective['tuned']:.4g}"]
    for m in result.figure_options["objective"]:
        parts.append(f"{m.replace('_', ' ')} {number(m, result.baseline[m])} → {number(m, result.tuned[m])}")
    for m, c in result.constraints.items():
        parts.append(f"{m.replace('_', ' ')} {number(m, c['value'])} (limit {number(m, c['limit'])})")
    return f"{result.status}: {design}\n" + "; ".join(parts)


def _limit_lines(ax, role, limits):
    """The upper limits of the peak metrics of ``role``, dotted at ± limit."""
    from . import plots
    unit, scale = plots.UNITS[role]
    for m, limit in limits.items():
        if _nlp.PEAK.get(m) == role:
            for sign in (1, -1):
                ax.axhline(sign * scale * limit, color="tab:red", ls=":", lw=1.2,
                           label=f"limit: {m.replace('_', ' ')}" if sign > 0 else None)


def scenario_figure(result):
    """One column per scenario, one row per output role: baseline (solid)
    against tuned (dashed), the scenario's road and its limits."""
    import matplotlib.pyplot as plt

    from . import plots
    options, names = result.figure_options, list(result.scenarios)
    first = next(iter(result.trajectories.values()))
    model = first.model
    roles = [r for r in ("displacement", "acceleration", "seat_acceleration", "travel", "tire_load_ratio")
             if r in model.roles]
    fig, axes = plt.subplots(len(roles), len(names), figsize=(5.2 * len(names), 2.3 * len(roles) + 1.0),
                             sharex=True, squeeze=False)
    for j, name in enumerate(names):
        for i, role in enumerate(roles):
            ax, (unit, scale) = axes[i, j], plots.UNITS[role]
            for k, label in enumerate(("baseline", "tuned")):
                traj = result.trajectories[f"{name}: {label}"]
                for out in model.roles[role]:
                    ax.plot(traj.t, scale * traj.output(out), "-" if k == 0 else "--", lw=1.3,
                            label=f"{label}: {plots.pretty(out)}")
            if role == "displacement":
                traj = result.trajectories[f"{name}: baseline"]
                for c in plots.road_channels(model)[:1]:
                    ax.plot(traj.t, 1e3 * traj.W[model.disturbances.index(c)], color="0.55", lw=1, label="road")
            _limit_lines(ax, role, options["scenario_limits"][name])
            ax.set_ylabel(f"{plots.TITLES[role]} [{unit}]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6, loc="upper right")
        j_s = result.scenarios[name]["objective"]
        axes[0, j].set_title(f"scenario {name}: objective {j_s['baseline']:.4g} → {j_s['tuned']:.4g}", fontsize=9)
        axes[-1, j].set_xlabel("time [s]")
    fig.suptitle(_title(result), fontsize=9)
    fig.tight_layout()
    return fig


def comparison_figure(result):
    """Baseline against tuned response (closed loop: with the actuator force),
    the upper limits of peak metrics drawn as dashed lines in their panel;
    over scenarios, :func:`scenario_figure`."""
    from . import plots
    options = result.figure_options
    if result.scenarios:
        return scenario_figure(result)
    if options["force_limit"] is not None:
        from .control_tuning import comparison_figure as closed_loop
        fig = closed_loop(result.trajectories, "", options["force_limit"])
    else:
        fig = plots.response(result.trajectories)
    for ax in fig.axes:
        role = next((r for r, t in plots.TITLES.items() if ax.get_ylabel().startswith(t + " [")), None)
        if role and any(_nlp.PEAK.get(m) == role for m in options["limits"]):
            _limit_lines(ax, role, options["limits"])
            ax.legend(fontsize=7, loc="upper right", ncol=2 if len(ax.lines) > 4 else 1)
    fig.axes[0].set_title(_title(result), fontsize=9)
    fig.tight_layout()
    return fig


def pareto_figure(result):
    """The front: the objective (a single metric in its units, else the
    weighted sum) against the ε-constrained metric, with the baseline and
    tuned designs marked and the metric's limit, if any, dashed."""
    import matplotlib.pyplot as plt

    from .plots import pretty
    front, options = result.pareto, result.figure_options
    metric, objective = options["pareto"], options["objective"]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    x = [p[metric] for p in front]
    if len(objective) == 1:
        (name,) = objective
        y, label = [p[name] for p in front], f"{pretty(name)} [{_metrics.unit(name)}]"
        base, tuned = result.baseline[name], result.tuned[name]
    else:
        y, label = [p["objective"] for p in front], "objective: weighted sum of metric / baseline [–]"
        base, tuned = result.objective["baseline"], result.objective["tuned"]
    ax.plot(x, y, "o-", lw=1.4, label="front (ε-constraint)")
    ax.plot(result.baseline[metric], base, "s", color="0.3", ms=8, label="baseline")
    ax.plot(result.tuned[metric], tuned, "*", color="tab:red", ms=13, label="tuned")
    if metric in options["limits"]:
        ax.axvline(options["limits"][metric], color="tab:red", ls=":", lw=1.2, label=f"limit: {pretty(metric)}")
    ax.set_xlabel(f"{pretty(metric)} [{_metrics.unit(metric)}]")
    ax.set_ylabel(label)
    ax.set_title(f"Pareto front: {label.split(' [')[0]} against {pretty(metric)}", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# -- command line ------------------------------------------------------------------

def cli(config, out, args) -> int:
    """``susopt tune CONFIG``: load -> :func:`tune` -> :meth:`TuneResult.save`;
    exit 3 (after saving) when no start satisfies the constraints."""
    result = tune(config, progress=lambda line: print(f"susopt tune: {line}", file=sys.stderr))
    result.save(out)
    summary = ", ".join(f"{k} = {v:.6g}" for k, v in result.variables.items())
    if not result.feasible:
        broken = [f"{m} = {c['value']:.6g} > limit {c['limit']:.6g} (tune.constraints.{m})"
                  for m, c in result.constraints.items() if not c["satisfied"]]
        raise SolverError(f"no start satisfies the constraints; best design found: {summary}; violated: "
                          + "; ".join(broken) + f"; written to {out}", "infeasible")
    print(f"susopt tune: {result.status}: {summary}; objective {result.objective['baseline']:.6g} -> "
          f"{result.objective['tuned']:.6g}; wrote {out}", file=sys.stderr)
    return 0

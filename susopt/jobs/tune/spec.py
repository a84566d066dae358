"""The ``[tune]`` table: objective, design variables with their bounds, limits on
metrics, Pareto front, design scenarios (:class:`Spec`), declared in the schema
registry and checked before any work: every variable exists and may move, the
integrator is stable over the whole box."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...config import scenarios as _scenarios
from ...config.excitation import ROAD_SCHEMAS
from ...config.model import flatten, param_problem, unknown_parameter
from ...config.schema import SCHEMAS, Key, Table, interval, join_dotted, register
from ...errors import hint
from ...metrics import limits as _limits, registry as _metrics
from ...metrics.limits import Limit
from . import limits, nlp as _nlp, robust_spec as _robust

AGGREGATES = ("worst", "mean")
"""``[tune] aggregate``: minimise the largest scenario objective, or their weighted mean."""
MAX_SCENARIOS = 16
"""Most scenarios of one tune (each adds a rollout to the NLP)."""
MAX_SAMPLES = 100_000
"""Most candidate designs of the coarse search."""


def _weight(value):
    """> 0"""
    return None if value > 0 else f"weight must be > 0, got {value!r}"


TUNE = register(
    "tune", "`susopt tune`: the design variables, the objective and the limits ([Tuning](tune.md)).",
    Key("objective", "str|table", doc="a metric name, or a table metric = weight. Each term is divided by its "
        "value at the baseline design (the [model.params] values), so weights are unit-free"),
    Key("variables", "table", doc="the design variables and their bounds"),
    Key("constraints", "table", None, doc="limits on metrics (in every scenario)"),
    Key("pareto", "table", None, doc="an epsilon-constraint front against a second metric (not with scenarios)"),
    Key("scenarios", "array", None, doc="design cases, tuned at once"),
    Key("aggregate", "str", "mean", doc="with scenarios: minimise the largest scenario objective (worst) or "
        "their weighted mean (weights normalised to sum 1)", choices=AGGREGATES),
    Key("starts", "int", 3, doc="IPOPT runs, from the best distinct candidates of the search",
        check=interval(1, 50, "between 1 and 50")),
    Key("samples", "int", 49, doc=f"candidate designs of the coarse search (a grid up to three variables, else "
        f"a seeded Latin hypercube): at least `starts`, at most {MAX_SAMPLES}, and samples x time steps within "
        "the search budget of 2e8"),
    Key("max_evaluations", "int", 60, doc="controller tuning, derivative-free: closed-loop runs per start",
        check=interval(2, 100000, "between 2 and 100000")),
    Key("solver", "table", None, doc="IPOPT's settings ([tune.solver])"), *_robust.KEYS)
register("tune.objective", "Objective terms: metric = weight.",
         entries=Key("<metric>", doc="weight of the metric's term ([Metrics](metrics.md); stationary metrics on "
                     "an ISO 8608 road)", check=_weight))
register("tune.variables", "Design variables: name = [lower, upper], lower < upper, both admissible.",
         entries=Key("<variable>", "list[float]", unit="the variable's",
                     doc="a model parameter ([model.params], not one that moves the road input), `road.height` "
                     "(quoted or dotted), or a controller parameter \"controllers.<name>.<parameter>\" "
                     "([Control](guide/control.md))"))
register("tune.constraints", "Limits: metric = upper limit, or { min, max }, in the metric's unit.",
         entries=Key("<metric>", "float|table", unit="the metric's", doc="upper limit on the metric (> 0), or a table { min = "
                     "lower, max = upper } with either or both; the tuner holds upper limits on maxima, peaks, "
                     "RMS values and times, lower limits on minima and on a single RMS or VDV "
                     "([Metrics](metrics.md)); or a chance constraint { max = ..., probability = ... } under "
                     "[tune.uncertainty]"))
register("tune.pareto", "A Pareto front of the objective against a second metric (epsilon constraints).",
         Key("metric", "str", doc="the second metric (not in the objective)"),
         Key("points", "int", 9, doc="points of the front", check=interval(2, 200, "between 2 and 200")))
HESSIANS = {"exact": "exact", "limited-memory": "limited-memory"}
"""``[tune.solver] hessian`` -> IPOPT's ``hessian_approximation``."""
SOLVER = register(
    "tune.solver", "IPOPT's settings for every local solve of the tune (each start, each step of the "
    "smoothing homotopy).",
    Key("max_iter", "int", 200, doc="IPOPT iterations per solve", check=interval(1, 100000, "between 1 and 100000")),
    Key("tol", "float", 1e-9, doc="IPOPT's convergence tolerance (scaled NLP; the status `Solve_Succeeded`)",
        check=interval(0.0, 1.0, "in (0, 1)", low_open=True, high_open=True)),
    Key("acceptable_tol", "float", 1e-6, doc="IPOPT's acceptable tolerance (the status "
        "`Solved_To_Acceptable_Level`, also optimal)", check=interval(0.0, 1.0, "in (0, 1)", low_open=True,
                                                                  high_open=True)),
    Key("hessian", "str", "exact", doc="the Hessian of the Lagrangian: exact (second-order sensitivities) or "
        "limited-memory (IPOPT's L-BFGS)", choices=tuple(HESSIANS)),
    Key("print_level", "int", 0, doc="IPOPT's log on stdout, 0 (none) to 12",
        check=interval(0, 12, "between 0 and 12")))
_scenarios.declare("tune", "One design case of the tune: its parameters, road and limits; limits of "
                   "[tune.constraints] hold in every case.",
                   Key("constraints", "table", None, schema="tune.constraints",
                       doc="this scenario's own limits, overriding [tune.constraints]"))


def _default(name: str):
    return TUNE.key(name).default


@dataclass(frozen=True)
class Spec:
    """A validated ``[tune]`` table.

    ``objective``: metric -> weight; ``variables``: parameter -> (lower,
    upper) in model units; ``constraints``: metric ->
    :class:`susopt.metrics.limits.Limit` (metric units); ``pareto``: (metric, points) or None; ``starts``: IPOPT runs;
    ``samples``: candidate designs of the coarse search. Controller tuning
    (:mod:`susopt.jobs.tune.closed_loop`): ``controller`` names the controller whose
    parameters ``controller_variables`` (full name -> ControllerVariable) are tuned;
    ``max_evaluations`` bounds its derivative-free outer loop per start.
    ``scenarios``: :class:`susopt.config.scenarios.Scenario` entries (empty:
    the config's one case), their objectives combined by ``aggregate``.
    Defaults: the schema's (:data:`TUNE`).
    """

    objective: dict
    variables: dict
    constraints: dict = field(default_factory=dict)
    pareto: tuple | None = None
    starts: int = _default("starts")
    samples: int = _default("samples")
    controller: str | None = None
    controller_variables: dict = field(default_factory=dict)
    max_evaluations: int = _default("max_evaluations")
    scenarios: tuple = ()
    aggregate: str = _default("aggregate")
    robust: _robust.RobustSpec | None = None
    """The spreads, robust mode and chance constraints (:mod:`susopt.jobs.tune.robust_spec`), or None."""
    solver: dict = field(default_factory=lambda: {k.name: k.default for k in SOLVER.keys})

    @property
    def ipopt(self) -> dict:
        """The ``[tune.solver]`` settings as IPOPT options (CasADi's ``ipopt.`` names)."""
        s = self.solver
        return {"ipopt.max_iter": s["max_iter"], "ipopt.tol": s["tol"], "ipopt.acceptable_tol": s["acceptable_tol"],
                "ipopt.hessian_approximation": HESSIANS[s["hessian"]], "ipopt.print_level": s["print_level"]}


def section(config) -> Spec:
    """The parsed ``[tune]`` table of ``config`` (required)."""
    return config.section("tune", parse, "susopt tune")


def parse(table, config) -> Spec:
    """Validate the ``[tune]`` table (a :class:`susopt.config.schema.Table`) of ``config``."""
    metric_key = _metric_checker(table, config)
    objective = _objective(table, metric_key)
    variables, controller, controller_variables = _variables(table, config)
    aggregate = TUNE.key("aggregate").read(table)
    scenarios = _tune_scenarios(table, config, variables, metric_key)
    _check_combinations(table, variables, objective, scenarios, controller)
    robust = _robust.parse(table, config, variables)
    ctable = TUNE.key("constraints").read(table)
    constraints = {name: _read_limit(ctable, name, metric_key, config.model) for name in ctable.data}
    pareto = _pareto(table, objective, scenarios, metric_key)
    starts, samples = _search(table, config)
    evaluations = TUNE.key("max_evaluations").read(table) if controller else _default("max_evaluations")
    solver = _solver(table)
    table.finish()
    limits.check_stationary_box(table, config, variables, [*objective, *constraints])
    limits.check_time(table, config, variables, scenarios, starts, samples, pareto, controller, evaluations,
                       controller_variables)
    return Spec(objective, variables, constraints, pareto, starts, samples, controller, controller_variables,
                evaluations, scenarios, aggregate, robust, solver)


def _solver(table) -> dict:
    """The ``[tune.solver]`` settings (the schema's defaults where not given)."""
    sub = TUNE.key("solver").read(table)
    values = {key.name: key.read(sub) for key in SOLVER.keys}
    sub.finish()
    return values


def _metric_checker(table, config):
    """``check(table, key, name)``: raise unless the metric ``name`` can be
    tuned on ``config`` (``key`` is the key to name in the message)."""
    from ...metrics.registry import STATIONARY
    from . import closed_loop as control_tuning
    model = config.model
    metrics = _nlp.available(model)
    if any(str(k).startswith(control_tuning.PREFIX) for k in (table.data.get("variables") or {})):
        metrics = (*metrics, *control_tuning.EXTRA_METRICS)  # closed loop: actuator force too

    def check(tbl, key, name):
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
    return check


def _objective(table, metric_key) -> dict:
    """metric -> weight of ``objective`` (a metric name: weight 1)."""
    if "objective" not in table:
        raise table.error("objective", "missing (required): a metric name or a table of weights")
    value = TUNE.key("objective").read(table)
    if isinstance(value, str):
        metric_key(table, "objective", value)
        _minimised(table, "objective", value)
        return {value: 1.0}
    weight = SCHEMAS[value.schema].entries
    objective = {}
    for name in value.data:
        metric_key(value, name, name)
        _minimised(value, name, name)
        objective[name] = weight.read(value, name=name)
    if not objective:
        raise table.error("objective", "needs at least one metric")
    return objective


def _read_limit(ctable, name: str, metric_key, model) -> Limit:
    """One limit of a ``constraints`` table (of ``[tune]`` or of a scenario):
    a number (upper limit) or ``{ min, max }``, on a side the tuner holds
    exactly (:func:`susopt.jobs.tune.nlp.limit_problem`)."""
    metric_key(ctable, name, name)
    if isinstance(ctable.data.get(name), dict) and "probability" in ctable.data[name]:
        raise ctable.error(name, "a chance constraint { max, probability } belongs in [tune.constraints] "
                           "(with [tune.uncertainty]); give a limit without probability here")
    ctable.used.add(name)
    try:
        limit = _limits.parse(ctable.data[name])
    except ValueError as exc:
        raise ctable.error(name, str(exc)) from None
    problem = _nlp.limit_problem(model, name, limit) if name in _metrics.REGISTRY else None
    if problem:
        raise ctable.error(name, problem)
    return limit


def _minimised(tbl, key: str, name: str) -> None:
    """Refuse a metric that cannot be minimised (a minimum) as an objective term or front metric."""
    metric = _metrics.REGISTRY.get(name)
    if metric is not None and metric.formula.not_minimised:
        raise tbl.error(key, f"{name} {metric.formula.not_minimised}")


def _variables(table, config) -> tuple[dict, str | None, dict]:
    """(variables name -> (lower, upper), controller name or None, controller
    variables) of ``[tune.variables]``, the box checked: no variable moves the
    road input, the integrator is stable over the box."""
    from . import closed_loop as control_tuning
    model = config.model
    sub = TUNE.key("variables").read(table)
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
            value = sub.data[name]  # static.spring_compression = [...] arrives as {"static": {...}}
            full = next(iter(flatten({name: value}))) if isinstance(value, dict) and value else name
            raise sub.error(full, unknown_parameter(model, full))
        param = model.param(name)
        variables[name] = _bounds(sub, name, lambda v, q=param: param_problem(q, v))
    controller, extra, controller_variables = control_tuning.parse_variables(sub, config)
    if not variables and not extra:
        raise table.error("variables", "needs at least one parameter = [lower, upper]")
    model_variables = {k: v for k, v in variables.items() if k in model.param_names}
    _check_disturbance(sub, config, model_variables)
    limits.check_plausible(sub, config, model_variables)
    _check_box(sub, config, model_variables)
    variables.update(extra)
    return variables, controller, controller_variables


def _bounds(sub, name: str, check) -> tuple[float, float]:
    """The ``[lower, upper]`` of the design variable ``name``, each bound admissible by ``check``."""
    bounds = SCHEMAS[sub.schema].entries.read(sub, name=name)
    if len(bounds) != 2 or not bounds[0] < bounds[1]:
        raise sub.error(name, f"must be [lower, upper] with lower < upper, got {bounds!r}")
    for value in bounds:
        problem = check(value) if check else None
        if problem:
            raise sub.error(name, f"bound {value!r}: {problem}")
    return tuple(bounds)


def _tune_scenarios(table, config, variables, metric_key) -> tuple:
    """The ``[[tune.scenarios]]`` (:func:`susopt.config.scenarios.parse`), each
    with its own limits, the integrator stable over the design box in each."""
    def limit(ctable, name):
        return _read_limit(ctable, name, metric_key, config.model)

    scenarios = _scenarios.parse(table, config, fixed=variables, limit=limit, most=MAX_SCENARIOS)
    box = {k: v for k, v in variables.items() if k in config.model.param_names}
    for case in scenarios:
        vtable = Table(table.data.get("variables", {}), table.file, table.key("variables"))
        limits.check_plausible(vtable, case.config, box, f" in scenario {case.name!r}")
        _check_box(vtable, case.config, box, f" in scenario {case.name!r}")
    if scenarios and not sum(case.weight for case in scenarios) > 0:
        raise table.error("scenarios", "the scenario weights must not all be 0")
    return scenarios


def _check_combinations(table, variables, objective, scenarios, controller) -> None:
    """Refuse what cannot be tuned together: scenarios with controller
    variables, a road variable with scenarios or settling time, settling time over scenarios."""
    constraints = table.data.get("constraints", {})
    if scenarios and controller:
        raise table.error("scenarios", "scenarios are not supported with controller variables")
    if any(k in _nlp.ROAD for k in variables) and (scenarios or _nlp.SETTLING in objective or
                                                    _nlp.SETTLING in constraints):
        raise table.error("variables", "a road key as a design variable cannot be combined with scenarios "
                          "or settling time (the settling band scales with the road height)")
    if scenarios and any(m == _nlp.SETTLING for m in (*objective, *constraints)):
        raise table.error("scenarios", "settling_time cannot be tuned over scenarios (its lobe-by-lobe "
                          "search is per response); use peak or RMS metrics")


def _pareto(table, objective, scenarios, metric_key) -> tuple | None:
    """(metric, points) of ``[tune.pareto]``, or None without one."""
    if "pareto" not in table:
        return None
    if scenarios:
        raise table.error("pareto", "a Pareto front over scenarios is not supported; tune one scenario")
    sub = TUNE.key("pareto").read(table)
    schema = SCHEMAS[sub.schema]
    metric = schema.key("metric").read(sub)
    if metric in objective:
        raise sub.error("metric", f"{metric} is already in the objective; a front needs a second metric")
    metric_key(sub, "metric", metric)
    _minimised(sub, "metric", metric)
    points = schema.key("points").read(sub)
    sub.finish()
    return metric, points


def _search(table, config) -> tuple[int, int]:
    """``starts`` and ``samples``, the coarse search within :data:`SEARCH_STEPS`."""
    starts = TUNE.key("starts").read(table)
    samples = TUNE.key("samples").read(table)
    if not starts <= samples <= MAX_SAMPLES:
        raise table.error("samples", f"must be between starts ({starts}) and {MAX_SAMPLES}, got {samples!r}")
    per_run = round(config.t_end / config.dt)
    steps = samples * per_run
    if steps > SEARCH_STEPS:
        raise table.error("samples", f"{samples} candidate designs x {per_run} time steps = {steps:.3g} "
                          f"integration steps, beyond the search budget of {SEARCH_STEPS:.3g}; use samples "
                          f"<= {max(starts, SEARCH_STEPS // per_run)}")
    return starts, samples


def _stationary_problem(config, name: str) -> str | None:
    """Why the stationary metric ``name`` cannot be tuned on ``config``
    (needs an ISO 8608 road and a linear model with the metric's role), or None."""
    if config.excitation.kind != "iso8608":
        return (f"{name} is a stationary random-road metric: it needs [road] kind = \"iso8608\" "
                f"(the road is {config.excitation.kind!r})")
    from ...analysis import stationary
    try:
        why = stationary.unavailable(config.model, config.excitation, config.params, name)
        if why:
            return why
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
    if name not in _nlp.ROAD:
        raise sub.error(name, ROAD_VARIABLES.get(name, f"unknown road design variable"
                                                      f"{hint(name, [*_nlp.ROAD, *ROAD_VARIABLES])}"))
    kind = config.excitation.kind
    if config.model.kind == "sdof" or kind not in ROAD_SCHEMAS or "height" not in ROAD_SCHEMAS[kind].names:
        raise sub.error(name, f"the {kind!r} {'forcing' if config.model.kind == 'sdof' else 'road'} has no "
                        "road height to vary")
    return _bounds(sub, name, ROAD_SCHEMAS[kind].key("height").check)


def road_table(excitation) -> dict:
    """Every field of ``excitation`` under its ``[road]`` key name where it has
    one (a scenario's road in result.json)."""
    import dataclasses
    values = dataclasses.asdict(excitation)
    names = {"road_class": "class", "tracks_mode": "tracks"}
    return {names.get(k, k): v for k, v in values.items()}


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
    from ...analysis.sampling import latin_hypercube  # scipy.stats.qmc's points, without importing it
    corners = np.array(np.meshgrid(*[[0.0, 1.0]] * n, indexing="ij")).reshape(n, -1).T
    if len(corners) > 256:
        corners = np.round(latin_hypercube(256, n, seed=1))
    return np.vstack([corners, latin_hypercube(BOX_INTERIOR, n, seed=0)])


def _check_box(sub, config, variables, where: str = ""):
    """The integrator must be stable over the whole box, not only at the
    nominal point: a corner beyond the step's stability limit (e.g. a 1e9 N/m
    tyre at dt = 1 ms) would make the search and IPOPT chase NaN. Checked at
    the box corners and interior points before anything is computed; the
    message names the variable whose bound alone breaks the limit (else the
    corner) and the limit."""
    from ...sim.integrate import LABELS, stability_limit
    if not variables:
        return
    model, names = config.model, list(variables)
    lower, upper = (np.array([variables[n][k] for n in names]) for k in (0, 1))
    label = LABELS[config.method]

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

"""The [sweep] table of a config: :class:`SweepSpec` and its checks (``susopt sweep``).

:func:`parse` reads the plan (``method``, ``samples``, ``seed``), the
variables (model parameters and ``road.*`` keys), the metrics and
``[sweep.constraints]``, the ``[[sweep.scenarios]]`` and their ``aggregate``;
then, before any design is built, checks the plan against the memory and
work budgets, the integrator's stability at every design
(:func:`susopt.kernels.batch.unstable_designs`) and the road resolution of every
distinct road. The evaluation lives in :mod:`susopt.jobs.sweep.run`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, field
from functools import cached_property

import numpy as np

from ...analysis.sampling import (
    METHODS,
    Grid,
    LatinHypercube,
    OneAtATime,
    Plan,
    SampledVariable,
    SobolPlan,
    check_sobol_samples,
)
from ...config import budget, uncertainty as _uncertainty
from ...config.excitation import FIELDS, ROAD_SCHEMAS
from ...config.model import DERIVED, box_problem, param_problem, replaced, unknown_parameter
from ...config.scenarios import Scenario, declare as declare_scenarios, parse as parse_scenarios
from ...config.schema import SCHEMAS, Derived, Key, Table, interval, join_dotted, register
from ...errors import ConfigError, hint
from ...kernels.batch import unstable_designs
from ...kernels.streaming import recorded_outputs
from ...metrics import limits, registry as _metrics
from ...metrics.limits import Limit
from ...models.base import Param
from ...sim.integrate import LABELS

WORK_BUDGET = 2e12
"""Most output samples a sweep may compute (designs × time samples × kernel
outputs): about three hours of the kernel on two cores."""

AGGREGATES = ("worst", "mean")
"""How scenario values combine: the largest (NaN if any is NaN) or the weighted mean."""

LIFT_OFF = _metrics.LIFT_OFF
"""The metric whose value <= 0 means a wheel leaves the road (flagged in ``wheel_lift_off``)."""

TABLE_EXCESS = "max_table_excess"
"""The metric whose value above 0 means a design left an element table (counted in one warning line)."""


# -- config ---------------------------------------------------------------------------------
SAMPLES = {"lhs": 1000, "sobol": 1024}
"""Default ``samples`` per ranged method (lhs: designs; sobol: base rows)."""

MAX_AXIS = 10 ** 7
"""Most values of one grid axis (the plan's memory and work budgets apply too)."""

MONTE_CARLO = "monte_carlo"
"""``[sweep] method``: the config's design at the samples of ``[sweep.uncertainty]`` (a yield study)."""
NOT_MONTE_CARLO = ("variables", "scenarios", "aggregate", "samples", "seed", "best", "sensitivity_step", "chunk")
"""``[sweep]`` keys of a plan of designs, refused with ``method = "monte_carlo"``."""
MAX_SCENARIOS = 64
"""Most scenarios of one sweep (every design is evaluated in each)."""

SWEEP = register(
    "sweep", "`susopt sweep`: a plan of designs of the config, evaluated at once ([Sweeps](sweep.md)).",
    Key("method", "str", "grid", doc="grid: full factorial (the last variable fastest); oat: each variable "
        "through its values, the others at the config's; lhs: Latin hypercube; sobol: Saltelli's A, B, AB_i "
        "blocks of a scrambled Sobol sequence; monte_carlo: the config's design at the [sweep.uncertainty] "
        "samples (a yield study, [Design under uncertainty](uncertainty.md))", choices=(*METHODS, MONTE_CARLO)),
    Key("uncertainty", "table", None, doc="method = monte_carlo: the parameter spreads sampled"),
    Key("metrics", "list[str]", Derived("every metric of the model and road but the MTVV and crest factor "
                                        "(recorded when listed)"),
        doc="metric keys to record ([Metrics](metrics.md)); on an ISO 8608 road also the stationary ones"),
    Key("variables", "table", doc="the swept quantities"),
    Key("constraints", "table", None, doc="limits on metrics: the best design satisfies them (in every scenario)"),
    Key("chunk", "int", 1024, doc="designs per checkpoint part (the resume granularity)",
        check=interval(1, 1_000_000, "in 1 .. 1000000")),
    Key("samples", "int", Derived(", ".join(f"{n} ({m})" for m, n in SAMPLES.items())),
        doc="lhs: designs; sobol: base rows N, a power of two, giving N (d + 2) designs for d variables",
        check=interval(2, 10 ** 9, "in 2 .. 1e9")),
    Key("seed", "int", 0, doc="seed of the lhs and sobol sequences and of the Sobol bootstrap"),
    Key("best", "str", Derived("the first metric"), doc="the metric the best design minimises"),
    Key("sensitivity_step", default=0.01, doc="relative step d of the sensitivities in ln(parameter) "
        "(the parameter scaled by e^+-d)", check=interval(0, 0.2, "in (0, 0.2]", low_open=True)),
    Key("scenarios", "array", None, doc="design cases: every design is evaluated in each"),
    Key("aggregate", "str", "worst", doc="with scenarios: the largest value over the scenarios (NaN if any is "
        "NaN) or their weighted mean", choices=AGGREGATES))
register("sweep.variables", "The swept quantities; each name is a column of sweep.csv.",
         entries=Key("<variable>", "table", doc="a model parameter ([model.params]) or a numeric key of the "
                     "config's road kind as \"road.<key>\" (speed, height, length, gap, frequency, start, "
                     "roughness)"))
register("sweep.variables.<variable>", "One swept quantity: {min, max} (lhs, sobol), {values = [...]} or "
         "{min, max, points, spacing} (grid, oat). Every value is checked as the parameter or road key.",
         Key("min", unit="the variable's", doc="lowest value (unless `values` is given)"),
         Key("max", unit="the variable's", doc="highest value, > min (unless `values` is given)"),
         Key("values", "list[float]", None, unit="the variable's", doc="grid, oat: the values themselves"),
         Key("points", "int", unit="", doc="grid, oat with min and max: number of values",
             check=interval(2, MAX_AXIS, f"in 2 .. {MAX_AXIS:.0e} (the sweep's memory and work budgets)")),
         Key("spacing", "str", "linear", doc="grid, oat: linear or logarithmic (min > 0) spacing",
             choices=("linear", "log")))
register("sweep.constraints", "Limits: metric = upper limit, or { min, max }; a design is feasible when every "
         "limit holds.",
         entries=Key("<metric>", "float|table", unit="the metric's", doc="upper limit on a metric of the sweep (> 0), or a table "
                     "{ min = lower, max = upper } with either or both"))
register("sweep.constraints.<metric>", "Both sides of a limit, either may be left out.",
         Key("min", "float", None, unit="the metric's", doc="lower limit"),
         Key("max", "float", None, unit="the metric's", doc="upper limit (> 0, above min)"))
_uncertainty.declare("sweep", "Parameter spreads of a yield study (method = \"monte_carlo\"): the population "
                     "the config's design is evaluated over.")
declare_scenarios("sweep", "One design case of the sweep: its parameters and road; its values are the "
                  "SCENARIO.METRIC columns, their aggregate the plain metric columns.")


@dataclass
class SweepSpec:
    """The validated [sweep] table.

    ``metrics`` the recorded metric keys (``min_tire_load_ratio`` added for
    vehicle models, for the lift-off flag; ``max_table_excess`` for models
    with element tables, for the table-range line); ``constraints`` metric ->
    :class:`susopt.metrics.limits.Limit` (the best design must satisfy them); ``chunk`` designs per
    checkpoint part; ``samples`` points (lhs) or base rows (sobol: samples ·
    (d + 2) designs; 0 for grid and oat); ``best`` the metric minimised by the marked design;
    ``sensitivity_step`` the relative step δ of the central differences in
    ln(parameter) (the parameter is scaled by e^±δ).
    """

    method: str
    metrics: list[str]
    variables: list[SampledVariable]
    baseline: dict[str, float]
    chunk: int = SWEEP.key("chunk").default
    samples: int = 0
    seed: int = SWEEP.key("seed").default
    best: str = ""
    sensitivity_step: float = SWEEP.key("sensitivity_step").default
    constraints: dict[str, Limit] = field(default_factory=dict)
    scenarios: list[Scenario] = field(default_factory=list)
    aggregate: str = SWEEP.key("aggregate").default

    @cached_property
    def plan(self) -> Plan:
        if self.method == "grid":
            return Grid(self.variables)
        if self.method == "oat":
            return OneAtATime(self.variables, self.baseline)
        if self.method == "lhs":
            return LatinHypercube(self.variables, self.samples, self.seed)
        return SobolPlan(self.variables, self.samples, self.seed)

    @property
    def size(self) -> int:
        """Designs in the plan (without building it)."""
        if self.method == "grid":
            return int(np.prod([float(len(v.values)) for v in self.variables]))
        if self.method == "oat":
            return sum(len(v.values) for v in self.variables)
        return self.samples * (len(self.variables) + 2 if self.method == "sobol" else 1)

    @property
    def lift_off(self) -> bool:
        return LIFT_OFF in self.metrics

    def cases(self, config) -> list[tuple[str, object]]:
        """(scenario name, config) pairs to evaluate: the scenarios, or the config itself ("")."""
        return [(s.name, s.config) for s in self.scenarios] or [("", config)]

    @property
    def scenario_columns(self) -> list[str]:
        """``scenario.metric`` for every scenario and metric (none without scenarios)."""
        return [f"{s.name}.{m}" for s in self.scenarios for m in self.metrics]

    @property
    def columns(self) -> list[str]:
        """Columns of sweep.csv: variables, metrics (aggregated over the scenarios),
        each scenario's metrics, then the flags."""
        flags = (["wheel_lift_off"] if self.lift_off else []) + (["feasible"] if self.constraints else [])
        return [v.name for v in self.variables] + self.metrics + self.scenario_columns + flags

    def fingerprint(self) -> dict:
        """What determines the computed values (not ``best``, constraints, the sensitivity step)."""
        return {"method": self.method, "metrics": self.metrics, "chunk": self.chunk,
                "variables": [asdict(v) for v in self.variables], "samples": self.samples, "seed": self.seed,
                "scenarios": [[s.name, s.params, s.road] for s in self.scenarios]}


def available_metrics(model, excitation, params=None, every: bool = False) -> list[str]:
    """The metric keys a sweep of ``model`` under ``excitation`` records
    without a ``metrics`` list: the time-domain ones and, on an ISO 8608
    road, the stationary ones (``susopt.analysis.stationary``: exact, no
    simulation). ``every``: also those recorded only when listed (MTVV,
    crest factor: :attr:`susopt.metrics.forms.Form.summarised`)."""
    keys = _metrics.available(model, excitation.kind, every)
    if excitation.kind == "iso8608":
        from ...analysis import stationary
        keys += stationary.available(model, params)
    return keys


def is_stationary(metric: str) -> bool:
    return metric.startswith("stationary_") or metric.startswith("seat_stationary_")


def section(config) -> SweepSpec:
    """The parsed ``[sweep]`` table of ``config`` (required)."""
    return config.section("sweep", parse, "susopt sweep")


def parse(table: Table, config) -> SweepSpec:
    """Validate the [sweep] table (:data:`SWEEP`), then the plan against the
    budgets and the integrator's stability at every design."""
    method = SWEEP.key("method").read(table)
    if method == MONTE_CARLO:
        return _yield_spec(table, config)
    if "uncertainty" in table:
        raise table.error("uncertainty", f"applies to method = \"{MONTE_CARLO}\" (a yield study of the config's "
                          "design)")
    available = available_metrics(config.model, config.excitation, config.params, every=True)
    metrics = _metric_list(table, config, available_metrics(config.model, config.excitation, config.params), available)
    vtable = _variables_table(table, config)
    ranged = method in ("lhs", "sobol")
    variables = [_variable(vtable.table(name), name, _key(vtable, name, config), ranged) for name in list(vtable.data)]
    vtable.finish()
    constraints = _constraints(table, config, available)
    metrics += [m for m in constraints if m not in metrics]
    if any(is_stationary(m) for m in metrics):
        _check_stationary(table, config, [m for m in metrics if is_stationary(m)], variables, vtable)
    if LIFT_OFF in available and LIFT_OFF not in metrics and not all(map(is_stationary, metrics)):
        metrics.append(LIFT_OFF)
    if TABLE_EXCESS in available and TABLE_EXCESS not in metrics and not all(map(is_stationary, metrics)):
        metrics.append(TABLE_EXCESS)
    chunk = SWEEP.key("chunk").read(table)
    samples = _samples(table, method) if ranged else 0
    seed = SWEEP.key("seed").read(table)
    best = SWEEP.key("best").read(table, default=metrics[0], choices=metrics)
    step = SWEEP.key("sensitivity_step").read(table)
    scenarios = _sweep_scenarios(table, config, metrics, [v.name for v in variables])
    aggregate = SWEEP.key("aggregate").read(table)
    if aggregate == "mean" and scenarios and not sum(s.weight for s in scenarios) > 0:
        raise table.error("scenarios", "the weights must not all be 0 for aggregate = \"mean\"")
    table.finish()
    baseline = {v.name: _road_value(config.excitation, v.name) if v.name.startswith(ROAD) else config.params[v.name]
                for v in variables}
    spec = SweepSpec(method, metrics, variables, baseline,
                     chunk, samples, seed, best, step, constraints, scenarios, aggregate)
    _check_budget(config, spec, table)
    for _, case in spec.cases(config):
        _check_plausible(case, variables, vtable)
        _check_disturbance(case, [v for v in variables if not v.name.startswith(ROAD)], vtable)
        _check_stability(case, spec, vtable)
        _check_roads(case, spec, vtable)
    return spec


@dataclass(frozen=True)
class YieldSpec:
    """A validated ``[sweep]`` table with ``method = "monte_carlo"``: the
    ``metrics`` recorded, the ``constraints`` (metric ->
    :class:`susopt.metrics.limits.Limit`) every
    sample must meet to count towards the yield, and the ``uncertainty``
    (:class:`susopt.config.uncertainty.Uncertainty`)."""

    metrics: list
    constraints: dict
    uncertainty: object
    method: str = MONTE_CARLO

    def as_dict(self) -> dict:
        return {"method": self.method, "metrics": self.metrics,
                "constraints": {m: limit.as_json() for m, limit in self.constraints.items()}}


def _yield_spec(table: Table, config) -> YieldSpec:
    """The ``[sweep]`` table of a yield study: metrics, limits and ``[sweep.uncertainty]``."""
    for key in NOT_MONTE_CARLO:
        if key in table:
            raise table.error(key, f"does not apply to method = \"{MONTE_CARLO}\" (the config's design at the "
                              "[sweep.uncertainty] samples; their count and seed are set there)")
    available = available_metrics(config.model, config.excitation, config.params, every=True)
    metrics = _metric_list(table, config, available_metrics(config.model, config.excitation, config.params), available)
    constraints = _constraints(table, config, available)
    metrics += [m for m in constraints if m not in metrics]
    if any(is_stationary(m) for m in metrics):
        _check_stationary(table, config, [m for m in metrics if is_stationary(m)], [], table)
    if TABLE_EXCESS in available and TABLE_EXCESS not in metrics and not all(map(is_stationary, metrics)):
        metrics.append(TABLE_EXCESS)  # samples beyond an element table are warned about
    uncertainty = _uncertainty.read(table, config)
    if uncertainty is None:
        raise table.error("uncertainty", f"method = \"{MONTE_CARLO}\" needs [sweep.uncertainty]: the parameter "
                          "spreads to sample")
    table.finish()
    return YieldSpec(metrics, constraints, uncertainty)


def _constraints(table: Table, config, available) -> dict:
    """``[sweep.constraints]``: metric -> :class:`susopt.metrics.limits.Limit`
    (a number: an upper limit; or ``{ min, max }``), each an available metric
    (an unavailable stationary one says why)."""
    ctable = SWEEP.key("constraints").read(table)
    constraints = {}
    for name in list(ctable.data):
        if name not in available:
            reason = (_stationary_reason(config, name) or "").removeprefix(f"{name}: ")
            raise ctable.error(name, reason or f"not a metric of this sweep{hint(name, available, 'available')}")
        constraints[name] = _limit(ctable, name)
    return constraints


def _limit(ctable: Table, name: str) -> Limit:
    """One ``[sweep.constraints]`` entry: a number (upper limit) or ``{ min, max }``."""
    ctable.used.add(name)
    try:
        return limits.parse(ctable.data[name])
    except ValueError as exc:
        raise ctable.error(name, str(exc)) from None


def _metric_list(table: Table, config, default, available) -> list[str]:
    """``metrics`` (``default`` without a list), each of ``available`` on the config."""
    metrics = SWEEP.key("metrics").read(table, default=default)
    if not metrics:
        raise table.error("metrics", "must list at least one metric")
    for name in metrics:
        if name not in available:
            reason = _stationary_reason(config, name)
            if reason:
                raise table.error("metrics", reason)
            why = (f"not available for the {config.model.kind} model with a {config.excitation.kind} excitation"
                   if name in _metrics.REGISTRY else "unknown metric")
            raise table.error("metrics", f"{why}: {name!r}{hint(name, available, 'available')}")
    return list(dict.fromkeys(metrics))


def _stationary_reason(config, name: str) -> str | None:
    """Why the stationary metric ``name`` is unavailable on ``config`` (None for other names)."""
    if not is_stationary(name) or name not in _metrics.REGISTRY:
        return None
    from ...analysis import stationary
    return stationary.unavailable(config.model, config.excitation, config.params, name)


def _variables_table(table: Table, config) -> Table:
    """``[sweep.variables]`` with TOML's dotted keys joined (``damper.rebound_scale``, ``road.speed``)."""
    model = config.model
    vtable = SWEEP.key("variables").read(table)
    vtable.data = join_dotted(vtable.data, model.param_names)  # damper.rebound_scale = [..]
    if not vtable.data:
        raise vtable.error("", "needs at least one variable (a model parameter)")
    keys = set(SCHEMAS["sweep.variables.<variable>"].names)

    def dotted(value):  # road.speed = {...}, static.x = {...}: a table of variable tables
        return isinstance(value, dict) and value and all(isinstance(w, dict) for w in value.values()) \
            and not keys & set(value)

    if any(map(dotted, vtable.data.values())):
        flat = {}
        for k, v in vtable.data.items():
            flat.update({f"{k}.{r}": w for r, w in v.items()} if dotted(v) else {k: v})
        vtable = Table(flat, vtable.file, vtable.path)
    return vtable


def _key(vtable: Table, name: str, config):
    """What checks the values of the variable ``name``: the model parameter or the road key."""
    model = config.model
    if name.startswith(ROAD):
        return _road_key(vtable, name, config)
    if name not in model.param_names:
        if name.startswith(DERIVED) or replaced(model, name):
            raise vtable.error(name, unknown_parameter(model, name))
        raise vtable.error(name, f"unknown parameter{hint(name, model.param_names, f'{model.kind} parameters')}"
                           + (f" (road keys are `{ROAD}speed`, ...)" if "." not in name and model.kind != "sdof"
                              else ""))
    return model.param(name)


def _samples(table: Table, method: str) -> int:
    """``samples`` of a ranged plan (a power of two for sobol)."""
    samples = SWEEP.key("samples").read(table, default=SAMPLES[method])
    if method == "sobol" and samples & (samples - 1):
        raise table.error("samples", f"must be a power of two for the Sobol sequence, got {samples} "
                          f"(e.g. {1 << (samples.bit_length() - 1)} or {1 << samples.bit_length()})")
    if method == "sobol" and check_sobol_samples(samples):
        raise table.error("samples", check_sobol_samples(samples))
    return samples


def _sweep_scenarios(table: Table, config, metrics, variables) -> list[Scenario]:
    """The [[sweep.scenarios]] (:func:`susopt.config.scenarios.parse`), each
    road able to give every metric of the sweep."""
    scenarios = list(parse_scenarios(table, config, fixed=variables, most=MAX_SCENARIOS))
    road_key = "forcing" if config.model.kind == "sdof" else "road"
    for case in scenarios:
        missing = [m for m in metrics if m not in available_metrics(config.model, case.excitation, every=True)]
        if missing:
            key = f"{case.key}.{road_key}" + (".kind" if "kind" in case.road else "")
            raise ConfigError(config.path, key, f"{', '.join(missing)} cannot be measured on this "
                              f"scenario's {case.excitation.kind} road")
    return scenarios


ROAD = "road."
"""Prefix of the [sweep.variables] that are [road] keys (``road.speed``, ``road.height``, ...)."""

ROAD_VARIABLES = ("height", "speed", "length", "gap", "frequency", "start", "roughness")
"""The numeric road keys a sweep can vary (those of the config's road kind)."""


def _road_key(vtable: Table, name: str, config):
    """The schema Key of the road variable ``name`` (``road.<key>``), refused
    on models without a road and for keys the config's road kind does not have."""
    key = name[len(ROAD):]
    if config.model.kind == "sdof":
        raise vtable.error(name, "the sdof model has no road ([forcing] keys cannot be swept)")
    kind = config.excitation.kind
    keys = [k for k in ROAD_SCHEMAS[kind].names if k in ROAD_VARIABLES]
    if key not in keys:
        raise vtable.error(name, f"cannot vary on the {kind} road of this config" + (
            f"; its sweepable keys: {', '.join(ROAD + k for k in keys)}" if keys else " (it has no numeric keys)"))
    return ROAD_SCHEMAS[kind].key(key)


def _road_value(excitation, name: str) -> float:
    key = name[len(ROAD):]
    return float(getattr(excitation, key) if hasattr(excitation, key) else getattr(excitation, FIELDS[key]))


def road_unit(config, name: str) -> str:
    return ROAD_SCHEMAS[config.excitation.kind].key(name[len(ROAD):]).unit


def with_road(config, names, values):
    """``config`` with its excitation's road keys ``names`` (``road.<key>``) set to ``values``."""
    exc = dataclasses.replace(config.excitation, **{FIELDS.get(n[len(ROAD):], n[len(ROAD):]): float(x)
                                                    for n, x in zip(names, values)})
    return dataclasses.replace(config, excitation=exc, sections={})


def _check_roads(config, spec: SweepSpec, vtable: Table):
    """The road-resolution check of ``susopt.config.load.check_step`` (samples per
    bump or sine period) and the horizon check of ``check_horizon`` (the road
    starts before t_end) at the corners of the road variables' box: the
    feature time (length / speed, 1 / frequency) and the onset (``start``) are
    monotonic in each key, so their extremes are at corners. The integrator's
    stability does not depend on the road (checked per design by :func:`_check_stability`)."""
    from ...config.load import check_horizon, check_step
    cols = [i for i, v in enumerate(spec.variables) if v.name.startswith(ROAD)]
    if not cols:
        return
    names = [spec.variables[i].name for i in cols]
    corners = np.array(np.meshgrid(*[(spec.variables[i].low, spec.variables[i].high) for i in cols],
                                   indexing="ij")).reshape(len(cols), -1).T
    for values in corners:
        case = with_road(config, names, values)
        try:
            check_step(config.path, config.model, config.params, case.excitation, config.dt, config.method)
            check_horizon(config.path, case.excitation, config.t_end, "road.start")
        except ConfigError as exc:
            at = ", ".join(f"{n} = {x:.6g}" for n, x in zip(names, values))
            raise vtable.error(names[0] if len(names) == 1 else names[-1], f"at {at}: {exc.problem}") from None


def _variable(t: Table, name: str, param, ranged: bool) -> SampledVariable:
    """One [sweep.variables] entry: {min, max} (lhs, sobol), {values = [...]}
    or {min, max, points, spacing = "linear" | "log"} (grid, oat)."""
    schema = SCHEMAS[t.schema]
    values = None
    if not ranged and "values" in t:
        values = schema.key("values").read(t)
        low, high = min(values), max(values)
    else:
        low, high = schema.key("min").read(t), schema.key("max").read(t)
        if high <= low:
            raise t.error("max", f"must be greater than min = {low!r}, got {high!r}")
        if not ranged:
            points = schema.key("points").read(t)
            spacing = schema.key("spacing").read(t)
            if spacing == "log" and low <= 0:
                raise t.error("min", f"must be > 0 for log spacing, got {low!r}")
            values = (np.geomspace if spacing == "log" else np.linspace)(low, high, points).tolist()
    t.finish()
    explicit = values is not None and "values" in t
    check = (lambda v: param_problem(param, v)) if isinstance(param, Param) else param.check
    for value in values if explicit else (low, high):  # a generated axis lies between its checked ends
        problem = check(value) if check else None
        if problem:
            raise t.error("values" if "values" in t else ("min" if value == low else "max"), problem)
    return SampledVariable(name, float(low), float(high), None if values is None else tuple(map(float, values)))


def _check_plausible(config, variables, vtable: Table):
    """Refuse a plan whose box has an implausible corner (the seat outside the
    body, a suspension sinking under its weight: :func:`susopt.config.model.box_problem`)."""
    box = {v.name: (v.low, v.high) for v in variables if not v.name.startswith(ROAD)}
    found = box_problem(config.model, config.params, box) if box else None
    if found is not None:
        raise vtable.error(found[0], found[1])


def _check_disturbance(config, variables, vtable):
    """Refuse variables that change the disturbance input (a wheelbase delay):
    the kernel shares one road between all designs."""
    model, exc = config.model, config.excitation
    t = np.linspace(0.0, config.t_end, 2001)
    base = model.excitation_samples(exc, t, config.params)
    for v in variables:
        for value in (v.low, v.high):
            other = model.excitation_samples(exc, t, {**config.params, v.name: value})
            if not np.array_equal(base, other):
                raise vtable.error(v.name, "changes the road input of the model (e.g. a wheelbase "
                                   "delay); sweeping it is not supported yet")


def _check_stationary(table: Table, config, keys, variables, vtable: Table):
    """Refuse stationary metrics the model or road cannot give (a nonlinear
    model, tyre damping with the tyre-load ratio, ...), with the
    ``susopt.analysis.stationary`` message, by computing them at the config's
    values, and those some design of the plan cannot give (a tyre damping
    variable above 0 with the tyre-load ratio, named)."""
    from ...analysis import stationary
    try:
        stationary.metrics(config.model, config.params, config.excitation, keys)
    except stationary.StationaryError as exc:
        raise table.error("metrics", str(exc)) from None
    box = {v.name: (v.low, v.high) for v in variables if not v.name.startswith(ROAD)}
    for key in keys:
        why = stationary.unavailable(config.model, config.excitation, None, key, box)
        if why:
            raise vtable.error(next(n for n in box if n.endswith("tire_damping")), why)


def _check_budget(config, spec: SweepSpec, table: Table):
    """Refuse plans beyond ``susopt.config.budget.MEMORY`` or :data:`WORK_BUDGET`,
    naming the key that sets the size (before any design is built)."""
    points, samples = spec.size, int(round(config.t_end / config.dt)) + 1
    outputs = len(recorded_outputs(config.model, [m for m in spec.metrics if not is_stationary(m)]))
    if spec.method in ("lhs", "sobol"):
        key = "samples"
    else:
        biggest = max(spec.variables, key=lambda v: len(v.values))
        key = f"variables.{biggest.name}." + ("points" if "points" in table.table("variables").data.get(
            biggest.name, {}) else "values")
    table_bytes = points * (len(spec.columns) + len(spec.variables) + len(spec.scenario_columns)) * 8.0
    work = points * samples * outputs * max(1, len(spec.scenarios))
    memory = budget.memory_budget()
    if table_bytes > memory or work > WORK_BUDGET:
        raise table.error(key, f"the plan has {points:.4g} designs: {budget.gib(table_bytes)} of results and "
                          f"{work:.3g} output samples to compute, beyond the sweep's budgets of "
                          f"{budget.gib(memory)} and {WORK_BUDGET:.0e} samples (SUSOPT_MEMORY_BUDGET, "
                          "susopt.jobs.sweep.spec.WORK_BUDGET); use fewer designs or split the sweep")
    budget.check(_work(config, spec, points), table.file, table.key(key),
                 "use fewer designs or scenarios (on a cluster, SUSOPT_TIME_BUDGET raises the limit)")


def _work(config, spec: SweepSpec, points: int) -> budget.Work:
    """Estimated work of the plan: every design (and the sensitivities' 2 d + 1)
    in every scenario through the vector kernel on every core, or the
    stationary metrics' Lyapunov solves (:data:`susopt.config.budget.COSTS`)."""
    designs = (points + 2 * len(spec.variables) + 1) * max(1, len(spec.scenarios))
    steps = budget.n_steps(config.t_end, config.dt)
    model = config.model
    seconds = budget.COSTS.figures
    if not all(map(is_stationary, spec.metrics)):
        step = budget.model_step(model, config.method)
        seconds += (designs * steps * (step.ops + step.out_ops) * budget.COSTS.kernel_op / budget.cores()
                    + budget.COSTS.kernel_fixed + budget.COSTS.compile_op * (step.ops + step.out_ops)
                    + budget.road_seconds(model, config.excitation, steps) * max(1, len(spec.scenarios)))
    if any(map(is_stationary, spec.metrics)):
        seconds += designs * (model.x.numel() + 4) ** 3 * budget.COSTS.lyapunov_op
    return budget.Work(seconds, 0.0, f"{designs:,} designs of {steps:,} steps on {budget.cores()} core(s)")


def _check_stability(config, spec: SweepSpec, vtable: Table):
    """Refuse a plan with a design where ``simulation.dt`` is beyond the
    integrator's stability limit, naming the variable that causes it (the
    config's own values are checked by :func:`susopt.config.load.load`)."""
    model, plan = config.model, spec.plan
    base = model.param_vector(config.params)
    pick = [i for i, v in enumerate(spec.variables) if not v.name.startswith(ROAD)]
    if not pick:
        return
    params = [spec.variables[i] for i in pick]
    columns = [model.param_names.index(v.name) for v in params]

    def full(rows):
        P = np.tile(base, (len(rows), 1))
        P[:, columns] = rows
        return P

    corners = np.array(np.meshgrid(*[(v.low, v.high) for v in params], indexing="ij")).reshape(
        len(columns), -1).T if len(columns) <= 10 else np.zeros((0, len(columns)))
    blocks = [corners] + [plan.rows(i, i + 65536)[:, pick] for i in range(0, plan.size, 65536)]
    for rows in blocks:
        bad = unstable_designs(model, full(rows), config.dt, config.method)
        if bad is None:
            continue
        i, limit, hz = bad
        row = rows[i]
        nominal = [spec.baseline[v.name] for v in params]
        culprit = next((v for j, v in enumerate(params)
                        if unstable_designs(model, full(np.where(np.arange(len(row)) == j, row, nominal)[None]),
                                            config.dt, config.method) is not None), params[0])
        at = ", ".join(f"{v.name} = {x:.6g}" for v, x in zip(params, row))
        method = LABELS[config.method]
        why = (f"{method} is unstable at every dt there (an undamped mode)" if limit == 0 else
               f"simulation.dt = {config.dt:g} s is beyond {method}'s stability limit {limit:.4g} s "
               f"(fastest mode {hz:.4g} Hz)")
        raise vtable.error(culprit.name, f"at {at}: {why}; narrow the range or use dt < {limit:.4g} s")

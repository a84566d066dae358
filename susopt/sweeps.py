"""``susopt sweep``: vectorised sensitivity sweeps; :func:`sweep` computes, ``SweepResult.save`` writes.

The [sweep] table of a config names a sampling plan (``susopt.sampling``), the
swept model parameters, the metrics to record and optional upper limits on
them (``[sweep.constraints]``). :func:`sweep`

1. checks the whole plan before computing anything (:func:`parse`): the
   work and memory it needs against :data:`WORK_BUDGET` and
   ``susopt.budget.MEMORY`` (the result table, designs × columns × 8 B, and
   the kernel's buffers, 2 × threads × lanes × outputs × time samples × 8 B), and the integrator's stability at every design
   (:func:`susopt.batch.unstable_designs`), not only at the config's values;
2. evaluates the designs in batches with one compiled kernel
   (:class:`susopt.batch.Kernel`: the model's RK4 or Euler step as element-wise
   operations on columns of designs, mapped over threads), and their metrics
   in numpy with the ``susopt.metrics`` functions along the time axis;
3. with a ``checkpoint`` folder (the CLI uses ``OUT/.sweep-parts/``) saves
   every chunk of ``chunk`` designs there as soon as it is done, beside a
   manifest holding a hash of the config: a rerun after Ctrl-C or kill skips
   the finished chunks, a changed config discards them (with a notice);
4. runs the chunks locally (``workers`` threads) or on a Dask distributed
   cluster (``scheduler`` address), with the same values either way;
5. returns a :class:`SweepResult` holding the whole table in memory: nothing
   is written until :meth:`SweepResult.save`.

Values equal single :meth:`Simulation.run(...).metrics() <susopt.simulation.Trajectory.metrics>`
runs of the same designs (the same IEEE operations in the same order; the
tests check 1e-12). pandas and matplotlib are imported only by
:meth:`SweepResult.to_frame` and :meth:`SweepResult.plot`.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import os
import re
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from . import budget, io
from . import metrics as _metrics
from .batch import LANE_BUDGET, MAX_LANES, Contexts, Kernel, unstable_designs
from .results import Result
from .schema import Table, hint, nonnegative
from .errors import ConfigError
from .sampling import (METHODS, Grid, LatinHypercube, OneAtATime, Plan, SobolPlan, Variable,
                       sobol_indices)

WORK_BUDGET = 2e12
"""Most output samples a sweep may compute (designs × time samples × kernel
outputs): about three hours of the kernel on two cores."""

AGGREGATES = ("worst", "mean")
"""How scenario values combine: the largest (NaN if any is NaN) or the weighted mean."""

LIFT_OFF = "max_tire_load_ratio"
"""The metric whose value above 1 means a wheel leaves the road (flagged in ``wheel_lift_off``)."""


# -- config ---------------------------------------------------------------------------------
@dataclass
class Scenario:
    """One [[sweep.scenarios]] entry: ``params`` and ``road`` overrides of the
    config (``config``: the config they give), ``weight`` for ``aggregate = "mean"``."""

    name: str
    weight: float
    params: dict
    road: dict
    config: object = field(repr=False, compare=False)


@dataclass
class SweepSpec:
    """The validated [sweep] table.

    ``metrics`` the recorded metric keys (``max_tire_load_ratio`` added for
    vehicle models, for the lift-off flag); ``constraints`` metric -> upper
    limit (the best design must satisfy them); ``chunk`` designs per
    checkpoint part; ``samples`` points (lhs) or base rows (sobol: samples ·
    (d + 2) designs); ``best`` the metric minimised by the marked design;
    ``sensitivity_step`` the relative step δ of the central differences in
    ln(parameter) (the parameter is scaled by e^±δ).
    """

    method: str
    metrics: list[str]
    variables: list[Variable]
    baseline: dict[str, float]
    chunk: int = 1024
    samples: int = 0
    seed: int = 0
    best: str = ""
    sensitivity_step: float = 0.01
    constraints: dict[str, float] = field(default_factory=dict)
    scenarios: list[Scenario] = field(default_factory=list)
    aggregate: str = "worst"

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


def available_metrics(model, excitation) -> list[str]:
    """The metric keys a sweep of ``model`` under ``excitation`` can record."""
    return _metrics.available(model, excitation.kind)


def section(config) -> SweepSpec:
    """The parsed ``[sweep]`` table of ``config`` (required)."""
    return config.section("sweep", parse, "susopt sweep")


def parse(table: Table, config) -> SweepSpec:
    """Validate the [sweep] table (docs/sweep.md: method, metrics, variables,
    constraints, chunk, samples, seed, best, sensitivity_step), then the plan
    against the budgets and the integrator's stability at every design."""
    model = config.model
    method = table.get("method", "grid", "str", choices=METHODS)
    available = available_metrics(model, config.excitation)
    metrics = table.get("metrics", available, "list[str]")
    if not metrics:
        raise table.error("metrics", "must list at least one metric")
    for name in metrics:
        if name not in available:
            why = (f"not available for the {model.kind} model with a {config.excitation.kind} excitation"
                   if name in _metrics.REGISTRY else "unknown metric")
            raise table.error("metrics", f"{why}: {name!r}{hint(name, available, 'available')}")
    metrics = list(dict.fromkeys(metrics))
    ranged = method in ("lhs", "sobol")
    vtable = table.table("variables", required=True)
    if not vtable.data:
        raise vtable.error("", "needs at least one variable (a model parameter)")
    if isinstance(vtable.data.get("road"), dict) and model.kind != "sdof":  # road.speed = {...}: a dotted key
        flat = {}
        for k, v in vtable.data.items():
            flat.update({ROAD + r: w for r, w in v.items()} if k == "road" else {k: v})
        vtable = Table(flat, vtable.file, vtable.path)
    variables = []
    for name in list(vtable.data):
        if name.startswith(ROAD):
            key = _road_key(vtable, name, config)
        elif name not in model.param_names:
            raise vtable.error(name, f"unknown parameter{hint(name, model.param_names, f'{model.kind} parameters')}"
                               + (f" (road keys are `{ROAD}speed`, ...)" if "." not in name and model.kind != "sdof"
                                  else ""))
        else:
            key = model.param(name)
        variables.append(_variable(vtable.table(name), name, key, ranged))
    vtable.finish()
    ctable = table.table("constraints")
    constraints = {}
    for name in list(ctable.data):
        if name not in available:
            raise ctable.error(name, f"not a metric of this sweep{hint(name, available, 'available')}")
        constraints[name] = ctable.get(name, check=lambda v: None if v > 0 else f"must be > 0, got {v!r}")
    metrics += [m for m in constraints if m not in metrics]
    if LIFT_OFF in available and LIFT_OFF not in metrics:
        metrics.append(LIFT_OFF)
    chunk = table.get("chunk", 1024, "int", check=lambda v: None if 0 < v <= 1_000_000 else
                      f"must be in 1 .. 1000000, got {v}")
    samples = 0
    if ranged:
        default = 1024 if method == "sobol" else 1000
        samples = table.get("samples", default, "int", check=lambda v: None if 2 <= v <= 10 ** 9 else
                            f"must be in 2 .. 1e9, got {v}")
        if method == "sobol" and samples & (samples - 1):
            raise table.error("samples", f"must be a power of two for the Sobol sequence, got {samples} "
                              f"(e.g. {1 << (samples.bit_length() - 1)} or {1 << samples.bit_length()})")
    seed = table.get("seed", 0, "int")
    best = table.get("best", metrics[0], "str", choices=metrics)
    step = table.get("sensitivity_step", 0.01, check=lambda v: None if 0 < v <= 0.2 else
                     f"must be in (0, 0.2], got {v!r}")
    scenarios = _scenarios(table, config, metrics)
    aggregate = table.get("aggregate", "worst", "str", choices=AGGREGATES)
    if aggregate == "mean" and scenarios and not sum(s.weight for s in scenarios) > 0:
        raise table.error("scenarios", "the weights must not all be 0 for aggregate = \"mean\"")
    table.finish()
    baseline = {v.name: _road_value(config.excitation, v.name) if v.name.startswith(ROAD) else config.params[v.name]
                for v in variables}
    spec = SweepSpec(method, metrics, variables, baseline,
                     chunk, samples, seed, best, step, constraints, scenarios, aggregate)
    _check_budget(config, spec, table)
    for _, case in spec.cases(config):
        _check_disturbance(case, [v for v in variables if not v.name.startswith(ROAD)], vtable)
        _check_stability(case, spec, vtable)
        _check_roads(case, spec, vtable)
    return spec


ROAD = "road."
"""Prefix of the [sweep.variables] that are [road] keys (``road.speed``, ``road.height``, ...)."""

ROAD_VARIABLES = ("height", "speed", "length", "gap", "frequency", "start")
"""The numeric road keys a sweep can vary (those of the config's road kind)."""


def _road_key(vtable: Table, name: str, config):
    """The schema Key of the road variable ``name`` (``road.<key>``), refused
    on models without a road and for keys the config's road kind does not have."""
    from . import roads
    key = name[len(ROAD):]
    if config.model.kind == "sdof":
        raise vtable.error(name, "the sdof model has no road ([forcing] keys cannot be swept)")
    kind = config.excitation.kind
    keys = [k for k in roads.ROAD_SCHEMAS[kind].names if k in ROAD_VARIABLES]
    if key not in keys:
        raise vtable.error(name, f"cannot vary on the {kind} road of this config" + (
            f"; its sweepable keys: {', '.join(ROAD + k for k in keys)}" if keys else " (it has no numeric keys)"))
    return roads.ROAD_SCHEMAS[kind].key(key)


def _road_value(excitation, name: str) -> float:
    return float(getattr(excitation, _FIELD.get(name[len(ROAD):], name[len(ROAD):])))


def _road_unit(config, name: str) -> str:
    from . import roads
    return roads.ROAD_SCHEMAS[config.excitation.kind].key(name[len(ROAD):]).unit


def with_road(config, names, values):
    """``config`` with its excitation's road keys ``names`` (``road.<key>``) set to ``values``."""
    exc = dataclasses.replace(config.excitation, **{_FIELD.get(n[len(ROAD):], n[len(ROAD):]): float(x)
                                                    for n, x in zip(names, values)})
    return dataclasses.replace(config, excitation=exc, sections={})


def _check_roads(config, spec: SweepSpec, vtable: Table):
    """The integrator and road-resolution checks of ``susopt.config.check_step``
    for every distinct road of the plan (e.g. a bump too short for dt at the
    highest speed), naming the road variable."""
    from .config import check_step
    cols = [i for i, v in enumerate(spec.variables) if v.name.startswith(ROAD)]
    if not cols:
        return
    names = [spec.variables[i].name for i in cols]
    roads_ = np.unique(np.vstack([spec.plan.rows(i, i + 65536)[:, cols] for i in range(0, spec.plan.size, 65536)]),
                       axis=0)
    for values in roads_:
        case = with_road(config, names, values)
        try:
            check_step(config.path, config.model, config.params, case.excitation, config.dt, config.method)
        except ConfigError as exc:
            at = ", ".join(f"{n} = {x:.6g}" for n, x in zip(names, values))
            raise vtable.error(names[0] if len(names) == 1 else names[-1], f"at {at}: {exc.problem}") from None


def _scenarios(table: Table, config, metrics) -> list[Scenario]:
    """The [[sweep.scenarios]] array: name (letters, digits, _ and -; unique),
    weight (>= 0, default 1), params (model parameter overrides) and road
    (overrides of [road] keys; with ``kind``, a new road of that kind) — for
    the sdof model ``forcing`` instead of ``road``."""
    raw = table.data.get("scenarios")
    table.used.add("scenarios")
    if raw is None:
        return []
    if not isinstance(raw, list) or not raw or not all(isinstance(item, dict) for item in raw):
        raise table.error("scenarios", "must be a non-empty array of tables: [[sweep.scenarios]] with name, "
                          "weight, params, road")
    model, road_key = config.model, "forcing" if config.model.kind == "sdof" else "road"
    out = []
    for i, item in enumerate(raw):
        t = Table(item, config.path, f"{table.key('scenarios')}[{i}]")
        name = t.get("name", kind="str", check=lambda v: None if re.fullmatch(r"[A-Za-z0-9_-]+", v) else
                     f"must be letters, digits, _ or - (it names columns), got {v!r}")
        if any(s.name == name for s in out):
            raise t.error("name", f"duplicate scenario name {name!r}")
        weight = t.get("weight", 1.0, check=nonnegative)
        ptable, params = t.table("params"), {}
        for key in list(ptable.data):
            if key not in model.param_names:
                raise ptable.error(key, f"unknown parameter{hint(key, model.param_names, f'{model.kind} parameters')}")
            params[key] = ptable.get(key, check=model.param(key).check)
        ptable.finish()
        rtable = t.table(road_key)
        excitation = _road(rtable, config)
        t.finish()
        case = dataclasses.replace(config, name=f"{config.name} [{name}]", params={**config.params, **params},
                                   excitation=excitation, sections={})
        from .config import check_step
        check_step(config.path, model, case.params, excitation, config.dt, config.method, key=t.key(""))
        missing = [m for m in metrics if m not in available_metrics(model, excitation)]
        if missing:
            raise rtable.error("kind" if "kind" in rtable else "", f"{', '.join(missing)} cannot be measured on "
                               f"this scenario's {excitation.kind} road")
        out.append(Scenario(name, weight, params, dict(rtable.data), case))
    return out


_FIELD = {"class": "road_class", "tracks": "tracks_mode", "amplitude": "height"}
"""[road] / [forcing] key -> the excitation dataclass field, where they differ."""


def _road(rtable: Table, config):
    """The excitation of a scenario: the config's with ``rtable``'s keys
    changed (each checked by the road schema), or a new road when ``kind`` is given."""
    from . import roads
    from .config import _excitation
    schemas = roads.FORCING_SCHEMAS if config.model.kind == "sdof" else roads.ROAD_SCHEMAS
    if "kind" in rtable:
        return _excitation(rtable, schemas)
    exc = config.excitation
    schema = schemas[exc.kind]
    for key in rtable.data:
        if key not in schema.names:
            raise rtable.error(key, f"not a key of the {exc.kind} road{hint(key, schema.names, 'its keys')}")
    values = {_FIELD.get(key, key): schema.key(key).read(rtable) for key in rtable.data}
    return dataclasses.replace(exc, **values)


MAX_AXIS = 10 ** 7
"""Most values of one grid axis (the plan's memory and work budgets apply too)."""


def _variable(t: Table, name: str, param, ranged: bool) -> Variable:
    """One [sweep.variables] entry: {min, max} (lhs, sobol), {values = [...]}
    or {min, max, points, spacing = "linear" | "log"} (grid, oat)."""
    values = None
    if not ranged and "values" in t:
        values = t.get("values", kind="list[float]")
        if not values:
            raise t.error("values", "must list at least one value")
        low, high = min(values), max(values)
    else:
        low, high = t.get("min"), t.get("max")
        if high <= low:
            raise t.error("max", f"must be greater than min = {low!r}, got {high!r}")
        if not ranged:
            points = t.get("points", kind="int", check=lambda v: None if 2 <= v <= MAX_AXIS else
                           f"must be in 2 .. {MAX_AXIS:.0e} (the sweep's memory and work budgets), got {v}")
            spacing = t.get("spacing", "linear", "str", choices=("linear", "log"))
            if spacing == "log" and low <= 0:
                raise t.error("min", f"must be > 0 for log spacing, got {low!r}")
            values = (np.geomspace if spacing == "log" else np.linspace)(low, high, points).tolist()
    t.finish()
    for value in (low, high) if values is None else values:
        problem = param.check(value) if param.check else None
        if problem:
            raise t.error("values" if "values" in t else ("min" if value == low else "max"), problem)
    return Variable(name, float(low), float(high), None if values is None else tuple(map(float, values)))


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


def kernel_outputs(model, metrics) -> list[str]:
    """The model outputs the kernel records for ``metrics`` (displacements always: the metric context)."""
    roles = ["displacement", *(_metrics.REGISTRY[m].role for m in metrics)]
    return list(dict.fromkeys(n for r in dict.fromkeys(roles) for n in model.roles[r]))


def _check_budget(config, spec: SweepSpec, table: Table):
    """Refuse plans beyond ``susopt.budget.MEMORY`` or :data:`WORK_BUDGET`,
    naming the key that sets the size (before any design is built)."""
    points, samples = spec.size, int(round(config.t_end / config.dt)) + 1
    outputs = len(kernel_outputs(config.model, spec.metrics))
    if spec.method in ("lhs", "sobol"):
        key = "samples"
    else:
        biggest = max(spec.variables, key=lambda v: len(v.values))
        key = f"variables.{biggest.name}." + ("points" if "points" in table.table("variables").data.get(
            biggest.name, {}) else "values")
    table_bytes = points * (len(spec.columns) + len(spec.variables) + len(spec.scenario_columns)) * 8.0
    kernel_bytes = 2 * (os.cpu_count() or 1) * 8 * outputs * samples * 8.0
    work = points * samples * outputs * max(1, len(spec.scenarios))
    budget.check_memory(kernel_bytes, config.path, "simulation.t_end", f"a sweep batch of {samples:,} time "
                        "samples", "shorten t_end or raise dt")
    if table_bytes > budget.MEMORY or work > WORK_BUDGET:
        raise table.error(key, f"the plan has {points:.4g} designs: {budget.gib(table_bytes)} of results and "
                          f"{work:.3g} output samples to compute, beyond the sweep's budgets of "
                          f"{budget.gib(budget.MEMORY)} and {WORK_BUDGET:.0e} samples (susopt.budget.MEMORY, "
                          "susopt.sweeps.WORK_BUDGET); use fewer designs or split the sweep")


def _check_stability(config, spec: SweepSpec, vtable: Table):
    """Refuse a plan with a design where ``simulation.dt`` is beyond the
    integrator's stability limit, naming the variable that causes it (the
    config's own values are checked by :func:`susopt.config.load`)."""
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
        method = {"rk4": "RK4", "euler": "explicit Euler"}[config.method]
        why = (f"{method} is unstable at every dt there (an undamped mode)" if limit == 0 else
               f"simulation.dt = {config.dt:g} s is beyond {method}'s stability limit {limit:.4g} s "
               f"(fastest mode {hz:.4g} Hz)")
        raise vtable.error(culprit.name, f"at {at}: {why}; narrow the range or use dt < {limit:.4g} s")


# -- evaluation -------------------------------------------------------------------------------
class Sweep:
    """The compiled evaluation of a config's [sweep]: ``evaluate(rows)``
    returns the metric values (n × n_metrics) of designs given as values of
    the sweep variables (n × n_variables), the other parameters at the
    config's values."""

    def __init__(self, config, threads: int | None = None, spec: SweepSpec | None = None, kernel=None):
        self.config = config
        self.spec = spec or section(config)
        model = config.model
        self.simulation = sim = config.simulation(compile=False)
        self.t, self.dt = sim.t, sim.dt
        roles = [_metrics.REGISTRY[m].role for m in self.spec.metrics]
        self.role_outputs = {r: model.roles[r] for r in dict.fromkeys(["displacement", *roles])}
        self.outputs = outputs = kernel_outputs(model, self.spec.metrics)
        index = [[outputs.index(o) for o in names] for names in self.role_outputs.values()]
        self._picks = {r: slice(i[0], i[-1] + 1) if i == list(range(i[0], i[-1] + 1)) else i
                       for r, i in zip(self.role_outputs, index)}  # views where the outputs are adjacent
        threads = max(1, int(threads or os.cpu_count() or 1))
        lanes = int(LANE_BUDGET // (8 * len(outputs) * (sim.n_steps + 1)))
        lanes = max(8, min(MAX_LANES, lanes - lanes % 8))
        if kernel is None or (kernel.threads, kernel.outputs) != (threads, tuple(outputs)):
            kernel = Kernel(model, sim.n_steps, sim.method, outputs, lanes, threads)
        self.kernel = kernel  # shared by the scenarios: each sets its road in stream()
        self.disturbance = sim.disturbance(config.params)
        self.contexts = Contexts(model, config.excitation, model.initial_state, self.kernel.capacity,
                                 config.params)
        self.base = model.param_vector(config.params)
        self.model_vars = [i for i, v in enumerate(self.spec.variables) if not v.name.startswith(ROAD)]
        self.road_vars = [i for i, v in enumerate(self.spec.variables) if v.name.startswith(ROAD)]
        self.columns = [model.param_names.index(self.spec.variables[i].name) for i in self.model_vars]

    @property
    def capacity(self) -> int:
        return self.kernel.capacity

    def params(self, rows: np.ndarray) -> np.ndarray:
        """Full parameter vectors (n × n_p) of designs ``rows``."""
        P = np.tile(self.base, (len(rows), 1))
        P[:, self.columns] = rows[:, self.model_vars]
        return P

    def on_road(self, values) -> "Sweep":
        """This evaluator (same kernel) on the road with the road variables at ``values``."""
        other = copy.copy(self)
        names = [self.spec.variables[i].name for i in self.road_vars]
        other.config = with_road(self.config, names, values)
        other.disturbance = other.config.simulation(compile=False).disturbance(self.config.params)
        other.contexts = self.contexts.on_road(other.config.excitation)
        other.road_vars = []
        return other

    def evaluate(self, rows: np.ndarray) -> np.ndarray:
        """Metric values (n × n_metrics) of the designs ``rows`` (n × n_variables)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.spec.variables))
        return next(self.stream([(0, rows)]))[1] if len(rows) else np.zeros((0, len(self.spec.metrics)))

    def stream(self, chunks):
        """Evaluate ``chunks`` (iterable of (key, rows)), yielding (key, values)
        in order. The kernel works on batch i + 1 in a background thread
        (CasADi releases the GIL) while numpy measures batch i. With road
        variables, each chunk's designs are evaluated in groups of one road
        (the kernel shares the road between the designs of a call)."""
        if self.road_vars:
            yield from self._stream_roads(chunks)
            return
        cap = self.capacity
        self.kernel.set_disturbance(self.disturbance, self.config.model.initial_state, self.dt)
        pending: list = []  # [key, values array, filled count, total]

        def batches():
            buf, owners, held = [], [], 0
            for key, rows in chunks:
                entry = [key, np.empty((len(rows), len(self.spec.metrics))), 0, len(rows)]
                pending.append(entry)
                start = 0
                while start < len(rows):
                    take = min(cap - held, len(rows) - start)
                    buf.append(rows[start:start + take])
                    owners.append((entry, start, take))
                    start += take
                    held += take
                    if held == cap:
                        yield np.vstack(buf), owners
                        buf, owners, held = [], [], 0
                if not len(rows):
                    owners.append((entry, 0, 0))
            if buf:
                yield np.vstack(buf), owners

        with ThreadPoolExecutor(1, thread_name_prefix="susopt-kernel") as pool:
            jobs = iter(batches())
            slot, current = 0, self._submit(pool, next(jobs, None), 0)
            while current is not None:
                future, P, n, owners = current
                slot ^= 1
                current = self._submit(pool, next(jobs, None), slot)
                values = self._measure(future.result(), P, n)
                offset = 0
                for entry, start, take in owners:
                    if take:
                        entry[1][start:start + take] = values[offset:offset + take]
                    entry[2] += take
                    offset += take
                while pending and pending[0][2] == pending[0][3]:
                    key, vals, _, _ = pending.pop(0)
                    yield key, vals

    def _stream_roads(self, chunks):
        for key, rows in chunks:
            values = np.empty((len(rows), len(self.spec.metrics)))
            roads, group = np.unique(rows[:, self.road_vars], axis=0, return_inverse=True)
            for g, road in enumerate(roads):
                sel = np.flatnonzero(group.ravel() == g)
                values[sel] = self.on_road(road).evaluate(rows[sel])
            yield key, values

    def _submit(self, pool, job, slot):
        if job is None:
            return None
        rows, owners = job
        n = len(rows)
        padded = np.vstack([rows, np.repeat(rows[-1:], self.capacity - n, axis=0)]) if n < self.capacity else rows
        P = self.params(padded)
        return (pool.submit(self.kernel, P, slot), P, n, owners)

    def _measure(self, Y: np.ndarray, P: np.ndarray, n: int) -> np.ndarray:
        """The metrics of the first ``n`` designs of a kernel result Y
        (threads, lanes, outputs, N + 1); padding lanes are not measured."""
        final, amplitude = self.contexts(P)
        B = self.kernel.lanes
        results = []
        for tau in range(self.kernel.threads):
            lo = tau * B
            if lo >= n:
                break
            m = min(B, n - lo)
            Yt = Y[tau, :m].transpose(1, 0, 2)  # (outputs, designs, time), a view
            series = {r: Yt[pick] for r, pick in self._picks.items()}
            values = _metrics.evaluate(self.spec.metrics, series, self.t, final[lo:lo + m].T,
                                       amplitude[lo:lo + m].T, self.config.excitation.onset, self.config.band)
            results.append(np.column_stack([values[name] for name in self.spec.metrics]))
        return np.vstack(results)


def sensitivity(spec: SweepSpec, evaluate) -> dict[str, np.ndarray]:
    """Normalised sensitivities d ln(metric) / d ln(parameter) at the
    baseline, by central differences in ln(parameter): the parameter scaled
    by e^±δ (δ = ``sensitivity_step``), (ln m+ − ln m−) / 2δ. NaN where the
    baseline parameter or a metric value is not positive (no logarithm), e.g.
    a settling time of 0. ``evaluate(rows)`` gives the metric values of designs
    (aggregated over the scenarios). Returns the columns of sensitivity.csv:
    one row per (parameter, metric) pair."""
    base = np.array([spec.baseline[v.name] for v in spec.variables])
    d = spec.sensitivity_step
    rows = [base]
    for i in range(len(base)):
        for sign in (1.0, -1.0):
            r = base.copy()
            r[i] = base[i] * np.exp(sign * d)
            rows.append(r)
    values = evaluate(np.array(rows))
    m0, up, down = values[0], values[1::2], values[2::2]
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (np.log(up) - np.log(down)) / (2 * d)
    ok = (base[:, None] > 0) & (up > 0) & (down > 0) & (m0[None] > 0)
    n_v, n_m = len(spec.variables), len(spec.metrics)
    return {"parameter": np.repeat([v.name for v in spec.variables], n_m),
            "metric": np.tile(spec.metrics, n_v), "baseline_parameter": np.repeat(base, n_m),
            "baseline_metric": np.tile(m0, n_v), "sensitivity": np.where(ok, s, np.nan).ravel()}


def sobol_table(values: np.ndarray, spec: SweepSpec) -> dict[str, np.ndarray]:
    """First-order and total Sobol indices with 95 % confidence half-widths
    (:func:`susopt.sampling.sobol_indices`) for every metric (the columns of
    ``values``, in plan order) and variable: the columns of sobol.csv."""
    idx = sobol_indices(values, len(spec.variables), seed=spec.seed)  # (metrics, variables) arrays
    n_v, n_m = len(spec.variables), len(spec.metrics)
    return {"metric": np.repeat(spec.metrics, n_v), "parameter": np.tile([v.name for v in spec.variables], n_m),
            **{k: a.ravel() for k, a in idx.items()}}


# -- result -------------------------------------------------------------------------------------
@dataclass
class SweepResult(Result):
    """What :func:`sweep` computed, in memory; ``save(out)`` writes the CLI's files.

    ``table`` (designs × ``columns``): the variables, the metrics and the
    flags ``wheel_lift_off`` (``max_tire_load_ratio`` > 1) and ``feasible``
    (every [sweep.constraints] limit met), as in sweep.csv. ``best``: column
    -> value of the design with the smallest ``best_metric`` among the
    feasible ones (empty if none); ``nan``: metric -> number of designs with a
    NaN value (a settling time still outside the band at the end).
    """

    name: str
    spec: SweepSpec
    units: dict[str, str]
    table: np.ndarray
    best: dict
    sensitivity_columns: dict
    sobol_columns: dict | None
    nan: dict[str, int]
    config_hash: str
    computed: int
    resumed_chunks: int
    elapsed: float
    workers: int | None
    scheduler: str | None
    lanes: int
    files: list[str] = field(default_factory=list)

    @property
    def columns(self) -> list[str]:
        return self.spec.columns

    @property
    def points(self) -> int:
        return len(self.table)

    @property
    def rate(self) -> float:
        """Designs computed per second (NaN if none were)."""
        return self.computed / self.elapsed if self.elapsed > 0 and self.computed else float("nan")

    def column(self, name: str) -> np.ndarray:
        return self.table[:, self.columns.index(name)]

    def to_frame(self):
        """sweep.csv as a pandas DataFrame (from memory)."""
        import pandas as pd
        frame = pd.DataFrame(self.table, columns=self.columns)
        for flag in ("wheel_lift_off", "feasible"):
            if flag in frame:
                frame[flag] = frame[flag].astype(bool)
        return frame

    @property
    def sensitivity(self):
        """sensitivity.csv as a pandas DataFrame."""
        import pandas as pd
        return pd.DataFrame(self.sensitivity_columns)

    @property
    def sobol(self):
        """sobol.csv as a pandas DataFrame (method sobol), else None."""
        import pandas as pd
        return None if self.sobol_columns is None else pd.DataFrame(self.sobol_columns)

    def summary(self) -> dict:
        """The content of sweep.json."""
        spec = self.spec
        counts = {}
        if spec.lift_off:
            counts["lift_off_designs"] = int(self.column("wheel_lift_off").sum())
        if spec.constraints:
            counts["feasible_designs"] = int(self.column("feasible").sum())
        units = {**{c: self.units[c] for c in self.columns}, "elapsed_s": "s", "designs_per_s": "1/s",
                 **{f"constraints.{m}": self.units[m] for m in spec.constraints}}
        return {"name": self.name, "config_hash": self.config_hash, "method": spec.method,
                "points": self.points, "chunk": spec.chunk, "chunks": -(-self.points // spec.chunk),
                "resumed_chunks": self.resumed_chunks, "computed": self.computed, "elapsed_s": self.elapsed,
                "designs_per_s": self.rate, "workers": self.workers, "scheduler": self.scheduler,
                "lanes": self.lanes, "columns": self.columns, "best_metric": spec.best,
                "constraints": spec.constraints, "best": self.best or None, **counts,
                "scenarios": [{"name": s.name, "weight": s.weight, "params": s.params, "road": s.road}
                              for s in spec.scenarios], "aggregate": spec.aggregate if spec.scenarios else None,
                "nan": self.nan, "units": units}

    def plot(self) -> dict:
        """The figures of :meth:`save` (name -> matplotlib Figure), not saved."""
        from . import sweep_plots
        return sweep_plots.figures(self)

    command = "sweep"

    def _write(self, folder):
        """sweep.csv, sensitivity.csv (sobol.csv), sweep.json and the plots."""
        from . import sweep_plots
        flags = {c for c in ("wheel_lift_off", "feasible") if c in self.columns}
        _write_csv(folder.path("sweep.csv"), self.columns, self.table.T, flags)
        _write_csv(folder.path("sensitivity.csv"), list(self.sensitivity_columns),
                   list(self.sensitivity_columns.values()))
        if self.sobol_columns is not None:
            _write_csv(folder.path("sobol.csv"), list(self.sobol_columns), list(self.sobol_columns.values()))
        folder.json("sweep.json", self.summary())
        for name, fig in sweep_plots.figures(self).items():
            sweep_plots.save(fig, folder.path(f"{name}.png"))
        self.files = list(folder.files)


def _write_csv(path: Path, header: list[str], columns, flags=frozenset()):
    """CSV of ``columns`` (one sequence per header name): floats at full
    precision (shortest round-trip repr), NaN as an empty field, flag columns
    as True/False (what pandas writes), without pandas: 4 times faster than
    ``DataFrame.to_csv`` on a 10,000-design table, and no pandas import."""
    cells = []
    for name, col in zip(header, columns):
        col = np.asarray(col)
        if name in flags:
            cells.append(np.where(col > 0, "True", "False").tolist())
        elif col.dtype.kind == "f":
            cells.append(["" if x != x else repr(x) for x in col.tolist()])
        else:
            cells.append([str(x) for x in col.tolist()])
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        fh.writelines(",".join(row) + "\n" for row in zip(*cells))


def aggregate(spec: SweepSpec, values: np.ndarray) -> np.ndarray:
    """Values (scenarios, designs, metrics) combined over the scenarios:
    ``worst`` the largest (NaN if any is NaN), ``mean`` the weighted mean."""
    if len(values) == 1:
        return values[0]
    if spec.aggregate == "worst":
        return values.max(axis=0)
    w = np.array([s.weight for s in spec.scenarios])
    return np.tensordot(w / w.sum(), values, axes=1)


def _finish(spec: SweepSpec, values: np.ndarray, rows: np.ndarray):
    """The table (rows, aggregated metrics, scenario metrics, flags) from the
    values (scenarios, designs, metrics), the best feasible design and the
    NaN counts of every metric column. Lift-off and the constraints are
    judged in every scenario."""
    agg = aggregate(spec, values)
    columns = [rows, agg] + ([np.hstack(list(values))] if spec.scenarios else [])
    with np.errstate(invalid="ignore"):
        if spec.lift_off:
            columns.append((values[..., spec.metrics.index(LIFT_OFF)] > 1.0).any(axis=0)[:, None])
        feasible = np.ones(agg.shape[0], bool)
        for metric, limit in spec.constraints.items():
            feasible &= (values[..., spec.metrics.index(metric)] <= limit).all(axis=0)
    if spec.constraints:
        columns.append(feasible[:, None])
    table = np.hstack([c.astype(float) for c in columns])
    finite = np.isfinite(agg).all(axis=1)
    score = np.where(feasible & finite, agg[:, spec.metrics.index(spec.best)], np.inf)
    best = {}
    if len(score) and np.isfinite(score).any():
        i = int(np.argmin(score))
        best = {c: (bool(x) if c in ("wheel_lift_off", "feasible") else float(x)) for c, x in zip(spec.columns, table[i])}
    n_v = len(spec.variables)
    metric_columns = spec.metrics + spec.scenario_columns
    nan = {c: int(np.isnan(table[:, n_v + j]).sum()) for j, c in enumerate(metric_columns)}
    return table, best, nan


# -- checkpoint, dask ---------------------------------------------------------------------------
def config_hash(config, spec: SweepSpec) -> str:
    """Hash of everything that determines the computed values."""
    from . import __version__
    exc = config.excitation
    payload = {"version": __version__, "model": config.model.kind, "params": config.params,
               "states": list(config.model.states), "x0": config.model.initial_state.tolist(),
               "excitation": {"type": type(exc).__name__, **asdict(exc)}, "t_end": config.t_end,
               "dt": config.dt, "method": config.method, "band": config.band, "sweep": spec.fingerprint()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:16]


class Checkpoint:
    """A folder of finished chunks (``part_NNNNNN.npy``: the metric values of
    chunk N, exact float64) and ``manifest.json`` (config hash, counts). Parts
    of another config are discarded with a notice. The CLI's folder is
    ``OUT/.sweep-parts`` under the lock of ``--out`` (``susopt.io.claim``)."""

    def __init__(self, folder, digest: str, n_chunks: int, points: int):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        manifest = self.folder / "manifest.json"
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError):
            old = {}
        stale = sorted(self.folder.glob("part_*.npy"))
        if old.get("config_hash") != digest:
            if stale:
                print(f"susopt: sweep: the config changed since the unfinished sweep in {self.folder} "
                      f"(hash {old.get('config_hash')} -> {digest}); discarding its {len(stale)} chunk(s) "
                      "and starting over", file=sys.stderr)
            for part in stale:
                part.unlink()
            io.write_json({"config_hash": digest, "points": points, "chunks": n_chunks}, manifest)

    def part(self, i: int) -> Path:
        return self.folder / f"part_{i:06d}.npy"

    def done(self, i: int, rows: int, metrics: int):
        """Values of finished chunk i, or None (absent or unreadable)."""
        try:
            values = np.load(self.part(i))
        except (OSError, ValueError):
            return None
        return values if values.shape == (rows, metrics) else None

    def save(self, i: int, values: np.ndarray):
        with io.atomic(self.part(i), "wb") as fh:
            np.save(fh, values)


_WORKER = threading.local()  # per worker thread: config hash -> Sweep
_BUILD_LOCK = threading.Lock()  # CasADi graph construction is not thread-safe


def _dask_chunk(text: str, name: str, digest: str, case: int, start: int, stop: int) -> np.ndarray:
    """Dask task: metric values of plan rows [start, stop) of the config ``text``
    in its scenario number ``case``.
    Each worker thread builds (once, under a lock) and keeps its own compiled
    Sweep with one kernel thread."""
    cache = _WORKER.__dict__.setdefault("sweeps", {})
    sweep = cache.get((digest, case))
    if sweep is None:
        from .config import load
        with _BUILD_LOCK:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp, name)
                path.write_text(text)
                config = load(path)
            got = config_hash(config, section(config))
            if got != digest:
                raise RuntimeError(f"worker's susopt computes config hash {got}, client {digest}: "
                                   "install the same susopt version on the workers")
            spec = section(config)
            sweep = cache[digest, case] = Sweep(spec.cases(config)[case][1], threads=1, spec=spec)
    return sweep.evaluate(sweep.spec.plan.rows(start, stop))


def _run_dask(config, scheduler, digest, case, todo, bounds, write):
    """Chunks ``todo`` of scenario ``case`` on the Dask cluster at ``scheduler``; ``write`` each
    result as it arrives (at most two tasks in flight per worker thread)."""
    from distributed import Client, as_completed

    text, name = config.path.read_text(), config.path.name
    with Client(scheduler, timeout="20s") as client:
        slots = max(2, 2 * sum(client.nthreads().values()))
        queue = list(todo)
        running = as_completed()

        def submit(i):
            running.add(client.submit(_dask_chunk, text, name, digest, case, *bounds[i],
                                      key=f"sweep-{digest}-{case}-{i}", pure=False))

        for _ in range(min(slots, len(queue))):
            submit(queue.pop(0))
        for future in running:
            write(int(future.key.rsplit("-", 1)[1]), future.result())
            if queue:
                submit(queue.pop(0))


def dask_available() -> bool:
    """Whether the optional dependency dask.distributed is installed."""
    import importlib.util
    return importlib.util.find_spec("distributed") is not None


# -- the call -----------------------------------------------------------------------------------
def sweep(config, workers: int | None = None, scheduler: str | None = None, checkpoint=None,
          progress: bool = False, stream=None) -> SweepResult:
    """Evaluate the config's [sweep] (a TOML path, a dict of tables or a
    Config) in every scenario and return the :class:`SweepResult`; writes
    nothing unless ``checkpoint`` names a folder to keep finished chunks in
    (a rerun with the same folder resumes).

    ``workers`` kernel threads on this machine (default: all cores);
    ``scheduler`` the address of a Dask distributed scheduler to run the
    chunks on instead; ``progress`` a progress line on ``stream`` (stderr).
    """
    from .config import load
    config = load(config)
    spec = section(config)
    if scheduler and not dask_available():
        raise ModuleNotFoundError("--scheduler needs dask.distributed", name="distributed")
    plan, digest, cases = spec.plan, config_hash(config, spec), spec.cases(config)
    points, n_metrics, n_cases = plan.size, len(spec.metrics), len(cases)
    n_chunks = -(-points // spec.chunk)
    bounds = [(i * spec.chunk, min(points, (i + 1) * spec.chunk)) for i in range(n_chunks)]
    values = np.empty((n_cases, points, n_metrics))  # part k = s · n_chunks + i: chunk i of scenario s
    store = Checkpoint(checkpoint, digest, n_cases * n_chunks, points) if checkpoint is not None else None
    todo = [[] for _ in cases]
    for s in range(n_cases):
        for i, (lo, hi) in enumerate(bounds):
            part = store.done(s * n_chunks + i, hi - lo, n_metrics) if store else None
            if part is None:
                todo[s].append(i)
            else:
                values[s, lo:hi] = part
    evaluators, kernel = [], None
    for _, case in cases:
        evaluators.append(Sweep(case, threads=workers, spec=spec, kernel=kernel))
        kernel = evaluators[-1].kernel
    size = [hi - lo for lo, hi in bounds]
    computed = sum(size[i] for chunks in todo for i in chunks)
    try:
        bar = Progress(n_cases * points, n_cases * points - computed, stream) if progress else None
        t0 = time.perf_counter()
        for s, evaluator in enumerate(evaluators):
            def write(i, chunk_values, s=s):
                lo, hi = bounds[i]
                values[s, lo:hi] = chunk_values
                if store:
                    store.save(s * n_chunks + i, chunk_values)
                if bar:
                    bar.update(hi - lo)

            if scheduler:
                _run_dask(config, scheduler, digest, s, todo[s], bounds, write)
            else:
                for i, chunk_values in evaluator.stream((i, plan.rows(*bounds[i])) for i in todo[s]):
                    write(i, chunk_values)
        elapsed = time.perf_counter() - t0
        if bar:
            bar.close()
    except KeyboardInterrupt:
        if store:
            kept = len(list(store.folder.glob("part_*.npy")))
            print(f"\nsusopt: sweep interrupted: {kept} of {n_cases * n_chunks} chunks are kept in "
                  f"{store.folder}; rerun the same command to resume", file=sys.stderr)
        raise
    table, best, nan = _finish(spec, values, plan.rows(0, points))
    units = {v.name: _road_unit(config, v.name) if v.name.startswith(ROAD) else config.model.param(v.name).unit
             for v in spec.variables}
    units.update({c: _metrics.unit(c.rsplit(".", 1)[-1]) for c in spec.metrics + spec.scenario_columns})
    units.update({"wheel_lift_off": "", "feasible": ""})
    sens = sensitivity(spec, lambda rows: aggregate(spec, np.stack([e.evaluate(rows) for e in evaluators])))
    sobol = sobol_table(aggregate(spec, values), spec) if spec.method == "sobol" else None
    resumed = n_cases * n_chunks - sum(map(len, todo))
    return SweepResult(config.name, spec, units, table, best, sens, sobol, nan, digest, computed,
                       resumed, elapsed, kernel.threads if not scheduler else None, scheduler, kernel.lanes)


class Progress:
    """A one-line progress bar on stderr: done/total, rate and ETA (redrawn at
    most 5 times a second; on a non-terminal only the final line)."""

    def __init__(self, total: int, done: int = 0, stream=None, label: str = "sweep"):
        self.total, self.done, self.start_done, self.label = total, done, done, label
        self.stream = stream or sys.stderr
        self.live = getattr(self.stream, "isatty", lambda: False)() or os.environ.get("SUSOPT_PROGRESS") == "1"
        self.t0 = self.last = time.perf_counter()

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        rate = (self.done - self.start_done) / elapsed if elapsed > 0 else 0.0
        frac = self.done / self.total if self.total else 1.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        bar = "#" * int(24 * frac)
        eta_text = time.strftime("%H:%M:%S", time.gmtime(eta)) if np.isfinite(eta) else "--:--:--"
        return (f"{self.label} [{bar:<24}] {100 * frac:5.1f}% {self.done:,}/{self.total:,} designs "
                f"{rate:,.0f}/s ETA {eta_text}")

    def update(self, n: int):
        self.done += n
        now = time.perf_counter()
        if self.live and (now - self.last > 0.2 or self.done >= self.total):
            self.last = now
            print("\r" + self.line(), end="", file=self.stream, flush=True)

    def close(self):
        print(("\r" if self.live else "") + self.line(), file=self.stream, flush=True)


PLOT_ROWS = 40_000
"""At most this many designs are drawn (a strided sub-grid or a random sample)."""


def plot_rows(spec: SweepSpec, points: int):
    """Indices of the designs to plot (None: all) and, for a grid, the
    values of its strided axes."""
    if points <= PLOT_ROWS or spec.method == "oat":
        return None, None
    if spec.method == "grid":
        shape = spec.plan.shape
        stride = [max(1, int(np.ceil(n / PLOT_ROWS ** (1 / len(shape))))) for n in shape]
        axes = [np.arange(0, n, s) for n, s in zip(shape, stride)]
        keep = np.ravel_multi_index(np.meshgrid(*axes, indexing="ij"), shape).ravel()
        return keep, [np.asarray(v.values)[a] for v, a in zip(spec.variables, axes)]
    return np.sort(np.random.default_rng(0).choice(points, PLOT_ROWS, replace=False)), None


CHECKPOINT = ".sweep-parts"
"""The CLI's checkpoint folder inside --out (removed once the outputs are written)."""


def cli(config, out, args) -> int:
    """``susopt sweep``: compute with a checkpoint in ``OUT/.sweep-parts``, then
    ``result.save(out)`` (the new set replaces the folder, parts included)."""
    if args.workers is not None and args.workers < 1:
        raise ConfigError(config.path, "", f"--workers must be >= 1, got {args.workers}")
    section(config)
    result = sweep(config, workers=args.workers, scheduler=args.scheduler,
                   checkpoint=io.work_folder(out, CHECKPOINT), progress=True)
    result.save(out)
    spec = result.spec
    if result.best:
        text = ", ".join(f"{v.name} = {result.best[v.name]:.6g}" for v in spec.variables)
        print(f"best {spec.best} = {result.best[spec.best]:.6g} at {text}"
              + (" (a wheel lifts off)" if result.best.get("wheel_lift_off") else ""))
    else:
        print(f"no design has a finite {spec.best}" + (" and meets the constraints" if spec.constraints else ""))
    if result.nan.get("settling_time"):
        print(f"susopt: warning: settling_time is NaN for {result.nan['settling_time']} of {result.points} "
              "design(s): still outside the band at the end of the horizon", file=sys.stderr)
    print(f"{result.points} designs ({result.computed} computed, {result.resumed_chunks} chunk(s) resumed) "
          f"in {result.elapsed:.2f} s: {result.rate:,.0f} designs/s", file=sys.stderr)
    print(f"wrote {', '.join(result.files)} in {out}", file=sys.stderr)
    return 0

"""Design scenarios: ``[[tune.scenarios]]`` and ``[[sweep.scenarios]]``, one table and one parser.

A scenario is one case a design must hold in: overrides of the config's
model parameters, overrides of its road (``forcing`` for the sdof model), a
weight for ``aggregate = "mean"`` and — for the tuner — its own limits on
metrics. :func:`declare` registers the table under a job's path,
:func:`parse` reads it into :class:`Scenario` objects, each checked like a
config of its own (parameter checks, the road schema, the integrator's step).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field

from .excitation import FORCING_SCHEMAS, ROAD_SCHEMAS, keys_of, read as read_excitation
from .load import check_horizon, check_resolution, check_stability
from .model import flatten, param_problem, plausibility, unknown_parameter
from .schema import SCHEMAS, Key, Schema, Table, nonnegative, register


def _name(value) -> str | None:
    """letters, digits, _ and -"""
    return None if re.fullmatch(r"[A-Za-z0-9_-]+", value) else \
        f"must be letters, digits, _ or - (it names columns), got {value!r}"


KEYS = (
    Key("name", "str", doc="the scenario's name, unique; it names the scenario's output columns", check=_name),
    Key("weight", default=1.0, doc="weight of the scenario in aggregate = \"mean\"", check=nonnegative),
    Key("params", "table", None, doc="overrides of model parameters (not of a design variable)"),
    Key("road", "table", None, schema="road",
        doc="vehicle models: overrides of [road] keys, checked as [road]; with `kind`, a road of that kind "
            "that keeps the config's values of the keys it shares"),
    Key("forcing", "table", None, schema="forcing", doc="sdof model: overrides of [forcing] keys, as `road`"),
)
"""Keys of every scenario table."""


def declare(job: str, doc: str, *extra: Key) -> Schema:
    """Register ``[[<job>.scenarios]]`` (:data:`KEYS` and the job's ``extra``
    keys) and its ``params`` table."""
    register(f"{job}.scenarios.params", "Model parameter overrides of one scenario.",
             entries=Key("<parameter>", unit="the parameter's", doc="a parameter of the model ([model.params])"))
    return register(f"{job}.scenarios", doc, *KEYS, *extra, array=True)


@dataclass(frozen=True)
class Scenario:
    """One design case: ``params`` overrides the model parameters, ``road``
    the road (or forcing) keys as written, ``excitation`` is the road they
    give; ``weight`` counts in a mean; ``constraints`` (tune) overrides some
    limits in this case. ``config`` is the config of the case (its params and
    road), ``key`` the table's key path (for messages)."""

    name: str
    weight: float = 1.0
    params: dict = field(default_factory=dict)
    road: dict = field(default_factory=dict)
    excitation: object = None
    constraints: dict = field(default_factory=dict)
    config: object = field(default=None, repr=False, compare=False)
    key: str = field(default="", repr=False, compare=False)


def parse(table: Table, config, fixed=(), limit=None, most: int | None = None) -> tuple[Scenario, ...]:
    """The ``scenarios`` array of the job table ``table`` (empty when absent).

    ``fixed``: parameter names a scenario may not override (the design
    variables); ``limit(table, metric)``: reads one per-scenario limit of the
    ``constraints`` table (None: the job's scenarios take none); ``most``: the
    largest number of scenarios."""
    schema_id = table.child("scenarios")
    table.used.add("scenarios")
    raw = table.data.get("scenarios")
    if raw is None:
        return ()
    if not isinstance(raw, list) or not raw or not all(isinstance(item, dict) for item in raw):
        raise table.error("scenarios", f"must be a non-empty array of tables: [[{table.key('scenarios')}]] "
                          "with name, weight, params, road")
    if most is not None and len(raw) > most:
        raise table.error("scenarios", f"{len(raw)} scenarios, at most {most} are accepted")
    out: list[Scenario] = []
    for i, item in enumerate(raw):
        sub = Table(item, table.file, f"{table.key('scenarios')}[{i}]", schema_id)
        out.append(_scenario(sub, config, fixed, limit, [s.name for s in out]))
    return tuple(out)


def _scenario(sub: Table, config, fixed, limit, taken) -> Scenario:
    """One scenario table; ``taken``: the names of the scenarios before it."""
    schema, model = SCHEMAS[sub.schema], config.model
    name = schema.key("name").read(sub)
    if name in taken:
        raise sub.error("name", f"duplicate scenario name {name!r}")
    weight = schema.key("weight").read(sub)
    params = _params(schema.key("params").read(sub), model, fixed)
    road_key = "forcing" if model.kind == "sdof" else "road"
    overrides = schema.key(road_key).read(sub)
    excitation = _excitation(overrides, config, road_key)
    limits = {}
    if limit is not None:
        ctab = schema.key("constraints").read(sub)
        limits = {metric: limit(ctab, metric) for metric in ctab.data}
        ctab.finish()
    sub.finish()
    full = model.param_dict({**config.params, **params})
    found = plausibility(model, full)
    if found is not None:
        where, what, problem = found
        key = f"params.{what}" if what in params else ("params" if where == "params" else "")
        raise sub.error(key, problem if what in params else f"{problem} (in this scenario)")
    check_stability(sub.file, model, full, config.dt, config.method, sub.key("params"))
    check_resolution(sub.file, excitation, config.dt, sub.key(road_key))
    check_horizon(sub.file, excitation, config.t_end, sub.key(f"{road_key}.start"))
    case = dataclasses.replace(config, name=f"{config.name} [{name}]", params=full, excitation=excitation,
                               sections={})
    return Scenario(name, weight, params, dict(overrides.data), excitation, limits, case, sub.path)


def _params(ptab: Table, model, fixed) -> dict[str, float]:
    """The parameter overrides, each a parameter of the model (checked) and not a design variable."""
    entry = SCHEMAS[ptab.schema].entries
    ptab.data = flatten(ptab.data)  # damper.rebound_scale = 1.2 arrives as {"damper": {...}}
    params = {}
    for key in ptab.data:
        if key not in model.param_names:
            raise ptab.error(key, unknown_parameter(model, key))
        if key in fixed:
            raise ptab.error(key, "is a design variable; a scenario cannot fix it")
        params[key] = entry.read(ptab, name=key)
        problem = param_problem(model.param(key), params[key])
        if problem:
            raise ptab.error(key, problem)
    ptab.finish()
    return params


def _excitation(overrides: Table, config, road_key: str):
    """The config's road (or forcing) with the ``overrides`` keys changed; with
    ``kind``, a road of that kind keeping the config's values of the keys it shares.
    Every key is checked by the road schema of its kind."""
    schemas = FORCING_SCHEMAS if road_key == "forcing" else ROAD_SCHEMAS
    base = keys_of(config.excitation, schemas)
    kind = overrides.data.get("kind", base["kind"])
    shared = schemas[kind].names if isinstance(kind, str) and kind in schemas else ()
    merged = {"kind": kind, **{k: v for k, v in base.items() if k in shared}, **overrides.data}
    return read_excitation(Table(merged, overrides.file, overrides.path, overrides.schema), schemas)

"""The identify config: ``[model]``, ``[identify]`` and its sub-tables, and the data.

A config of its own (not :func:`susopt.config.load.load`): the damper component
models are no vehicles and have no road or simulation grid; the time grid is
the record's. The same :class:`susopt.config.load.Table` reader gives the one-line
errors, and the records are read (and checked) when the config is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ...config import inherit
from ...config.model import param_key
from ...config.schema import SCHEMAS, Derived, Key, Table, nonnegative, positive, register
from ...errors import hint
from .data import Channel, Record, read_record, sample_bytes
from .lsq import EstimatedParameter
from .systems import KINDS, System, build

FILE = "identify"
"""Config family of the identify configs in the schema registry (ids ``identify:<path>``)."""


def _nonzero(value):
    """nonzero"""
    return None if value != 0 else "must be nonzero (it converts the column to SI)"


register("", "Top level of an identify config: its name, the model and the record.",
         Key("name", "str", Derived("the file stem"), doc="label of the run in titles and outputs (never inherited)"),
         Key("extends", "str", None, doc="an identify config this one inherits, relative to this file: tables "
             "merged key by key, this file's values winning, lists replaced whole "
             "([Configuration](configuration.md#inheritance))"),
         Key("model", "table", doc="the identified model"),
         Key("identify", "table", doc="the record, its channels, the estimated parameters, the fit"), file=FILE)
register("model", "The identified model: a damper component model or a vehicle model ([Identification](identify.md)).",
         Key("kind", "str", doc="the model", choices=KINDS),
         Key("params", "table", None, doc="initial values of the estimated parameters, values of the fixed ones"),
         file=FILE)
register("model.params", "Parameter values in SI units; the keys depend on [model] kind.", file=FILE)
for _kind in KINDS:
    register(f"model.params.{_kind}", f"Parameters of the {_kind} model.",
             *(param_key(q) for q in build(_kind).params),
             base=f"{FILE}:model.params", variant=f'kind = "{_kind}"', file=FILE)
IDENTIFY = register(
    "identify", "Identification from a measured record ([Identification](identify.md)).",
    Key("data", "str", doc="CSV record with a header row, relative to the config file"),
    Key("time", "str", "t", doc="column of time (s), strictly increasing"),
    Key("window", "list[float]", None, unit="s", doc="[start, end] of the fitted part (default: all)"),
    Key("warmup", default=0.0, unit="s", doc="simulated before the window, not fitted", check=nonnegative),
    Key("segments", "int", 1, doc="multiple shooting pieces (1: single shooting)", check=positive),
    Key("continuity_weight", default=1.0, doc="weight of the multiple shooting continuity residuals",
        check=positive),
    Key("starts", "int", 1, doc="start points: the initial values, then Latin-hypercube points of the box",
        check=positive),
    Key("seed", "int", 0, doc="seed of the Latin-hypercube start points", check=nonnegative),
    Key("max_iterations", "int", 100, doc="Levenberg-Marquardt iterations per start", check=positive),
    Key("ftol", default=1e-8, doc="relative change of the cost for convergence", check=positive),
    Key("xtol", default=1e-8, doc="relative step of the scaled parameters for convergence", check=positive),
    Key("lags", "int", 20, doc="residual autocorrelation lags of the whiteness check", check=positive),
    Key("covariance", "str", "scaled", doc="scaled: s^2 = SSR/(n - p); absolute: s^2 = 1 (weights exact 1/sigma)",
        choices=("scaled", "absolute")),
    Key("inputs", "table", doc="the measured inputs of the model"),
    Key("outputs", "table", doc="the measured outputs, at least one"),
    Key("variables", "table", doc="the estimated parameters and their bounds"),
    Key("validation", "table", None, doc="a second record (or window) never used for fitting"),
    file=FILE)
_COLUMN = Key("column", "str", doc="the column of the record")
_SCALE = Key("scale", default=1.0, doc="factor to SI units", check=_nonzero)
register("identify.inputs", "Measured inputs: damper models displacement, velocity (optional: else the rate of "
         "the displacement), voltage; vehicle models the road heights and actuator forces.",
         entries=Key("<input>", "str|table", doc="a column name, or {column, scale}"), file=FILE)
register("identify.inputs.<input>", "One measured input.", _COLUMN, _SCALE, file=FILE)
register("identify.outputs", "Measured outputs: any output of the model (damper models: force).",
         entries=Key("<output>", "str|table", doc="a column name, or {column, scale, weight}"), file=FILE)
register("identify.outputs.<output>", "One measured output.", _COLUMN, _SCALE,
         Key("weight", default=1.0, doc="weight of its residuals (1/sigma for exact weights)", check=positive),
         file=FILE)
register("identify.variables", "The estimated parameters: name = [lower, upper] in SI, containing the initial value.",
         entries=Key("<parameter>", "list[float]", unit="the parameter's", doc="a parameter of the model"), file=FILE)
register("identify.validation", "A validation record: the same channels on another file or window.",
         Key("data", "str", Derived("the fitted record's file"), doc="CSV record, relative to the config file"),
         Key("time", "str", Derived("[identify] time"), doc="column of time (s)"),
         Key("window", "list[float]", None, unit="s", doc="[start, end] of the validated part (default: all)"),
         Key("warmup", default=Derived("[identify] warmup"), unit="s", doc="simulated before the window",
             check=nonnegative), file=FILE)
FILE_KEYS = ("identify.data", "identify.validation.data")
"""Keys naming files relative to the config file (kept pointing at the same file
when written in a base config in another folder)."""
OPTIONS = ("warmup", "segments", "continuity_weight", "starts", "seed", "max_iterations", "ftol", "xtol", "lags")
"""Estimator options of ``[identify]`` passed to the estimator."""


@dataclass
class IdentifyConfig:
    """A validated identify config with its records read."""

    path: Path
    name: str
    system: System
    params: dict[str, float]
    inputs: list[Channel]
    outputs: list[Channel]
    variables: list[EstimatedParameter]
    record: Record
    validation: Record | None
    options: dict = field(default_factory=dict)
    covariance: str = "scaled"
    source: inherit.Source | None = None
    """The tables as read, merged over the configs it extends."""

    @property
    def stem(self) -> str:
        return self.path.stem

    @property
    def files(self) -> tuple[Path, ...]:
        """The config file and the files it extends, nearest first (``extends``)."""
        return self.source.files if self.source is not None else (self.path,)


def load(source) -> IdentifyConfig:
    """Read ``source`` (a TOML path, or a dict of tables read relative to the
    working directory), merged over the configs it ``extends``
    (:mod:`susopt.config.inherit`, the reader of every config); raise
    :class:`ConfigError` naming the file that wrote the key, and the key."""
    merged = inherit.read(source)
    merged.rebase(FILE_KEYS)
    with merged.errors():
        config = parse(merged.data, merged.path, merged.folder)
    config.source = merged
    return config


def _channels(table: Table, allowed, required, role: str, weights: bool) -> list[Channel]:
    out = []
    for name in table.data:
        if name not in allowed:
            raise table.error(name, f"unknown {role}{hint(name, allowed)}")
        value = table.data[name]
        if isinstance(value, str):
            table.used.add(name)
            out.append(Channel(name, value, key=table.key(name)))
            continue
        sub = table.table(name)
        schema = SCHEMAS[sub.schema]
        ch = Channel(name, schema.key("column").read(sub), schema.key("scale").read(sub),
                     schema.key("weight").read(sub) if weights else 1.0, key=sub.key("column"))
        sub.finish()
        out.append(ch)
    missing = [n for n in required if n not in table.data]
    if missing:
        raise table.error(missing[0], "missing (required)")
    return out


def parse(data: dict, path: Path, base: Path) -> IdentifyConfig:
    top = Table(data, path, schema=f"{FILE}:")
    name = SCHEMAS[top.schema].key("name").read(top, default=path.stem)
    kind, system, params = _model(SCHEMAS[top.schema].key("model").read(top))
    ident = SCHEMAS[top.schema].key("identify").read(top)
    options = {k: IDENTIFY.key(k).read(ident) for k in OPTIONS}
    covariance = IDENTIFY.key("covariance").read(ident)
    required_inputs = [n for n in system.inputs if n not in system.optional]
    inputs = _channels(IDENTIFY.key("inputs").read(ident), system.inputs, required_inputs, "input", False)
    outputs = _channels(IDENTIFY.key("outputs").read(ident), system.output_names, [], "output", True)
    if not outputs:
        raise ident.error("outputs", "needs at least one measured output, e.g. force = { column = \"F\" }")
    if not any(c.name == "velocity" for c in inputs) and "velocity" in system.inputs:
        system = build(kind, measured_velocity=False)
    variables = _variables(IDENTIFY.key("variables").read(ident), kind, system, params)

    time = IDENTIFY.key("time").read(ident)
    window = _window(ident)
    data_file = base / IDENTIFY.key("data").read(ident)
    n_states = system.x.numel()
    record = read_record(data_file, path, time, inputs, outputs, window, options["warmup"], len(variables),
                         ident.key("data"), ident.key("window"),
                         sample_bytes(n_states, len(outputs), len(variables), options["segments"]))
    validation = None
    if "validation" in ident:
        vt = IDENTIFY.key("validation").read(ident)
        keys = SCHEMAS[vt.schema]
        vfile = base / keys.key("data").read(vt, default=str(data_file.relative_to(base))
                                             if data_file.is_relative_to(base) else str(data_file))
        validation = read_record(vfile, path, keys.key("time").read(vt, default=time), inputs, outputs,
                                 _window(vt), keys.key("warmup").read(vt, default=options["warmup"]), 0,
                                 vt.key("data"), vt.key("window"), sample_bytes(n_states, len(outputs), 0))
        vt.finish()
    ident.finish()
    top.finish()
    return IdentifyConfig(path, name, system, params, inputs, outputs, variables, record, validation,
                          options, covariance)


def _model(model: Table) -> tuple[str, System, dict[str, float]]:
    """The ``[model]`` table: the system kind, the system and its parameter
    values (defaults where not given)."""
    kind = SCHEMAS[model.schema].key("kind").read(model)
    system = build(kind)
    ptable = SCHEMAS[model.schema].key("params").read(model)
    ptable.schema = f"{FILE}:model.params.{kind}"
    params = system.defaults
    for key in ptable.data:
        if key in params:
            params[key] = ptable.get(key)
            problem = system.param(key).check(params[key])
            if problem:
                raise ptable.error(key, problem)
    ptable.finish(system.param_names)
    model.finish()
    return kind, system, params


def _variables(vtable: Table, kind: str, system: System, params) -> list[EstimatedParameter]:
    """``[identify.variables]``: name = [lower, upper] (SI), containing the initial value."""
    bounds_key = SCHEMAS[vtable.schema].entries
    variables = []
    for key in vtable.data:
        if key not in params:
            raise vtable.error(key, f"{kind} has no parameter {key!r}{hint(key, system.param_names)}")
        bounds = bounds_key.read(vtable, name=key)
        if len(bounds) != 2 or not bounds[0] < bounds[1]:
            raise vtable.error(key, f"must be [lower, upper] with lower < upper (SI), got {vtable.data[key]!r}")
        lo, hi = bounds
        if not lo <= params[key] <= hi:
            raise vtable.error(key, f"the initial value {params[key]!r} (model.params or the default) is "
                               f"outside [{lo!r}, {hi!r}]")
        variables.append(EstimatedParameter(key, lo, hi))
    vtable.finish()
    if not variables:
        raise vtable.error("", "needs at least one parameter to estimate, e.g. c0a = [50.0, 1.0e5]")
    return variables


def _window(table: Table):
    if "window" not in table:
        return None
    w = SCHEMAS[table.schema].key("window").read(table)
    if len(w) != 2 or not w[0] <= w[1]:
        raise table.error("window", f"must be [start, end] in s with start <= end, got {table.data['window']!r}")
    return w[0], w[1]

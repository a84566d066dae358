"""TOML configs: loading, validation with one-line errors, typed objects.

:func:`load` reads the tables every command shares — ``name``, ``[model]``,
``[road]`` (or ``[forcing]`` for the sdof model), ``[simulation]``,
``[metrics]`` — through the :mod:`susopt.config.schema` reader and returns a
:class:`Config`. The tables of the jobs (``[tune]``, ``[sweep]``,
``[controllers]``) are parsed by the job that uses them (:meth:`Config.section`),
which declares their schemas too: this module imports no job module, so data flows
one way (config -> model -> rollout -> job -> result -> files).
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import ConfigError
from ..excitation import roads
from ..models import Model
from ..sim.integrate import LABELS, METHODS, stability_limit
from . import budget, inherit, model as model_table
from .excitation import FORCING_SCHEMAS, ROAD_SCHEMAS, read as read_excitation
from .schema import Derived, Key, Table, interval, positive, register

JOB_SECTIONS = ("controllers", "tune", "sweep")
"""Top-level tables read by the jobs (names only: their parsers, and their
schemas, live with the jobs)."""

MIN_SAMPLES_PER_FEATURE = 20
"""A road feature (bump, sine period) must span at least this many steps."""

SIMULATION = register(
    "simulation", "The time grid of every run. The step is checked against the integrator's stability "
    "limit for the model's fastest mode and against the road: a bump or sine period must span at least "
    f"{MIN_SAMPLES_PER_FEATURE} steps.",
    Key("t_end", default=5.0, unit="s", doc="simulated time", check=positive),
    Key("dt", default=1e-3, unit="s", doc="fixed step of the integrator", check=positive),
    Key("method", "str", "rk4", doc="integrator: classical Runge-Kutta 4 or explicit Euler", choices=METHODS))
METRICS = register(
    "metrics", "Options of the metric definitions ([Metrics](metrics.md)).",
    Key("band", default=0.02, doc="settling band as a fraction of the reference amplitude A",
        check=interval(0, 1, "between 0 and 1 (a fraction)", low_open=True, high_open=True)))
TOP = register(
    "", "Top level of a config file: its name and tables.",
    Key("name", "str", Derived("the file stem"), doc="label of the run in titles and outputs (never inherited)"),
    Key("extends", "str", None, doc="a config this one inherits, relative to this file: tables merged key by "
        "key, this file's values winning, lists replaced whole ([Configuration](configuration.md#inheritance))"),
    Key("model", "table", doc="the model"),
    Key("road", "table", None, doc="vehicle models: the road under the wheels (default: none)"),
    Key("forcing", "table", None, doc="sdof model: the applied force (default: none)"),
    Key("simulation", "table", None, doc="time grid and integrator"),
    Key("metrics", "table", None, doc="metric options"),
    Key("tune", "table", None, doc="`susopt tune`: design variables, objective and limits ([Tuning](tune.md))"),
    Key("sweep", "table", None, doc="`susopt sweep`: the design plan ([Sweeps](sweep.md))"),
    Key("controllers", "table", None, doc="`susopt control` and `susopt export`: the controllers to compare"))


@dataclass
class Config:
    """A validated config: the model with its parameter values, the
    excitation, the time grid, the raw job tables (``tables``) and the ones
    parsed so far (``sections``, see :meth:`section`). ``source``: the tables as
    read, merged over the configs it extends (:class:`susopt.config.inherit.Source`)."""

    path: Path
    name: str
    model: Model
    params: dict[str, float]
    excitation: roads.Excitation
    t_end: float
    dt: float
    method: str
    band: float = METRICS.key("band").default
    sections: dict[str, Any] = field(default_factory=dict)
    tables: dict[str, dict] = field(default_factory=dict)
    source: inherit.Source | None = None

    @property
    def stem(self) -> str:
        return self.path.stem

    @property
    def files(self) -> tuple[Path, ...]:
        """The config file and the files it extends, nearest first (``extends``)."""
        return self.source.files if self.source is not None else (self.path,)

    def section(self, name: str, parse: Callable[[Table, "Config"], Any], required: str | None = None):
        """The ``[name]`` table parsed by ``parse(table, config)`` (once; cached in
        ``sections``), or None when the file has no such table. ``required``:
        the command that needs it (then a missing table is an error)."""
        if name not in self.sections:
            if name not in self.tables:
                if required:
                    raise ConfigError(self.path, name, f"missing table (required by {required})")
                return None
            with self.source.errors() if self.source is not None else nullcontext():
                self.sections[name] = parse(Table(self.tables[name], self.path, name), self)
        return self.sections[name]

    def simulation(self, method: str | None = None, dt: float | None = None, compile: bool = True):
        """The :class:`susopt.sim.simulation.Simulation` this config describes, its
        base parameters the config's (``params``): ``simulation().run(overrides)``
        overrides them (optionally on another ``method`` or step ``dt``)."""
        from ..sim.simulation import Simulation
        return Simulation(self.model, self.excitation, self.t_end, dt or self.dt,
                          method or self.method, compile=compile, params=self.params)


FILE_KEYS = ("controllers.*.params",)
"""Keys whose values are file names relative to the config file (kept pointing
at the same file when written in a base in another folder)."""


def load(source) -> Config:
    """Read and validate a config: a TOML file path, a dict of the same tables
    (its ``path`` is ``<dict>``; an ``extends`` relative to the working directory),
    or a :class:`Config` (returned as is). A config that ``extends`` another is
    merged over it first (:mod:`susopt.config.inherit`). Raises
    :class:`ConfigError` with a one-line message naming the file that wrote the key."""
    if isinstance(source, Config):
        return source
    merged = inherit.read(source)
    merged.rebase(FILE_KEYS)
    with merged.errors():
        return _parse(merged)


def _parse(source: inherit.Source) -> Config:
    """The :class:`Config` of the merged tables ``source``."""
    path, data = source.path, source.data
    top = Table(data, path)
    name = TOP.key("name").read(top, default=path.stem) or path.stem  # an empty name too
    model, params = model_table.read(TOP.key("model").read(top))

    sim = TOP.key("simulation").read(top)
    t_end, dt, method = (SIMULATION.key(k).read(sim) for k in ("t_end", "dt", "method"))
    sim.finish()
    if t_end <= dt:
        raise sim.error("t_end", f"must be greater than dt = {dt!r} s, got {t_end!r}")
    budget.check_steps(t_end, dt, path)
    band = METRICS.read(TOP.key("metrics").read(top))["band"]

    if model.kind == "sdof":
        if "road" in data:
            raise top.error("road", "the sdof model takes [forcing] (a force in N), not [road]")
        excitation = read_excitation(TOP.key("forcing").read(top), FORCING_SCHEMAS)
    else:
        if "forcing" in data:
            raise top.error("forcing", f"the {model.kind} model takes [road], not [forcing]")
        excitation = read_excitation(TOP.key("road").read(top), ROAD_SCHEMAS)
    check_horizon(path, excitation, t_end, f"{'forcing' if model.kind == 'sdof' else 'road'}.start")

    check_step(path, model, params, excitation, dt, method)
    top.finish(JOB_SECTIONS)  # job tables absent from this file are still valid names
    tables = {k: data[k] for k in JOB_SECTIONS if k in data}
    for key, value in tables.items():
        if not isinstance(value, dict):
            raise top.error(key, f"must be a table, got {type(value).__name__}")
    return Config(path, name, model, params, excitation, t_end, dt, method, band, tables=tables, source=source)


def check_horizon(path, excitation, t_end: float, key: str) -> None:
    """Refuse an excitation that begins at or after ``t_end``: it would never be
    seen (an all-zero response reported as a result)."""
    if excitation.kind != "none" and excitation.onset >= t_end:
        raise ConfigError(path, key, f"the excitation starts at {excitation.onset:g} s, "
                          f"not before the end of the simulation (t_end = {t_end:g} s)")


def check_step(path, model: Model, params, excitation, dt: float, method: str, key: str = "simulation.dt"):
    """Refuse a dt beyond the method's stability limit or too coarse for the road."""
    check_stability(path, model, params, dt, method, key)
    check_resolution(path, excitation, dt, key)


def check_stability(path, model: Model, params, dt: float, method: str, key: str = "simulation.dt"):
    """Refuse a dt beyond the method's stability limit for the model's fastest mode at ``params``."""
    eigs = model.eigenvalues(params)
    limit = stability_limit(eigs, method)
    if dt > limit:
        fastest = max(eigs, key=abs)
        label = LABELS[method]
        if limit == 0.0:
            problem = (f"{label} is unstable at every dt for this model (an undamped mode); "
                       "use method = \"rk4\"")
        else:
            problem = (f"dt = {dt:g} s is beyond {label}'s stability limit {limit:.4g} s for the "
                       f"model's fastest mode ({abs(fastest) / (2 * np.pi):.3g} Hz); use dt < {limit:.4g} s")
        raise ConfigError(path, key, problem)


def check_resolution(path, excitation, dt: float, key: str = "simulation.dt"):
    """Refuse a dt with fewer than :data:`MIN_SAMPLES_PER_FEATURE` steps across a bump or sine period."""
    feature = excitation.feature_time
    if feature is not None and feature / dt < MIN_SAMPLES_PER_FEATURE:
        what = "sine period" if excitation.kind == "sine" else "bump"
        raise ConfigError(path, key,
                          f"dt = {dt:g} s gives {feature / dt:.3g} samples across the {what} "
                          f"({feature:g} s); at least {MIN_SAMPLES_PER_FEATURE} are needed: use "
                          f"dt <= {feature / MIN_SAMPLES_PER_FEATURE:g} s")

"""Parameter spreads: ``[tune.uncertainty]`` and ``[sweep.uncertainty]``, one table and one parser.

```toml
[tune.uncertainty]
sprung_mass = { std = "15%" }         # normal: a percentage of the value in the design evaluated
damping = { std = 50.0 }              # normal: absolute, the parameter's unit
tire_stiffness = { range = [150000.0, 170000.0] }   # uniform
from = "results/id/identified.json"   # identified estimates, robust standard errors, correlation
samples = 10000                       # Monte-Carlo samples
seed = 1
```

:func:`declare` registers the table under a job's path, :func:`read` parses
it into an :class:`Uncertainty` (a :class:`susopt.analysis.uncertainty.Population`
with the sample count and seed). Every uncertain parameter is a parameter of
the model (element scales included, ``damper.rebound_scale``), not a derived
one and not one that moves the road input. A design variable (``design``)
takes a normal spread only (it is the spread about the design's value); with
``from =`` it is not sampled (the design sets it), the other identified
parameters keep their estimates, robust standard errors and correlations (the
marginal of the identified normal). Before any work the samples are drawn at
the given designs (the config's values and the corners of a tune's design box)
and refused when one is inadmissible (a negative mass) or beyond the
integrator's stability limit.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.uncertainty import Population, Spread
from ..errors import hint
from .schema import SCHEMAS, Key, Schema, Table, interval, join_dotted, register

MAX_SAMPLES = 1_000_000
"""Most Monte-Carlo samples (each is a simulation per design checked)."""
SAMPLE_STEPS = 2e10
"""Most integration steps of one Monte-Carlo check: samples × time steps × designs
(about ten minutes of the sweep kernel on two cores)."""


def _percent(value) -> float:
    """N of a string "N%" (NaN when it is not one)."""
    text = value.strip()
    try:
        return float(text[:-1]) if text.endswith("%") else math.nan
    except ValueError:
        return math.nan


def positive_or_percent(value) -> str | None:
    """A number > 0 or a percentage "N%" with N > 0."""
    if isinstance(value, str):
        ok = math.isfinite(_percent(value)) and _percent(value) > 0
    else:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    return None if ok else f"must be a number > 0 or a percentage \"N%\" with N > 0, got {value!r}"


positive_or_percent.text = "> 0: a number (absolute) or \"N%\" (of the value in the design evaluated)"


def declare(job: str, doc: str) -> Schema:
    """Register ``[<job>.uncertainty]`` and its parameter tables."""
    register(f"{job}.uncertainty.<parameter>", "The spread of one uncertain parameter: `std` (normal) or "
             "`range` (uniform), one of them.",
             Key("std", "float|str", None, unit="the parameter's, or %", check=positive_or_percent,
                 doc="normal: the standard deviation, absolute (30.0) or a percentage (\"15%\") of the "
                     "parameter's value in the design evaluated (for a tuned variable: of the tuned value for "
                     "the tuned design, of the baseline value for the baseline)"),
             Key("range", "list[float]", None, unit="the parameter's",
                 doc="uniform: [low, high], low < high, both admissible values of the parameter (not for a "
                     "design variable)"))
    return register(
        f"{job}.uncertainty", doc,
        Key("from", "str", None, doc="an identified.json of `susopt identify` (relative to this file): its "
            "estimates, robust standard errors and correlation (`uncertainty` block) as correlated normals; a "
            "design variable among them is not sampled"),
        Key("samples", "int", 10_000, doc="Monte-Carlo samples (seeded)",
            check=interval(2, MAX_SAMPLES, f"between 2 and {MAX_SAMPLES}")),
        Key("seed", "int", 0, doc="seed of the samples (numpy.random.default_rng)"),
        entries=Key("<parameter>", "table", doc="a model parameter (element scales too, "
                    "\"damper.rebound_scale\"): { std = ... } or { range = [low, high] }"))


@dataclass(frozen=True)
class Uncertainty:
    """A parsed uncertainty table: the ``population`` (spreads, correlation),
    the Monte-Carlo ``samples`` and ``seed``, the identified file read
    (``identified``, or None) and the table's key path ``key`` (messages)."""

    population: Population
    samples: int
    seed: int
    identified: str | None = None
    key: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return self.population.names

    def summary(self) -> dict:
        """The spreads as result.json reports them."""
        return {"samples": self.samples, "seed": self.seed, "from": self.identified,
                "parameters": {s.name: s.describe() for s in self.population.spreads},
                "correlation": {a: {b: float(self.population.correlation[i, j]) for j, b in enumerate(self.names)}
                                for i, a in enumerate(self.names)}}


def read(table: Table, config, design=(), designs=(), runs: int = 1) -> Uncertainty | None:
    """The ``uncertainty`` table of the job table ``table`` (None when absent).

    ``design``: the names of the design variables; ``designs``: parameter
    overrides of the config's values at which every sample must be
    admissible and stable (default: the config's values); ``runs``: designs
    the Monte-Carlo check simulates (its work budget)."""
    if "uncertainty" not in table:
        table.used.add("uncertainty")
        return None
    sub = table.table("uncertainty")
    schema = SCHEMAS[sub.schema]
    samples, seed = schema.key("samples").read(sub), schema.key("seed").read(sub)
    identified = schema.key("from").read(sub)
    sub.data = join_dotted(sub.data, config.model.param_names)
    declared = [_spread(sub, name, config, design) for name in sub.data if name not in schema.names]
    spreads, correlation = list(declared), np.eye(len(declared))
    if identified is not None:
        extra, block = _identified(sub, identified, config, design, [s.name for s in declared])
        spreads += extra
        correlation = _blocks(correlation, block)
    sub.finish()
    if not spreads:
        raise sub.error("", "names no uncertain parameter (a parameter = { std = ... } or { range = [...] }, "
                        "or from = \"identified.json\")")
    try:
        population = Population(tuple(spreads), correlation, identified or "")
    except np.linalg.LinAlgError:
        raise sub.error("from", "the identified correlation of the sampled parameters is not positive definite "
                        "(a nearly exact dependence: fix one of them in the identification)") from None
    out = Uncertainty(population, samples, seed, identified, sub.path)
    _check_budget(sub, config, samples, runs)
    for values in designs or ({},):
        check_samples(sub, config, population, {**config.params, **values}, samples, seed)
    return out


def _spread(sub: Table, name: str, config, design) -> Spread:
    """One declared ``name = { std = ... }`` or ``{ range = [low, high] }``."""
    model = config.model
    if name not in model.param_names:
        raise sub.error(name, f"unknown {model.kind} parameter{hint(name, model.param_names)}")
    _check_parameter(sub, name, config)
    t = sub.table(name)
    schema = SCHEMAS[t.schema]
    given = [k for k in ("std", "range") if k in t]
    if len(given) != 1:
        raise t.error("", "takes one of std (normal) or range (uniform)" + (", not both" if given else ""))
    if given == ["range"]:
        if name in design:
            raise t.error("range", f"{name} is a design variable: the design sets its value; give its tolerance "
                          "as std (absolute or \"N%\" of the design's value)")
        low, high = _range(t, schema, model.param(name))
        t.finish()
        return Spread(name, "uniform", low=low, high=high)
    t.used.add("std")
    std, relative = _std(t, t.data["std"])
    t.finish()
    return Spread(name, "normal", std=std, relative=relative)


def _std(t: Table, value) -> tuple[float, float]:
    """(absolute, relative) standard deviation of ``std`` (a number or "N%")."""
    problem = positive_or_percent(value)
    if problem:
        raise t.error("std", problem)
    return (0.0, _percent(value) / 100.0) if isinstance(value, str) else (float(value), 0.0)


def _range(t: Table, schema, param) -> tuple[float, float]:
    """[low, high] of a uniform spread, low < high, both admissible."""
    bounds = schema.key("range").read(t)
    if len(bounds) != 2 or not bounds[0] < bounds[1]:
        raise t.error("range", f"must be [low, high] with low < high, got {bounds!r}")
    for value in bounds:
        problem = param.check(value)
        if problem:
            raise t.error("range", f"{value!r}: {problem}")
    return float(bounds[0]), float(bounds[1])


def _check_parameter(sub: Table, name: str, config) -> None:
    """Refuse a derived parameter and one that moves the road input (the
    kernel and the NLP share one road between the samples)."""
    model = config.model
    if model.param(name).minimum == "derived":
        raise sub.error(name, model.param(name).check(config.params[name]))
    if model.excitation_samples is None:
        return
    t = np.linspace(0.0, config.t_end, 257)
    base = model.excitation_samples(config.excitation, t, config.params)
    moved = model.excitation_samples(config.excitation, t, {**config.params, name: 1.1 * config.params[name] + 0.1})
    if not np.allclose(base, moved, rtol=0, atol=1e-12):
        raise sub.error(name, "changes the road input (a wheelbase delay); it cannot be uncertain here")


def _identified(sub: Table, file: str, config, design, declared) -> tuple[list[Spread], np.ndarray]:
    """The spreads and correlation block of the ``uncertainty`` block of an identified.json."""
    block = _load_identified(sub, file)
    parameters, correlation = block["parameters"], block["correlation"]
    names = [n for n in parameters if n not in design]
    model = config.model
    for name in names:
        if name not in model.param_names:
            raise sub.error("from", f"{file}: {name!r} is not a {config.model.kind} parameter"
                            f"{hint(name, model.param_names)}")
        if name in declared:
            raise sub.error(name, f"is declared here and identified in {file}; give it in one place")
        _check_parameter(sub, name, config)
    spreads = []
    for name in names:
        entry = parameters[name]
        value, std = entry.get("value") if isinstance(entry, dict) else None, \
            entry.get("std_error") if isinstance(entry, dict) else None
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (value, std)):
            raise sub.error("from", f"{file}: {name} has no finite estimate and standard error (an infinite "
                            "variance: a null direction of the identification); fix it there")
        if std <= 0:
            raise sub.error("from", f"{file}: the standard error of {name} is {std!r}; it must be > 0")
        spreads.append(Spread(name, "normal", std=float(std), mean=float(value)))
    try:
        C = np.array([[float(correlation[a][b]) for b in names] for a in names])
    except (KeyError, TypeError, ValueError):
        raise sub.error("from", f"{file}: uncertainty.correlation does not hold every pair of "
                        f"{', '.join(names)}") from None
    if not np.all(np.isfinite(C)):
        raise sub.error("from", f"{file}: the correlation of the sampled parameters is not finite")
    return spreads, C


def _load_identified(sub: Table, file: str) -> dict:
    """The ``uncertainty`` block of the identified.json ``file`` (relative to the config's folder)."""
    path = Path(sub.file).parent / file
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise sub.error("from", f"no such file {str(path)!r}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise sub.error("from", f"cannot read {str(path)!r}: {exc}") from None
    block = data.get("uncertainty") if isinstance(data, dict) else None
    if not (isinstance(block, dict) and isinstance(block.get("parameters"), dict)
            and isinstance(block.get("correlation"), dict)):
        raise sub.error("from", f"{path.name} has no uncertainty block with parameters and correlation "
                        "(written by `susopt identify`)")
    return block


def _blocks(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The block-diagonal matrix of ``a`` and ``b``."""
    out = np.zeros((len(a) + len(b),) * 2)
    out[:len(a), :len(a)], out[len(a):, len(a):] = a, b
    return out


def _check_budget(sub: Table, config, samples: int, designs: int) -> None:
    steps = samples * round(config.t_end / config.dt) * designs
    if steps > SAMPLE_STEPS:
        raise sub.error("samples", f"{samples} samples x {round(config.t_end / config.dt)} time steps x {designs} "
                        f"designs = {steps:.3g} integration steps, beyond the budget of {SAMPLE_STEPS:.3g}")


def check_samples(sub: Table, config, population: Population, design: dict, samples: int, seed: int) -> None:
    """Refuse a spread whose samples at ``design`` (a full parameter dict)
    leave the parameter's admissible values, or make the integrator unstable
    at the config's step (naming the parameter)."""
    model = config.model
    values = population.sample(design, samples, seed)
    for j, spread in enumerate(population.spreads):
        check = model.param(spread.name).check
        extremes = [v for v in (values[:, j].min(), values[:, j].max()) if check(v)]  # admissible: an interval
        if extremes:
            count = sum(bool(check(v)) for v in values[:, j])
            where = "from" if spread.mean is not None else spread.name
            raise sub.error(where, f"{count} of {samples} samples of {spread.name} are inadmissible ("
                            f"{check(extremes[0])}) at {spread.name} = {design[spread.name]:g}; narrow the spread")
    unstable = _unstable(config, population, design, values)
    if unstable is not None:
        i, limit, hz = unstable
        at = ", ".join(f"{n} = {v:.6g}" for n, v in zip(population.names, values[i]))
        raise sub.error(population.names[0], f"the sample at {at} is unstable at simulation.dt = {config.dt:g} s "
                        f"(stability limit {limit:.4g} s, fastest mode {hz:.4g} Hz); narrow the spread or use a "
                        "smaller dt")


def _unstable(config, population: Population, design: dict, values: np.ndarray):
    """:func:`susopt.kernels.batch.unstable_designs` of the samples ``values``
    at ``design``: first at the corners of the samples' ranges (the fastest
    modes of a box of masses, stiffnesses and dampings lie at its corners),
    every sample only when a corner is unstable (about 10 µs per sample)."""
    from ..kernels.batch import unstable_designs
    model = config.model
    columns = [model.param_names.index(n) for n in population.names]

    def check(rows):
        P = np.tile(model.param_vector(design), (len(rows), 1))
        P[:, columns] = rows
        return unstable_designs(model, model.complete(P), config.dt, config.method)

    d = len(columns)
    if d <= 10:
        box = np.array([values.min(axis=0), values.max(axis=0)])
        corners = box[np.array(np.meshgrid(*[[0, 1]] * d, indexing="ij")).reshape(d, -1).T, np.arange(d)]
        if check(corners) is None:
            return None
    return check(values)

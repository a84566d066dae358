"""Operating conditions apart from the design: the best design per condition and over the worst one.

The variables under ``road.*`` (speed, height, length, ...) are operating
conditions, the other variables the design; the [[sweep.scenarios]] are
conditions too. Taking the smallest metric over every row would pick the
easiest condition (the lowest speed), so :func:`study` compares designs
condition by condition:

- the conditions are the scenarios times the road **levels**: a grid's own
  values of its road variables (the grid crosses every design with every
  condition, so the plan's table holds every value), or, for ``lhs``,
  ``sobol`` and ``oat`` plans, :data:`LEVELS` evenly spaced values from each
  road variable's min to its max (an ``oat`` plan's own values), at which
  every distinct design of the plan is evaluated once more (the sweep kernel;
  beyond :data:`EVALUATION_BUDGET` evaluations only the best designs near
  each level, see :func:`_candidates`); without road variables the
  scenarios alone;
- **per condition**, the best design is the feasible one (every
  [sweep.constraints] limit met in that condition) with the smallest ``best``
  metric;
- **over the worst condition**, each design's metrics are combined over the
  scenarios as the sweep's ``aggregate`` says (worst or mean), then the worst
  over the road levels is taken; the best design is the one with the smallest
  worst ``best`` metric among those feasible in every condition.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...metrics import registry as _metrics
from .spec import LIFT_OFF, ROAD

LEVELS = {1: 5, 2: 3}
"""Levels per road variable of lhs, sobol and oat plans, by the number of road variables (2 for three or more)."""

MAX_OAT_LEVELS = 7
"""At most this many of an ``oat`` road variable's values (evenly picked, the ends kept)."""

EVALUATION_BUDGET = 200_000
"""Most extra evaluations (designs × levels) for the conditions of a plan that does not cross them."""


@dataclass
class ConditionStudy:
    """The designs of a sweep compared condition by condition (see the module docstring).

    ``variables`` the road variables (condition axes), ``levels`` (n_levels ×
    n_variables) their values, ``scenarios`` the scenario names ([""]
    without scenarios), ``designs`` (n_designs × the design variables
    ``design_variables``), ``values`` (scenarios × designs × levels ×
    metrics) and ``feasible`` (scenarios × designs × levels), ``source``
    "plan" (read from the table) or "evaluated"; ``per_condition`` one entry
    per (scenario, level), ``robust`` the best over the worst condition
    (None if no design is feasible in every condition)."""

    variables: list[str]
    design_variables: list[str]
    levels: np.ndarray
    scenarios: list[str]
    designs: np.ndarray
    values: np.ndarray
    feasible: np.ndarray
    lift_off: np.ndarray | None
    source: str
    per_condition: list[dict]
    robust: dict | None
    elapsed: float

    def summary(self) -> dict:
        """The ``conditions`` entry of sweep.json."""
        return {"variables": self.variables, "scenarios": [s for s in self.scenarios if s],
                "levels": {v: sorted(set(self.levels[:, i].tolist())) for i, v in enumerate(self.variables)},
                "source": self.source, "designs": len(self.designs), "elapsed_s": self.elapsed}

    def flat_best(self, metrics: list[str]) -> dict:
        """The best design over the worst condition as one row: the design
        variables, the road variables at the condition where its ``best``
        metric is worst, every metric's worst value, the flags."""
        if self.robust is None:
            return {}
        row = {**self.robust["design"], **{k: v for k, v in self.robust["worst_condition"].items()
                                           if k != "scenario"}}
        row.update({m: self.robust["metrics"][m] for m in metrics})
        row.update({k: self.robust[k] for k in ("wheel_lift_off", "feasible") if k in self.robust})
        return row


def worst_of(spec, values: np.ndarray, axis: int) -> np.ndarray:
    """The worst of ``values`` (... × metrics) along ``axis``, metric by metric:
    the largest, the smallest of a minimum (``min_tire_load_ratio``); NaN if any is NaN."""
    smallest = np.array([m in _metrics.REGISTRY and _metrics.REGISTRY[m].formula.sign < 0 for m in spec.metrics])
    return np.where(smallest, values.min(axis=axis), values.max(axis=axis))


def aggregate(spec, values: np.ndarray) -> np.ndarray:
    """Values (scenarios × ...) combined over the scenarios (the first axis):
    ``worst`` the worst (:func:`worst_of`), ``mean`` the weighted mean."""
    if len(values) == 1:
        return values[0]
    if spec.aggregate == "worst":
        return worst_of(spec, values, 0)
    w = np.array([s.weight for s in spec.scenarios])
    return np.tensordot(w / w.sum(), values, axes=1)


def study(spec, values: np.ndarray, rows: np.ndarray, evaluate, aggregate) -> ConditionStudy | None:
    """The condition study of a sweep with road variables or scenarios (None without):
    ``values`` (scenarios × designs of the plan × metrics) and ``rows`` the
    plan; ``evaluate(rows)`` gives (scenarios × len(rows) × metrics) of
    other rows; ``aggregate(values)`` combines the scenario axis."""
    road = [i for i, v in enumerate(spec.variables) if v.name.startswith(ROAD)]
    if not road and not spec.scenarios:
        return None
    t0 = time.perf_counter()
    design = [i for i in range(len(spec.variables)) if i not in road]
    if not road:  # the scenarios are the only conditions: every row is a design
        designs, levels, V = rows[:, design], np.zeros((1, 0)), values[:, :, None]
        source = "plan"
    elif spec.method == "grid":
        designs, levels, V = _crossed(spec, values, road, design)
        source = "plan"
    else:
        levels = _levels(spec, road)
        candidates = _candidates(spec, values, rows, road, design, levels, aggregate)
        designs = np.unique(candidates, axis=0) if design else np.zeros((1, 0))
        grid = np.empty((len(designs) * len(levels), len(spec.variables)))
        grid[:, design] = np.repeat(designs, len(levels), axis=0)
        grid[:, road] = np.tile(levels, (len(designs), 1))
        V = evaluate(grid).reshape(len(values), len(designs), len(levels), -1)
        source = "evaluated"
    feasible, lift = _flags(spec, V)
    names = [spec.variables[i].name for i in road]
    scenarios = [s.name for s in spec.scenarios] or [""]
    out = ConditionStudy(names, [spec.variables[i].name for i in design], levels, scenarios, designs, V, feasible,
                         lift, source, [], None, 0.0)
    out.per_condition = _per_condition(spec, out)
    out.robust = _robust(spec, out, aggregate)
    out.elapsed = time.perf_counter() - t0
    return out


def _crossed(spec, values, road, design):
    """(designs, levels, values as scenarios × designs × levels × metrics) of a grid plan."""
    axes = [np.asarray(v.values, dtype=float) for v in spec.variables]
    shape = [len(a) for a in axes]
    V = values.reshape(len(values), *shape, values.shape[-1])
    V = V.transpose(0, *[1 + i for i in design + road], 1 + len(shape))
    n_design = int(np.prod([shape[i] for i in design])) if design else 1
    V = V.reshape(len(values), n_design, -1, values.shape[-1])

    def product(idx):
        if not idx:
            return np.zeros((1, 0))
        mesh = np.meshgrid(*[axes[i] for i in idx], indexing="ij")
        return np.column_stack([m.ravel() for m in mesh])

    return product(design), product(road), V


def _levels(spec, road) -> np.ndarray:
    """The road levels of a plan that does not cross designs and conditions:
    :data:`LEVELS` evenly spaced values per road variable, ends included (an
    oat variable's own values), crossed."""
    count = LEVELS.get(len(road), 2)
    axes = []
    for i in road:
        v = spec.variables[i]
        if spec.method == "oat":
            vals = np.asarray(v.values, dtype=float)
            pick = np.unique(np.round(np.linspace(0, len(vals) - 1, min(len(vals), MAX_OAT_LEVELS))).astype(int))
            axes.append(vals[pick])
        else:
            axes.append(np.linspace(v.low, v.high, count))
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([m.ravel() for m in mesh])


def _candidates(spec, values, rows, road, design, levels, aggregate) -> np.ndarray:
    """The design parts of the rows to evaluate at every level: every row,
    or beyond :data:`EVALUATION_BUDGET` evaluations, for each level the rows
    nearest to it (in road variables scaled to their ranges) with the
    smallest ``best`` metric, feasible first, budget / levels² of them."""
    if not design:
        return np.zeros((1, 0))
    designs = rows[:, design]
    if len(designs) * len(levels) <= EVALUATION_BUDGET:
        return designs
    span = np.array([max(spec.variables[i].high - spec.variables[i].low, 1e-300) for i in road])
    nearest = np.argmin((((rows[:, road][:, None, :] - levels[None]) / span) ** 2).sum(axis=2), axis=1)
    agg = aggregate(values)
    score = agg[:, spec.metrics.index(spec.best)]
    feasible = _flags(spec, values[:, :, None])[0][:, :, 0].all(axis=0)
    score = np.where(np.isfinite(score), score, np.inf) + np.where(feasible, 0.0, np.inf)
    keep = max(1, EVALUATION_BUDGET // len(levels) ** 2)
    picked = [np.flatnonzero(nearest == c)[np.argsort(score[nearest == c], kind="stable")[:keep]]
              for c in range(len(levels))]
    return designs[np.concatenate(picked)]


def _flags(spec, V):
    """(feasible, lift-off) of values (scenarios × designs × levels × metrics), per condition."""
    with np.errstate(invalid="ignore"):
        feasible = np.ones(V.shape[:-1], bool)
        for metric, limit in spec.constraints.items():
            feasible &= limit.holds(V[..., spec.metrics.index(metric)])
        lift = _metrics.lifts_off(V[..., spec.metrics.index(LIFT_OFF)]) if spec.lift_off else None
    return feasible, lift


def _entry(spec, study, d: int, metrics: np.ndarray, lift, feasible) -> dict:
    entry = {"design": dict(zip(study.design_variables, map(float, study.designs[d]))),
             "metrics": dict(zip(spec.metrics, map(float, metrics)))}
    if lift is not None:
        entry["wheel_lift_off"] = bool(lift)
    if spec.constraints:
        entry["feasible"] = bool(feasible)
    return entry


def _condition(study, s: int, c: int) -> dict:
    named = {"scenario": study.scenarios[s]} if study.scenarios[s] else {}
    return {**named, **dict(zip(study.variables, map(float, study.levels[c])))}


def _per_condition(spec, study) -> list[dict]:
    """The best design of each (scenario, level): None where no design is feasible with a finite value."""
    j = spec.metrics.index(spec.best)
    out = []
    for s in range(len(study.scenarios)):
        for c in range(len(study.levels)):
            score = study.values[s, :, c, j]
            ok = study.feasible[s, :, c] & np.isfinite(score)
            best = None
            if ok.any():
                d = int(np.argmin(np.where(ok, score, np.inf)))
                best = _entry(spec, study, d, study.values[s, d, c],
                              None if study.lift_off is None else study.lift_off[s, d, c], True)
            out.append({"condition": _condition(study, s, c), "best": best})
    return out


def _robust(spec, study, aggregate) -> dict | None:
    """The best design over the worst condition: the scenario aggregate,
    then the worst level (NaN if any is NaN); feasible in every condition."""
    A = aggregate(study.values)  # designs × levels × metrics
    worst = np.where(np.isnan(A).any(axis=1), np.nan, worst_of(spec, A, 1))
    j = spec.metrics.index(spec.best)
    ok = study.feasible.all(axis=(0, 2)) & np.isfinite(worst[:, j])
    if not ok.any():
        return None
    d = int(np.argmin(np.where(ok, worst[:, j], np.inf)))
    c = int(np.argmax(A[d, :, j]))
    lift = None if study.lift_off is None else study.lift_off[:, d].any()
    entry = _entry(spec, study, d, worst[d], lift, True)
    entry["worst_condition"] = dict(zip(study.variables, map(float, study.levels[c])))
    return entry

"""The robust keys of ``[tune]``: ``robust``, ``k``, ``points``, ``level``,
``[tune.uncertainty]`` and the chance constraints ``{ max = ..., probability = ... }``.

:data:`KEYS` are declared in the ``[tune]`` schema; :func:`parse` reads them
into a :class:`RobustSpec` (None without ``[tune.uncertainty]``), taking the
``probability`` of each chance constraint out of ``[tune.constraints]`` so
that the limit reads as any other upper limit.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ...analysis.uncertainty import POINT_SETS
from ...config import uncertainty as _uncertainty
from ...config.schema import SCHEMAS, Key, Table, interval, positive, register
from ...errors import AccuracyWarning
from . import nlp as _nlp

MODES = ("worst", "moments")
"""``[tune] robust``: the objective and every limit at covering points, or on mean + k σ."""

KEYS = (
    Key("robust", "str", None, doc="robust design under [tune.uncertainty]: worst (the objective and every limit "
        "at points covering the spread, `points` at `level`) or moments (on mean + k sigma of each metric, first "
        "order with exact sensitivities); none: the nominal design (checked by Monte Carlo all the same)",
        choices=MODES),
    Key("k", default=2.0, doc="robust = moments: the objective and the plain limits on mean + k sigma",
        check=positive),
    Key("points", "str", "sigma", doc="robust = worst: the covering points, the sigma points (the centre and +-r "
        "along each axis of the standard space, 2d + 1) or the corners (the centre and r (+-1, ..., +-1)/sqrt(d), "
        "2^d + 1), r the radius of the `level` ellipsoid", choices=POINT_SETS),
    Key("level", default=0.95, doc="robust = worst: the confidence level of the normal ellipsoid the points lie on "
        "(r = sqrt of the chi-square quantile with d degrees of freedom)",
        check=interval(0, 1, "in (0, 1)", low_open=True, high_open=True)),
    Key("uncertainty", "table", None, doc="parameter spreads: the robust tune's population and the Monte-Carlo "
        "check of the baseline and tuned designs ([Design under uncertainty](uncertainty.md))"),
)
"""Keys of the ``[tune]`` schema read here."""

_uncertainty.declare("tune", "Parameter spreads of the tune: the population a robust tune designs for and "
                     "that the Monte-Carlo check samples for the baseline and the tuned design.")
register("tune.constraints.<metric>", "A limit with a lower and/or upper side ({ min, max }), or a chance "
         "constraint: P(metric <= max) >= probability over the "
         "[tune.uncertainty] population, tuned on mean + z sigma <= max (z the normal quantile of the probability, "
         "first order; with robust = worst: max held at every covering point) and verified by the Monte-Carlo "
         "check (not met: exit 3).",
         Key("min", "float", None, unit="the metric's", doc="lower limit (not with probability)"),
         Key("max", "float", None, unit="the metric's", doc="upper limit (> 0, above min; required with "
             "probability)", check=positive),
         Key("probability", doc="the probability the limit holds with", check=interval(
             0.5, 1, "in [0.5, 1)", high_open=True)))


@dataclass(frozen=True)
class RobustSpec:
    """The robust part of a ``[tune]`` table: ``mode`` (None, ``"worst"`` or
    ``"moments"``), ``k`` (moments: mean + k σ), the covering ``points`` and their ``level``, the ``uncertainty``
    (:class:`susopt.config.uncertainty.Uncertainty`) and the chance
    constraints ``chance`` (metric -> probability; their limits stay in the
    spec's ``constraints``)."""

    mode: str | None
    uncertainty: object
    k: float = 2.0
    points: str = "sigma"
    level: float = 0.95
    chance: dict = field(default_factory=dict)


def parse(table: Table, config, variables: dict) -> RobustSpec | None:
    """The robust keys of the ``[tune]`` table ``table`` (None without
    ``[tune.uncertainty]``); the ``probability`` of each chance constraint
    is taken out of ``table``'s constraints (a new dict: the caller's is kept)."""
    chance = _chance(table)
    mode = SCHEMAS["tune"].key("robust").read(table)
    model_variables = {k: v for k, v in variables.items() if k in config.model.param_names}
    designs = [{}] + _corners(model_variables)
    uncertainty = _uncertainty.read(table, config, tuple(variables), designs, runs=2)
    if uncertainty is None:
        for key in ("robust", "k", "points", "level"):
            if key in table:
                raise table.error(key, "needs [tune.uncertainty]: the parameter spreads to design for")
        if chance:
            raise table.error(f"constraints.{next(iter(chance))}", "a probability needs [tune.uncertainty]: the "
                              "population it holds over")
        return None
    _check_combinations(table, mode, chance, variables)
    k = SCHEMAS["tune"].key("k").read(table)
    points, level = (SCHEMAS["tune"].key(n).read(table) for n in ("points", "level"))
    for key, needs in (("k", "moments"), ("points", "worst"), ("level", "worst")):
        if key in table and mode != needs:
            raise table.error(key, f"applies to robust = \"{needs}\"")
    for metric, p in chance.items():
        expected = (1 - p) * uncertainty.samples
        if expected < 10:
            warnings.warn(f"tune.constraints.{metric}: {uncertainty.samples} samples expect {expected:.3g} "
                          f"failures at probability {p:g}; the Monte-Carlo check needs more samples "
                          "(tune.uncertainty.samples) to tell", AccuracyWarning, stacklevel=2)
    return RobustSpec(mode, uncertainty, k, points, level, chance)


def _chance(table: Table) -> dict:
    """Metric -> probability of the constraints written ``{ max = v, probability = p }``;
    each becomes the plain limit v in ``table`` (its data replaced by a copy)."""
    raw = table.data.get("constraints")
    if not isinstance(raw, dict):
        return {}
    constraints, chance = dict(raw), {}
    for metric, value in raw.items():
        if not isinstance(value, dict) or "probability" not in value:  # a number or { min, max }: a plain limit
            continue
        sub = Table(value, table.file, table.key(f"constraints.{metric}"), "tune.constraints.<metric>")
        if "min" in value:
            raise sub.error("min", "a chance constraint is an upper limit with its probability: { max, probability }")
        schema = SCHEMAS[sub.schema]
        chance[metric] = schema.key("probability").read(sub)
        constraints[metric] = schema.key("max").read(sub)
        if constraints[metric] is None:
            raise sub.error("max", "a chance constraint needs its upper limit max")
        sub.finish()
    if chance:
        table.data = {**table.data, "constraints": constraints}
    return chance


def _corners(variables: dict) -> list[dict]:
    """The corners of the design box of ``variables`` (at most 8: for more
    variables the lower and upper corner), where the samples are checked."""
    names = list(variables)
    if not names:
        return []
    if len(names) > 3:
        return [{n: variables[n][k] for n in names} for k in (0, 1)]
    corners = np.array(np.meshgrid(*[[0, 1]] * len(names), indexing="ij")).reshape(len(names), -1).T
    return [{n: variables[n][c] for n, c in zip(names, corner)} for corner in corners]


def _check_combinations(table: Table, mode, chance, variables) -> None:
    """Refuse what robust tuning does not support: scenarios, a Pareto front,
    controller variables, road variables and settling time in a robust tune
    or with chance constraints."""
    terms = {*(table.data.get("constraints") or {})}
    objective = table.data.get("objective")
    terms |= {objective} if isinstance(objective, str) else set(objective or {})
    if "scenarios" in table:
        raise table.error("uncertainty", "is not supported with [[tune.scenarios]] yet: tune one case, or write "
                          "the cases' spreads in [tune.uncertainty]")
    if "pareto" in table:
        raise table.error("uncertainty", "is not supported with [tune.pareto]")
    from .closed_loop import PREFIX
    if any(str(k).startswith(PREFIX) for k in variables):
        raise table.error("uncertainty", "is not supported with controller variables")
    if any(k in _nlp.ROAD for k in variables) and (mode or chance):
        raise table.error("robust" if mode else "uncertainty", "a road key as a design variable cannot be tuned "
                          "robustly (the points and moments hold the road fixed)")
    if (mode or chance) and _nlp.SETTLING in terms:
        raise table.error("robust" if mode else f"constraints.{next(iter(chance))}", "settling_time cannot be "
                          "tuned robustly (it is not smooth in the parameters: its last band crossing jumps between lobes); use peak, "
                          "RMS or stationary metrics")

"""Limits on metrics: ``lower <= value <= upper``, either side optional.

A ``[tune.constraints]`` or ``[sweep.constraints]`` entry is ``name = v``
(an upper limit, as ever), ``name = { max = v }``, ``name = { min = v }`` or
``name = { min = a, max = b }`` (:func:`parse`). Each metric form says which
sides the tuner holds exactly (:attr:`susopt.metrics.forms.Form.sides`); a
sweep judges any side, sample by sample of its table.

The relative excess of a value over a limit (:meth:`Limit.excess`, 0 or
less when it holds) ranks designs: value/upper − 1 above an upper limit
(upper > 0), (lower − value)/abs(lower) below a lower one, and lower − value
(in the metric's unit) below a lower limit of 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SIDES = ("min", "max")
"""The keys of a limit table, lower then upper."""


@dataclass(frozen=True)
class Limit:
    """``lower <= value <= upper`` (None: that side is open); ``upper`` > 0."""

    lower: float | None = None
    upper: float | None = None

    @property
    def sides(self) -> tuple[str, ...]:
        """The bounded sides, of :data:`SIDES`."""
        return tuple(s for s, v in zip(SIDES, (self.lower, self.upper)) if v is not None)

    def excess(self, value: float) -> float:
        """Relative excess of ``value`` over the limit (module doc): <= 0 when
        it holds; infinite for NaN (a response that never settles, say, never
        meets its limit, and ``max`` over excesses keeps it)."""
        if value != value:
            return math.inf
        parts = []
        if self.upper is not None:
            parts.append(value / self.upper - 1)
        if self.lower is not None:
            parts.append((self.lower - value) / abs(self.lower) if self.lower else self.lower - value)
        return max(parts)

    def holds(self, value, tolerance: float = 0.0):
        """Whether ``value`` (a number or an array) meets the limit within the
        relative ``tolerance`` (a NaN never does)."""
        ok = np.ones(np.shape(value), bool)
        if self.upper is not None:
            ok &= np.asarray(value) <= self.upper * (1 + tolerance)
        if self.lower is not None:
            ok &= np.asarray(value) >= self.lower - tolerance * (abs(self.lower) if self.lower else 1.0)
        return bool(ok) if ok.ndim == 0 else ok

    def as_json(self):
        """The config's own form: the number of an upper limit alone, else {min, max}."""
        if self.sides == ("max",):
            return self.upper
        return {s: v for s, v in zip(SIDES, (self.lower, self.upper)) if v is not None}

    def text(self, unit: str = "") -> str:
        """``<= 0.04 m``, ``>= 0.2``, ``in [0.2, 0.9]``."""
        unit = f" {unit}" if unit and unit not in ("-", "–") else ""
        if self.lower is not None and self.upper is not None:
            return f"in [{self.lower:.6g}, {self.upper:.6g}]{unit}"
        return f"<= {self.upper:.6g}{unit}" if self.upper is not None else f">= {self.lower:.6g}{unit}"

    def report(self, value: float, tolerance: float) -> dict:
        """The limit as result.json reports it: ``limit`` (the upper limit),
        ``lower_limit``, the ``value`` and whether it is ``satisfied``."""
        out = {"limit": self.upper} if self.upper is not None else {}
        if self.lower is not None:
            out["lower_limit"] = self.lower
        return {**out, "value": value, "satisfied": bool(self.holds(value, tolerance))}


def _number(value) -> float | None:
    """A finite float, or None."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    return float(value) if ok else None


def parse(value) -> Limit:
    """The :class:`Limit` of one constraints entry (a number: an upper limit;
    a table with ``min`` and/or ``max``). Raises ``ValueError`` with the
    problem (one line) for anything else."""
    if not isinstance(value, dict):
        upper = _number(value)
        if upper is None:
            raise ValueError(f"must be an upper limit (a number) or a table {{ min = .., max = .. }}, got {value!r}")
        return _checked(Limit(upper=upper))
    unknown = [k for k in value if k not in SIDES]
    if unknown:
        raise ValueError(f"unknown key {unknown[0]!r} of a limit: it takes min and/or max")
    bounds = {}
    for side in SIDES:
        if side in value:
            bounds[side] = _number(value[side])
            if bounds[side] is None:
                raise ValueError(f"{side} must be a finite number, got {value[side]!r}")
    if not bounds:
        raise ValueError("a limit table needs min and/or max")
    return _checked(Limit(bounds.get("min"), bounds.get("max")))


def _checked(limit: Limit) -> Limit:
    if limit.upper is not None and not limit.upper > 0:
        raise ValueError(f"upper limit must be > 0, got {limit.upper!r}")
    if limit.lower is not None and limit.upper is not None and not limit.lower < limit.upper:
        raise ValueError(f"needs min < max, got min = {limit.lower!r}, max = {limit.upper!r}")
    return limit

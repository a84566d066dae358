"""Nonlinear suspension force elements: tabulated and asymmetric dampers,
progressive springs, bump and rebound stops, tyre lift-off.

Sign conventions (SI units):

- compression c (m) is positive in bump (wheel towards body) and measured
  from the design position (c = 0); extension e = −c;
- the damper velocity v (m/s) is the extension rate, positive in rebound;
  the damper force is positive when it resists extension (tension);
- spring, bump-stop and tyre forces are positive in compression.

A table is an exact piecewise-linear function of its points, extended
linearly beyond them with the end slopes (the bump and rebound stops give no
force before their first point: exactly 0.0, :meth:`Curve.contact`). It is
written in the *ramp basis*

    f(x) = y₀ + s₀ (x − x₀) + Σₖ (sₖ − sₖ₋₁) ramp(x − xₖ),   ramp(r) = (r + |r|)/2,

so it is exact on every segment and costs one ``fabs`` per interior point in
CasADi (regrouped as α + β x + Σₖ γₖ |x − xₖ|; the stops keep the ramps
themselves, each exactly 0.0 below its point). CasADi differentiates ``fabs`` at 0 as ``sign(0) = 0``: the Jacobian
at a breakpoint is the *average* of the two one-sided slopes. That is the
slope a linearisation at a kink should use: for a small harmonic motion
about the kink, the first-harmonic (describing-function) gain of a
piecewise-linear element with slopes s₋ and s₊ is exactly (s₋ + s₊)/2, so
modes, frequency responses and LQR/MPC plants of an asymmetric damper at
rest use the mean of its rebound and compression slopes.

An element may sit on the suspension through an installation ratio
(:class:`MotionRatio`): its table is then on its own side (spring and stop
compression, damper velocity at the element) and its force reaches the wheel
multiplied by the ratio (virtual work).

The element tables of ``[model]`` (``spring``, ``damper``, ``bump_stop``,
``rebound_stop`` — with ``front_``/``rear_`` prefixes on the half and full
car — and ``tire``) are read into :class:`Group` objects by
:func:`susopt.config.model.groups`; their tunable keys become model
parameters with dotted names (``damper.rebound``, ``front_damper.rebound_scale``,
``bump_stop.clearance_shift``, ``damper.motion_ratio``, ``spring_motion_ratio``, …).
:meth:`Group.tables` lists the tables a run can leave and :func:`left_tables`
says which a trajectory left and how far.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import AccuracyWarning
from .base import Param

LINEAR_KEY = {"spring": "spring_stiffness", "damper": "damping"}
"""The linear parameter each element replaces (with the axle prefix on half and full cars)."""
DAMPER_VELOCITY = 0.1
"""Rounding scale (m/s) of an asymmetric damper's kinks in a smoothed model
(:data:`SMOOTHING`): its knee velocity, if smaller."""


SMOOTHING = "smoothing"
"""The kink-rounding parameter σ (dimensionless, >= 0) of a *smoothed* model
(``susopt.models.suspension.build(..., smoothing=True)``, the tuner's NLP):
with it in the parameter dict ``P`` every |r| of the elements below is
:func:`kink_abs`'s rounding over w = σ × the kink's own scale; σ = 0 is the
exact element. A model built without it (every model a config gives) has
exact kinks, the same expressions as without this hook."""


def kink_abs(r, P=None, scale=1.0):
    """|r| (CasADi); in a smoothed model (``P`` holds :data:`SMOOTHING` = σ)
    sqrt(r² + w²) with w = σ · ``scale`` (in the unit of r): smooth, within w
    of |r| (at r = 0) and w²/(2|r|) away from the kink, |r| again as σ → 0."""
    if P is None or SMOOTHING not in P:
        return ca.fabs(r)
    w = P[SMOOTHING] * scale
    return ca.sqrt(r * r + w * w)


def ramp(r, P=None, scale=1.0):
    """max(r, 0) as (r + |r|)/2: exact, with derivative 1/2 at r = 0 in CasADi
    (rounded in a smoothed model, :func:`kink_abs`)."""
    return 0.5 * (r + kink_abs(r, P, scale))


@dataclass(frozen=True)
class Curve:
    """Points (x, y) of a piecewise-linear table, x strictly increasing.

    ``floor`` (stops): zero before the first point, which must carry zero
    force; otherwise the first segment extends to the left.
    """

    x: np.ndarray
    y: np.ndarray
    floor: bool = False

    @property
    def slopes(self) -> np.ndarray:
        return np.diff(self.y) / np.diff(self.x)

    def kink_scale(self, k: int) -> float:
        """Length (unit of x) of the shorter table segment at point k: the
        rounding scale of its kink in a smoothed model."""
        return float(np.diff(self.x)[max(k - 1, 0):k + 1].min())

    def expression(self, q, shift=0.0, absolute=None, P=None):
        """f(q − shift) as a CasADi expression: the ramp basis of the module
        docstring regrouped as α + β r + Σₖ γₖ |r − xₖ| (r = q − shift; four
        operations per kink). ``absolute`` may map a kink xₖ to a ready
        |r − xₖ| expression (shared between curves); ``P``: the parameters
        (a smoothed model's round each |r − xₖ| over σ × :meth:`kink_scale`)."""
        x, y, s = self.x, self.y, self.slopes
        kinks = list(range(0 if self.floor else 1, len(x) - 1))
        jumps = {k: (s[k] - (s[k - 1] if k > 0 else 0.0)) for k in kinks}
        if self.floor:
            alpha, beta = 0.0, 0.0
        else:
            alpha, beta = y[0] - s[0] * x[0], s[0]
        alpha -= sum(0.5 * jumps[k] * x[k] for k in kinks)
        beta += sum(0.5 * jumps[k] for k in kinks)
        r = q - shift
        out = alpha + beta * r if (alpha or beta) else ca.SX(0)
        for k in kinks:
            term = (absolute or {}).get(float(x[k]))
            term = kink_abs(r - x[k], P, self.kink_scale(k)) if term is None else term
            out = out + 0.5 * jumps[k] * term
        return out

    def contact(self, q, shift=0.0, P=None):
        """A stop's force f(q − shift) in the ramp basis itself,
        Σₖ ½ (sₖ − sₖ₋₁) ((r − xₖ) + |r − xₖ|) over its points but the last
        (r = q − shift): each term is exactly 0.0 for r ≤ xₖ (a + |a| = 0 for
        a ≤ 0), so the force is exactly 0.0 up to the first point, where the
        regrouped sum of :meth:`expression` leaves round-off of about
        1e-13 N. Same cost: five operations per kink. The slope at a point is
        the mean of its two sides, as everywhere. ``P``: the parameters (a
        smoothed model's round each |r − xₖ| over σ × :meth:`kink_scale`, so
        its force is no longer exactly 0.0 below the first point)."""
        x, s = self.x, self.slopes
        r = q - shift
        out = None
        for k in range(len(x) - 1):
            jump = s[k] - (s[k - 1] if k > 0 else 0.0)
            if jump:
                a = r - x[k]
                term = 0.5 * jump * (a + kink_abs(a, P, self.kink_scale(k)))
                out = term if out is None else out + term
        return ca.SX(0) if out is None else out

    def breakpoints(self, shift=0.0) -> list:
        return [float(v) + shift for v in self.x]

    def __call__(self, q) -> np.ndarray:
        """Numeric value at ``q`` (array), the same function as :meth:`expression`."""
        q = np.asarray(q, dtype=float)
        out = np.interp(q, self.x, self.y)
        s = self.slopes
        below, above = q < self.x[0], q > self.x[-1]
        out = np.where(below, 0.0 if self.floor else self.y[0] + s[0] * (q - self.x[0]), out)
        return np.where(above, self.y[-1] + s[-1] * (q - self.x[-1]), out)


@dataclass(frozen=True)
class MotionRatio:
    """The installation (motion) ratio of an element: how far the element
    moves per unit of wheel travel, dx_e/dc (–), c the wheel compression (m,
    bump positive, from the design position).

    Either a constant (``param``: the model parameter holding it) or a table
    over wheel compression (``travel``, strictly increasing, and ``ratio`` > 0
    at those points), piecewise linear between the points and held at its end
    values beyond them (so the element displacement stays strictly
    increasing). The element's displacement is the integral of the ratio from
    the design position, x_e(c) = ∫₀ᶜ MR(s) ds (a constant: MR·c), and by
    virtual work (F_w δc = F_e δx_e) the element's force F_e acts at the
    wheel as F_w = MR(c)·F_e; a damper's own velocity is MR(c)·ċ.

    With the ratio in the ramp basis MR(c) = r₀ + Σₖ dₖ ramp(c − tₖ) (dₖ the
    slope change at point tₖ), the integral is exact:
    x_e(c) = r₀ c + Σₖ dₖ (ramp(c − tₖ)² − ramp(−tₖ)²)/2, and CasADi's
    derivative of it is MR(c)."""

    param: str | None = None
    travel: np.ndarray | None = None
    ratio: np.ndarray | None = None

    @property
    def table(self) -> bool:
        return self.travel is not None

    def _changes(self) -> np.ndarray:
        """Slope change of the ratio at each point (constant beyond the ends)."""
        s = np.diff(self.ratio) / np.diff(self.travel)
        return np.concatenate([[s[0]], np.diff(s), [-s[-1]]])

    def at(self, c, P):
        """The ratio MR(c) (–) at wheel compression c (SX, or a float)."""
        if not self.table:
            return P[self.param]
        out = float(self.ratio[0])
        for t, d in zip(self.travel, self._changes()):
            if d:
                out = out + d * ramp(c - t)
        return out

    def displacement(self, c, P):
        """The element's displacement x_e(c) (m, in the element's compression
        direction) at wheel compression c (SX, or a float)."""
        if not self.table:
            return P[self.param] * c
        out = float(self.ratio[0]) * c
        for t, d in zip(self.travel, self._changes()):
            if d:
                out = out + 0.5 * d * (ramp(c - t) ** 2 - max(-float(t), 0.0) ** 2)
        return out

    def travel_at(self, x, P):
        """The wheel compression c (m) at which the element's displacement is
        ``x`` (the exact inverse of :meth:`displacement`: on each segment of
        the table the root of a quadratic, c = tₖ + 2Δ/(rₖ + √(rₖ² + 2 sₖ Δ)),
        Δ = x − x_e(tₖ), sₖ the segment's slope)."""
        if not self.table:
            return x / P[self.param]
        t, r = self.travel, self.ratio
        at_points = [self.displacement(float(v), P) for v in t]
        slopes = np.diff(r) / np.diff(t)
        out = t[-1] + (x - at_points[-1]) / r[-1]
        for k in range(len(t) - 2, -1, -1):
            delta = x - at_points[k]
            segment = t[k] + 2 * delta / (r[k] + ca.sqrt(ca.fmax(r[k] ** 2 + 2 * slopes[k] * delta, 0.0)))
            out = ca.if_else(x < at_points[k + 1], segment, out)
        return ca.if_else(x < at_points[0], t[0] + (x - at_points[0]) / r[0], out)


@dataclass(frozen=True)
class TableRange:
    """A table a run can leave: ``label`` for the messages (``damper table``,
    ``front_spring motion-ratio table``), ``stem`` the name of its excess
    output without the corner suffix, its ends ``lo`` and ``hi`` in ``unit``,
    and whether leaving it below its first point counts (``lower``; not for
    the stops, which give no force there)."""

    label: str
    stem: str
    lo: float
    hi: float
    unit: str
    lower: bool = True

    def excess(self, x):
        """How far x lies outside the table, as a fraction of its span hi − lo:
        positive beyond the last point, negative before the first (when
        ``lower``), exactly 0 within (SX): (x − clamp(x))/span."""
        inside = ca.fmin(ca.fmax(x, self.lo), self.hi) if self.lower else ca.fmin(x, self.hi)
        return (x - inside) * (1.0 / (self.hi - self.lo))

    def beyond(self, x):
        """The size of :meth:`excess` (≥ 0, exactly 0 within), in the ramp form
        the sweep kernel evaluates cheaply: ramp(|x − mid| − span/2)/span
        (stops: ramp(x − hi)/span)."""
        span = self.hi - self.lo
        if not self.lower:
            return ramp(x - self.hi) * (1.0 / span)
        return ramp(ca.fabs(x - 0.5 * (self.lo + self.hi)) - 0.5 * span) * (1.0 / span)

    def message(self, low: float, high: float) -> str | None:
        """The one line saying how far a run left the table, from the smallest
        and largest excess over the run (None if it stayed inside)."""
        span = self.hi - self.lo
        below, above = self.lower and low < 0, high > 0
        lo, hi = self.lo + span * low, self.hi + span * high
        u = self.unit
        if below and above:
            return (f"{self.label} spans {self.lo:.3g} to {self.hi:.3g} {u}; this run reached {lo:.3g} and "
                    f"{hi:.3g} {u} (extended with the end slopes)")
        if above:
            return (f"{self.label} ends at {self.hi:.3g} {u}; this run reached {hi:.3g} {u} "
                    "(extended with its end slope)")
        if below:
            return (f"{self.label} starts at {self.lo:.3g} {u}; this run reached {lo:.3g} {u} "
                    "(extended with its end slope)")
        return None


AXIS_UNIT = {"spring": "m", "damper": "m/s", "bump_stop": "m", "rebound_stop": "m"}
"""Unit of each element's table axis (compression, extension rate, compression, extension)."""

EXCESS_ROLE = "table_excess"
"""Model role (and output name, with the corner suffix) of each corner's
largest :meth:`TableRange.beyond` over its tables."""

RATIO_STEPS = 8
"""Newton steps of the static equilibrium of a corner with a motion-ratio
table (its corner force is then piecewise cubic, not linear); the result's
force residual is checked (``susopt.models.suspension.STATIC_RESIDUAL``)."""


@dataclass
class Element:
    """One force element of a corner group: ``role`` spring | damper |
    bump_stop | rebound_stop, ``kind`` linear | asymmetric | table, its
    ``curve`` (tables), the ``params`` it adds to the model and its
    ``motion_ratio`` (None: it moves with the wheel, ratio 1)."""

    role: str
    kind: str
    curve: Curve | None = None
    params: tuple[Param, ...] = ()
    motion_ratio: MotionRatio | None = None


@dataclass
class Group:
    """The force elements of one corner group (``prefix`` "" on the quarter
    car, "front"/"rear" on the half and full car) and the tyre lift-off flag.

    Every force method takes the *wheel* compression c (m, from the design
    position) and returns the element's own force (what its table gives, on
    its own side of the installation ratio); :meth:`at_wheel` refers a force
    to the wheel."""

    prefix: str
    elements: dict[str, Element] = field(default_factory=dict)
    lift_off: bool = False

    def name(self, role: str) -> str:
        """Config table / parameter prefix of an element: ``damper`` or ``front_damper``."""
        return f"{self.prefix}_{role}" if self.prefix else role

    @property
    def nonlinear(self) -> bool:
        return self.lift_off or any(e.kind != "linear" or (e.motion_ratio is not None and e.motion_ratio.table)
                                    for e in self.elements.values())

    @property
    def installed(self) -> bool:
        """True when an element has a motion ratio."""
        return any(e.motion_ratio is not None for e in self.elements.values())

    @property
    def params(self) -> tuple[Param, ...]:
        return tuple(q for e in self.elements.values() for q in e.params)

    @property
    def newton_steps(self) -> int:
        """Newton steps of :func:`inverse` for this group's static corner force."""
        return RATIO_STEPS if any(e.motion_ratio is not None and e.motion_ratio.table
                                  for e in self.elements.values()) else 1

    def _ratio(self, role: str) -> MotionRatio | None:
        e = self.elements.get(role)
        return None if e is None else e.motion_ratio

    def coordinate(self, role: str, c, P):
        """The element's own coordinate at wheel compression c: its
        compression (spring, bump stop) or extension (rebound stop), m."""
        mr = self._ratio(role)
        x = c if mr is None else mr.displacement(c, P)
        return -x if role == "rebound_stop" else x

    def travel(self, role: str, x, P):
        """The wheel compression at which the element's compression is ``x``."""
        mr = self._ratio(role)
        return x if mr is None else mr.travel_at(x, P)

    def at_wheel(self, role: str, force, c, P):
        """An element's force referred to the wheel at compression c: MR(c)·force."""
        mr = self._ratio(role)
        return force if mr is None else mr.at(c, P) * force

    # -- forces ---------------------------------------------------------------------------
    def spring(self, c, P, preload):
        """Spring force (N, compressive) at wheel compression c; a linear
        spring carries ``preload`` at the wheel (its static share of the
        weight) at c = 0, so preload / MR(0) on its own side."""
        e = self.elements.get("spring")
        x = self.coordinate("spring", c, P)
        if e is None or e.kind == "linear":
            mr = self._ratio("spring")
            return (preload if mr is None else preload / mr.at(0.0, P)) + P[_key(self.prefix, LINEAR_KEY["spring"])] * x
        return e.curve.expression(x, P=P)

    def damper_velocity(self, c, v, P):
        """The damper's own extension rate (m/s) at wheel compression c and wheel extension rate v."""
        mr = self._ratio("damper")
        return v if mr is None else mr.at(c, P) * v

    def damper(self, v, P):
        """Damper force (N, positive resisting extension) at its own extension rate v."""
        e = self.elements.get("damper")
        if e is None or e.kind == "linear":
            return P[_key(self.prefix, LINEAR_KEY["damper"])] * v
        n = self.name("damper")
        if e.kind == "asymmetric":
            cr, cc = P[f"{n}.rebound"], P[f"{n}.compression"]
            knee = P.get(f"{n}.knee_velocity")
            scale = DAMPER_VELOCITY if knee is None else ca.fmin(knee, DAMPER_VELOCITY)
            force = cr * ramp(v, P, scale) - cc * ramp(-v, P, scale)
            if knee is not None:
                force += ((P[f"{n}.rebound_high"] - cr) * ramp(v - knee, P, scale)
                          - (P[f"{n}.compression_high"] - cc) * ramp(-v - knee, P, scale))
            return force
        rebound, compression = _split_at_zero(e.curve)
        shared = {0.0: kink_abs(v, P, min(rebound.kink_scale(0), compression.kink_scale(0)))}  # |v|: both halves
        return (P[f"{n}.rebound_scale"] * rebound.expression(v, absolute=shared, P=P)
                - P[f"{n}.compression_scale"] * compression.expression(-v, absolute=shared, P=P))

    def stop(self, role: str, c, P):
        """Bump-stop force (its compression) or rebound-stop force (its
        extension) at wheel compression c, N: exactly 0.0 out of contact."""
        e = self.elements.get(role)
        if e is None:
            return ca.SX(0)
        return e.curve.contact(self.coordinate(role, c, P), P[f"{self.name(role)}.clearance_shift"], P)

    def corner_force(self, c, P, preload):
        """Static force (N, compressive, at the wheel) of spring and stops at wheel compression c."""
        return (self.at_wheel("spring", self.spring(c, P, preload), c, P)
                + self.at_wheel("bump_stop", self.stop("bump_stop", c, P), c, P)
                - self.at_wheel("rebound_stop", self.stop("rebound_stop", c, P), c, P))

    def contact(self, role: str, P):
        """Wheel compression (m) at which a stop's force begins (SX)."""
        x = self.elements[role].curve.x[0] + P[f"{self.name(role)}.clearance_shift"]
        return self.travel(role, x if role == "bump_stop" else -x, P)

    def tables(self) -> list[tuple[TableRange, str]]:
        """The tables a run can leave, each with the coordinate it is read
        at: ``"spring"``, ``"damper"``, ``"bump_stop"``, ``"rebound_stop"``
        (the element's own, the stops' less their clearance shift) or
        ``"wheel"`` (motion-ratio tables: wheel compression). A two-point
        element table is a straight line, which its extension continues: it
        cannot be left."""
        out = []
        for role, e in self.elements.items():
            n = self.name(role)
            if e.curve is not None and len(e.curve.x) > 2:
                out.append((TableRange(f"{n} table", f"{role}_table_excess", float(e.curve.x[0]),
                                       float(e.curve.x[-1]), AXIS_UNIT[role], lower="stop" not in role), role))
            if e.motion_ratio is not None and e.motion_ratio.table:
                t = e.motion_ratio.travel
                out.append((TableRange(f"{n} motion-ratio table", f"{role}_motion_ratio_table_excess",
                                       float(t[0]), float(t[-1]), "m of wheel travel"), "wheel"))
        return out

    def kinks(self, c, v, P) -> list:
        """Expressions of wheel compression c and extension rate v whose
        zeros are the kinks of this group's forces (for reference solvers' events)."""
        out = [c - b for b in self.breakpoints(P)]
        damper = self.elements.get("damper")
        v = self.damper_velocity(c, v, P)
        if damper is not None and damper.kind == "table":
            out += [v - x for x in damper.curve.x[1:-1]] + ([v] if 0.0 not in damper.curve.x[1:-1] else [])
        elif damper is not None and damper.kind == "asymmetric":
            out.append(v)
            n = self.name("damper")
            if f"{n}.knee_velocity" in P:
                out += [v - P[f"{n}.knee_velocity"], v + P[f"{n}.knee_velocity"]]
        return out

    def breakpoints(self, P) -> list:
        """Wheel compressions (m, SX) where the static corner force has a
        kink: the spring and stop table points through their installation
        ratios, and the points of every motion-ratio table."""
        points = []
        spring = self.elements.get("spring")
        if spring is not None and spring.kind == "table":
            points += [self.travel("spring", x, P) for x in spring.curve.breakpoints()]
        for role, sign in (("bump_stop", 1.0), ("rebound_stop", -1.0)):
            e = self.elements.get(role)
            if e is not None:
                shift = P[f"{self.name(role)}.clearance_shift"]
                points += [self.travel(role, sign * (x + shift), P) for x in e.curve.x]
        ratios = {float(t) for e in self.elements.values() if e.motion_ratio is not None and e.motion_ratio.table
                  for t in e.motion_ratio.travel}
        return points + sorted(ratios)


def _key(prefix: str, name: str) -> str:
    return f"{prefix}_{name}" if prefix else name


def _split_at_zero(curve: Curve) -> tuple[Curve, Curve]:
    """A damper table through (0, 0) as two stop-like curves: rebound force
    of v ≥ 0 and compression force (positive) of −v ≥ 0, each zero before 0."""
    x, y = curve.x, curve.y
    if 0.0 not in x:  # a point on a segment does not change the function
        k = np.searchsorted(x, 0.0)
        x, y = np.insert(x, k, 0.0), np.insert(y, k, 0.0)
    k = int(np.flatnonzero(x == 0.0)[0])
    rebound = Curve(x[k:], y[k:], floor=True) if k < len(x) - 1 else None
    compression = Curve(-x[k::-1], -y[k::-1], floor=True) if k > 0 else None
    s = curve.slopes
    if rebound is None:  # no point above 0: the last slope extends
        rebound = Curve(np.array([0.0, 1.0]), np.array([0.0, s[-1]]), floor=True)
    if compression is None:
        compression = Curve(np.array([0.0, 1.0]), np.array([0.0, s[0]]), floor=True)
    return rebound, compression


# -- tables a run left ----------------------------------------------------------------------------
def left_tables(model, output) -> list[str]:
    """One line per element table a run of ``model`` left, with how far
    (:meth:`TableRange.message`), from its table excess outputs;
    ``output(name)`` returns an output's samples (a trajectory's ``output``).
    An element on several corners (front left and right) gives one line."""
    lines = []
    for prefix, group in model.groups.items():
        suffixes = [f"_{c}" if c else "" for c, g in zip(model.corners, model.corner_groups) if g == prefix]
        for table, _ in group.tables():
            excess = np.concatenate([np.ravel(output(f"{table.stem}{s}")) for s in suffixes])
            line = table.message(float(np.min(excess)), float(np.max(excess)))
            if line:
                lines.append(line)
    return lines


def warn_left_tables(runs, what: str = "") -> None:
    """One :class:`~susopt.errors.AccuracyWarning` line per element table a
    run left (:func:`left_tables`). ``runs`` is a trajectory or a mapping of
    names (controllers, scenarios) to trajectories; ``what`` (e.g. "tuned
    design") and the name start the line."""
    for name, trajectory in (runs.items() if isinstance(runs, dict) else [("", runs)]):
        label = ", ".join(t for t in (what, name) if t)
        for line in left_tables(trajectory.model, trajectory.output):
            warnings.warn(f"{label}: {line}" if label else line, AccuracyWarning, stacklevel=2)


def warn_designs_left(excess) -> None:
    """The one line of a sweep: how many designs left an element table, from
    ``excess``, the ``max_table_excess`` of each design (shape (designs,) or
    (scenarios, designs): a design counts when it left a table in any)."""
    left = np.atleast_2d(np.asarray(excess) > 0).any(axis=0)
    if left.any():
        warnings.warn(f"{int(left.sum())} of {left.size} designs left an element table (max_table_excess > 0: "
                      "beyond a table's points its end slopes extend it); simulate one to see which table "
                      "and how far", AccuracyWarning, stacklevel=2)


# -- inverse of a monotone function (static equilibrium) ------------------------
def inverse(force, target, points, steps: int = 1):
    """c with force(c) = target, for ``force`` a strictly increasing function
    (callable on SX), smooth between its kinks, which lie only at ``points``
    (SX or floats, any order): differentiable (CasADi SX).

    The segment holding the solution lies between the largest point with
    force <= target and the smallest with force > target. For a
    piecewise-linear force (``steps`` = 1) one Newton step from the segment's
    midpoint c_m, c_m + (target − force(c_m))/force'(c_m), is exact, and so
    are its derivatives (the result does not depend on c_m within the
    segment). A force smooth but not linear on the segment (a motion-ratio
    table) takes ``steps`` Newton steps, each kept inside the segment; the
    last one gives the implicit-function derivatives at convergence."""
    c = ca.SX.sym("c")
    slope = ca.jacobian(force(c), c)
    big = 1e6
    lo = hi = None
    if not points:
        mid = ca.SX(0)
    else:
        values = [force(b) for b in points]
        for b, v in zip(points, values):
            lo_b, hi_b = ca.if_else(v <= target, b, -big), ca.if_else(v > target, b, big)
            lo = lo_b if lo is None else ca.fmax(lo, lo_b)
            hi = hi_b if hi is None else ca.fmin(hi, hi_b)
        first, last = points[0], points[0]
        for b in points[1:]:
            first, last = ca.fmin(first, b), ca.fmax(last, b)
        mid = ca.if_else(lo <= -big, first - 1.0, ca.if_else(hi >= big, last + 1.0, 0.5 * (lo + hi)))
    for _ in range(steps - 1):
        mid = mid + (target - force(mid)) / ca.substitute(slope, c, mid)
        if lo is not None:
            mid = ca.fmin(ca.fmax(mid, lo), hi)
    return mid + (target - force(mid)) / ca.substitute(slope, c, mid)

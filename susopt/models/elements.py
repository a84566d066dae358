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
force before their first point). It is written in the *ramp basis*

    f(x) = y₀ + s₀ (x − x₀) + Σₖ (sₖ − sₖ₋₁) ramp(x − xₖ),   ramp(r) = (r + |r|)/2,

so it is exact on every segment and costs one ``fabs`` per interior point in
CasADi. CasADi differentiates ``fabs`` at 0 as ``sign(0) = 0``: the Jacobian
at a breakpoint is the *average* of the two one-sided slopes. That is the
slope a linearisation at a kink should use: for a small harmonic motion
about the kink, the first-harmonic (describing-function) gain of a
piecewise-linear element with slopes s₋ and s₊ is exactly (s₋ + s₊)/2, so
modes, frequency responses and LQR/MPC plants of an asymmetric damper at
rest use the mean of its rebound and compression slopes.

The element tables of ``[model]`` (``spring``, ``damper``, ``bump_stop``,
``rebound_stop`` — with ``front_``/``rear_`` prefixes on the half and full
car — and ``tire``) are read into :class:`Group` objects by
:func:`susopt.config.model.groups`; their tunable keys become model
parameters with dotted names (``damper.rebound``, ``front_damper.rebound_scale``,
``bump_stop.clearance_shift``, …).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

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


@dataclass
class Element:
    """One force element of a corner group: ``role`` spring | damper |
    bump_stop | rebound_stop, ``kind`` linear | asymmetric | table, its
    ``curve`` (tables) and the ``params`` it adds to the model."""

    role: str
    kind: str
    curve: Curve | None = None
    params: tuple[Param, ...] = ()


@dataclass
class Group:
    """The force elements of one corner group (``prefix`` "" on the quarter
    car, "front"/"rear" on the half and full car) and the tyre lift-off flag."""

    prefix: str
    elements: dict[str, Element] = field(default_factory=dict)
    lift_off: bool = False

    def name(self, role: str) -> str:
        """Config table / parameter prefix of an element: ``damper`` or ``front_damper``."""
        return f"{self.prefix}_{role}" if self.prefix else role

    @property
    def nonlinear(self) -> bool:
        return self.lift_off or any(e.kind != "linear" for e in self.elements.values())

    @property
    def params(self) -> tuple[Param, ...]:
        return tuple(q for e in self.elements.values() for q in e.params)

    # -- forces ---------------------------------------------------------------------------
    def spring(self, c, P, preload):
        """Spring force (N, compressive) at compression c; a linear spring
        carries ``preload`` (its static share of the weight) at c = 0."""
        e = self.elements.get("spring")
        if e is None or e.kind == "linear":
            return preload + P[_key(self.prefix, LINEAR_KEY["spring"])] * c
        return e.curve.expression(c, P=P)

    def damper(self, v, P):
        """Damper force (N, positive resisting extension) at extension rate v."""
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
        """Bump-stop force (compression c) or rebound-stop force (extension −c), N, ≥ 0."""
        e = self.elements.get(role)
        if e is None:
            return ca.SX(0)
        q = c if role == "bump_stop" else -c
        return e.curve.expression(q, P[f"{self.name(role)}.clearance_shift"], P=P)

    def corner_force(self, c, P, preload):
        """Static force (N, compressive) of spring and stops at compression c."""
        return self.spring(c, P, preload) + self.stop("bump_stop", c, P) - self.stop("rebound_stop", c, P)

    def kinks(self, c, v, P) -> list:
        """Expressions of compression c and extension rate v whose zeros are
        the kinks of this group's forces (for reference solvers' events)."""
        out = [c - b for b in self.breakpoints(P)]
        damper = self.elements.get("damper")
        if damper is not None and damper.kind == "table":
            out += [v - x for x in damper.curve.x[1:-1]] + ([v] if 0.0 not in damper.curve.x[1:-1] else [])
        elif damper is not None and damper.kind == "asymmetric":
            out.append(v)
            n = self.name("damper")
            if f"{n}.knee_velocity" in P:
                out += [v - P[f"{n}.knee_velocity"], v + P[f"{n}.knee_velocity"]]
        return out

    def breakpoints(self, P) -> list:
        """Compressions (m, SX) where the static corner force has a kink."""
        points = []
        spring = self.elements.get("spring")
        if spring is not None and spring.kind == "table":
            points += spring.curve.breakpoints()
        for role, sign in (("bump_stop", 1.0), ("rebound_stop", -1.0)):
            e = self.elements.get(role)
            if e is not None:
                shift = P[f"{self.name(role)}.clearance_shift"]
                points += [sign * (x + shift) for x in e.curve.x]
        return points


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


# -- inverse of a monotone piecewise-linear function (static equilibrium) ------------------------
def inverse(force, target, points, refine: int = 0):
    """c with force(c) = target, for ``force`` a strictly increasing
    piecewise-linear function (callable on SX) with kinks only at ``points``
    (SX or floats, any order): exact and differentiable (CasADi SX).

    The segment holding the solution lies between the largest point with
    force <= target and the smallest with force > target; from its midpoint
    c_m one Newton step c_m + (target − force(c_m))/force'(c_m) is exact, and
    so are its derivatives (the result does not depend on c_m within the
    segment). ``refine``: Newton steps more, for a smoothed model's rounded
    kinks (:data:`SMOOTHING`), where one step is exact only outside them."""
    c = ca.SX.sym("c")
    slope = ca.jacobian(force(c), c)
    if not points:
        mid = ca.SX(0)
    else:
        big = 1e6
        values = [force(b) for b in points]
        lo = hi = None
        for b, v in zip(points, values):
            lo_b, hi_b = ca.if_else(v <= target, b, -big), ca.if_else(v > target, b, big)
            lo = lo_b if lo is None else ca.fmax(lo, lo_b)
            hi = hi_b if hi is None else ca.fmin(hi, hi_b)
        first, last = points[0], points[0]
        for b in points[1:]:
            first, last = ca.fmin(first, b), ca.fmax(last, b)
        mid = ca.if_else(lo <= -big, first - 1.0, ca.if_else(hi >= big, last + 1.0, 0.5 * (lo + hi)))
    c_s = mid + (target - force(mid)) / ca.substitute(slope, c, mid)
    for _ in range(refine):
        c_s = c_s + (target - force(c_s)) / ca.substitute(slope, c, c_s)
    return c_s

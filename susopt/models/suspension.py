"""Quarter, half and full car with nonlinear force elements, about their static equilibrium.

The rigid-body kinematics of :mod:`susopt.models.kinematics`, shared with
``susopt.models.lagrange.vehicle`` (small angles, ISO 8855 axes; the quarter
car is one corner under a heaving body), in absolute coordinates measured
from the *design position* and loaded by gravity:

    M q̈ = −∂V/∂q + Σᵢ [ −(∂cᵢ/∂q) Fᵢ + (∂z_wᵢ/∂q) Tᵢ ]

with V the gravity potential, the seat spring and the anti-roll bars
(½ k_roll ((c_L − c_R)/track)² per axle), cᵢ the compression of corner i
(wheel minus body point, positive in bump), Fᵢ = spring(cᵢ) + bump_stop(cᵢ) −
rebound_stop(−cᵢ) − damper(−ċᵢ) + uᵢ the compressive corner force
(``susopt.models.elements``) and Tᵢ = max(0, k_t (z_r − z_w) + c_t (ż_r − ż_w))
with lift-off (without: the same expression, which may go negative). At the
design position every spring and the tyres are as given by their tables
(a ``linear`` spring carries its corner's static share of the weight at
c = 0, so its design position is the static one).

The static equilibrium q_s(p) (no road, no actuator force) is carried in the
parameter vector as *derived* parameters ``static.<coordinate>``
(:attr:`Model.static`, recomputed by :meth:`Model.param_vector` and
:meth:`Model.complete`); the states are q − q_s, so every displacement output is
measured from the static equilibrium. q_s is computed exactly in CasADi SX
(differentiable, for the NLP): each corner's compression under its static load
is the exact inverse of its monotone piecewise-linear force
(:func:`susopt.models.elements.inverse`); the half car's axle loads and the
full car's symmetric corner loads are statically determinate; the moment of an
off-centre seat on the full car is then taken up by Newton steps on the whole
static system (exact once the kinks are bracketed; the residual is checked).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import PhysicsWarning
from . import full_car, half_car, quarter_car
from .base import GRAVITY, Model, Param, symbols
from .elements import EXCESS_ROLE, LINEAR_KEY, SMOOTHING, Group, inverse, ramp
from .kinematics import QUARTER, SEAT, Kinematics, axle_param, suffix

NEWTON_STEPS = 4
"""Newton steps on the full static system of the full car (off-centre seat)."""

LINEAR = {"quarter_car": quarter_car, "half_car": half_car, "full_car": full_car}
"""The linear model of each kind (its parameters, names, roles and excitation)."""

CORNERS = {"quarter_car": QUARTER, "half_car": half_car.CORNERS, "full_car": full_car.CORNERS}


def build(kind: str, groups: list[Group], smoothing: bool = False, **options) -> Model:
    """The ``kind`` model (quarter_car | half_car | full_car) with the
    element ``groups`` (``susopt.models.elements.parse``); ``options`` as the
    linear builder's (``seat``, ``delay``). ``smoothing``: the tuner's smoothed
    twin, with the parameter :data:`susopt.models.elements.SMOOTHING` rounding
    every kink (0: the exact model's numbers)."""
    linear = LINEAR[kind].build(**options)
    groups = {g.prefix: g for g in groups}
    kin = Kinematics(CORNERS[kind], pitch=kind != "quarter_car", roll=kind == "full_car",
                     seat=kind == "full_car" and "seat_mass" in linear.param_names)
    params = _parameters(linear, groups, kin, smoothing)
    p = symbols("p", [q.name for q in params])
    P = {q.name: p[i] for i, q in enumerate(params)}
    corners = _Corners(kind, kin, groups, P)
    qs = ca.vertcat(*[P[f"static.{d.position}"] for d in kin.dofs])
    q, qd = kin.coordinates()
    u, w = linear.u, linear.w
    # dynamics in the deviation q from the static equilibrium: qa = q + qs
    Q, corner_out, kinks = corners.forces(q, q + qs, qd, u, w)
    qdd = ca.vertcat(*[Q[i] / m for i, m in enumerate(kin.masses(P))])
    rates = {d.position: qd[i] for i, d in enumerate(kin.dofs)} | {d.rate: qdd[i] for i, d in enumerate(kin.dofs)}
    states = {d.position: q[i] for i, d in enumerate(kin.dofs)} | {d.rate: qd[i] for i, d in enumerate(kin.dofs)}
    x = ca.vertcat(*[states[n] for n in linear.states])
    rhs = ca.vertcat(*[rates[n] for n in linear.states])
    qs_tire = [P[axle_param(c.axle, "tire_stiffness")] * -qs[kin.n_body + i] for i, c in enumerate(kin.corners)]
    v = ca.SX.sym("v")
    # the builder serves nonlinear elements; linear ones with constant installation ratios are linear
    nonlinear = any(g.nonlinear for g in groups.values()) or not any(g.installed for g in groups.values())
    return Model(kind=kind, states=linear.states, inputs=linear.inputs, disturbances=linear.disturbances,
                 params=params, x=x, u=u, w=w, p=p, rhs=rhs,
                 outputs=_outputs(kin, groups, P, (q, qd, qdd), u, w, corner_out, qs_tire),
                 roles=_roles(linear, groups, kin),
                 excitation_samples=linear.excitation_samples,
                 static=_static(kind, corners, p, q, u, w), nonlinear=nonlinear,
                 description=linear.description + (" — nonlinear force elements" if nonlinear
                                                    else " — force elements with installation ratios"),
                 statics=_statics(kin, p, P, x, u, w, Q, corner_out, qs_tire),
                 kinks=ca.Function("kinks", [x, u, w, p], [ca.vertcat(*kinks)], ["x", "u", "w", "p"], ["g"]),
                 damper_curve={a: ca.Function(f"damper{a}", [v, p], [g.damper(v, P)]) for a, g in groups.items()},
                 corners=tuple(c.name for c in kin.corners), groups=groups,
                 corner_groups=tuple(c.axle for c in kin.corners))


def _parameters(linear: Model, groups: dict[str, Group], kin: Kinematics, smoothing: bool) -> tuple[Param, ...]:
    """The linear model's parameters without those the elements replace, the
    elements' own (and a smoothed model's rounding), then the derived static
    equilibrium ``static.<coordinate>``."""
    replaced = {axle_param(g.prefix, LINEAR_KEY[r]) for g in groups.values() for r, e in g.elements.items()
                if r in LINEAR_KEY and e.kind != "linear"}
    user = tuple(q for q in linear.params if q.name not in replaced)
    user += tuple(q for g in groups.values() for q in g.params)
    if smoothing:
        user += (Param(SMOOTHING, 0.0, "–", "kink rounding of the element curves (0: exact)", "nonnegative"),)
    return user + tuple(Param(f"static.{d.position}", 0.0, "rad" if d.position in ("pitch", "roll") else "m",
                              f"{d.position} at the static equilibrium, from the design position", "derived")
                        for d in kin.dofs)


class _Corners:
    """The force elements of every corner on the body's kinematics: the
    generalised forces and the corner quantities at any coordinates."""

    def __init__(self, kind: str, kin: Kinematics, groups: dict[str, Group], P: dict):
        self.kind, self.kin, self.groups, self.P = kind, kin, groups, P
        self.loads = _design_loads(kind, kin.corners, P, kin.seat)

    def forces(self, q, qa, va, u, w):
        """(Q, corner quantities, kink expressions) at the absolute coordinates
        ``qa`` (from the design position) and rates ``va``; Q is the
        generalised force (gravity, elements, tyres, anti-roll bars, seat),
        differentiated with respect to the symbols ``q`` (qa = q + constant)."""
        kin, P = self.kin, self.P
        V = kin.gravity_potential(qa, P)
        comp = [kin.compression(qa, i, P) for i in range(len(kin.corners))]
        rate = [kin.compression(va, i, P) for i in range(len(kin.corners))]
        out, kinks, Q = [], [], ca.SX.zeros(kin.n)
        for i, c in enumerate(kin.corners):
            g, ci = self.groups[c.axle], comp[i]
            spring = g.spring(ci, P, self.loads[i])
            bump, rebound = g.stop("bump_stop", ci, P), g.stop("rebound_stop", ci, P)
            damper = g.damper(g.damper_velocity(ci, -rate[i], P), P)
            kt, ct = P[axle_param(c.axle, "tire_stiffness")], P[axle_param(c.axle, "tire_damping")]
            contact = kt * (w[2 * i] - kin.wheel(qa, i)) + ct * (w[2 * i + 1] - kin.wheel(va, i))
            load = self.loads[i] + P[axle_param(c.axle, "unsprung_mass")] * GRAVITY  # static tyre load
            tire = ramp(contact, P, load) if g.lift_off else contact  # max(0, ·), exact, SIMD-friendly
            F = (g.at_wheel("spring", spring, ci, P) + g.at_wheel("bump_stop", bump, ci, P)
                 - g.at_wheel("rebound_stop", rebound, ci, P) - g.at_wheel("damper", damper, ci, P) + u[i])
            kinks.extend(g.kinks(ci, -rate[i], P) + ([contact] if g.lift_off else []))
            Q -= ca.jacobian(ci, q).T * F  # comp is linear in qa = q + qs
            Q[kin.n_body + i] += tire
            out.append({"spring_force": spring, "damper_force": damper, "bump_stop_force": bump,
                        "rebound_stop_force": rebound, "tire_force": tire, "compression": ci,
                        "damper_velocity": g.damper_velocity(ci, kin.travel(va, i, P), P),
                        **_corner_statics(g, ci, P), "excess": _excess(g, ci, -rate[i], P)})
        if kin.roll:
            for bar in kin.anti_roll_energies(comp, P):
                V += bar
        if kin.seat:  # linear seat spring and damper at (seat_x, seat_y)
            V += 0.5 * P["seat_stiffness"] * kin.seat_travel(qa, P) ** 2
            Q -= P["seat_damping"] * kin.seat_travel(va, P) * ca.jacobian(kin.seat_travel(q, P), q).T
        Q -= ca.gradient(V, q)
        return Q, out, kinks


def _corner_statics(g: Group, c, P) -> dict:
    """The spring's own compression and each stop's clearance (m of wheel
    travel from compression c to where its force begins; NaN without the stop)."""
    out = {"spring_compression": g.coordinate("spring", c, P)}
    out["bump_stop_clearance"] = g.contact("bump_stop", P) - c if "bump_stop" in g.elements else ca.SX(np.nan)
    out["rebound_stop_clearance"] = c - g.contact("rebound_stop", P) if "rebound_stop" in g.elements else ca.SX(np.nan)
    return out


def _excess(g: Group, c, v, P) -> dict:
    """Output stem -> how far each table of the group lies outside its points
    at wheel compression c and wheel extension rate v (:meth:`TableRange.excess`),
    and under :data:`EXCESS_ROLE` the largest of their sizes (max(a, b) as
    (a + b + |a − b|)/2, cheap in the sweep kernel)."""
    out, largest = {}, None
    for table, where in g.tables():
        if where == "wheel":
            x = c
        elif where == "damper":
            x = g.damper_velocity(c, v, P)
        else:
            x = g.coordinate(where, c, P)
            if "stop" in where:
                x = x - P[f"{g.name(where)}.clearance_shift"]
        out[table.stem] = table.excess(x)
        size = table.beyond(x)
        largest = size if largest is None else 0.5 * (largest + size + ca.fabs(largest - size))
    if largest is not None:
        out[EXCESS_ROLE] = largest
    return out


def _outputs(kin: Kinematics, groups: dict[str, Group], P: dict, coordinates, u, w, corner_out, qs_tire) -> dict:
    """The ``coordinates`` (q, q', q''), and per corner the kinematics, the
    (total) tyre force, the tyre load ratio total/static (1 at rest, exactly
    0 while a lift-off tyre is airborne) and the dynamic ratio
    (total − static)/static, the actuator and element forces and the damper
    velocity; the seat travel."""
    q, qd, qdd = coordinates
    outputs = kin.dof_outputs(q, qd, qdd)
    rebound_stops = any("rebound_stop" in g.elements for g in groups.values())
    for i, c in enumerate(kin.corners):
        s, o = suffix(c), corner_out[i]
        outputs.update(kin.corner_outputs(q, w, i, P))
        outputs.update({
            f"tire_force{s}": o["tire_force"],
            f"tire_load_ratio{s}": o["tire_force"] / qs_tire[i],
            f"dynamic_tire_load_ratio{s}": (o["tire_force"] - qs_tire[i]) / qs_tire[i],
            f"force{s}": u[i],
            f"spring_force{s}": o["spring_force"],
            f"damper_force{s}": o["damper_force"],
            f"damper_velocity{s}": o["damper_velocity"],
            f"bump_stop_force{s}": o["bump_stop_force"],
        })
        if rebound_stops:
            outputs[f"rebound_stop_force{s}"] = o["rebound_stop_force"]
        outputs.update({f"{stem}{s}": value for stem, value in o["excess"].items()})
    if kin.seat:
        outputs["seat_travel"] = kin.seat_travel(q, P)
    return outputs


def _roles(linear: Model, groups: dict[str, Group], kin: Kinematics) -> dict:
    """The linear model's roles, with the bump-stop and (lift-off) tyre
    forces and the table excess (``table_excess``: per corner, the largest over its tables)."""
    roles = dict(linear.roles)
    names = [suffix(c) for c in kin.corners]
    if any("bump_stop" in g.elements for g in groups.values()):
        roles["bump_stop_force"] = tuple(f"bump_stop_force{s}" for s in names)
    if any(g.lift_off for g in groups.values()):
        roles["tire_force"] = tuple(f"tire_force{s}" for s in names)
    excess = tuple(f"{EXCESS_ROLE}{suffix(c)}" for c in kin.corners if groups[c.axle].tables())
    if excess:
        roles[EXCESS_ROLE] = excess
    return roles


STATICS = ("wheel_compression", "spring_compression", "spring_force", "bump_stop_force", "rebound_stop_force",
           "bump_stop_clearance", "rebound_stop_clearance")
"""Per-corner quantities at rest of :attr:`Model.statics` (before the tyre load and the residual)."""


def _statics(kin: Kinematics, p, P, x, u, w, Q, corner_out, qs_tire) -> ca.Function:
    """Function p -> per corner at the static equilibrium: the wheel's and
    the spring's compression (m, from the design position), the spring and
    stop forces (N, on their own side), each stop's clearance (m of wheel
    travel to where its force begins; NaN without it), the tyre load (N);
    and the largest static force residual (relative to the weight)."""
    rest = ca.vertcat(x, u, w)
    zero = ca.DM.zeros(rest.numel())
    columns = {"wheel_compression": "compression"} | {k: k for k in STATICS[1:]}
    at_rest = [ca.substitute(ca.vertcat(*[o[columns[k]] for o in corner_out]), rest, zero) for k in STATICS]
    residual = ca.mmax(ca.fabs(ca.substitute(Q, rest, zero))) / kin.weight(P)
    return ca.Function("statics", [p], [*at_rest, ca.vertcat(*qs_tire), residual],
                       ["p"], [*STATICS, "tire_load", "residual"])


def _design_loads(kind, corners, P, seat) -> list:
    """Static load (N) of each corner's suspension from statics: the sprung
    weight split by the axle distances (and the seat's pitch moment), equally
    over an axle's two sides."""
    g = GRAVITY
    if kind == "quarter_car":
        return [P["sprung_mass"] * g]
    a, b = P["front_axle_distance"], P["rear_axle_distance"]
    weight, moment = P["sprung_mass"] * g, 0.0  # moment about the centre of gravity, nose down
    if seat:
        weight += P["seat_mass"] * g
        moment = P["seat_mass"] * g * P["seat_x"]
    front = (weight * b + moment) / (a + b)
    rear = weight - front
    per = 1 if kind == "half_car" else 2
    return [(front if c.axle == "front" else rear) / per for c in corners]


def _static(kind: str, corners: _Corners, p, q, u, w) -> ca.Function:
    """SX Function p -> q_s, the static equilibrium from the design position."""
    g, kin, P = GRAVITY, corners.kin, corners.P
    wheels, bodies = [], []
    for i, c in enumerate(kin.corners):
        grp, L = corners.groups[c.axle], corners.loads[i]
        steps = max(grp.newton_steps, 1 + NEWTON_STEPS) if SMOOTHING in P else grp.newton_steps
        comp = inverse(lambda s, grp=grp, L=L: grp.corner_force(s, P, L), L, grp.breakpoints(P), steps)
        zw = -(L + P[axle_param(c.axle, "unsprung_mass")] * g) / P[axle_param(c.axle, "tire_stiffness")]
        wheels.append(zw)
        bodies.append(zw - comp)
    if kind == "quarter_car":
        pose = [bodies[0]]
    else:
        a, b = P["front_axle_distance"], P["rear_axle_distance"]
        front = sum(bodies[i] for i, c in enumerate(kin.corners) if c.axle == "front")
        rear = sum(bodies[i] for i, c in enumerate(kin.corners) if c.axle == "rear")
        per = 1 if kind == "half_car" else 2
        front, rear = front / per, rear / per
        theta = (rear - front) / (a + b)
        pose = [front + a * theta, theta] + ([ca.SX(0)] if kind == "full_car" else [])
    qs = pose + wheels
    if kin.seat:
        qs.append(kin.point(ca.vertcat(*pose), SEAT, P) - P["seat_mass"] * g / P["seat_stiffness"])
    qs = ca.vertcat(*qs)
    if kind == "full_car":
        zero_u, zero_w = ca.SX.zeros(u.numel()), ca.SX.zeros(w.numel())
        G = corners.forces(q, q, ca.SX.zeros(kin.n), zero_u, zero_w)[0]
        J = ca.jacobian(G, q)
        newton = ca.Function("newton", [q, p], [q - ca.solve(J, G)])
        for _ in range(NEWTON_STEPS):
            qs = newton(qs, p)
    return ca.Function("static", [p], [qs], ["p"], ["q_static"])


STATIC_RESIDUAL = 1e-9
"""Largest accepted static force residual, relative to the weight."""


def check_static(model: Model, values, table):
    """Refuse a design without a static equilibrium inside its spring tables
    (one line naming the spring table and the preload needed), warn when a
    stop carries load at rest (one :class:`~susopt.errors.PhysicsWarning` line
    per stop) and report the static equilibrium (:func:`static_report`)."""
    p = model.param_vector(values)
    rest = {k: np.array(v, dtype=float).ravel() for k, v in model.statics(p=p).items()}
    if not rest["residual"][0] <= STATIC_RESIDUAL:
        raise table.error("", f"no static equilibrium found (force residual {rest['residual'][0]:.3g} of the weight)")
    for i, axle in enumerate(model.corner_groups):
        _check_spring(model.groups[axle], rest["spring_compression"][i], rest["spring_force"][i], table)
    _warn_stops_at_rest(model, rest)
    return static_report(model, rest)


def _check_spring(group: Group, c: float, force: float, table) -> None:
    """A spring table must hold the static position (its own compression c, force N)."""
    spring = group.elements.get("spring")
    if spring is None or spring.kind != "table":
        return
    curve = spring.curve
    lo, hi = curve.x[0], curve.x[-1]
    if lo <= c <= hi:
        return
    if c > hi:
        need = force - curve.y[-1]
        what = (f"cannot carry its static load {force:.6g} N within its travel (up to {hi:g} m, "
                f"{curve.y[-1]:.6g} N; it would compress {c:.4g} m): add {need:.4g} N of preload")
    else:
        need = curve.y[0] - force
        what = (f"its force at the first point ({lo:g} m, {curve.y[0]:.6g} N) exceeds the static "
                f"load {force:.6g} N (it would extend to {c:.4g} m): remove {need:.4g} N of preload")
    raise table.error(f"{group.name('spring')}.force", f"no static equilibrium within the table: the spring {what}")


def _warn_stops_at_rest(model: Model, rest: dict) -> None:
    """One line per stop that carries load at the static equilibrium."""
    import warnings
    for role, where in (("bump_stop", "model.bump_stop.compression"), ("rebound_stop", "model.rebound_stop.extension")):
        for axle, group in model.groups.items():
            corners = [i for i, g in enumerate(model.corner_groups) if g == axle and rest[f"{role}_force"][i] > 0]
            if not corners:
                continue
            worst = max(corners, key=lambda i: rest[f"{role}_force"][i])
            at = f" at {', '.join(model.corners[i] for i in corners)}" if model.corners[worst] else ""
            name = group.name(role)
            warnings.warn(f"the {name.replace('_', ' ')} carries {rest[f'{role}_force'][worst]:.4g} N at rest{at} "
                          f"(the static position is {-1e3 * rest[f'{role}_clearance'][worst]:.3g} mm of wheel "
                          f"travel into it): move it ({where.replace(role, name)} or {name}.clearance_shift) "
                          "or change the spring", PhysicsWarning, stacklevel=4)


def static_report(model: Model, rest: dict) -> dict:
    """The static equilibrium as ``metrics.json`` reports it: per corner the
    spring's and the wheel's compression (m, from the design position), the
    tyre load (N) and each stop's clearance (m of wheel travel from the static
    position to where the stop's force begins; negative: it carries load at
    rest); plain numbers on the quarter car."""
    keys = ["spring_compression", "wheel_compression", "tire_load"]
    keys += [f"{role}_clearance" for role in ("bump_stop", "rebound_stop")
             if any(role in g.elements for g in model.groups.values())]
    report = {}
    for key in keys:
        values = {c: float(v) for c, v in zip(model.corners, rest[key]) if np.isfinite(v)}
        report[key] = values[""] if model.corners == ("",) else values
    return report

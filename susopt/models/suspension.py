"""Quarter, half and full car with nonlinear force elements, about their static equilibrium.

The same rigid-body kinematics as ``susopt.models.lagrange.vehicle`` (small
angles, ISO 8855 axes; the quarter car is one corner under a heaving body),
written in absolute coordinates measured from the *design position* and
loaded by gravity:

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

from . import full_car, half_car, quarter_car
from .base import GRAVITY, Model, Param, symbols
from .elements import LINEAR_KEY, Group, inverse, ramp
from .lagrange import Corner

NEWTON_STEPS = 4
"""Newton steps on the full static system of the full car (off-centre seat)."""

_QUARTER = (Corner("", "", lambda P: 0.0, lambda P: 0.0),)
SEAT = Corner("seat", "", lambda P: P["seat_x"], lambda P: P["seat_y"])


def _sfx(corner: Corner) -> str:
    return f"_{corner.name}" if corner.name else ""


def _p(axle: str, key: str) -> str:
    return f"{axle}_{key}" if axle else key


def build(kind: str, groups: list[Group], **options) -> Model:
    """The ``kind`` model (quarter_car | half_car | full_car) with the
    element ``groups`` (``susopt.models.elements.parse``); ``options`` as the
    linear builder's (``seat``, ``delay``)."""
    module = {"quarter_car": quarter_car, "half_car": half_car, "full_car": full_car}[kind]
    linear = module.build(**options)
    groups = {g.prefix: g for g in groups}
    replaced = {_p(g.prefix, LINEAR_KEY[r]) for g in groups.values() for r, e in g.elements.items()
                if r in LINEAR_KEY and e.kind != "linear"}
    user = tuple(q for q in linear.params if q.name not in replaced)
    user += tuple(q for g in groups.values() for q in g.params)
    roll = kind == "full_car"
    seat = roll and "seat_mass" in linear.param_names
    corners = {"quarter_car": _QUARTER, "half_car": half_car.CORNERS, "full_car": full_car.CORNERS}[kind]

    body = [("body_displacement", "body_velocity", "body_acceleration", "sprung_mass")]
    if kind != "quarter_car":
        body.append(("pitch", "pitch_rate", "pitch_acceleration", "pitch_inertia"))
    if roll:
        body.append(("roll", "roll_rate", "roll_acceleration", "roll_inertia"))
    dofs = body + [(f"wheel_displacement{_sfx(c)}", f"wheel_velocity{_sfx(c)}", f"wheel_acceleration{_sfx(c)}",
                    _p(c.axle, "unsprung_mass")) for c in corners]
    if seat:
        dofs.append(("seat_displacement", "seat_velocity", "seat_acceleration", "seat_mass"))
    derived = tuple(Param(f"static.{d[0]}", 0.0, "rad" if d[0] in ("pitch", "roll") else "m",
                          f"{d[0]} at the static equilibrium, from the design position", "derived")
                    for d in dofs)
    params = user + derived
    p = symbols("p", [q.name for q in params])
    P = {q.name: p[i] for i, q in enumerate(params)}
    nb, n = len(body), len(dofs)
    qs = ca.vertcat(*[P[q.name] for q in derived])
    q, qd = symbols("x", [d[0] for d in dofs]), symbols("x", [d[1] for d in dofs])
    u, w = linear.u, linear.w
    mass = [P[d[3]] for d in dofs]

    def point(v, c: Corner):
        out = v[0]
        if nb > 1:
            out = out - c.x(P) * v[1]
        if roll:
            out = out + c.y(P) * v[2]
        return out

    loads = _design_loads(kind, corners, P, seat)
    kinks: list = []  # filled by forces(): zeros of these are the kinks of the right-hand side

    def forces(qa, va, u, w):
        """Generalised forces (gravity, elements, tyres) and the corner quantities."""
        V = GRAVITY * sum(mass[i] * qa[i] for i in range(n) if i == 0 or i >= nb)
        comp, rate, out, Q = [], [], [], ca.SX.zeros(n)
        kinks.clear()
        for i, c in enumerate(corners):
            comp.append(qa[nb + i] - point(qa, c))
            rate.append(va[nb + i] - point(va, c))
        for i, c in enumerate(corners):
            g, ci = groups[c.axle], comp[i]
            spring = g.spring(ci, P, loads[i])
            bump, rebound = g.stop("bump_stop", ci, P), g.stop("rebound_stop", ci, P)
            damper = g.damper(-rate[i], P)
            kt, ct = P[_p(c.axle, "tire_stiffness")], P[_p(c.axle, "tire_damping")]
            zr, vr = w[2 * i], w[2 * i + 1]
            contact = kt * (zr - qa[nb + i]) + ct * (vr - va[nb + i])
            tire = ramp(contact) if g.lift_off else contact  # max(0, ·), exact, SIMD-friendly
            F = spring + bump - rebound - damper + u[i]
            kinks.extend(g.kinks(ci, -rate[i], P) + ([contact] if g.lift_off else []))
            Q -= ca.jacobian(ci, q).T * F  # comp is linear in qa = q + qs
            Q[nb + i] += tire
            out.append({"spring_force": spring, "damper_force": damper, "bump_stop_force": bump,
                        "rebound_stop_force": rebound, "tire_force": tire, "compression": ci})
        if roll:
            for axle, (left, right) in (("front", (0, 1)), ("rear", (2, 3))):
                V += (0.5 * P[f"{axle}_anti_roll_stiffness"]
                      * ((comp[left] - comp[right]) / P[f"{axle}_track"]) ** 2)
        if seat:  # linear seat spring and damper at (seat_x, seat_y)
            V += 0.5 * P["seat_stiffness"] * (qa[-1] - point(qa, SEAT)) ** 2
            Q -= P["seat_damping"] * (va[-1] - point(va, SEAT)) * ca.jacobian(q[-1] - point(q, SEAT), q).T
        Q -= ca.gradient(V, q)
        return Q, out

    # dynamics in the deviation q from the static equilibrium: qa = q + qs
    Q, corner_out = forces(q + qs, qd, u, w)
    kink_exprs = ca.vertcat(*kinks)
    qdd = ca.vertcat(*[Q[i] / mass[i] for i in range(n)])
    static = _static(kind, corners, groups, p, P, q, u, w, forces, loads, point, seat)

    exprs = {d[0]: q[i] for i, d in enumerate(dofs)}
    exprs.update({d[1]: qd[i] for i, d in enumerate(dofs)})
    rates = {d[0]: qd[i] for i, d in enumerate(dofs)}
    rates.update({d[1]: qdd[i] for i, d in enumerate(dofs)})
    x = ca.vertcat(*[exprs[s] for s in linear.states])
    rhs = ca.vertcat(*[rates[s] for s in linear.states])

    outputs = {d[0]: q[i] for i, d in enumerate(dofs)}
    outputs.update({d[1]: qd[i] for i, d in enumerate(dofs)})
    outputs.update({d[2]: qdd[i] for i, d in enumerate(dofs)})
    rebound_stops = any("rebound_stop" in g.elements for g in groups.values())
    qs_tire = [P[_p(c.axle, "tire_stiffness")] * -qs[nb + i] for i, c in enumerate(corners)]
    for i, c in enumerate(corners):
        s, o = _sfx(c), corner_out[i]
        if s:
            outputs[f"body_displacement{s}"] = point(q, c)
        outputs.update({
            f"suspension_travel{s}": point(q, c) - q[nb + i],
            f"tire_deflection{s}": q[nb + i] - w[2 * i],
            f"tire_force{s}": o["tire_force"],
            f"tire_load_ratio{s}": (o["tire_force"] - qs_tire[i]) / qs_tire[i],
            f"force{s}": u[i],
            f"spring_force{s}": o["spring_force"],
            f"damper_force{s}": o["damper_force"],
            f"damper_velocity{s}": point(qd, c) - qd[nb + i],
            f"bump_stop_force{s}": o["bump_stop_force"],
        })
        if rebound_stops:
            outputs[f"rebound_stop_force{s}"] = o["rebound_stop_force"]
    if seat:
        outputs["seat_travel"] = q[-1] - point(q, SEAT)
    roles = dict(linear.roles)
    names = [_sfx(c) for c in corners]
    if any("bump_stop" in g.elements for g in groups.values()):
        roles["bump_stop_force"] = tuple(f"bump_stop_force{s}" for s in names)
    if any(g.lift_off for g in groups.values()):
        roles["tire_force"] = tuple(f"tire_force{s}" for s in names)

    model = Model(kind=kind, states=linear.states, inputs=linear.inputs, disturbances=linear.disturbances,
                  params=params, x=x, u=u, w=w, p=p, rhs=rhs, outputs=outputs, roles=roles,
                  excitation_samples=linear.excitation_samples, static=static,
                  nonlinear=True, description=linear.description + " — nonlinear force elements")
    rest = ca.vertcat(x, u, w)
    at_rest = [ca.substitute(e, rest, ca.DM.zeros(rest.numel())) for e in (
        Q, ca.vertcat(*[o["compression"] for o in corner_out]), ca.vertcat(*[o["spring_force"] for o in corner_out]))]
    weight = GRAVITY * sum(mass[i] for i in range(n) if i == 0 or i >= nb)
    model.statics = ca.Function("statics", [p], [at_rest[1], at_rest[2], ca.vertcat(*qs_tire),
                                                 ca.mmax(ca.fabs(at_rest[0])) / weight],
                                ["p"], ["spring_compression", "spring_force", "tire_load", "residual"])
    model.kinks = ca.Function("kinks", [x, u, w, p], [kink_exprs], ["x", "u", "w", "p"], ["g"])
    v = ca.SX.sym("v")
    model.damper_curve = {a: ca.Function(f"damper{a}", [v, p], [g.damper(v, P)]) for a, g in groups.items()}
    model.corners = tuple(c.name for c in corners)
    model.groups = groups
    model.corner_groups = tuple(c.axle for c in corners)
    return model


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


def _static(kind, corners, groups, p, P, q, u, w, forces, loads, point, seat):
    """SX Function p -> q_s, the static equilibrium from the design position."""
    g = GRAVITY
    wheels, bodies = [], []
    for i, c in enumerate(corners):
        grp, L = groups[c.axle], loads[i]
        comp = inverse(lambda s, grp=grp, L=L: grp.corner_force(s, P, L), L, grp.breakpoints(P))
        zw = -(L + P[_p(c.axle, "unsprung_mass")] * g) / P[_p(c.axle, "tire_stiffness")]
        wheels.append(zw)
        bodies.append(zw - comp)
    if kind == "quarter_car":
        pose = [bodies[0]]
    else:
        a, b = P["front_axle_distance"], P["rear_axle_distance"]
        front = sum(bodies[i] for i, c in enumerate(corners) if c.axle == "front")
        rear = sum(bodies[i] for i, c in enumerate(corners) if c.axle == "rear")
        per = 1 if kind == "half_car" else 2
        front, rear = front / per, rear / per
        theta = (rear - front) / (a + b)
        pose = [front + a * theta, theta] + ([ca.SX(0)] if kind == "full_car" else [])
    qs = pose + wheels
    if seat:
        qs.append(point(ca.vertcat(*pose), SEAT) - P["seat_mass"] * g / P["seat_stiffness"])
    qs = ca.vertcat(*qs)
    if kind == "full_car":
        n = q.numel()
        zero_u, zero_w = ca.SX.zeros(u.numel()), ca.SX.zeros(w.numel())
        G = forces(q, ca.SX.zeros(n), zero_u, zero_w)[0]
        J = ca.jacobian(G, q)
        newton = ca.Function("newton", [q, p], [q - ca.solve(J, G)])
        for _ in range(NEWTON_STEPS):
            qs = newton(qs, p)
    return ca.Function("static", [p], [qs], ["p"], ["q_static"])


STATIC_RESIDUAL = 1e-9
"""Largest accepted static force residual, relative to the weight."""


def check_static(model: Model, values, table):
    """Refuse a design without a static equilibrium inside its spring tables
    (one line naming the spring table and the preload needed) and report the
    static equilibrium: {spring_compression: {corner: m}, tire_load: {corner: N}}."""
    p = model.param_vector(values)
    comp, spring_force, load, residual = (np.array(v, dtype=float).ravel() for v in model.statics(p))
    if not residual[0] <= STATIC_RESIDUAL:
        raise table.error("", f"no static equilibrium found (force residual {residual[0]:.3g} of the weight)")
    for i, (corner, axle) in enumerate(zip(model.corners, model.corner_groups)):
        group = model.groups[axle]
        spring = group.elements.get("spring")
        if spring is None or spring.kind != "table":
            continue
        curve, c = spring.curve, comp[i]
        force = spring_force[i]
        lo, hi = curve.x[0], curve.x[-1]
        if lo <= c <= hi:
            continue
        name = group.name("spring")
        if c > hi:
            need = force - curve.y[-1]
            what = (f"cannot carry its static load {force:.6g} N within its travel (up to {hi:g} m, "
                    f"{curve.y[-1]:.6g} N; it would compress {c:.4g} m): add {need:.4g} N of preload")
        else:
            need = curve.y[0] - force
            what = (f"its force at the first point ({lo:g} m, {curve.y[0]:.6g} N) exceeds the static "
                    f"load {force:.6g} N (it would extend to {c:.4g} m): remove {need:.4g} N of preload")
        raise table.error(f"{name}.force", f"no static equilibrium within the table: the spring {what}")
    if model.corners == ("",):  # the quarter car: one corner, plain numbers
        return {"spring_compression": float(comp[0]), "tire_load": float(load[0])}
    return {"spring_compression": dict(zip(model.corners, comp.tolist())),
            "tire_load": dict(zip(model.corners, load.tolist()))}

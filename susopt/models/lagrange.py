"""Equations of motion from the Lagrangian, by CasADi symbolic differentiation.

Given generalised coordinates q (SX column), their rates q', the kinetic
energy T(q, q'), the potential energy V(q, ...), the Rayleigh dissipation
function D(q', ...) and the generalised non-conservative forces Q (all SX
expressions; road inputs and actuator forces may appear in V, D and Q),
Lagrange's equations

    d/dt (∂T/∂q') − ∂T/∂q + ∂V/∂q + ∂D/∂q' = Q

are written as M(q) q'' = F(q, q', ...), with M = ∂²T/∂q'² and

    F = Q − (∂/∂q (∂T/∂q')) q' + ∂T/∂q − ∂V/∂q − ∂D/∂q'.

For a linear system (T quadratic in q' with constant M, V and D quadratic)
this is M q'' + C q' + K q = Q_ext with C = −∂F/∂q', K = −∂F/∂q and
Q_ext = F(q = 0, q' = 0): :meth:`Lagrangian.matrices` returns M, C, K as SX.
Nothing is typed by hand: every matrix is a derivative of the energies.

:func:`vehicle` assembles the half and full car Models from their energies.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import casadi as ca

from .base import GRAVITY, Model, Param, symbols


@dataclass
class Lagrangian:
    """Second-order equations of motion of (q, q', T, V, D, Q); see the module docstring.

    ``q`` and ``qdot`` are SX columns of symbols; ``T``, ``V``, ``D`` are SX
    scalars (J, J and W/2: the dissipated power is 2D for a quadratic D) and
    ``Q`` an SX column like ``q`` (N or N m), or None for no external forces.
    """

    q: ca.SX
    qdot: ca.SX
    T: ca.SX
    V: ca.SX
    D: ca.SX
    Q: ca.SX | None = None

    def __post_init__(self):
        q, qd = self.q, self.qdot
        Q = ca.SX.zeros(q.numel()) if self.Q is None else self.Q
        momentum = ca.gradient(self.T, qd)
        self.M = ca.jacobian(momentum, qd)
        self.F = (Q - ca.mtimes(ca.jacobian(momentum, q), qd) + ca.gradient(self.T, q)
                  - ca.gradient(self.V, q) - ca.gradient(self.D, qd))

    @cached_property
    def accelerations(self) -> ca.SX:
        """q'' = M⁻¹ F: a division per row when M is diagonal, else a symbolic solve."""
        M = self.M
        n = M.shape[0]
        rows, cols = M.sparsity().get_triplet()
        if rows == cols:
            return ca.vertcat(*[self.F[i] / M[i, i] for i in range(n)])
        return ca.solve(M, self.F)

    def first_order(self, interleave: bool = False) -> tuple[ca.SX, ca.SX]:
        """States x and dx/dt: x = [q; q'] (or q1, q1', q2, q2', … if ``interleave``)."""
        qdd = self.accelerations
        n = self.q.numel()
        if interleave:
            x = ca.vertcat(*[e for i in range(n) for e in (self.q[i], self.qdot[i])])
            xdot = ca.vertcat(*[e for i in range(n) for e in (self.qdot[i], qdd[i])])
            return x, xdot
        return ca.vertcat(self.q, self.qdot), ca.vertcat(self.qdot, qdd)

    def matrices(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """M, C, K (SX) of the linearisation at q = q' = 0 (exact for linear systems)."""
        state = ca.vertcat(self.q, self.qdot)
        rest = ca.SX.zeros(state.numel())
        M, C, K = self.M, -ca.jacobian(self.F, self.qdot), -ca.jacobian(self.F, self.q)
        return tuple(ca.substitute(m, state, rest) for m in (M, C, K))

    def static_deflection(self, weight: ca.SX) -> ca.SX:
        """q at rest under the gravity potential ``weight`` (J, e.g. g Σ mᵢ zᵢ(q)):
        the solution of K q = −∂weight/∂q, with the other inputs at zero."""
        _, _, K = self.matrices()
        return -ca.solve(K, ca.gradient(weight, self.q))

    def energy(self) -> ca.SX:
        """Stored energy T + V (J)."""
        return self.T + self.V

    def input_power(self, positions: ca.SX, rates: ca.SX) -> ca.SX:
        """Power (W) fed in by prescribed inputs (road heights ``positions``
        with rates ``rates``): Σ rate · (∂V/∂position + ∂D/∂rate). With D
        quadratic in (q', rates), d(T + V)/dt = q'ᵀQ − 2D + this power."""
        return ca.dot(rates, ca.gradient(self.V, positions) + ca.gradient(self.D, rates))


# -- vehicle assembly: a rigid body on wheel stations, optionally with a seat -----------------

@dataclass(frozen=True)
class Corner:
    """A wheel station: output suffix ``name``, axle (``front``/``rear``, the
    parameter prefix), and its position as functions of the parameter symbols:
    ``x`` ahead of the centre of gravity and ``y`` left of it (m)."""

    name: str
    axle: str
    x: Callable[[dict], ca.SX]
    y: Callable[[dict], ca.SX]


def vehicle(kind: str, params: tuple[Param, ...], corners: tuple[Corner, ...], roll: bool,
            seat: bool, excitation_samples, description: str) -> Model:
    """A vehicle Model from its energies (small angles, displacements from
    static equilibrium, ISO 8855 axes: x forward, y left, z up).

    Body: heave z at the centre of gravity, pitch θ (positive nose down) and,
    with ``roll``, roll φ (positive left side up); the body point at (x, y)
    moves z − x θ + y φ. Each corner has an unsprung mass on a tyre spring and
    damper over its road input, a suspension spring and damper, and an
    actuator force (positive pushes the body up and the wheel down). With
    ``seat`` a seat mass hangs on a spring and damper at (seat_x, seat_y).

    The returned model also carries ``lagrangian`` (the :class:`Lagrangian`)
    and ``energy``, a Function (x, u, w, p) -> (stored energy T + V in J,
    dissipated power 2D, road power, actuator power in W).
    """
    names = [q.name for q in params]
    p = symbols("p", names)
    P = {n: p[i] for i, n in enumerate(names)}
    body = [("body_displacement", "body_velocity", "body_acceleration", P["sprung_mass"]),
            ("pitch", "pitch_rate", "pitch_acceleration", P["pitch_inertia"])]
    if roll:
        body.append(("roll", "roll_rate", "roll_acceleration", P["roll_inertia"]))
    dofs = body + [(f"wheel_displacement_{c.name}", f"wheel_velocity_{c.name}",
                    f"wheel_acceleration_{c.name}", P[f"{c.axle}_unsprung_mass"]) for c in corners]
    if seat:
        dofs.append(("seat_displacement", "seat_velocity", "seat_acceleration", P["seat_mass"]))
    q, qd = symbols("x", [d[0] for d in dofs]), symbols("x", [d[1] for d in dofs])
    u = symbols("u", [f"force_{c.name}" for c in corners])
    w = symbols("w", [n for c in corners for n in (f"road_{c.name}", f"road_velocity_{c.name}")])
    nb = len(body)

    def point(v, x, y):
        return v[0] - x * v[1] + (y * v[2] if roll else 0)

    T = 0.5 * sum(d[3] * qd[i] ** 2 for i, d in enumerate(dofs))
    V, D = ca.SX(0), ca.SX(0)
    travel, travel_rate, tire_def, tire_force = [], [], [], []
    for i, c in enumerate(corners):
        x, y, a = c.x(P), c.y(P), c.axle
        zw, vw, zr, vr = q[nb + i], qd[nb + i], w[2 * i], w[2 * i + 1]
        travel.append(point(q, x, y) - zw)
        travel_rate.append(point(qd, x, y) - vw)
        tire_def.append(zw - zr)
        tire_force.append(P[f"{a}_tire_stiffness"] * (zr - zw) + P[f"{a}_tire_damping"] * (vr - vw))
        V += 0.5 * P[f"{a}_spring_stiffness"] * travel[-1] ** 2 + 0.5 * P[f"{a}_tire_stiffness"] * tire_def[-1] ** 2
        D += 0.5 * P[f"{a}_damping"] * travel_rate[-1] ** 2 + 0.5 * P[f"{a}_tire_damping"] * (vw - vr) ** 2
    if roll:  # anti-roll bars: ½ k_roll ((travel_left − travel_right)/track)² per axle
        for axle, left, right in (("front", 0, 1), ("rear", 2, 3)):
            V += 0.5 * P[f"{axle}_anti_roll_stiffness"] * ((travel[left] - travel[right]) / P[f"{axle}_track"]) ** 2
    if seat:
        seat_travel = q[-1] - point(q, P["seat_x"], P["seat_y"])
        V += 0.5 * P["seat_stiffness"] * seat_travel ** 2
        D += 0.5 * P["seat_damping"] * (qd[-1] - point(qd, P["seat_x"], P["seat_y"])) ** 2
    travel_v = ca.vertcat(*travel)
    Q = ca.mtimes(ca.jacobian(travel_v, q).T, u)
    lag = Lagrangian(q, qd, T, V, D, Q)
    x, xdot = lag.first_order()
    qdd = lag.accelerations

    weight = GRAVITY * sum(d[3] * q[i] for i, d in enumerate(dofs) if i == 0 or i >= nb)
    static = lag.static_deflection(weight)
    outputs = {d[0]: q[i] for i, d in enumerate(dofs)}
    outputs.update({d[1]: qd[i] for i, d in enumerate(dofs)})
    outputs.update({d[2]: qdd[i] for i, d in enumerate(dofs)})
    for i, c in enumerate(corners):
        static_load = -P[f"{c.axle}_tire_stiffness"] * static[nb + i]
        outputs.update({
            f"body_displacement_{c.name}": point(q, c.x(P), c.y(P)),
            f"suspension_travel_{c.name}": travel[i],
            f"tire_deflection_{c.name}": tire_def[i],
            f"tire_force_{c.name}": tire_force[i],
            f"tire_load_ratio_{c.name}": tire_force[i] / static_load,
            f"force_{c.name}": u[i],
        })
    if seat:
        outputs["seat_travel"] = seat_travel
    roles = {"displacement": ("body_displacement",), "acceleration": ("body_acceleration",),
             "travel": tuple(f"suspension_travel_{c.name}" for c in corners),
             "tire_load_ratio": tuple(f"tire_load_ratio_{c.name}" for c in corners)}
    if seat:
        roles["seat_acceleration"] = ("seat_acceleration",)
    model = Model(kind=kind, states=tuple(d[0] for d in dofs) + tuple(d[1] for d in dofs),
                  inputs=tuple(f"force_{c.name}" for c in corners),
                  disturbances=tuple(f"{k}_{c.name}" for c in corners for k in ("road", "road_velocity")),
                  params=params, x=x, u=u, w=w, p=p, rhs=xdot, outputs=outputs, roles=roles,
                  excitation_samples=excitation_samples, description=description)
    road_power = lag.input_power(w[0::2], w[1::2])
    model.lagrangian = lag
    model.energy = ca.Function("energy", [x, u, w, p], [lag.energy(), 2 * D, road_power, ca.dot(qd, Q)],
                               ["x", "u", "w", "p"], ["stored", "dissipated_power", "road_power",
                                                      "actuator_power"])
    return model

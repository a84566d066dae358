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

import casadi as ca

from .base import Model, Param, symbols
from .kinematics import Corner, Kinematics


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

def vehicle(kind: str, params: tuple[Param, ...], corners: tuple[Corner, ...], roll: bool,
            seat: bool, excitation_samples, description: str) -> Model:
    """A vehicle Model from its energies (small angles, displacements from
    static equilibrium; the coordinates of :class:`susopt.models.kinematics.Kinematics`).

    Body: heave z at the centre of gravity, pitch θ (positive nose down) and,
    with ``roll``, roll φ (positive left side up). Each corner has an unsprung
    mass on a tyre spring and damper over its road input, a suspension spring
    and damper, and an actuator force (positive pushes the body up and the
    wheel down). With ``seat`` a seat mass hangs on a spring and damper at
    (seat_x, seat_y).

    The returned model also carries ``lagrangian`` (the :class:`Lagrangian`)
    and ``energy``, a Function (x, u, w, p) -> (stored energy T + V in J,
    dissipated power 2D, road power, actuator power in W).
    """
    kin = Kinematics(corners, pitch=True, roll=roll, seat=seat)
    p = symbols("p", [q.name for q in params])
    P = {q.name: p[i] for i, q in enumerate(params)}
    q, qd = kin.coordinates()
    u = symbols("u", [f"force_{c.name}" for c in corners])
    w = symbols("w", [n for c in corners for n in (f"road_{c.name}", f"road_velocity_{c.name}")])
    lag = Lagrangian(q, qd, *_energies(kin, q, qd, u, w, P))
    x, xdot = lag.first_order()
    outputs = _outputs(kin, lag, u, w, P)
    roles = {"displacement": ("body_displacement",), "acceleration": ("body_acceleration",),
             "travel": tuple(f"suspension_travel_{c.name}" for c in corners),
             "tire_load_ratio": tuple(f"tire_load_ratio_{c.name}" for c in corners),
             "dynamic_tire_load_ratio": tuple(f"dynamic_tire_load_ratio_{c.name}" for c in corners)}
    if seat:
        roles["seat_acceleration"] = ("seat_acceleration",)
    energy = ca.Function("energy", [x, u, w, p], [lag.energy(), 2 * lag.D, lag.input_power(w[0::2], w[1::2]),
                                                  ca.dot(qd, lag.Q)],
                         ["x", "u", "w", "p"], ["stored", "dissipated_power", "road_power", "actuator_power"])
    return Model(kind=kind, states=tuple(d.position for d in kin.dofs) + tuple(d.rate for d in kin.dofs),
                 inputs=tuple(f"force_{c.name}" for c in corners),
                 disturbances=tuple(f"{k}_{c.name}" for c in corners for k in ("road", "road_velocity")),
                 params=params, x=x, u=u, w=w, p=p, rhs=xdot, outputs=outputs, roles=roles,
                 excitation_samples=excitation_samples, description=description, lagrangian=lag, energy=energy)


def _energies(kin: Kinematics, q, qd, u, w, P):
    """T, V, D and the actuator forces Q of the vehicle: suspension and tyre
    springs and dampers per corner (road height w[2i], rate w[2i+1]), the
    anti-roll bars (with roll) and the seat; the actuators act along the travels."""
    T = 0.5 * sum(m * qd[i] ** 2 for i, m in enumerate(kin.masses(P)))
    V, D = ca.SX(0), ca.SX(0)
    travel = []
    for i, c in enumerate(kin.corners):
        a, zw, vw, vr = c.axle, kin.wheel(q, i), kin.wheel(qd, i), w[2 * i + 1]
        travel.append(kin.travel(q, i, P))
        V += 0.5 * P[f"{a}_spring_stiffness"] * travel[-1] ** 2 + 0.5 * P[f"{a}_tire_stiffness"] * (zw - w[2 * i]) ** 2
        D += 0.5 * P[f"{a}_damping"] * kin.travel(qd, i, P) ** 2 + 0.5 * P[f"{a}_tire_damping"] * (vw - vr) ** 2
    if kin.roll:  # anti-roll bars
        for bar in kin.anti_roll_energies(travel, P):
            V += bar
    if kin.seat:
        V += 0.5 * P["seat_stiffness"] * kin.seat_travel(q, P) ** 2
        D += 0.5 * P["seat_damping"] * kin.seat_travel(qd, P) ** 2
    Q = ca.mtimes(ca.jacobian(ca.vertcat(*travel), q).T, u)
    return T, V, D, Q


def _outputs(kin: Kinematics, lag: Lagrangian, u, w, P) -> dict:
    """Coordinates, their rates and accelerations, and per corner the body
    point, travel, tyre deflection, dynamic tyre force, the tyre load ratio
    (static + dynamic)/static and the dynamic ratio dynamic/static (the static
    load from the static deflection of the Lagrangian) and the actuator
    force; the seat travel."""
    q, qd = lag.q, lag.qdot
    outputs = kin.dof_outputs(q, qd, lag.accelerations)
    static = lag.static_deflection(kin.gravity_potential(q, P))
    for i, c in enumerate(kin.corners):
        kt = P[f"{c.axle}_tire_stiffness"]
        tire_force = kt * (w[2 * i] - kin.wheel(q, i)) + P[f"{c.axle}_tire_damping"] * (w[2 * i + 1] - kin.wheel(qd, i))
        static_load = -kt * kin.wheel(static, i)
        outputs.update(kin.corner_outputs(q, w, i, P))
        outputs.update({f"tire_force_{c.name}": tire_force,
                        f"tire_load_ratio_{c.name}": (static_load + tire_force) / static_load,
                        f"dynamic_tire_load_ratio_{c.name}": tire_force / static_load,
                        f"force_{c.name}": u[i]})
    if kin.seat:
        outputs["seat_travel"] = kin.seat_travel(q, P)
    return outputs

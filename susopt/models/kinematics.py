"""Vehicle kinematics, derived once: a rigid body on wheel stations.

Small angles, ISO 8855 axes (x forward, y left, z up), coordinates measured
from a reference position (the static equilibrium for the linear half and
full car, the design position for the nonlinear corners). The body has heave
z at the centre of gravity and optionally pitch θ (positive nose down) and
roll φ (positive left side up): the body point at (x, y) moves z − x θ + y φ.
Each corner (:class:`Corner`) has a wheel moving vertically under it; a seat
mass may hang on the body at (seat_x, seat_y).

Per corner i, with z_w its wheel and z_r its road:

- suspension travel (extension positive) = body point − z_w; compression
  (bump positive) = z_w − body point; their rates likewise from the velocities;
- tyre deflection = z_w − z_r;
- seat travel = z_seat − body point at the seat.

:func:`susopt.models.lagrange.vehicle` (the linear half and full car, from
their energies) and :func:`susopt.models.suspension.build` (the nonlinear
quarter, half and full car) both use :class:`Kinematics`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca

from .base import GRAVITY, symbols


@dataclass(frozen=True)
class Corner:
    """A wheel station: output suffix ``name``, axle (``front``/``rear``, the
    parameter prefix; empty for the quarter car), and its position as
    functions of the parameter symbols: ``x`` ahead of the centre of gravity
    and ``y`` left of it (m)."""

    name: str
    axle: str
    x: Callable[[dict], ca.SX]
    y: Callable[[dict], ca.SX]


QUARTER = (Corner("", "", lambda P: 0.0, lambda P: 0.0),)
"""The quarter car's one corner, under the heaving body."""

SEAT = Corner("seat", "", lambda P: P["seat_x"], lambda P: P["seat_y"])
"""Where the seat hangs on the body."""

ANTI_ROLL_PAIRS = (("front", 0, 1), ("rear", 2, 3))
"""(axle, left corner, right corner) of the four-corner layout."""


def suffix(corner: Corner) -> str:
    """Output-name suffix of a corner: ``_front_left``, or empty for the quarter car."""
    return f"_{corner.name}" if corner.name else ""


def axle_param(axle: str, key: str) -> str:
    """Parameter name of a corner quantity: ``front_tire_stiffness``, or ``tire_stiffness``."""
    return f"{axle}_{key}" if axle else key


@dataclass(frozen=True)
class Dof:
    """A degree of freedom: the names of its position, rate and acceleration
    outputs, and of its mass (or inertia) parameter."""

    position: str
    rate: str
    acceleration: str
    mass: str


class Kinematics:
    """The coordinates of a body (heave, with ``pitch`` and ``roll``) on the
    wheels of ``corners``, with a seat when ``seat``; see the module docstring.

    ``dofs``: body, then one wheel per corner, then the seat; ``n_body`` the
    number of body coordinates, so corner i's wheel is coordinate ``n_body + i``.
    """

    def __init__(self, corners: Sequence[Corner], pitch: bool, roll: bool, seat: bool):
        self.corners, self.pitch, self.roll, self.seat = tuple(corners), pitch, roll, seat
        body = [Dof("body_displacement", "body_velocity", "body_acceleration", "sprung_mass")]
        if pitch:
            body.append(Dof("pitch", "pitch_rate", "pitch_acceleration", "pitch_inertia"))
        if roll:
            body.append(Dof("roll", "roll_rate", "roll_acceleration", "roll_inertia"))
        wheels = [Dof(f"wheel_displacement{suffix(c)}", f"wheel_velocity{suffix(c)}",
                      f"wheel_acceleration{suffix(c)}", axle_param(c.axle, "unsprung_mass")) for c in self.corners]
        self.n_body = len(body)
        self.dofs = tuple(body + wheels + ([Dof("seat_displacement", "seat_velocity", "seat_acceleration",
                                                "seat_mass")] if seat else []))

    @property
    def n(self) -> int:
        """Number of coordinates."""
        return len(self.dofs)

    def coordinates(self) -> tuple[ca.SX, ca.SX]:
        """SX columns q (positions) and q' (rates) named after their outputs."""
        return symbols("x", [d.position for d in self.dofs]), symbols("x", [d.rate for d in self.dofs])

    def masses(self, P: dict) -> list:
        """Mass (or inertia) of each coordinate."""
        return [P[d.mass] for d in self.dofs]

    def point(self, v, corner: Corner, P: dict):
        """Displacement (from q) or velocity (from q') of the body point above ``corner``."""
        out = v[0]
        if self.pitch:
            out = out - corner.x(P) * v[1]
        if self.roll:
            out = out + corner.y(P) * v[2]
        return out

    def wheel(self, v, i: int):
        """Corner i's wheel coordinate (or its rate) in ``v``."""
        return v[self.n_body + i]

    def travel(self, v, i: int, P: dict):
        """Suspension travel of corner i (m, extension positive), or its rate from q'."""
        return self.point(v, self.corners[i], P) - self.wheel(v, i)

    def compression(self, v, i: int, P: dict):
        """Compression of corner i (m, bump positive), or its rate from q'."""
        return self.wheel(v, i) - self.point(v, self.corners[i], P)

    def seat_travel(self, v, P: dict):
        """Seat displacement relative to the body point it hangs on (or its rate)."""
        return v[-1] - self.point(v, SEAT, P)

    def gravity_potential(self, q, P: dict):
        """g Σ mᵢ zᵢ over the vertical coordinates (heave, wheels, seat), J."""
        return GRAVITY * sum(P[d.mass] * q[i] for i, d in enumerate(self.dofs) if i == 0 or i >= self.n_body)

    def weight(self, P: dict):
        """Total weight g Σ mᵢ of the vertical coordinates (N)."""
        return GRAVITY * sum(P[d.mass] for i, d in enumerate(self.dofs) if i == 0 or i >= self.n_body)

    def anti_roll_energies(self, per_corner: Sequence, P: dict) -> list:
        """Per axle, ½ k_roll ((a_left − a_right)/track)² (J) with ``per_corner``
        the travels (or compressions) of the four corners."""
        return [0.5 * P[f"{axle}_anti_roll_stiffness"] * ((per_corner[left] - per_corner[right])
                                                           / P[f"{axle}_track"]) ** 2
                for axle, left, right in ANTI_ROLL_PAIRS]

    def dof_outputs(self, q, qd, qdd) -> dict:
        """Positions, then rates, then accelerations of every coordinate, by name."""
        out = {d.position: q[i] for i, d in enumerate(self.dofs)}
        out.update({d.rate: qd[i] for i, d in enumerate(self.dofs)})
        out.update({d.acceleration: qdd[i] for i, d in enumerate(self.dofs)})
        return out

    def corner_outputs(self, q, w, i: int, P: dict) -> dict:
        """Corner i's ``body_displacement`` (not for the quarter car, where it
        is the heave), ``suspension_travel`` and ``tire_deflection`` (road
        height w[2 i]), with the corner's suffix."""
        c, s = self.corners[i], suffix(self.corners[i])
        out = {f"body_displacement{s}": self.point(q, c, P)} if s else {}
        out[f"suspension_travel{s}"] = self.travel(q, i, P)
        out[f"tire_deflection{s}"] = self.wheel(q, i) - w[2 * i]
        return out

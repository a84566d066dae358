"""Full car (7-DOF body and wheels, + driver seat = 8-DOF).

Derived from the Lagrangian (``susopt.models.lagrange.vehicle``): body heave
z, pitch θ (positive nose down) and roll φ (positive left side up) about the
centre of gravity, four corners at x = +a (front) / −b (rear) and
y = ±track/2 (left +), each with an unsprung mass, suspension spring and
damper, tyre spring and damper and an actuator force; a seat mass (seat and
occupant) on a spring and damper at (seat_x, seat_y) on the body. Parameters
are per corner (``front_spring_stiffness`` is one front corner's spring).
The left wheels run on the road's left track, the right wheels on its right
track (the same profile, or an independent one for
``iso8608`` with ``tracks = "independent"``); rear wheels see their track
delayed by (a + b)/speed.

Corner suffixes: ``front_left``, ``front_right``, ``rear_left``,
``rear_right``. Defaults: the MathWorks Simulink "automotive suspension"
example (sldemo_suspdat: m 1200 kg, I_yy 2100 kg m², I_xx 1500 kg m²,
a 0.9 m, b 1.2 m, track 2 × 0.9 m, axle springs 28/21 kN/m and dampers
2500/2000 N s/m split over two corners) with MATLAB Robust Control
quarter-car wheels (60 kg, 190 kN/m); seat values are assumed (no citable
8-DOF set): 80 kg, 50 kN/m (≈ 4 Hz), 1200 N s/m, 0.25 m behind and 0.37 m
left of the centre of gravity.
"""

from __future__ import annotations

import numpy as np

from .base import Model, Param
from .half_car import wheelbase_delay
from .kinematics import Corner
from .lagrange import vehicle

VEHICLE_PARAMS = (
    Param("sprung_mass", 1200.0, "kg", "body (sprung) mass m, without the seat"),
    Param("pitch_inertia", 2100.0, "kg m^2", "body pitch inertia I_yy about the centre of gravity"),
    Param("roll_inertia", 1500.0, "kg m^2", "body roll inertia I_xx about the centre of gravity"),
    Param("front_axle_distance", 0.9, "m", "centre of gravity to front axle a"),
    Param("rear_axle_distance", 1.2, "m", "centre of gravity to rear axle b"),
    Param("front_track", 1.8, "m", "front track width (wheel centre to wheel centre)"),
    Param("rear_track", 1.8, "m", "rear track width"),
    Param("front_unsprung_mass", 60.0, "kg", "unsprung mass of one front corner"),
    Param("rear_unsprung_mass", 60.0, "kg", "unsprung mass of one rear corner"),
    Param("front_spring_stiffness", 14000.0, "N/m", "suspension stiffness of one front corner"),
    Param("rear_spring_stiffness", 10500.0, "N/m", "suspension stiffness of one rear corner"),
    Param("front_damping", 1250.0, "N s/m", "suspension damping of one front corner", "nonnegative"),
    Param("rear_damping", 1000.0, "N s/m", "suspension damping of one rear corner", "nonnegative"),
    Param("front_tire_stiffness", 190000.0, "N/m", "tyre stiffness of one front corner"),
    Param("rear_tire_stiffness", 190000.0, "N/m", "tyre stiffness of one rear corner"),
    Param("front_tire_damping", 0.0, "N s/m", "tyre damping of one front corner", "nonnegative"),
    Param("rear_tire_damping", 0.0, "N s/m", "tyre damping of one rear corner", "nonnegative"),
    Param("front_anti_roll_stiffness", 0.0, "N m/rad", "front anti-roll bar: roll moment per rad of "
          "(left − right compression)/track", "nonnegative"),
    Param("rear_anti_roll_stiffness", 0.0, "N m/rad", "rear anti-roll bar roll stiffness", "nonnegative"),
)
SEAT_PARAMS = (
    Param("seat_mass", 80.0, "kg", "seat and occupant mass"),
    Param("seat_stiffness", 50000.0, "N/m", "seat (cushion and suspension) stiffness"),
    Param("seat_damping", 1200.0, "N s/m", "seat damping", "nonnegative"),
    Param("seat_x", -0.25, "m", "seat position ahead of the centre of gravity", None),
    Param("seat_y", 0.37, "m", "seat position left of the centre of gravity", None),
)
KIND = "full_car"
"""The ``[model] kind``."""

PARAMS = VEHICLE_PARAMS + SEAT_PARAMS

CORNERS = (
    Corner("front_left", "front", lambda P: P["front_axle_distance"], lambda P: 0.5 * P["front_track"]),
    Corner("front_right", "front", lambda P: P["front_axle_distance"], lambda P: -0.5 * P["front_track"]),
    Corner("rear_left", "rear", lambda P: -P["rear_axle_distance"], lambda P: 0.5 * P["rear_track"]),
    Corner("rear_right", "rear", lambda P: -P["rear_axle_distance"], lambda P: -0.5 * P["rear_track"]),
)


def build(seat: bool = True, delay: bool = True) -> Model:
    """The full car; ``seat=False`` leaves the seat out (7-DOF, no seat
    parameters), ``delay=False`` feeds the rear wheels their track undelayed."""

    def excitation_samples(road, t, values):
        left, right = road.tracks() if hasattr(road, "tracks") else (road, road)
        lag = wheelbase_delay(road, values) if delay else 0.0
        rows = []
        for track, shift in ((left, 0.0), (right, 0.0), (left, lag), (right, lag)):
            rows += [track.value(t - shift), track.rate(t - shift)]
        return np.vstack(rows)

    return vehicle("full_car", PARAMS if seat else VEHICLE_PARAMS, CORNERS, roll=True, seat=seat,
                   excitation_samples=excitation_samples, description=__doc__.splitlines()[0])

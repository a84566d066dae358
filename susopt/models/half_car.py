"""Half car (4-DOF): body heave and pitch on a front and a rear wheel station.

Derived from the Lagrangian (``susopt.models.lagrange.vehicle``): body mass
m and pitch inertia I_yy about the centre of gravity, axles at a ahead of
and b behind it (the body point at an axle moves z − a θ resp. z + b θ;
pitch θ positive nose down), per axle an unsprung mass, suspension spring and
damper, tyre spring and damper and an actuator force. Axle values are the sums
of the axle's two corners (the bicycle or "pitch plane" model). The rear wheel
sees the front road delayed by (a + b)/speed.

States ``body_displacement``, ``pitch``, ``wheel_displacement_front/rear`` and
their rates; inputs ``force_front/rear`` (N); disturbances ``road_front``,
``road_velocity_front``, ``road_rear``, ``road_velocity_rear``. Defaults: the
MathWorks Simulink "automotive suspension" example (sldemo_suspdat: m 1200 kg,
I_yy 2100 kg m², a 0.9 m, b 1.2 m, springs 28/21 kN/m, dampers 2500/2000 N s/m)
with two MATLAB Robust Control quarter-car wheels per axle (60 kg and
190 kN/m each).
"""

from __future__ import annotations

import numpy as np

from .base import Model, Param
from .kinematics import Corner
from .lagrange import vehicle

KIND = "half_car"
"""The ``[model] kind``."""

PARAMS = (
    Param("sprung_mass", 1200.0, "kg", "body (sprung) mass m"),
    Param("pitch_inertia", 2100.0, "kg m^2", "body pitch inertia I_yy about the centre of gravity"),
    Param("front_axle_distance", 0.9, "m", "centre of gravity to front axle a"),
    Param("rear_axle_distance", 1.2, "m", "centre of gravity to rear axle b"),
    Param("front_unsprung_mass", 120.0, "kg", "front axle unsprung mass"),
    Param("rear_unsprung_mass", 120.0, "kg", "rear axle unsprung mass"),
    Param("front_spring_stiffness", 28000.0, "N/m", "front axle suspension stiffness"),
    Param("rear_spring_stiffness", 21000.0, "N/m", "rear axle suspension stiffness"),
    Param("front_damping", 2500.0, "N s/m", "front axle suspension damping", "nonnegative"),
    Param("rear_damping", 2000.0, "N s/m", "rear axle suspension damping", "nonnegative"),
    Param("front_tire_stiffness", 380000.0, "N/m", "front axle tyre stiffness"),
    Param("rear_tire_stiffness", 380000.0, "N/m", "rear axle tyre stiffness"),
    Param("front_tire_damping", 0.0, "N s/m", "front axle tyre damping", "nonnegative"),
    Param("rear_tire_damping", 0.0, "N s/m", "rear axle tyre damping", "nonnegative"),
)

CORNERS = (
    Corner("front", "front", lambda P: P["front_axle_distance"], lambda P: 0),
    Corner("rear", "rear", lambda P: -P["rear_axle_distance"], lambda P: 0),
)


def wheelbase_delay(road, values) -> float:
    """Time (s) between the front and the rear wheel passing a point: (a + b)/speed."""
    return (values["front_axle_distance"] + values["rear_axle_distance"]) / road.speed


def build(delay: bool = True) -> Model:
    """The half car; ``delay=False`` feeds the rear wheel the front road undelayed."""

    def excitation_samples(road, t, values):
        lag = wheelbase_delay(road, values) if delay else 0.0
        return np.vstack([road.value(t), road.rate(t), road.value(t - lag), road.rate(t - lag)])

    return vehicle("half_car", PARAMS, CORNERS, roll=False, seat=False,
                   excitation_samples=excitation_samples, description=__doc__.splitlines()[0])

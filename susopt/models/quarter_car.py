"""Quarter car (2-DOF): sprung body over one unsprung wheel on a tyre spring.

    m_s z_s'' = -k_s (z_s - z_u) - c_s (z_s' - z_u') + F
    m_u z_u'' =  k_s (z_s - z_u) + c_s (z_s' - z_u') - F
                 + k_t (z_r - z_u) + c_t (z_r' - z_u')

Displacements (m) from static equilibrium, upwards; F (N) is the actuator
force between the masses, positive pushing the body up and the wheel down;
z_r is the road (m). The tyre force output is the dynamic one, k_t (z_r − z_u)
+ c_t (z_r' − z_u'); ``tire_load_ratio`` = (static + dynamic)/static load
(1 at rest, <= 0: the wheel would leave the road), ``dynamic_tire_load_ratio``
= dynamic/static, the static load (m_s + m_u) g. Defaults: MATLAB Robust Control Toolbox "active
suspension" example (m_s 300 kg, m_u 60 kg, k_s 16 kN/m, c_s 1 kN s/m,
k_t 190 kN/m).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import GRAVITY, Model, Param, symbols

KIND = "quarter_car"
"""The ``[model] kind``."""

PARAMS = (
    Param("sprung_mass", 300.0, "kg", "body (sprung) mass m_s"),
    Param("unsprung_mass", 60.0, "kg", "wheel (unsprung) mass m_u"),
    Param("spring_stiffness", 16000.0, "N/m", "suspension spring k_s"),
    Param("damping", 1000.0, "N s/m", "suspension damper c_s", "nonnegative"),
    Param("tire_stiffness", 190000.0, "N/m", "tyre vertical stiffness k_t"),
    Param("tire_damping", 0.0, "N s/m", "tyre damping c_t", "nonnegative"),
)

STATES = ("body_displacement", "body_velocity", "wheel_displacement", "wheel_velocity")


def build() -> Model:
    """The quarter-car model with the parameters of ``PARAMS``."""
    x, u, w = symbols("x", STATES), symbols("u", ["force"]), symbols("w", ["road", "road_velocity"])
    p = symbols("p", [q.name for q in PARAMS])
    zs, vs, zu, vu = (x[i] for i in range(4))
    ms, mu, ks, cs, kt, ct = (p[i] for i in range(6))
    zr, vr = w[0], w[1]

    suspension = ks * (zs - zu) + cs * (vs - vu)
    tire_force = kt * (zr - zu) + ct * (vr - vu)
    static_load = (ms + mu) * GRAVITY
    acc_s = (-suspension + u[0]) / ms
    acc_u = (suspension - u[0] + tire_force) / mu

    outputs = {
        "body_displacement": zs, "wheel_displacement": zu,
        "body_velocity": vs, "wheel_velocity": vu,
        "body_acceleration": acc_s, "wheel_acceleration": acc_u,
        "suspension_travel": zs - zu, "tire_deflection": zu - zr,
        "tire_force": tire_force, "tire_load_ratio": (static_load + tire_force) / static_load,
        "dynamic_tire_load_ratio": tire_force / static_load,
        "force": u[0],
    }

    def excitation_samples(road, t, values):
        return np.vstack([road.value(t), road.rate(t)])

    return Model(
        kind="quarter_car", states=STATES, inputs=("force",), disturbances=("road", "road_velocity"),
        params=PARAMS, x=x, u=u, w=w, p=p, rhs=ca.vertcat(vs, acc_s, vu, acc_u), outputs=outputs,
        roles={"displacement": ("body_displacement",), "acceleration": ("body_acceleration",),
               "travel": ("suspension_travel",), "tire_load_ratio": ("tire_load_ratio",),
               "dynamic_tire_load_ratio": ("dynamic_tire_load_ratio",)},
        excitation_samples=excitation_samples,
        description=__doc__.splitlines()[0],
    )

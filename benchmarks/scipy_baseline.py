"""What a user writes without susopt: the quarter car over the bump in SciPy.

One definition shared by the benchmarks: a plain-Python right-hand side with
the cosine bump (docs/roads.md) as a scalar function, integrated by ``solve_ivp``
RK45 with ``max_step = dt`` (what it takes to resolve the 0.2 s bump).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def simulate(config, t, spring_stiffness=None, damping=None):
    """``solve_ivp`` solution on the grid ``t`` (s) of the config's quarter car,
    with optional spring (N/m) and damper (N s/m) overrides."""
    p = config.params
    ms, mu, kt, ct = p["sprung_mass"], p["unsprung_mass"], p["tire_stiffness"], p["tire_damping"]
    ks = p["spring_stiffness"] if spring_stiffness is None else spring_stiffness
    cs = p["damping"] if damping is None else damping
    road = config.excitation
    t0, duration, height = road.start, road.length / road.speed, road.height
    omega = 2 * math.pi / duration

    def rhs(time_, s):
        zs, vs, zu, vu = s
        if t0 <= time_ <= t0 + duration:
            phase = omega * (time_ - t0)
            zr, vr = 0.5 * height * (1 - math.cos(phase)), 0.5 * height * omega * math.sin(phase)
        else:
            zr, vr = 0.0, 0.0
        f = ks * (zs - zu) + cs * (vs - vu)
        return [vs, -f / ms, vu, (f + kt * (zr - zu) + ct * (vr - vu)) / mu]

    return solve_ivp(rhs, (0.0, t[-1]), np.zeros(4), method="RK45", max_step=config.dt, t_eval=t)

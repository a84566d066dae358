"""Mass–spring–damper a·y'' + b·y' + c·y = f(t) + u on one to three axes.

Each axis is an independent oscillator with its own mass (kg), damping
(N s/m) and stiffness (N/m), driven by the forcing f(t) (N, from
``[forcing]``) and an actuator force u (N). With one axis the names carry no
suffix (``mass``, ``displacement``); with several they end in the axis name
(``mass_x``, ``displacement_y``), as in configs/sdof_xyz.toml.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import Model, Param, symbols

KIND = "sdof"
"""The ``[model] kind``."""

PARAMS = (
    Param("mass", 1.5, "kg", "oscillating mass a"),
    Param("damping", 4.0, "N s/m", "viscous damping b", "nonnegative"),
    Param("stiffness", 20.0, "N/m", "spring stiffness c"),
)


def build(axes: tuple[str, ...] = ("",), displacement=0.0, velocity=0.0) -> Model:
    """SDOF model on ``axes`` with initial displacement (m) and velocity (m/s),
    each a number shared by all axes or one number per axis."""
    axes = tuple(axes) or ("",)
    sfx = [f"_{a}" if a else "" for a in axes]
    x0 = np.broadcast_to(np.asarray(displacement, dtype=float), (len(axes),))
    v0 = np.broadcast_to(np.asarray(velocity, dtype=float), (len(axes),))

    states = tuple(n for s in sfx for n in (f"displacement{s}", f"velocity{s}"))
    inputs = tuple(f"force{s}" for s in sfx)
    disturbances = tuple(f"forcing{s}" for s in sfx)
    params = tuple(Param(q.name + s, q.default, q.unit, q.description + (f" ({s[1:]} axis)" if s else ""),
                         q.minimum) for s in sfx for q in PARAMS)
    x, u, w, p = (symbols(k, n) for k, n in
                  (("x", states), ("u", inputs), ("w", disturbances), ("p", [q.name for q in params])))

    rhs, outputs = [], {}
    for i, s in enumerate(sfx):
        y, v = x[2 * i], x[2 * i + 1]
        m, b, c = p[3 * i], p[3 * i + 1], p[3 * i + 2]
        acc = (w[i] + u[i] - b * v - c * y) / m
        rhs += [v, acc]
        outputs.update({f"displacement{s}": y, f"velocity{s}": v, f"acceleration{s}": acc})

    def excitation_samples(excitation, t, values):
        return np.tile(excitation.value(t), (len(axes), 1))

    return Model(
        kind="sdof", states=states, inputs=inputs, disturbances=disturbances, params=params,
        x=x, u=u, w=w, p=p, rhs=ca.vertcat(*rhs), outputs=outputs,
        roles={"displacement": tuple(f"displacement{s}" for s in sfx),
               "acceleration": tuple(f"acceleration{s}" for s in sfx)},
        excitation_samples=excitation_samples,
        initial_state=np.column_stack([x0, v0]).ravel(),
        description=__doc__.splitlines()[0],
    )

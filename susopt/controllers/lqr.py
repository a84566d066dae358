"""Linear-quadratic regulator on the model's state space.

Minimises Σ_k zᵀQz z + uᵀRu (``design = "discrete"``, default: the model
discretised exactly at the controller sample time, DARE) or
∫ zᵀQz z + uᵀRu dt (``"continuous"``, CARE), z the weighted performance
outputs of :mod:`susopt.controllers.linear` (body acceleration, travel, tyre
deflection, …; cross terms from the direct feedthrough of the force into the
body acceleration are included). The law u = −K x is saturated at
``force_limit`` (N); K is its tunable parameter.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import Active, Controller
from .linear import discretise, lqr_gain, performance

DEFAULT_WEIGHTS = {"body_acceleration": 1.0, "suspension_travel": 1.0e4, "tire_deflection": 1.0e5,
                   "force": 1.0e-6}


class LQR(Controller):
    """State feedback u = −K x from the Riccati equation (see module doc)."""

    kind = "lqr"

    def __init__(self, name=None, dt=0.01, weights=None, design="discrete", force_limit=np.inf):
        if design not in ("discrete", "continuous"):
            raise ValueError(f"design must be 'discrete' or 'continuous', got {design!r}")
        super().__init__(name, dt, Active(force_limit))
        self.weights = dict(weights or DEFAULT_WEIGHTS)
        self.design = design
        self.K = None

    def bind(self, plant):
        super().bind(plant)
        ss = plant.state_space
        self.performance = performance(plant.model, ss, self.weights)
        Q, R, S = self.performance.lq()
        A, B = ss["A"], ss["B"]
        if self.design == "discrete":
            A, B, _, _ = discretise(ss["A"], ss["B"], ss["L"], self.dt)
        self.K, self.P = lqr_gain(A, B, Q, R, S, discrete=self.design == "discrete")
        xc, x, w, theta = self.symbols()
        K = ca.reshape(theta, self.K.shape[0], self.K.shape[1])
        self._law = ca.Function("lqr", [xc, x, w, theta], [-ca.mtimes(K, x), xc], ["xc", "x", "w", "theta"],
                                ["command", "xc_next"])

    def parameters(self):
        return {"K": self.K}

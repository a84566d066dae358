"""Rollout of a :class:`~susopt.jobs.identify.systems.System` on a measured
record, with the substep count chosen from a stability bound.

The scheme is :func:`susopt.sim.sensitivity.first_order_rollout` on the
system's :attr:`~susopt.jobs.identify.systems.System.model`: between samples
k and k+1 (interval H_k, not necessarily uniform) the inputs are the linear
interpolant of the measured samples and their rates its slope; the state is
advanced by M classical RK4 substeps of H_k/M (the RK4 step of
:mod:`susopt.sim.integrate`), and its sensitivity S = dx/dq (q: the
estimated parameters, and with ``initial=True`` also the initial state)
through the same substeps, S' = (dF/dx) S + dF/dq, so the Jacobian of the
simulated outputs is exact for the scheme the optimiser sees. That rollout
and the state Jacobian df/dx on the samples are compiled as one function.

What is specific to identification is the choice of M: the Bouc-Wen equation
is stiff, so after simulating, the spectral radius rho_k of df/dx along the
trajectory must satisfy rho_k H_k / M <= :data:`STEP_BOUND` (a point
well inside RK4's stability region, where its damping of the fastest mode is
also accurate to 2 %); otherwise M is raised to the next power of two and the
record simulated again. A simulation that is still not finite at
:data:`MAX_SUBSTEPS`, or that would need more than ``limit`` substeps (the
estimator allows 4 times those of its current iterate, so that one wild trial
point cannot make every later evaluation expensive), is reported as not
finite and never accepted as an iterate.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ...sim.compile import Evaluator, compiled
from ...sim.sensitivity import first_order_rollout
from .systems import System

STEP_BOUND = 2.0
"""Largest rho h per substep (rho: spectral radius of df/dx); R(-1) = 0.375 vs e^-1 = 0.368."""
MAX_SUBSTEPS = 256


@lru_cache(maxsize=64)
def _rollout_function(system: System, n: int, substeps: int, sensitivities: bool, initial: bool,
                      estimated: tuple, outputs: tuple):
    """The compiled ``(x0, S0, W0, W1, W, H, p) -> (X, Y, DY, J, S_end)``:
    :func:`~susopt.sim.sensitivity.first_order_rollout` and J, df/dx at
    the samples (n_x × n n_x)."""
    model = system.model
    rollout = first_order_rollout(model, n, substeps, outputs, estimated if sensitivities else (),
                                  initial and sensitivities)
    args = rollout.mx_in()
    X, Y, DY, S_end = rollout(*args)
    W, p = args[4], args[6]
    jac = ca.Function("state_jacobian", [model.x, model.w, model.p],
                      [ca.densify(ca.jacobian(model.rhs, model.x))]).map(n)
    J = jac(X, W, ca.repmat(p, 1, n))
    name = f"identify_{system.kind}_{n}_{substeps}_{int(sensitivities)}{int(initial)}_{len(estimated)}_{len(outputs)}"
    return Evaluator(compiled(ca.Function(name, args, [X, Y, DY, J, S_end])))


class Rollout:
    """Simulate ``system`` on one record: inputs ``D`` (n_d x n), times ``t`` (s);
    outputs ``outputs`` (indices, default all) and sensitivities to the
    parameters ``estimated`` (indices, default all).

    ``run(p, x0)`` returns ``(X, Y, dY)`` with ``dY`` of shape
    (n_y, n, n_sens) or None without sensitivities; after a run,
    ``substeps`` is the number M it needed, ``finite`` whether it stayed
    finite and ``last_state_sensitivity`` dx_end/dq (n_x x n_sens).
    """

    def __init__(self, system: System, t: np.ndarray, D: np.ndarray, estimated=None, outputs=None):
        self.system, self.t, self.D = system, np.asarray(t, float), np.asarray(D, float)
        self.estimated = tuple(range(system.p.numel())) if estimated is None else tuple(map(int, estimated))
        self.outputs = tuple(range(len(system.outputs))) if outputs is None else tuple(map(int, outputs))
        self.H = np.diff(self.t)
        slope = np.diff(self.D, axis=1) / self.H
        # rate at a sample: the slope of the interval starting there (the last: the one ending there)
        self.R = np.hstack([slope, slope[:, -1:]])
        # the model's disturbance [inputs; rates]: at the samples, and at both ends of each interval
        self.W = np.vstack([self.D, self.R])
        self.W0 = np.vstack([self.D[:, :-1], slope])
        self.W1 = np.vstack([self.D[:, 1:], slope])
        self.substeps = 1
        self.limit = MAX_SUBSTEPS

    def _call(self, p, x0, substeps, sensitivities, initial):
        n, nx = self.t.size, self.system.x.numel()
        n_est = len(self.estimated)
        n_sens = (n_est + (nx if initial else 0)) if sensitivities else 0
        ev = _rollout_function(self.system, n, substeps, sensitivities, initial, self.estimated, self.outputs)
        S0 = np.zeros((nx, n_sens))
        if initial and sensitivities:
            S0[:, n_est:] = np.eye(nx)
        with np.errstate(all="ignore"):
            return ev(x0, S0, self.W0, self.W1, self.W, self.H[None, :], p)

    def run(self, p, x0, sensitivities=True, initial=False, substeps=None):
        """Simulate; ``substeps=None`` chooses M from the stability bound (see
        the module docstring), at most ``self.limit``: a point that needs more
        is reported as not finite (the estimator rejects it and shortens its step)."""
        p, x0 = np.asarray(p, float), np.asarray(x0, float)
        m = substeps or self.substeps
        while True:
            X, Y, DY, J, S_end = self._call(p, x0, m, sensitivities, initial)
            finite = bool(np.all(np.isfinite(X)) and np.all(np.isfinite(Y)))
            if substeps is not None:
                break
            if finite:
                need = self.required_substeps(J)
                if need <= m:
                    break
                if need > self.limit:
                    finite = False
                    break
                m = need
            elif 2 * m > self.limit:
                break
            else:
                m = 2 * m
        self.finite = finite and (DY is None or bool(np.all(np.isfinite(DY))))
        if self.finite and substeps is None:
            self.substeps = m
        self.last_state_sensitivity = S_end
        ny, n = Y.shape
        dY = DY.reshape(ny, n, -1) if sensitivities else None
        return X, Y, dY

    def required_substeps(self, J) -> int:
        """Smallest power of two M with rho_k H_k / M <= STEP_BOUND on every interval."""
        nx, n = self.system.x.numel(), self.t.size
        jac = J.reshape(nx, n, nx).transpose(1, 0, 2)[:-1]
        if np.all(jac == jac[:1]):  # a linear model: one Jacobian for the whole record
            jac = jac[:1]
        rho = np.abs(np.linalg.eigvals(jac)).max(axis=1) if nx > 1 else np.abs(jac[:, 0, 0])
        rho = np.broadcast_to(rho, self.H.shape)
        need = float(np.max(rho * self.H)) / STEP_BOUND
        return int(2 ** max(0, int(np.ceil(np.log2(max(need, 1.0))))))

"""Linear MPC on OSQP: sparse QP built once, warm-started, vectors updated per step.

Prediction model: the model's state space (CasADi Jacobians) discretised
exactly at the controller sample time T (zero-order hold on the force,
first-order hold on the road, :func:`susopt.controllers.linear.discretise`):
``x_{k+1} = Ad x_k + Bd u_k + L0 w_k + L1 w_{k+1}``. With ``preview`` the
road is known at the N + 1 samples of the horizon; without, the current
sample is held over the horizon.

QP over the horizon N (decision vector [x_0..x_N, u_0..u_{N−1},
z_0..z_{N−1}, s_1..s_N]):

    min  Σ_k z_kᵀ Qz z_k + u_kᵀ R u_k + x_Nᵀ P x_N + ρ Σ_k 1ᵀ s_k
    s.t. x_0 = x̂,  dynamics,  z_k = Cz x_k + Dz u_k + Ez w_k,
         |u_k| <= force_limit                     (hard)
         |g_k| <= limit + s_k,  s_k >= 0,  k = 1..N  (soft)

z are the weighted outputs (:mod:`susopt.controllers.linear`), g the travel
(``travel_limit``, m) and tyre-load-ratio (``tire_load_limit``) outputs,
P the DARE solution of the same stage cost (``terminal = "dare"``; "none"
for no terminal cost). The L1 penalty is exact: for ρ above the largest
constraint multiplier the soft problem has the hard solution whenever that is
feasible, and the QP is always feasible. Each step only l, u (the measured
state and road) change; the previous solution shifted by one stage is the
warm start. For ADMM's sake the QP is scaled: u by ``force_scale`` (N),
states and slacks by ``state_scale`` (m → cm by default), z to unit weight and
every constraint row to unit infinity norm (without it OSQP needed thousands
of iterations on steps with active soft constraints). ``solve_times`` holds
the wall time (s) of update + solve per step, ``solver_times`` OSQP's own
solve time and ``statuses`` its status. The command applies at the sample
instant (no computational delay is modelled).
"""

from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from .base import Active, Controller
from .linear import discretise, lqr_gain, performance, select
from .lqr import DEFAULT_WEIGHTS


class MPC(Controller):
    """Linear MPC (see module doc). ``horizon`` in samples, ``dt`` in s."""

    kind = "mpc"
    optimisation = True

    def __init__(self, name=None, dt=0.01, horizon=30, weights=None, force_limit=np.inf,
                 travel_limit=None, tire_load_limit=None, preview=True, soft_penalty=1.0e5,
                 terminal="dare", force_scale=None, state_scale=0.01, eps_abs=1e-5, eps_rel=1e-5,
                 max_iter=4000, polish=False):
        if terminal not in ("dare", "none"):
            raise ValueError(f"terminal must be 'dare' or 'none', got {terminal!r}")
        super().__init__(name, dt, Active(force_limit), preview=horizon if preview else 0)
        self.N, self.has_preview = int(horizon), bool(preview)
        self.weights = dict(weights or DEFAULT_WEIGHTS)
        self.force_limit, self.rho, self.terminal = float(force_limit), float(soft_penalty), terminal
        self.limits = {k: v for k, v in (("suspension_travel", travel_limit), ("tire_load", tire_load_limit))
                       if v is not None}
        self.force_scale = float(force_scale or (force_limit if np.isfinite(force_limit) else 1000.0))
        self.state_scale = float(state_scale)
        self.settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter, polishing=polish,
                             verbose=False, warm_starting=True)

    def bind(self, plant):
        super().bind(plant)
        model, ss, N, su = plant.model, plant.state_space, self.N, self.force_scale
        perf = performance(model, ss, self.weights)
        Ad, Bd, L0, L1 = discretise(ss["A"], ss["B"], ss["L"], self.dt)
        Q, R, S = perf.lq()
        self.K, P = lqr_gain(Ad, Bd, Q, R, S)
        P = P if self.terminal == "dare" else np.zeros_like(P)
        _, Cg, Dg, Eg = select(model, ss, list(self.limits))
        if np.any(Dg):
            raise ValueError("soft-constrained outputs must not depend on the force")
        glim = np.concatenate([[self.limits[k]] * len(select(model, ss, [k])[0]) for k in self.limits]
                              ) if self.limits else np.zeros(0)
        nx, nu, nz, ng = Ad.shape[0], Bd.shape[1], perf.Cz.shape[0], Cg.shape[0]
        self.dims = (nx, nu, nz, ng)
        self.mats = dict(L0=L0, L1=L1, Ez=perf.Ez, Eg=Eg, glim=glim)
        I, eye = sp.identity, lambda n, m=None, k=0: sp.eye(n, m if m is not None else n, k)
        nX, nU, nZ, nS = nx * (N + 1), nu * N, nz * N, ng * N
        self.offsets = np.cumsum([0, nX, nU, nZ, nS])
        sel_x = eye(N, N + 1)          # x_0..x_{N-1}
        sel_x1 = eye(N, N + 1, 1)      # x_1..x_N
        zero = lambda r, c: sp.csc_matrix((r, c))  # noqa: E731
        rows = [
            sp.hstack([eye(nx, nX), zero(nx, nU + nZ + nS)]),                                   # x0
            sp.hstack([sp.kron(sel_x1, I(nx)) - sp.kron(sel_x, Ad), -sp.kron(I(N), Bd * su),
                       zero(nx * N, nZ + nS)]),                                                  # dynamics
            sp.hstack([-sp.kron(sel_x, perf.Cz), -sp.kron(I(N), perf.Dz * su), I(nZ), zero(nZ, nS)]),  # outputs
            sp.hstack([zero(nU, nX), I(nU), zero(nU, nZ + nS)]),                                # force
            sp.hstack([sp.kron(sel_x1, Cg), zero(nS, nU + nZ), -I(nS)]),                        # g - s <= lim
            sp.hstack([sp.kron(sel_x1, Cg), zero(nS, nU + nZ), I(nS)]),                         # g + s >= -lim
            sp.hstack([zero(nS, nX + nU + nZ), I(nS)]),                                         # s >= 0
        ]
        A = sp.vstack(rows).tocsc()
        self.row_offsets = np.cumsum([0] + [r.shape[0] for r in rows])
        Pq = sp.block_diag([sp.csc_matrix((nx * N, nx * N)), sp.csc_matrix(P),
                            sp.kron(I(N), sp.diags(perf.r * su ** 2)), sp.kron(I(N), sp.diags(perf.qz)),
                            sp.csc_matrix((nS, nS))])
        q = np.concatenate([np.zeros(nX + nU + nZ), np.full(nS, self.rho)])
        # scaling: states and slacks by state_scale, z to unit weight, rows to unit inf-norm
        zs = np.where(perf.qz > 0, 1.0 / np.sqrt(np.where(perf.qz > 0, perf.qz, 1.0)), 1.0)
        self.scale = np.concatenate([np.full(nX, self.state_scale), np.ones(nU), np.tile(zs, N),
                                     np.full(nS, self.state_scale)])
        D = sp.diags(self.scale)
        A = A @ D
        self.row_scale = 1.0 / np.maximum(abs(A).max(axis=1).toarray().ravel(), 1e-300)
        A = (sp.diags(self.row_scale) @ A).tocsc()
        ulim = self.force_limit / su if np.isfinite(self.force_limit) else np.inf
        self.l = np.full(A.shape[0], -np.inf)
        self.u = np.full(A.shape[0], np.inf)
        r = self.row_offsets
        self.l[r[3]:r[4]], self.u[r[3]:r[4]] = -ulim, ulim
        self.l[r[6]:r[7]] = 0.0
        self.qp = dict(P=sp.triu(D @ (2 * Pq) @ D).tocsc(), q=self.scale * q, A=A)
        self.solver = osqp.OSQP()
        self.solver.setup(self.qp["P"], self.qp["q"], A, self.row_scale * self.l, self.row_scale * self.u,
                          **self.settings)
        self._shift_x = self._shift(self.offsets, [(N + 1, nx), (N, nu), (N, nz), (N, ng)])
        self._shift_y = self._shift(self.row_offsets, [(1, nx), (N, nx), (N, nz), (N, nu), (N, ng), (N, ng), (N, ng)])

    @staticmethod
    def _shift(offsets, blocks):
        """Index array moving every stage-structured block one stage ahead."""
        out = []
        for off, (count, size) in zip(offsets, blocks):
            k = np.minimum(np.arange(count) + 1, count - 1)
            out.append((off + k[:, None] * size + np.arange(size)).ravel())
        return np.concatenate(out)

    def reset(self):
        super().reset()
        self.statuses, self.solver_times, self._x, self._y = [], [], None, None

    def bounds(self, x, road):
        """Unscaled (l, u) of the QP for the measured state x and the road
        samples (n_w × (N+1), or n_w × 1 held over the horizon)."""
        N, ng, m, r = self.N, self.dims[3], self.mats, self.row_offsets
        W = road if road.shape[1] == N + 1 else np.repeat(road[:, :1], N + 1, axis=1)
        l, u = self.l, self.u
        l[r[0]:r[1]] = u[r[0]:r[1]] = x
        l[r[1]:r[2]] = u[r[1]:r[2]] = (m["L0"] @ W[:, :N] + m["L1"] @ W[:, 1:]).ravel(order="F")
        l[r[2]:r[3]] = u[r[2]:r[3]] = (m["Ez"] @ W[:, :N]).ravel(order="F")
        if ng:
            g = (m["Eg"] @ W[:, 1:]).ravel(order="F")
            lim = np.tile(m["glim"], N)
            u[r[4]:r[5]] = lim - g
            l[r[5]:r[6]] = -lim - g
        return l, u

    def command(self, t, x, road):
        t0 = time.perf_counter()
        l, u = self.bounds(x, road)
        self.solver.update(l=self.row_scale * l, u=self.row_scale * u)
        if self._x is not None:
            self.solver.warm_start(x=self._x[self._shift_x], y=self._y[self._shift_y])
        res = self.solver.solve(raise_error=False)
        self.statuses.append(res.info.status)
        self.solver_times.append(res.info.solve_time)
        if res.x is not None and np.all(np.isfinite(res.x)):
            self._x, self._y = res.x, res.y
        elif self._x is not None:  # keep the previous plan, shifted
            self._x, self._y = self._x[self._shift_x], self._y[self._shift_y]
        else:
            self.solve_times.append(time.perf_counter() - t0)
            return np.zeros(self.dims[1])
        o = self.offsets
        u0 = self.force_scale * self._x[o[1]:o[1] + self.dims[1]]
        self.solve_times.append(time.perf_counter() - t0)
        return u0

    @property
    def solution(self):
        """Last QP solution, unscaled (x in the model's units, u in force_scale)."""
        return None if self._x is None else self.scale * self._x

    def prediction(self):
        """Last solution as (X n_x × (N+1), U n_u × N in N, Z n_z × N, S n_g × N)."""
        N, (nx, nu, nz, ng), o, s = self.N, self.dims, self.offsets, self.solution
        return (s[o[0]:o[1]].reshape(nx, N + 1, order="F"),
                self.force_scale * s[o[1]:o[2]].reshape(nu, N, order="F"),
                s[o[2]:o[3]].reshape(nz, N, order="F"), s[o[3]:o[4]].reshape(ng, N, order="F"))

"""Composable linear MPC on OSQP: cost terms and bounds on named signals, input
rate, computation delay, road preview or a road model, Kalman output feedback.

Signals are the model's outputs by name (a group name such as
``suspension_travel`` or ``body_acceleration`` covers every corner: see
:func:`susopt.controllers.linear.output_names`), ``force`` (the actuator inputs, N)
and ``force_rate`` ((u_j − u_{j−1}) / dt, N/s). Terms are given as
``weights`` (signal -> weight, per unit² of the signal) and ``constraints``
(signal -> bound b, |signal| <= b, or [lower, upper]), as dicts or as
:class:`Cost` / :class:`Bound` objects. Bounds on ``force`` and ``force_rate``
are hard; bounds on outputs hold on the output's value (its value at the
static equilibrium plus the predicted deviation: the tyre load ratio is 1 at
rest) and are soft with the exact L1 penalty
``soft_penalty`` ρ (per unit of the signal and sample): for ρ above the
largest multiplier the soft QP has the hard solution whenever that is
feasible, and the QP is always feasible.

Prediction model: :class:`susopt.controllers.linear.DiscretePlant` at the sample
time T (exact for linear models; nonlinear ones linearised at the static
equilibrium by their ``state_space``, the plant still simulated nonlinear).
The measurement y_k is taken at the sample instant with the force held just
before it. The command computed at sample k is applied from sample k + d
(``delay`` d whole samples, d < N), so the prediction starts from the state
at k + d, propagated from the estimate with the d commands already sent:
the delay is compensated. With ``preview`` the road is known at the samples
k .. k + d + N; without, the controller holds the current road sample over
the horizon (full state) or predicts it with the road model of its Kalman
filter (:mod:`susopt.controllers.kalman`).

QP over the horizon N, decision vector [x_0..x_N, u_0..u_{N−1},
v_0..v_{N−1}, z_0..z_{N−1}, s_0..s_{N−1}] (v the input increments, only
with a ``force_rate`` term; z the
signals with a weight or bound, s the slacks of the soft bounds):

    min  Σ_j z_jᵀ Qz z_j + u_jᵀ R u_j + v_jᵀ Rv v_j + terminal + ρ Σ_j 1ᵀ s_j
    s.t. x_0 = x̂_{k+d},  x_{j+1} = A x_j + B u_j + L0 w_j + L1 w_{j+1},
         z_j = C x_j + D u_j + E w_j,  v_j = u_j − u_{j−1} (u_{−1} the last command),
         u_lo <= u_j <= u_hi,  T r_lo <= v_j <= T r_hi              (hard)
         z_lo − s_j <= z_j <= z_hi + s_j,  s_j >= 0                  (soft)

Rv = w_rate / T²; the terminal cost is the infinite-horizon tail of the same
stage cost (``terminal = "dare"``; "none": no terminal cost): the DARE on x,
or, with a rate weight, on the state [x; u_{j−1}] with input v_j (then the
term is [x_N; u_{N−1}]ᵀ P [x_N; u_{N−1}], and a force weight is not needed). Each step only the
equality right-hand sides change (the QP vectors l, u); OSQP is warm-started
with the previous solution shifted by one stage. OSQP adapts its ADMM step ρ
every 25 iterations (an iteration count, so the iterates do not depend on the
machine's speed); the exported C code (OSQP's code generation with matrix
updates, which carries the refactorisation) computes the same iterates. On
the half car with a body-displacement cost, adapting ρ took the median
iterations per step from 235 (fixed ρ) to 35. Termination is checked every 5
iterations instead of OSQP's 25 (warm-started steps converge in about 15). A
step that reaches ``max_iter`` uses the last iterate (status "maximum
iterations reached", counted in the results). The first input is finally
clipped to the hard force and rate bounds (ADMM meets them to its tolerance
only), so the applied force holds them exactly. Variables and rows are scaled
for ADMM's sake (states and slacks by ``state_scale``, forces by
``force_scale``, z to unit weight, rows to unit infinity norm).

The step is three small CasADi functions around the QP — ``pre``
(measurement, road, controller state) -> (l, u, estimate); ``post``
(solution, controller state, estimate) -> (command, next state); ``shift``
(the warm start) — the same ones :mod:`susopt.jobs.export.run` writes as C.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from ..config.schema import SCHEMAS, Derived, Key, nonnegative, positive, register as register_schema
from ..errors import hint
from .base import Active, Controller
from .kalman import Kalman, sensor_channels
from .kinds import ParamError, register
from .linear import DiscretePlant, lqr_gain, output_names

MAX_HORIZON = 500
"""Longest accepted horizon (samples): the QP grows linearly with it."""
INPUTS = ("force", "force_rate")
"""Signals of the actuator inputs (N) and their rate (N/s)."""
DEFAULT_WEIGHTS = {"body_acceleration": 1.0, "suspension_travel": 1.0e4, "tire_deflection": 1.0e5,
                   "force": 1.0e-6}


@dataclass(frozen=True)
class Cost:
    """A cost term ``weight · signal²`` (weight per unit² of the signal)."""

    signal: str
    weight: float


@dataclass(frozen=True)
class Bound:
    """A bound ``lower <= signal <= upper`` (``upper`` alone: |signal| <= upper)."""

    signal: str
    upper: float
    lower: float | None = None

    @property
    def interval(self) -> tuple[float, float]:
        return (-self.upper if self.lower is None else self.lower, self.upper)


def _terms(items, cls):
    """A list of ``cls`` from a dict (signal -> value) or a list of terms/dicts."""
    if items is None:
        return []
    if isinstance(items, Mapping):
        if cls is Cost:
            return [Cost(k, float(v)) for k, v in items.items()]
        return [Bound(k, float(v[1]), float(v[0])) if isinstance(v, (list, tuple)) else Bound(k, float(v))
                for k, v in items.items()]
    return [t if isinstance(t, cls) else cls(**t) for t in items]


class MPC(Controller):
    """Composable linear MPC (see module doc). ``horizon`` in samples, ``dt``
    in s, ``delay`` in samples; ``estimator`` a :class:`Kalman` (None: full
    state feedback); ``force_limit`` (N) also saturates the actuator (default:
    the force bound); ``travel_limit`` (m) and ``tire_load_limit`` (–) are
    short for soft bounds on ``suspension_travel`` and
    ``dynamic_tire_load_ratio`` (|dynamic tyre force| / static load)."""

    kind = "mpc"
    optimisation = True

    def __init__(self, name=None, dt=0.01, horizon=30, weights=None, constraints=None, force_limit=np.inf,
                 travel_limit=None, tire_load_limit=None, preview=True, delay=0, estimator: Kalman | None = None,
                 soft_penalty=1.0e5, terminal="dare", force_scale=None, state_scale=0.01, eps_abs=1e-5,
                 eps_rel=1e-5, max_iter=4000, model_params=None):
        if terminal not in ("dare", "none"):
            raise ParamError("terminal", f"must be 'dare' or 'none', got {terminal!r}")
        if not 1 <= int(horizon) <= MAX_HORIZON:
            raise ParamError("horizon", f"must be between 1 and {MAX_HORIZON} samples, got {horizon!r}")
        if not 0 <= int(delay) < int(horizon):
            raise ParamError("delay", f"must be a whole number of samples in 0 .. horizon - 1 = "
                             f"{int(horizon) - 1}, got {delay!r}")
        self.costs = _terms(DEFAULT_WEIGHTS if weights is None else weights, Cost)
        self.bounds = _terms(constraints, Bound)
        for sig, value in (("suspension_travel", travel_limit), ("dynamic_tire_load_ratio", tire_load_limit)):
            if value is not None:
                self.bounds.append(Bound(sig, float(value)))
        if np.isfinite(force_limit) and not any(b.signal == "force" for b in self.bounds):
            self.bounds.append(Bound("force", float(force_limit)))
        for b in self.bounds:
            lo, hi = b.interval
            if not lo < hi:
                raise ParamError(f"constraints.{b.signal}", f"needs lower < upper, got [{lo!r}, {hi!r}]")
            if b.signal in INPUTS and not lo <= 0 <= hi:
                raise ParamError(f"constraints.{b.signal}", f"a hard {b.signal} bound must admit 0 (the "
                                 f"controller starts at rest), got [{lo!r}, {hi!r}]")
            if b.signal == "force_rate" and not (lo < 0 < hi):
                raise ParamError("constraints.force_rate", f"a rate limit must be > 0, got [{lo!r}, {hi!r}]")
        for c in self.costs:
            if not (np.isfinite(c.weight) and c.weight >= 0):
                raise ParamError(f"weights.{c.signal}", f"must be >= 0, got {c.weight!r}")
        force = next((b for b in self.bounds if b.signal == "force"), None)
        limit = force_limit if np.isfinite(force_limit) else (max(map(abs, force.interval)) if force else np.inf)
        self.N, self.delay, self.has_preview = int(horizon), int(delay), bool(preview)
        self.estimator = estimator
        super().__init__(name, dt, Active(limit), preview=self.N + self.delay if preview else 0,
                         model_params=model_params)
        self.rho, self.terminal, self.state_scale = float(soft_penalty), terminal, float(state_scale)
        self.force_scale = float(force_scale or (limit if np.isfinite(limit) else 1000.0))
        self.settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, max_iter=int(max_iter), polishing=False,
                             verbose=False, warm_starting=True, check_termination=5,
                             adaptive_rho=1, adaptive_rho_interval=25)  # ρ updates every 25 iterations

    # -- tuning: weights by signal ----------------------------------------------------
    @property
    def weights(self) -> dict[str, float]:
        return {c.signal: c.weight for c in self.costs}

    @weights.setter
    def weights(self, values: Mapping[str, float]):
        self.costs = _terms(values, Cost)

    @property
    def limits(self) -> dict[str, float]:
        """Largest bound magnitude per signal (for plots)."""
        return {b.signal: max(map(abs, b.interval)) for b in self.bounds}

    @property
    def sensors(self) -> tuple[str, ...]:
        """Measured model outputs (empty: the controller measures the full state)."""
        return self.estimator.channels(self.plant.model)[0] if self.estimator is not None else ()

    @property
    def noise(self) -> np.ndarray:
        return self.estimator.channels(self.plant.model)[1] if self.estimator is not None else np.zeros(0)

    # -- building ------------------------------------------------------------------------
    def bind(self, plant):
        super().bind(plant)
        model = plant.model
        self.discrete = dp = DiscretePlant.of(model, plant.params, self.dt)
        nu = dp.B.shape[1]
        # signals: z rows (weighted or bounded outputs), input weights and bounds
        rows, qz, zlo, zhi = [], {}, {}, {}
        r = np.zeros(nu)
        rv = np.zeros(nu)
        ulo, uhi = np.full(nu, -np.inf), np.full(nu, np.inf)
        vlo, vhi = np.full(nu, -np.inf), np.full(nu, np.inf)

        def names(signal, key):
            try:
                return output_names(model, signal)
            except KeyError:
                raise ParamError(f"{key}.{signal}", f"{signal!r} is no signal of {model.kind}"
                                 + hint(signal, (*INPUTS, *model.output_names, "body_acceleration",
                                                 "suspension_travel", "tire_load"))) from None

        for c in self.costs:
            if c.signal == "force":
                r[:] += c.weight
            elif c.signal == "force_rate":
                rv[:] += c.weight / self.dt ** 2
            else:
                for n in names(c.signal, "weights"):
                    rows.append(n) if n not in rows else None
                    qz[n] = qz.get(n, 0.0) + c.weight
        for b in self.bounds:
            lo, hi = b.interval
            if b.signal == "force":
                ulo, uhi = np.maximum(ulo, lo), np.minimum(uhi, hi)
            elif b.signal == "force_rate":
                vlo, vhi = np.maximum(vlo, lo * self.dt), np.minimum(vhi, hi * self.dt)
            else:
                for n in names(b.signal, "constraints"):
                    rows.append(n) if n not in rows else None
                    zlo[n], zhi[n] = max(zlo.get(n, -np.inf), lo), min(zhi.get(n, np.inf), hi)
        C, D, E = dp.rows(rows)
        q = np.array([qz.get(n, 0.0) for n in rows])
        Q, R, S = C.T @ np.diag(q) @ C, np.diag(r) + D.T @ np.diag(q) @ D, C.T @ np.diag(q) @ D
        nx = dp.A.shape[0]
        if self.terminal == "none":
            self.K, P = None, np.zeros((nx + nu, nx + nu))
        elif rv.any():  # the tail of the stage cost with the rate term: state [x; u_prev], input Δu
            W = np.block([[Q, S], [S.T, R]])
            Aa = np.block([[dp.A, dp.B], [np.zeros((nu, nx)), np.eye(nu)]])
            self.K, P = lqr_gain(Aa, np.vstack([dp.B, np.eye(nu)]), W, R + np.diag(rv), W[:, nx:])
        else:
            if np.linalg.eigvalsh(R).min() <= 0:
                raise ParamError("weights.force", "the DARE terminal cost needs a cost on the force or its "
                                 "rate: give `force` or `force_rate` a weight > 0 (or terminal = 'none')")
            self.K, P = lqr_gain(dp.A, dp.B, Q, R, S)
            P = np.block([[P, np.zeros((nx, nu))], [np.zeros((nu, nx + nu))]])
        self.signals = tuple(rows)
        soft = [i for i, n in enumerate(rows) if n in zlo]
        rate = any(t.signal == "force_rate" for t in (*self.costs, *self.bounds))
        self.layout = dict(nx=dp.A.shape[0], nu=nu, nv=nu if rate else 0, nz=len(rows), ns=len(soft))
        rest = np.array(model.h(np.zeros(model.x.numel()), np.zeros(nu), np.zeros(model.w.numel()),
                                model.param_vector(plant.params))).ravel()[[model.output_index(n) for n in rows]]
        # z is the deviation from the static equilibrium: a bound on an output's value (e.g. the
        # tyre load ratio, 1 at rest) is a bound on its deviation from the value at rest
        self._qp(dp, C, D, E, q, r, rv, soft, [zlo[rows[i]] - rest[i] for i in soft],
                 [zhi[rows[i]] - rest[i] for i in soft], P, (ulo, uhi), (vlo, vhi))
        self._functions(dp, C, D, E)
        self.reset()

    def _qp(self, dp, C, D, E, q, r, rv, soft, slo, shi, P, ubounds, vbounds):
        """The scaled QP (``self.qp``: P, q, A, l, u with ±inf bounds) and the
        maps of the per-step right-hand sides."""
        import scipy.sparse as sp
        N, nx, nu, nv, nz, ns = self.N, *(self.layout[k] for k in ("nx", "nu", "nv", "nz", "ns"))
        I, eye, zero = sp.identity, sp.eye, lambda a, b: sp.csc_matrix((a, b))  # noqa: E731
        nX, nU, nV, nZ, nS = nx * (N + 1), nu * N, nv * N, nz * N, ns * N
        cols = [nX, nU, nV, nZ, nS]  # the increments v only with a force_rate term
        Iv = I(nu) if nv else zero(0, nu)
        self.offsets = np.cumsum([0, *cols])
        sel_x, sel_x1 = eye(N, N + 1), eye(N, N + 1, 1)
        Csoft = sp.csc_matrix(np.eye(nz)[soft]) if ns else zero(0, nz)

        blocks = []
        for parts in (
            [eye(nx, nX), None, None, None, None],                                            # x0
            [sp.kron(sel_x1, I(nx)) - sp.kron(sel_x, dp.A), -sp.kron(I(N), dp.B), None, None, None],  # dynamics
            [-sp.kron(sel_x, C), -sp.kron(I(N), D), None, I(nZ), None],                        # signals
            [None, -sp.kron(I(N) - eye(N, N, -1), Iv), I(nV), None, None],                     # increments
            [None, I(nU), None, None, None],                                                   # force bounds
            [None, None, I(nV), None, None],                                                   # rate bounds
            [None, None, None, sp.kron(I(N), Csoft), -I(nS)],                                  # z - s <= hi
            [None, None, None, sp.kron(I(N), Csoft), I(nS)],                                   # z + s >= lo
            [None, None, None, None, I(nS)],                                                   # s >= 0
        ):
            height = next(b.shape[0] for b in parts if b is not None)
            blocks.append(sp.hstack([b if b is not None else zero(height, c) for b, c in zip(parts, cols)]))
        A = sp.vstack(blocks).tocsc()
        self.row_offsets = np.cumsum([0] + [b.shape[0] for b in blocks])
        Pq = sp.block_diag([zero(nx * N, nx * N), sp.csc_matrix(P[:nx, :nx]), sp.kron(I(N), sp.diags(r)),
                            sp.kron(I(N), sp.diags(rv[:nv])), sp.kron(I(N), sp.diags(q)), zero(nS, nS)]).tocsc()
        # terminal cost on [x_N; u_{N-1}] (the u part is zero without a rate term)
        xN, uN = np.arange(nX - nx, nX), nX + nu * (N - 1) + np.arange(nu)
        T = sp.lil_matrix(Pq.shape)
        T[np.ix_(xN, uN)], T[np.ix_(uN, xN)], T[np.ix_(uN, uN)] = P[:nx, nx:], P[nx:, :nx], P[nx:, nx:]
        Pq = (Pq + T.tocsc()).tocsc()
        qv = np.concatenate([np.zeros(nX + nU + nV + nZ), np.full(nS, self.rho)])
        # a soft-bounded signal and its slack in units of its bound; weighted signals to unit weight
        bound = np.full(nz, self.state_scale)
        bound[soft] = np.maximum(np.abs(slo), np.abs(shi))
        zs = np.where(q > 0, 1.0 / np.sqrt(np.where(q > 0, q, 1.0)), bound)
        su = self.force_scale
        scale = np.concatenate([np.full(nX, self.state_scale), np.full(nU + nV, su), np.tile(zs, N),
                                np.tile(bound[soft], N)])
        A = A @ sp.diags(scale)
        row_scale = 1.0 / np.maximum(abs(A).max(axis=1).toarray().ravel(), 1e-300)
        A = (sp.diags(row_scale) @ A).tocsc()
        o = self.row_offsets
        lo, hi = np.full(A.shape[0], -np.inf), np.full(A.shape[0], np.inf)
        lo[:o[4]] = hi[:o[4]] = 0.0  # equality rows (their values change per step, their type never:
        # OSQP's step size per row, and so its factorisation, is fixed, as in the generated C code)
        lo[o[4]:o[5]], hi[o[4]:o[5]] = np.tile(ubounds[0], N), np.tile(ubounds[1], N)
        lo[o[5]:o[6]], hi[o[5]:o[6]] = np.tile(vbounds[0][:nv], N), np.tile(vbounds[1][:nv], N)
        hi[o[6]:o[7]] = np.tile(shi, N)
        lo[o[7]:o[8]] = np.tile(slo, N)
        lo[o[8]:o[9]] = 0.0
        self.qp = dict(P=sp.triu(sp.diags(scale) @ (2 * Pq) @ sp.diags(scale)).tocsc(), q=scale * qv, A=A,
                       l=row_scale * lo, u=row_scale * hi)
        self.scale, self.row_scale = scale, row_scale
        self.input_bounds = (ubounds, vbounds)
        self._shift_x = _shift(self.offsets, [(N + 1, nx), (N, nu), (N, nv), (N, nz), (N, ns)])
        self._shift_y = _shift(self.row_offsets, [(1, nx), (N, nx), (N, nz), (N, nv), (N, nu), (N, nv), (N, ns),
                                                  (N, ns), (N, ns)])

    def _functions(self, dp, C, D, E):
        """``pre``, ``post``, ``shift`` (module doc) as CasADi SX functions."""
        N, d, nx, nu = self.N, self.delay, self.layout["nx"], self.layout["nu"]
        nw = dp.L0.shape[1]
        est = self.estimator
        if est is not None:
            channels, sigma = est.channels(self.plant.model)
            Cs, Ds, Es = dp.rows(channels)
            alpha, a, var = est.road_model(self.dt)
            M = _height_map(dp.disturbances, alpha)
            if self.has_preview:
                Ae, Ce, G = dp.A, Cs, (dp.L0 + dp.L1) @ M
            else:
                nr = M.shape[1]
                Ae = np.block([[dp.A, (dp.L0 + a * dp.L1) @ M], [np.zeros((nr, nx)), a * np.eye(nr)]])
                Ce, G = np.hstack([Cs, Es @ M]), np.vstack([dp.L1 @ M, np.eye(nr)])
            self.kalman_gain = est.gain(Ae, Ce, G, var, sigma)
            n_meas, n_est = len(channels), Ae.shape[0]
        else:
            n_meas, n_est = nx, 0
        n_road = (d + N + 1) if self.has_preview else (1 if est is None else 0)
        keep_w = nw if (est is not None and self.has_preview) else 0
        ns = n_est + keep_w + nu * (d + 1)
        self.state_layout = dict(estimate=n_est, road=keep_w, commands=nu * (d + 1))
        y, W, s = ca.SX.sym("y", n_meas), ca.SX.sym("W", nw, n_road), ca.SX.sym("s", ns)
        xe, wprev, buf = s[:n_est], s[n_est:n_est + keep_w], ca.reshape(s[n_est + keep_w:], nu, d + 1)
        dm = ca.DM
        if est is None:
            xhat = y
            roads = [W[:, min(i, n_road - 1)] for i in range(d + N + 1)]
            est_next = ca.SX(0, 1)
        elif self.has_preview:
            xbar = dm(dp.A) @ xe + dm(dp.B) @ buf[:, 0] + dm(dp.L0) @ wprev + dm(dp.L1) @ W[:, 0]
            innov = y - dm(Cs) @ xbar - dm(Ds) @ buf[:, 0] - dm(Es) @ W[:, 0]
            xhat = xbar + dm(self.kalman_gain) @ innov
            roads = [W[:, i] for i in range(d + N + 1)]
            est_next = ca.vertcat(xhat, W[:, 0])
        else:
            xbar = dm(Ae) @ xe + dm(np.vstack([dp.B, np.zeros((Ae.shape[0] - nx, nu))])) @ buf[:, 0]
            innov = y - dm(Ce) @ xbar - dm(Ds) @ buf[:, 0]
            xa = xbar + dm(self.kalman_gain) @ innov
            xhat, rhat = xa[:nx], xa[nx:]
            roads = [dm(M) @ (a ** i * rhat) for i in range(d + N + 1)]
            est_next = xa
        x = xhat
        for i in range(d):  # the commands already sent, applied at k .. k + d - 1
            x = dm(dp.A) @ x + dm(dp.B) @ buf[:, i + 1] + dm(dp.L0) @ roads[i] + dm(dp.L1) @ roads[i + 1]
        Wq = ca.horzcat(*roads[d:])
        rhs = ca.vertcat(x, ca.vec(dm(dp.L0) @ Wq[:, :N] + dm(dp.L1) @ Wq[:, 1:]), ca.vec(dm(E) @ Wq[:, :N]),
                         -buf[:, d] if self.layout["nv"] else ca.SX(0, 1), ca.SX.zeros(self.layout["nv"] * (N - 1)))
        o, rs = self.row_offsets, self.row_scale
        big = 1e30  # OSQP's infinity: the bounds Python and the generated C pass are the same numbers
        lo, hi = ca.SX(dm(np.clip(self.qp["l"], -big, big))), ca.SX(dm(np.clip(self.qp["u"], -big, big)))
        eq = rs[:o[4]] * rhs
        lo, hi = ca.vertcat(eq, lo[o[4]:]), ca.vertcat(eq, hi[o[4]:])
        self.pre = ca.Function("pre", [y, W, s], [lo, hi, est_next], ["y", "W", "s"], ["l", "u", "estimate"])
        sol, e = ca.SX.sym("sol", self.qp["A"].shape[1]), ca.SX.sym("e", est_next.numel())
        (ulo, uhi), (vlo, vhi) = self.input_bounds
        last = buf[:, d]
        u0 = self.force_scale * sol[self.offsets[1]:self.offsets[1] + nu]
        cmd = ca.fmin(ca.fmax(u0, ca.fmax(dm(ulo), last + dm(vlo))), ca.fmin(dm(uhi), last + dm(vhi)))
        nxt = ca.vertcat(e, ca.vec(ca.horzcat(buf[:, 1:], cmd)))
        self.post = ca.Function("post", [sol, s, e], [cmd, nxt], ["sol", "s", "estimate"], ["force", "s_next"])
        xs, ys = ca.SX.sym("x", sol.numel()), ca.SX.sym("y", self.qp["A"].shape[0])
        self.shift = ca.Function("shift", [xs, ys], [xs[self._shift_x.tolist()], ys[self._shift_y.tolist()]],
                                 ["x", "y"], ["x_warm", "y_warm"])
        self.n_state = ns
        self.n_measure, self.n_road = n_meas, n_road

    # -- stepping ---------------------------------------------------------------------------
    def reset(self):
        """Back to the start: controller state zero, a freshly set-up solver (its
        iterate and adapted ρ from an earlier run would change the next one)."""
        super().reset()
        self.statuses, self.solver_times, self.iterations = [], [], []
        self._s = np.zeros(getattr(self, "n_state", 0))
        self._warm = None
        if getattr(self, "qp", None) is not None:
            import osqp
            self.solver = osqp.OSQP()
            self.solver.setup(self.qp["P"], self.qp["q"], self.qp["A"], self.qp["l"], self.qp["u"], **self.settings)

    def step(self, measurement, preview=None) -> np.ndarray:
        """The command (N per actuator) for the measurement (sensor values in
        the order of :attr:`sensors`, or the full state) and the road preview
        (n_w × :attr:`n_road`: the road at this and the next d + N samples;
        without preview the current sample, or nothing with an estimator).
        It is applied ``delay`` samples later."""
        t0 = time.perf_counter()
        W = np.zeros((self.discrete.L0.shape[1], self.n_road)) if preview is None and not self.n_road else preview
        W = np.asarray(W, float).reshape(self.discrete.L0.shape[1], -1)[:, :self.n_road]
        lo, hi, est = (np.array(v).ravel() for v in self.pre(np.asarray(measurement, float), W, self._s))
        self.solver.update(l=lo, u=hi)
        if self._warm is not None:
            self.solver.warm_start(x=self._warm[0], y=self._warm[1])
        res = self.solver.solve(raise_error=False)
        self.statuses.append(res.info.status)
        self.solver_times.append(res.info.solve_time)
        self.iterations.append(res.info.iter)
        sol = np.asarray(res.x, float)
        cmd, s = self.post(sol, self._s, est)
        self._s = np.array(s).ravel()
        self._warm = tuple(np.array(v).ravel() for v in self.shift(sol, res.y))
        self._last = sol
        self.solve_times.append(time.perf_counter() - t0)
        return np.array(cmd).ravel()

    def command(self, t, x, road):
        """:meth:`step` as the closed loop calls it (``x``: the measurement)."""
        return self.step(x, road)

    def prediction(self):
        """Last solution, unscaled: (X n_x × (N+1), U n_u × N in N, Z n_z × N
        (rows :attr:`signals`), S n_s × N)."""
        N, L, o = self.N, self.layout, self.offsets
        s = self.scale * self._last
        return (s[o[0]:o[1]].reshape(L["nx"], N + 1, order="F"), s[o[1]:o[2]].reshape(L["nu"], N, order="F"),
                s[o[3]:o[4]].reshape(L["nz"], N, order="F"), s[o[4]:o[5]].reshape(L["ns"], N, order="F"))


def _shift(offsets, blocks):
    """Index array moving every stage-structured block one stage ahead."""
    out = []
    for off, (count, size) in zip(offsets, blocks):
        k = np.minimum(np.arange(count) + 1, count - 1)
        out.append((off + k[:, None] * size + np.arange(size)).ravel())
    return np.concatenate(out).astype(int)


def _height_map(disturbances, alpha) -> np.ndarray:
    """n_w × n_r map from road heights to the disturbance vector: heights
    themselves, road rates −α · height (the mean of the road model)."""
    heights = [n for n in disturbances if "velocity" not in n]
    M = np.zeros((len(disturbances), len(heights)))
    for i, n in enumerate(disturbances):
        h = n.replace("road_velocity", "road")
        M[i, heights.index(h)] = 1.0 if "velocity" not in n else -alpha
    return M


# -- config -----------------------------------------------------------------------------
def _signal_table(table, name):
    """Sub-table ``name`` as signal -> value (number, or [lower, upper] for bounds)."""
    t = table.table(name)
    entry = SCHEMAS[t.schema].entries
    out = {}
    for key in t.data:
        value = entry.read(t, name=key)
        if isinstance(value, list) and len(value) != 2:
            raise t.error(key, f"a bound is a number b (|{key}| <= b) or [lower, upper], got {value!r}")
        out[key] = value
    t.finish()
    return out


def _bound(value):
    """> 0, or [lower, upper]"""
    return None if isinstance(value, list) else positive(value)


def _estimator(table, context):
    t = table.table("estimator")
    if not t.data:
        return None
    schema = SCHEMAS[t.schema]
    schema.key("kind").read(t)
    sensors = schema.key("sensors").read(t)
    if not sensors:
        raise t.error("sensors", "an estimator needs at least one sensor (model outputs by name)")
    for s in sensors:
        try:
            sensor_channels(context.model, [s])
        except ParamError as exc:
            raise t.error("sensors", exc.problem) from None
    noise = t.table("noise")
    sigma = {k: SCHEMAS[noise.schema].entries.read(noise, name=k) for k in noise.data}
    for k in sigma:
        if k not in sensors:
            raise noise.error(k, f"is not one of the sensors {sensors}" + hint(k, sensors))
    noise.finish()
    road = context.excitation
    kalman = Kalman(sensors, sigma, schema.key("seed").read(t),
                    schema.key("road_class").read(t, default=getattr(road, "road_class", "C")),
                    schema.key("speed").read(t, default=float(getattr(road, "speed", 10.0))),
                    schema.key("cutoff").read(t))
    t.finish()
    return kalman


def _build(name, values, table, context):
    from .base import Plant
    horizon, dt = values["horizon"], values["dt"]
    if horizon * dt > context.t_end:
        raise table.error("horizon", f"horizon * dt = {horizon * dt:g} s must not exceed simulation.t_end = "
                          f"{context.t_end:g} s (the prediction would reach beyond the run)")
    if values["delay"] >= horizon:
        raise table.error("delay", f"must be less than the horizon ({horizon} samples), got {values['delay']!r}")
    weights = _signal_table(table, "weights") or dict(DEFAULT_WEIGHTS)
    constraints = _signal_table(table, "constraints")
    for key in ("force_rate",):
        if isinstance(constraints.get(key), list) and not constraints[key][0] < 0 < constraints[key][1]:
            raise table.error(f"constraints.{key}", f"a rate limit must be > 0, got {constraints[key]!r}")
    ctrl = MPC(name, dt, horizon=horizon, weights=weights, constraints=constraints,
               force_limit=values.get("force_limit", np.inf), travel_limit=values.get("travel_limit"),
               tire_load_limit=values.get("tire_load_limit"), preview=values["preview"], delay=values["delay"],
               estimator=_estimator(table, context), soft_penalty=values["soft_penalty"],
               terminal=values["terminal"], eps_abs=values["eps_abs"], eps_rel=values["eps_rel"],
               max_iter=values["max_iter"])
    ctrl.bind(Plant(context.model, context.model.param_dict(dict(context.params))))  # checks the signals
    return ctrl


def _horizon(value):
    """1 .. MAX_HORIZON samples"""
    return None if 1 <= value <= MAX_HORIZON else f"must be between 1 and {MAX_HORIZON} samples, got {value!r}"


register("mpc", "linear MPC on OSQP: cost terms and bounds on named signals, delay, preview, Kalman filter",
         0.01, _build,
         Key("horizon", "int", 30, "samples", f"prediction horizon N (at most {MAX_HORIZON})", check=_horizon),
         Key("preview", "bool", True, "", "the road is known over the horizon (false: road model)"),
         Key("delay", "int", 0, "samples", "computation delay: a command is applied this many samples later",
             check=nonnegative),
         Key("force_limit", "float", None, "N", "actuator saturation and hard bound |F| <= force_limit",
             check=positive),
         Key("travel_limit", "float", None, "m", "soft bound on the suspension travel", check=positive),
         Key("tire_load_limit", "float", None, "-", "soft bound on the dynamic tyre-load ratio", check=positive),
         Key("soft_penalty", "float", 1.0e5, "per unit and sample", "exact L1 penalty of the soft bounds",
             check=positive),
         Key("terminal", "str", "dare", "", "terminal cost: the DARE solution or none", choices=("dare", "none")),
         Key("eps_abs", "float", 1e-5, "", "OSQP absolute tolerance", check=positive),
         Key("eps_rel", "float", 1e-5, "", "OSQP relative tolerance", check=positive),
         Key("max_iter", "int", 4000, "", "OSQP iteration limit", check=positive),
         Key("weights", "table", None, doc="cost terms weight * signal^2"),
         Key("constraints", "table", None, doc="bounds held in the prediction (soft for outputs, hard for inputs)"),
         Key("estimator", "table", None, doc="a Kalman filter on the sensors (default: full state feedback)"))
register_schema(
    "controllers.mpc.weights", "Cost terms: weight * signal^2 per sample.",
    entries=Key("<signal>", default=Derived("an empty table: " + ", ".join(f"{k} {v:g}" for k, v in
                                                                              DEFAULT_WEIGHTS.items())),
                unit="per signal unit^2", doc="a model output (body_acceleration, suspension_travel, "
                "tire_deflection for every corner, pitch, …), `force` or `force_rate`", check=nonnegative))
register_schema(
    "controllers.mpc.constraints", "Bounds on named signals, held in the prediction (outputs soft, inputs hard).",
    entries=Key("<signal>", "float_or_list", unit="the signal's", doc="b: |signal| <= b, or [lower, upper]; "
                "a model output, `force` (N) or `force_rate` (N/s)", check=_bound))
register_schema(
    "controllers.mpc.estimator", "A steady-state Kalman filter on the discrete plant: the controller sees the "
    "sensors (with measurement noise) and, with preview, the road.",
    Key("kind", "str", "kalman", doc="the estimator", choices=("kalman",)),
    Key("sensors", "list[str]", [], doc="the measured model outputs, at least one"),
    Key("noise", "table", None, doc="measurement standard deviation per sensor"),
    Key("seed", "int", 0, doc="seed of the simulated measurement noise"),
    Key("road_class", "str", Derived("the config road's ISO 8608 class, else C"),
        doc="road model of the process noise: ISO 8608 class", choices=tuple("ABCDEFGH")),
    Key("speed", "float", Derived("the config road's speed, else 10"), "m/s", "road model: vehicle speed",
        check=positive),
    Key("cutoff", "float", 0.01, "cycles/m", "road model: cut-off spatial frequency", check=positive))
register_schema("controllers.mpc.estimator.noise", "Measurement standard deviation of each sensor, SI.",
                entries=Key("<sensor>", unit="the sensor's", doc="one of `sensors`", check=nonnegative))

"""Batched, compiled rollouts of many designs at once (the sweep kernel).

:class:`Kernel` runs the model's own RK4 (or Euler) step
(``susopt.sim.integrate.step_function``) for many designs at once as vector C
(``susopt.kernels.simd``: SIMD across designs), folding every sample of the outputs
into the running metric accumulators of ``susopt.kernels.streaming`` (no trajectory
is stored), on several threads. :class:`Contexts` is
:meth:`susopt.sim.simulation.Simulation.context` for a whole batch of parameter
vectors (final values and band amplitudes of the primary displacements).
:func:`unstable_designs` checks the integrator's stability for every design of a
batch before any is computed.
"""

from __future__ import annotations

import ctypes
import warnings
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np

from ..errors import PerformanceWarning
from ..excitation.roads import Step
from ..sim.compile import Evaluator, compiled, shared_library
from ..sim.integrate import amplification, stability_limit, stage_samples, stage_times, step_function
from ..sim.simulation import band_reference
from . import simd

NATIVE = ("-march=native", "-mprefer-vector-width=512")
"""Extra compiler flags of the kernel (SIMD across designs; IEEE results unchanged)."""

PER_THREAD = 1024
"""Most designs per thread and kernel call (a multiple of ``susopt.kernels.simd.LANES``;
a call computes only the vectors its designs fill)."""


FALLBACK_DESIGNS = 16
"""Designs per call of the fallback kernel (CasADi's scalar C or VM)."""

_POOLS: dict[int, ThreadPoolExecutor] = {}


def _pool(threads: int) -> ThreadPoolExecutor:
    """One pool per thread count, shared by the kernels of a process."""
    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="susopt-kernel")
    return _POOLS[threads]


class Kernel:
    """The metric accumulators of ``streams`` (:class:`susopt.kernels.streaming.Streams`)
    over ``model``'s RK4 or Euler rollout on t_k = k·dt, k = 0..N, without
    actuator forces, for :attr:`capacity` designs per call.

    One SX function folds a sample into the accumulators and takes a step,
    (x_k, a_k, w_k, k, p, c, h) -> (x_k+1, a_k+1), with the step of
    ``susopt.sim.integrate.step_function`` and the outputs of ``model.h``; a second
    folds in the last sample. Both are written as vector C
    (:func:`susopt.kernels.simd.loop`: the state stays in registers over the horizon),
    compiled with :data:`NATIVE` flags and called through ctypes on
    ``threads`` threads (ctypes releases the GIL). An operation without a
    vector form gives CasADi's scalar C code of the same two functions (with
    a notice), no compiler CasADi's VM (slower, same numbers). Call
    :meth:`set_disturbance` (the road), then the kernel with the parameter
    and context matrices.
    """

    def __init__(self, model, n_steps: int, method: str, streams, threads: int, per_thread: int = PER_THREAD,
                 road=None):
        self.model, self.n_steps, self.threads = model, int(n_steps), int(threads)
        self.streams, self.road = streams, road
        self.capacity = self.threads * per_thread
        nw, nu = model.w.numel(), model.u.numel()
        sel = [model.output_index(n) for n in streams.outputs]
        step = step_function(model, method, outputs=True)
        x, _, w3, p, h = step.sx_in()
        zero_u = ca.SX.zeros(nu)
        a, k, c = ca.SX.sym("a", streams.size), ca.SX.sym("k"), ca.SX.sym("c", streams.n_context)
        w_last = ca.SX.sym("w", nw)

        def functions(w3_in, w3_value, last_in, last_value):
            x_next, y = step(x, zero_u, w3_value, p, h)
            return (ca.Function("sweep_step", [x, a, w3_in, k, p, c, h], [x_next, streams.update(a, y[sel], k, c)]),
                    ca.Function("sweep_last", [x, a, last_in, k, p, c, h],
                                [streams.update(a, model.h(x, zero_u, last_value, p)[sel], k, c)]))

        self._step, self._last = functions(w3, w3, w_last, w_last)  # the road as inputs w (the fallback's form)
        native = (self._step, self._last)
        if road is not None:  # the road's samples as inputs, w computed from them per stage
            n = road.n_samples
            r3, r_last = ca.SX.sym("r", 3 * n), ca.SX.sym("r", n)
            native = functions(r3, ca.vertcat(*[road.rows(r3[i * n:(i + 1) * n]) for i in range(3)]),
                               r_last, road.rows(r_last))
        name = f"sweep_{model.kind}_{method}" + (f"_{road.kind}" if road is not None else "")
        self._native = self._compile(*native, name)
        self.lanes = simd.LANES if self._native else 1
        """Designs per vector operation."""
        self._vm = None if self._native else compiled(self._casadi())  # CasADi's code (or VM)
        self._pool = _pool(self.threads) if self._native and self.threads > 1 else None
        self._shared = None

    @property
    def key(self) -> tuple:
        """What the kernel computes besides the designs' inputs: threads, metrics, the road's form."""
        return self.threads, tuple(self.streams.keys), self.road.signature if self.road is not None else None

    def _compile(self, step, last, name: str):
        """The ctypes function of the vector C kernel of ``step`` and ``last``, or
        None (no compiler, or an operation without a vector form)."""
        try:
            source = simd.loop(step, last, name, road=self.road)
        except simd.Unsupported as exc:
            warnings.warn(f"the sweep kernel runs as scalar code ({exc})", PerformanceWarning, stacklevel=2)
            return None
        library = shared_library(name, source, NATIVE)
        if library is None:
            return None
        fn = getattr(ctypes.CDLL(str(library)), name)
        double_p = ctypes.POINTER(ctypes.c_double)
        fn.argtypes = [ctypes.c_long] * 4 + [ctypes.c_double] + [double_p] * (7 if self.road is None else 8)
        fn.restype = None
        return fn

    def _casadi(self) -> ca.Function:
        """The fallback kernel: (x0, W, wN, P, C, a0, h) -> accumulators,
        mapped over :data:`FALLBACK_DESIGNS` designs."""
        s = self._step
        nx, na, nw3, N = s.nnz_in(0), s.nnz_in(1), s.nnz_in(2), self.n_steps
        xa, wk, p, c, h = (ca.SX.sym("xa", nx + na), ca.SX.sym("wk", nw3 + 1), *s.sx_in()[4:])
        x_next, a_next = s(xa[:nx], xa[nx:], wk[:nw3], wk[nw3], p, c, h)
        step = ca.Function("sweep_fold", [xa, wk, p, c, h], [ca.vertcat(x_next, a_next)])
        x0, W, wN, a0 = ca.MX.sym("x0", nx), ca.MX.sym("W", nw3 + 1, N), ca.MX.sym("wN", self._last.nnz_in(2)), \
            ca.MX.sym("a0", na)
        P, C, H = ca.MX.sym("p", p.numel()), ca.MX.sym("c", c.numel()), ca.MX.sym("h")
        XA = step.mapaccum(N)(ca.vertcat(x0, a0), W, ca.repmat(P, 1, N), ca.repmat(C, 1, N), ca.repmat(H, 1, N))
        final = XA[:, -1] if N else ca.vertcat(x0, a0)
        out = self._last(final[:nx], final[nx:], wN, N, P, C, H)
        design = ca.Function("sweep_design", [x0, W, wN, a0, P, C, H], [out])
        return design.map(FALLBACK_DESIGNS)

    def set_disturbance(self, W: np.ndarray, x0: np.ndarray, dt: float):
        """The shared inputs of a kernel without ``road``: W (3 n_w × N,
        ``Simulation.disturbance``), x0, dt (s)."""
        nw = W.shape[0] // 3
        self._shared = (np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(W.T, dtype=float),
                        np.ascontiguousarray(W[2 * nw:, -1], dtype=float), float(dt))

    def set_road(self, road, x0: np.ndarray, dt: float):
        """The shared inputs of a kernel with a road of this form (``road``, a
        :class:`susopt.kernels.conditions.DesignRoads` of the same
        ``signature``: its ISO 8608 grids), x0 and dt (s): the stage times of
        every step, as ``susopt.sim.integrate.stage_times`` of t_k = k·dt."""
        if road.signature != self.road.signature:
            raise ValueError("the road's form differs from the kernel's")
        t = float(dt) * np.arange(self.n_steps + 1)
        T = np.ascontiguousarray(stage_times(t[:-1], float(dt)).T, dtype=float)
        self._shared = (np.ascontiguousarray(x0, dtype=float), T, road.data, float(dt), road)

    def __call__(self, P: np.ndarray, C: np.ndarray, count: int | None = None, Q: np.ndarray | None = None
                 ) -> np.ndarray:
        """Accumulators (capacity × streams.size) of the designs P
        (capacity × n_p) with contexts C (capacity × streams.n_context) and,
        with a road, its fields Q (capacity × fields); only the first
        ``count`` rows (default all, rounded up to whole vectors; the other
        rows are not computed) are valid."""
        n, lanes = self.capacity, simd.LANES
        count = n if count is None else min(n, count)
        if self._native is None:
            return self._fallback(P, C, count, Q)
        x0, W, wN, dt = self._shared[:4]
        a0 = self.streams.init
        groups = -(-count // lanes)
        per_thread = -(-groups // self.threads)
        parts = [(i * per_thread * lanes, min(per_thread, groups - i * per_thread) * lanes)
                 for i in range(self.threads) if groups > i * per_thread]
        Pf, Cf = np.asfortranarray(P, dtype=float), np.asfortranarray(C, dtype=float)
        R = np.empty((n, self.streams.size), order="F")
        arrays = (x0, W, wN, Pf, Cf, a0, R) + (() if self.road is None else (np.asfortranarray(Q, dtype=float),))
        ptr = [arr.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for arr in arrays]

        def run(part):
            self._native(part[0], part[1], n, self.n_steps, dt, *ptr)

        if self._pool is None or len(parts) == 1:
            for part in parts:
                run(part)
        else:
            list(self._pool.map(run, parts))
        return R

    def _fallback(self, P, C, count, Q):
        """The accumulators by CasADi's scalar code (or VM), :data:`FALLBACK_DESIGNS`
        designs per call; with a road, each design's W from its own road
        (``susopt.excitation.roads``, as a single simulation computes it)."""
        n, m = self.capacity, FALLBACK_DESIGNS
        R = np.empty((n, self.streams.size))
        steps = np.arange(self.n_steps)
        for start in range(0, count, m):
            block = np.arange(start, start + m) % n  # whole blocks (wrapped rows are not used)
            if self.road is None:
                x0, W, wN, dt = self._shared
                Wk, wl = np.vstack([W.T, steps]), wN
            else:
                x0, T, _, dt, road = self._shared
                times = T.T.ravel()
                Ws = [stage_samples(self.model.excitation_samples(road.excitation_of(Q[i]), times,
                                                                  dict(zip(self.model.param_names, P[i]))))
                      for i in block]
                nw = self.model.w.numel()
                Wk = np.hstack([np.vstack([w, steps]) for w in Ws])
                wl = np.column_stack([w[2 * nw:, -1] for w in Ws])
            R[block] = np.asarray(self._vm(x0, Wk, wl, self.streams.init, P[block].T, C[block].T, dt)).T
        return R


class Contexts:
    """:meth:`Simulation.context <susopt.sim.simulation.Simulation.context>` for a
    batch of parameter vectors at once: final values and band amplitudes
    (n_designs × n_displacements) of the primary displacements."""

    def __init__(self, model, excitation, x0, capacity: int, params: dict):
        self.model, self.excitation, self.capacity = model, excitation, capacity
        names = model.roles["displacement"]
        idx = [model.output_index(n) for n in names]
        x, u, w, p = model.x, model.u, model.w, model.p
        y = ca.vertcat(*model.outputs.values())[idx]
        equilibrium = ca.vertcat(x, u, w)
        jac = [ca.substitute(ca.densify(ca.vec(ca.jacobian(e, v))), equilibrium, ca.DM.zeros(equilibrium.numel()))
               for e in (model.rhs, y) for v in (x, w)]
        y0 = ca.substitute(y, ca.vertcat(u, w), ca.DM.zeros(u.numel() + w.numel()))
        f = ca.Function("sweep_context", [x, p], [*jac, ca.densify(y0)])
        self._evaluate = Evaluator(f.map(capacity))
        self.x0 = np.asarray(x0, float)
        self.n_disp = len(idx)

        def steady_input(value):
            return model.excitation_samples(Step(height=value, start=0.0), np.array([1e9]), params)[:, 0]

        self.w_final = steady_input(excitation.final)
        self.w_height = steady_input(excitation.height)
        self.w_unit = steady_input(1.0)
        """The constant disturbance of a road at 1 m (w is linear in the road's value)."""

    def __call__(self, P: np.ndarray, count: int | None = None, final=None, height=None):
        """(final, amplitude) of the designs P (capacity × n_p): solved for
        the first ``count`` (default all), the rest copies of the last of them.
        ``final`` and ``height`` (capacity,: each design's final road value and
        height, m) replace the excitation's when its road is per design."""
        nx, nw, nd, n = self.model.x.numel(), self.model.w.numel(), self.n_disp, len(P)
        A, L, C, E, y0 = self._evaluate(np.tile(self.x0[:, None], (1, self.capacity)), P.T)
        m = n if count is None else max(1, min(n, count))
        pick = np.minimum(np.arange(n), m - 1)
        A = A.reshape((nx, nx, n), order="F").transpose(2, 0, 1)[:m]
        L = L.reshape((nx, nw, n), order="F").transpose(2, 0, 1)[:m]
        C = C.reshape((nd, nx, n), order="F").transpose(2, 0, 1)[:m]
        E = E.reshape((nd, nw, n), order="F").transpose(2, 0, 1)[:m]
        y0 = y0.T[:m]

        def steady(w):
            if w.ndim == 1:
                xs = np.linalg.solve(A, -(L @ w)[..., None])[..., 0]
                return (C @ xs[..., None])[..., 0] + E @ w
            xs = np.linalg.solve(A, -(L @ w[..., None]))[..., 0]
            return (C @ xs[..., None])[..., 0] + (E @ w[..., None])[..., 0]

        w_final = self.w_final if final is None else np.asarray(final, float)[:m, None] * self.w_unit
        w_height = self.w_height if height is None else np.asarray(height, float)[:m, None] * self.w_unit
        final = steady(w_final)
        amplitude = band_reference(self.excitation.kind, final, y0, lambda: steady(w_height))
        return final[pick], amplitude[pick]


_STATE_MATRIX: dict = {}  # (model id, n) -> (model, mapped Function of A); the model kept alive


def _state_matrix(model, n: int) -> ca.Function:
    """p (n_p × n) -> the linearised A (n_x² × n, column-major) of n designs at the equilibrium."""
    key = (id(model), n)
    if key not in _STATE_MATRIX:
        x, u, w, p = model.x, model.u, model.w, model.p
        zero = ca.vertcat(x, u, w)
        A = ca.substitute(ca.densify(ca.vec(ca.jacobian(model.rhs, x))), zero, ca.DM.zeros(zero.numel()))
        _STATE_MATRIX[key] = (model, ca.Function("sweep_state_matrix", [p], [A]).map(n))
    return _STATE_MATRIX[key][1]


def unstable_designs(model, P: np.ndarray, dt: float, method: str):
    """The first design of P (n × n_p) the integrator cannot step stably at
    ``dt``: (index, stability limit in s, fastest mode in Hz), or None.

    A design is unstable when |R(dt λ)| > 1 (R the method's stability
    polynomial) for an eigenvalue λ of its A with Re λ < 0 or on the imaginary
    axis (the rule of :func:`susopt.sim.integrate.stability_limit`, vectorised: one
    ``np.linalg.eigvals`` call for the whole batch, about 2 µs per design of
    the quarter car)."""
    n, nx = len(P), model.x.numel()
    if not n:
        return None
    A = np.asarray(_state_matrix(model, n)(P.T)).reshape((nx, nx, n), order="F").transpose(2, 0, 1)
    lam = np.linalg.eigvals(A)
    mag = np.abs(lam)
    decaying = (mag > 0) & ~(lam.real > 1e-12 * mag)
    growth = np.abs(amplification(dt * lam, method))
    bad = np.flatnonzero((decaying & (growth > 1 + 1e-9)).any(axis=1))
    for i in bad:
        limit = stability_limit(lam[i], method)
        if dt > limit:
            return int(i), limit, float(mag[i].max() / (2 * np.pi))
    return None


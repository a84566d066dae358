"""Batched, compiled rollouts of many designs at once (the sweep kernel).

:class:`Kernel` replays the model's own RK4 (or Euler) step
(``susopt.integrate.step_function``) as element-wise operations on columns of
``lanes`` designs (SIMD across designs), ``K`` steps per compiled block,
rolled over the horizon with ``mapaccum`` and mapped over ``threads`` CPU
threads with CasADi ``map(..., "thread")``. :class:`Contexts` is
:meth:`susopt.simulation.Simulation.context` for a whole batch of parameter
vectors (final values and band amplitudes of the primary displacements).
:func:`unstable_designs` checks the integrator's stability for every design of a
batch before any is computed.
"""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np

from .compile import Evaluator, compiled
from .integrate import _STABILITY_POLYNOMIAL, stability_limit, step_function
from .roads import Step
from .simulation import band_reference

NATIVE = ("-march=native", "-mprefer-vector-width=512")
"""Extra compiler flags of the kernel blocks (SIMD across designs; IEEE results unchanged)."""

LANE_BUDGET = 16e6
"""Bytes of kernel output per thread and batch; sets the designs per lane group."""

MAX_LANES = 32
"""Most designs per lane group: SIMD width × a few, small enough for the L1 cache
(and for CasADi's transient sparsity patterns while the horizon is built)."""




# -- vectorised kernel ----------------------------------------------------------------------
def _vectorised(f: ca.Function, args: list[list[ca.MX]]) -> list[list[ca.MX]]:
    """Replay the SX algorithm of ``f`` on MX columns: ``args[i][k]`` is
    non-zero k of input i (an MX column of designs, or a scalar shared by
    all); returns the output non-zeros the same way. Every SX operation
    becomes one element-wise MX operation, so the generated C code loops over
    designs (SIMD) with exactly the scalar operations of ``f``."""
    work: dict[int, ca.MX] = {}
    out = [[None] * f.nnz_out(i) for i in range(f.n_out())]
    for k in range(f.n_instructions()):
        op, i_in, i_out = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = args[i_in[0]][i_in[1]]
        elif op == ca.OP_OUTPUT:
            out[i_out[0]][i_out[1]] = work[i_in[0]]
        elif op == ca.OP_CONST:
            work[i_out[0]] = ca.MX(f.instruction_constant(k))
        elif len(i_in) == 2:
            work[i_out[0]] = ca.MX.binary(op, work[i_in[0]], work[i_in[1]])
        else:
            work[i_out[0]] = ca.MX.unary(op, work[i_in[0]])
    return out


BLOCK_OPERATIONS = 800
"""Target number of element-wise operations per compiled block (compile time grows with it)."""


def _block_steps(n_steps: int, step_operations: int) -> int:
    """Steps per compiled block: about BLOCK_OPERATIONS / step_operations, at
    most 5, a divisor of N when one is near (the rest of the horizon is a
    second, shorter block)."""
    target = int(min(5, max(1, BLOCK_OPERATIONS // max(step_operations, 1))))
    for k in range(target, (target + 1) // 2 - 1, -1):
        if n_steps % k == 0:
            return k
    return target


def _roll(block: ca.Function, n: int, X0, W, P, H):
    """(final state, outputs) of ``n`` chained calls of ``block``
    (X, w, P, h) -> (X_next, Y), call k taking column k of W: the result of
    ``block.mapaccum(n)``, built as m calls of an m-call mapaccum (m ≈ √n)
    plus the rest. The calls and their order are the same; CasADi builds one
    n-call mapaccum in time growing faster than n (3.2 s for n = 1250 here,
    0.15 s nested), which was most of a sweep's start-up."""
    nx = block.size2_in(0)
    m = max(1, int(round(np.sqrt(n))))
    q, r = divmod(n, m)
    Xs, Ws = ca.MX.sym("X", block.sparsity_in(0)), ca.MX.sym("W", block.size1_in(1), m)
    Ps, Hs = ca.MX.sym("P", block.sparsity_in(2)), ca.MX.sym("h")
    Xa, Ya = block.mapaccum(f"{block.name()}_x{m}", m)(Xs, Ws, ca.repmat(Ps, 1, m), ca.repmat(Hs, 1, m))
    group = ca.Function(f"{block.name()}_group", [Xs, Ws, Ps, Hs], [Xa[:, -nx:], Ya])
    Xq, Y = group.mapaccum(f"{block.name()}_x{m}x{q}", q)(X0, W[:, :q * m], ca.repmat(P, 1, q), ca.repmat(H, 1, q))
    xN, pieces = Xq[:, -nx:], [Y]
    if r:
        Xr, Yr = block.mapaccum(f"{block.name()}_x{r}", r)(xN, W[:, q * m:], ca.repmat(P, 1, r), ca.repmat(H, 1, r))
        xN = Xr[:, -nx:]
        pieces.append(Yr)
    return xN, ca.horzcat(*pieces)


class Kernel:
    """Outputs ``outputs`` of ``model`` on the grid t_k = k·dt, k = 0..N,
    for ``threads`` × ``lanes`` designs per call, without actuator forces.

    The step of ``susopt.integrate.step_function`` and the output function
    ``model.h`` are replayed on columns of ``lanes`` designs
    (:func:`_vectorised`), ``K`` steps per block; the block is compiled
    (``susopt.compile.compiled`` with :data:`NATIVE` flags; CasADi's VM
    without a compiler; a hand-fused single lane loop was measured 1.5×
    slower than CasADi's per-operation loops, which the compiler vectorises), rolled over the horizon with ``mapaccum`` (:func:`_roll`) and
    mapped over the threads with ``map(threads, "thread")``. Call
    :meth:`set_disturbance` (the road), then the kernel with a parameter matrix.
    """

    def __init__(self, model, n_steps: int, method: str, outputs, lanes: int, threads: int):
        self.model, self.n_steps, self.lanes, self.threads = model, int(n_steps), int(lanes), int(threads)
        self.outputs = tuple(outputs)
        self.capacity = self.lanes * self.threads
        nx, nw, npar, nu = model.x.numel(), model.w.numel(), model.p.numel(), model.u.numel()
        sel = [model.output_index(n) for n in self.outputs]
        step = step_function(model, method)
        x, _, w3, p, h = step.sx_in()
        zero_u = ca.SX.zeros(nu)
        self._h = ca.Function("sweep_outputs", [x, w3[:nw], p], [model.h(x, zero_u, w3[:nw], p)[sel]])
        self._step = ca.Function("sweep_step", [x, w3, p, h], [step(x, zero_u, w3, p, h)])
        ops = self._step.n_instructions() + self._h.n_instructions()
        self.K = K = _block_steps(self.n_steps, ops)
        self.n_blocks, remainder = divmod(self.n_steps, K)
        tag = f"{model.kind}_{method}_{'_'.join(map(str, sel))}_{self.lanes}"
        blocks = [compiled(self._block(k, f"sweep_block_{tag}_{k}"), NATIVE)
                  for k in ((K, remainder) if remainder else (K,))]
        self.remainder = remainder

        B = self.lanes
        x0 = ca.MX.sym("x0", nx)
        WB = ca.MX.sym("WB", 3 * nw * K, self.n_blocks)
        WR = ca.MX.sym("WR", 3 * nw * max(remainder, 1))
        wN = ca.MX.sym("wN", nw)
        P = ca.MX.sym("P", B, npar)
        H = ca.MX.sym("h")
        xN, Y = _roll(blocks[0], self.n_blocks, ca.repmat(x0.T, B, 1), WB, P, H)
        pieces = [Y]
        if remainder:
            xN, Yr = blocks[1](xN, WR, P, H)
            pieces.append(Yr)
        yN = _vectorised(self._h, [[xN[:, i] for i in range(nx)], [wN[i] for i in range(nw)],
                                   [P[:, i] for i in range(npar)]])[0]
        design = ca.Function(f"sweep_{tag}", [x0, WB, WR, wN, P, H], [ca.vec(ca.horzcat(*pieces, *yN))],
                             ["x0", "WB", "WR", "wN", "P", "h"], ["Y"])
        self.function = design.map(self.threads, "thread", self.threads)
        self._evaluators = [Evaluator(self.function, copy=False) for _ in range(2)]
        self._shared = None

    def _block(self, K: int, name: str) -> ca.Function:
        """(X[lanes × n_x], w[3 n_w K], P[lanes × n_p], h) -> (X_next, Y[lanes × K n_y])."""
        model, B = self.model, self.lanes
        nx, nw, npar = model.x.numel(), model.w.numel(), model.p.numel()
        X, w, P, H = ca.MX.sym("X", B, nx), ca.MX.sym("w", 3 * nw * K), ca.MX.sym("P", B, npar), ca.MX.sym("h")
        xs, ps, ys = [X[:, i] for i in range(nx)], [P[:, i] for i in range(npar)], []
        for k in range(K):
            wk = [w[i] for i in range(3 * nw * k, 3 * nw * (k + 1))]
            ys += _vectorised(self._h, [xs, wk[:nw], ps])[0]
            xs = _vectorised(self._step, [xs, wk, ps, [H]])[0]
        return ca.Function(name, [X, w, P, H], [ca.horzcat(*xs), ca.horzcat(*ys)])

    def set_disturbance(self, W: np.ndarray, x0: np.ndarray, dt: float):
        """The shared inputs: W (3 n_w × N, ``Simulation.disturbance``), x0, dt (s)."""
        nw3, K, nb, T = W.shape[0], self.K, self.n_blocks, self.threads
        WB = W[:, :nb * K].reshape(nw3, nb, K).transpose(2, 0, 1).reshape(nw3 * K, nb)
        WR = W[:, nb * K:].T.reshape(-1) if self.remainder else np.zeros(nw3)
        nw = nw3 // 3
        self._shared = (np.tile(np.asarray(x0, float)[:, None], (1, T)), np.tile(WB, (1, T)),
                        np.tile(WR[:, None], (1, T)), np.tile(W[2 * nw:, -1:], (1, T)), np.full(T, float(dt)))

    def __call__(self, P: np.ndarray, slot: int = 0) -> np.ndarray:
        """Outputs for the designs P (capacity × n_p): array (threads, lanes,
        n_outputs, N + 1), a view of evaluator ``slot``'s buffer (valid until
        the next call on that slot)."""
        B, T, npar = self.lanes, self.threads, P.shape[1]
        x0, WB, WR, wN, h = self._shared
        Pm = P.reshape(T, B, npar).transpose(1, 0, 2).reshape(B, T * npar)
        out, = self._evaluators[slot](x0, WB, WR, wN, Pm, h)
        n_out = len(self.outputs)
        return out.reshape((B, n_out, self.n_steps + 1, T), order="F").transpose(3, 0, 1, 2)


class Contexts:
    """:meth:`Simulation.context <susopt.simulation.Simulation.context>` for a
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

        self._steady_input = steady_input
        self.w_final = steady_input(excitation.final)
        self.w_height = steady_input(excitation.height)

    def on_road(self, excitation) -> "Contexts":
        """The same contexts for another road of the same kind (its final value and height)."""
        other = copy.copy(self)
        other.excitation = excitation
        other.w_final, other.w_height = self._steady_input(excitation.final), self._steady_input(excitation.height)
        return other

    def __call__(self, P: np.ndarray):
        nx, nw, nd, n = self.model.x.numel(), self.model.w.numel(), self.n_disp, len(P)
        A, L, C, E, y0 = self._evaluate(np.tile(self.x0[:, None], (1, self.capacity)), P.T)
        A = A.reshape((nx, nx, n), order="F").transpose(2, 0, 1)
        L = L.reshape((nx, nw, n), order="F").transpose(2, 0, 1)
        C = C.reshape((nd, nx, n), order="F").transpose(2, 0, 1)
        E = E.reshape((nd, nw, n), order="F").transpose(2, 0, 1)
        y0 = y0.T

        def steady(w):
            xs = np.linalg.solve(A, -(L @ w)[..., None])[..., 0]
            return (C @ xs[..., None])[..., 0] + E @ w

        final = steady(self.w_final)
        return final, band_reference(self.excitation.kind, final, y0, lambda: steady(self.w_height))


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
    axis (the rule of :func:`susopt.integrate.stability_limit`, vectorised: one
    ``np.linalg.eigvals`` call for the whole batch, about 2 µs per design of
    the quarter car)."""
    n, nx = len(P), model.x.numel()
    if not n:
        return None
    A = np.asarray(_state_matrix(model, n)(P.T)).reshape((nx, nx, n), order="F").transpose(2, 0, 1)
    lam = np.linalg.eigvals(A)
    mag = np.abs(lam)
    decaying = (mag > 0) & ~(lam.real > 1e-12 * mag)
    coeff = _STABILITY_POLYNOMIAL[method]
    growth = np.abs(np.polyval(coeff[::-1], dt * lam))
    bad = np.flatnonzero((decaying & (growth > 1 + 1e-9)).any(axis=1))
    for i in bad:
        limit = stability_limit(lam[i], method)
        if dt > limit:
            return int(i), limit, float(mag[i].max() / (2 * np.pi))
    return None


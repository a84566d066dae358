"""Stationary random-road metrics: exact RMS responses of linear models on ISO 8608 roads.

With waviness w = 2 the ISO 8608 road velocity is white noise: its one-sided
PSD in time is G_v(f) = (2π n0)² Gd(n0) v (m²/s² per Hz; n0 = 0.1 cycle/m,
Gd(n0) the class roughness in m³, v the speed in m/s), so the stationary
covariance P of a linear model solves the Lyapunov equation

    A P + P Aᵀ + B W Bᵀ = 0,   W = G_v / 2   (two-sided intensity, per Hz)

and σ² = C P Cᵀ equals ∫₀^∞ |H(j2πf)|² G_v df (docs/stationary.md derives it).
The road displacement (integrated white noise) is not stationary; with x = x̃ +
S z (S = −A⁻¹ L_z the static response to each wheel's road displacement) x̃ is
driven by the wheel road velocities only. The outputs used here have zero
static gain to a whole track raised (a rigid-body motion); the full car's
warp gain to one wheel leaves a term g·d with d(t) = z(t) − z(t − τ), which is
stationary. The rear wheels see their track delayed by τ = wheelbase/speed,
treated exactly (no Padé approximation): the front/rear cross covariance is
e^{Aτ} X with A X + X Aᵀ + B_f B_rᵀ = 0, and E[x̃ d] = A⁻¹(e^{Aτ} − I) B_f.
Left and right tracks are independent or identical as the road says
(``tracks = "independent" | "identical"``). The weighted metrics append the
ISO 2631-1 Wk filter's states (:func:`susopt.excitation.comfort.with_weighting`), or
for small undelayed models (the quarter car) use the filter's partial
fractions on the plain covariance (:func:`_weighted_variance`).

Metrics (``KEYS``; the worst output of the role, like the time-domain ones):

- ``stationary_rms_acceleration``: body vertical acceleration (m/s²),
- ``stationary_rms_weighted_acceleration``: Wk-weighted body acceleration (m/s²),
- ``stationary_rms_suspension_travel``: largest over the corners (m),
- ``stationary_rms_tire_load_ratio``: rms dynamic tyre force / static load, largest corner (–),
- ``seat_stationary_rms_acceleration``, ``seat_stationary_rms_weighted_acceleration``
  (models with a seat).

Public interface:

- ``KEYS``, ``UNITS``, :func:`available` ``(model, params=None) -> list[str]``,
- :func:`metrics` ``(model, params, road, keys=None) -> dict[str, float]``,
- :func:`report` ``(model, params, road) -> dict``: the metrics that apply to a
  run, {} otherwise (``susopt simulate`` adds them to ``metrics.json``),
- :func:`batch` ``(model, road, keys, P, speed=None, roughness=None) -> dict[str, ndarray]``
  for sweeps (P: n_designs × n_params in model order; NaN where a design has
  no stationary response, i.e. A is not asymptotically stable),
- :func:`variance_function` ``(model, road, keys, speed_input=False) -> casadi.Function``
  ``p [, speed] -> one column of variances per key`` (one entry per output of
  the role, in role order; the metric is sqrt of the largest; +inf for a
  tyre load ratio with tyre damping > 0), exact derivatives for IPOPT,
- :func:`intensity` ``(road, speed=None, roughness=None)``: W (m²/s),
- :func:`check` ``(model, road, keys)`` (raises) and :func:`is_linear` ``(model)``,
- :class:`StationaryError` (a ValueError with a one-line message: nonlinear
  model, non-ISO road, waviness ≠ 2, unknown key, tyre damping with the tyre
  load ratio, a model without the role).

Not covered: tyre damping makes the tyre force contain the white road
velocity itself (infinite variance): ``stationary_rms_tire_load_ratio`` is
refused when a tyre damping parameter is > 0 (the other metrics are finite).
The ideal w = 2 spectrum has no band limits; the seeded time-domain roads of
:class:`susopt.excitation.roads.Iso8608` are limited to [min_frequency, max_frequency].
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import SusoptError
from ..excitation.comfort import with_weighting, wk_state_space
from ..excitation.roads import ISO8608_N0, Iso8608
from ..metrics.registry import REGISTRY, keys_of
from ..models.base import Model
from ..models.half_car import wheelbase_delay

KEYS = keys_of("stationary")
"""Stationary metric keys, in report order (registered in :mod:`susopt.metrics.registry`)."""

ROLE = {"stationary_rms_acceleration": ("acceleration", False),
        "stationary_rms_weighted_acceleration": ("acceleration", True),
        "stationary_rms_suspension_travel": ("travel", False),
        "stationary_rms_tire_load_ratio": ("dynamic_tire_load_ratio", False),
        "seat_stationary_rms_acceleration": ("seat_acceleration", False),
        "seat_stationary_rms_weighted_acceleration": ("seat_acceleration", True)}
"""Key -> (model role of its outputs, Wk-weighted)."""

UNITS = {key: REGISTRY[key].unit for key in KEYS}


@dataclass(frozen=True)
class Layout:
    """Where each wheel's road comes from: per wheel (in the order of the
    model's disturbance pairs) the track (0 left, 1 right) and whether it is
    delayed; ``delay(road, values)`` is the delay in s (SX, MX or arrays)."""

    wheels: tuple[tuple[int, bool], ...]
    delay: Callable | None = None


LAYOUTS = {
    "quarter_car": Layout(((0, False),)),
    "half_car": Layout(((0, False), (0, True)), wheelbase_delay),
    "full_car": Layout(((0, False), (1, False), (0, True), (1, True)), wheelbase_delay),
}
"""Road layout of every vehicle model kind."""

SX_MAX_STATES = 4
"""Models with at most this many states and no delay are solved fully
symbolically (SX: the Kronecker system's QR factorisation unrolled, compiled
to straight-line C code for batches); the others by SciPy's solvers in
batches and through CasADi's sparse QR (MX) in :func:`variance_function`."""

CHUNK = 2048
"""Designs per call of the compiled batch function."""

COMPILE_MIN = 256
"""Batches of at least this many designs run compiled (the CasADi VM below: no
compile for single designs; the VM is about 25 times slower per design)."""


class StationaryError(SusoptError, ValueError):
    """A stationary metric that cannot be computed; ``str(error)`` is one line (exit 2)."""

    exit_code = 2


def intensity(road: Iso8608, speed=None, roughness=None):
    """Two-sided white-noise intensity W = G_v/2 = 2π² n0² Gd(n0) v of the road
    velocity (m²/s² per Hz = m²/s), for the road's or the given speed (m/s)
    and roughness Gd(n0) (m³)."""
    speed = road.speed if speed is None else speed
    roughness = road.roughness if roughness is None else roughness
    return 2 * np.pi ** 2 * ISO8608_N0 ** 2 * roughness * speed


def is_linear(model: Model) -> bool:
    """True when f and h are affine in (x, u, w) and the model is not marked nonlinear."""
    if model.nonlinear:
        return False
    v = ca.vertcat(model.x, model.u, model.w)
    y = ca.vertcat(*model.outputs.values())
    return not any(ca.depends_on(ca.jacobian(e, v), v) for e in (model.rhs, y))


def available(model: Model, params: Mapping[str, float] | None = None) -> list[str]:
    """The keys computable for ``model`` (its roles; the tyre load ratio only
    without tyre damping at ``params``); [] for models without a road layout."""
    if model.kind not in LAYOUTS:
        return []
    keys = [k for k in KEYS if ROLE[k][0] in model.roles]
    if params is not None and _tire_damped(model, params):
        keys.remove("stationary_rms_tire_load_ratio")
    return keys


def _tire_damped(model: Model, params) -> bool:
    values = model.param_dict(params)
    return any(v > 0 for n, v in values.items() if n.endswith("tire_damping"))


def check(model: Model, road, keys: Sequence[str]) -> tuple[str, ...]:
    """Raise :class:`StationaryError` unless ``keys`` can be computed for
    ``model`` on ``road``; returns the keys as a tuple."""
    keys = tuple(keys)
    for key in keys:
        if key not in ROLE:
            from ..errors import hint
            raise StationaryError(f"unknown stationary metric {key!r}{hint(key, KEYS)}")
    label = keys[0] if keys else "stationary metrics"
    if not isinstance(road, Iso8608):
        raise StationaryError(f"{label}: needs an iso8608 road, got {getattr(road, 'kind', road)!r}")
    if road.waviness != 2.0:
        raise StationaryError(f"{label}: needs road waviness = 2 (white road velocity), got {road.waviness!r}")
    if model.kind not in LAYOUTS:
        raise StationaryError(f"{label}: not defined for the {model.kind} model (no road input)")
    if not is_linear(model):
        raise StationaryError(f"{label}: needs a linear model; this {model.kind} is nonlinear "
                              "(use the time-domain rms_* metrics on a seeded road)")
    for key in keys:
        if ROLE[key][0] not in model.roles:
            raise StationaryError(f"{key}: the {model.kind} model has no {ROLE[key][0]} output")
    return keys


TIRE_DAMPED = ("stationary_rms_tire_load_ratio: infinite with tire_damping > 0 (the white road velocity "
               "reaches the tyre force directly); set it to 0")
"""Why the stationary tyre-load ratio is refused with tyre damping."""


def _refuse_tire_damping(keys, damped):
    if "stationary_rms_tire_load_ratio" in keys and np.any(damped):
        raise StationaryError(TIRE_DAMPED)


def unavailable(model: Model, road, params: Mapping[str, float] | None, key: str,
                box: Mapping[str, tuple] | None = None) -> str | None:
    """Why the stationary metric ``key`` cannot be computed for ``model`` on
    ``road`` at ``params`` (or anywhere in the design ``box``: parameter ->
    (lower, upper)), one line, or None when it can (the reason of :func:`check`,
    or tyre damping for the tyre-load ratio)."""
    try:
        check(model, road, [key])
    except StationaryError as exc:
        return str(exc)
    if key != "stationary_rms_tire_load_ratio":
        return None
    if params is not None and _tire_damped(model, params):
        return TIRE_DAMPED
    damped = [n for n, (_, high) in (box or {}).items() if n.endswith("tire_damping") and high > 0]
    if damped:
        return TIRE_DAMPED.replace("; set it to 0", f" at {damped[0]} > 0: keep its bounds at 0")
    return None


# -- the core: covariance of x̃ and the variances of output rows --------------------------------
class _Symbolic:
    """CasADi backend (SX or MX, one design): exact derivatives through every
    step; ``squarings`` fixes the scaling of the exponential (:func:`expm_pade`)."""

    def __init__(self, squarings: int = 0):
        self.squarings = squarings

    @staticmethod
    def mm(a, b):
        return ca.mtimes(a, ca.DM(b) if isinstance(b, np.ndarray) else b)

    @staticmethod
    def T(a):
        return a.T

    solve = staticmethod(ca.solve)
    absolute = staticmethod(ca.fabs)

    @staticmethod
    def pairs(a, i):
        """Columns i, i + 2, … (the road displacements, i = 0, or rates, i = 1)."""
        return a[:, i::2]

    @staticmethod
    def rowdot(a, b):
        return ca.sum2(a * b)

    @staticmethod
    def times(x, tau):
        return x * tau

    @staticmethod
    def lyap(A, Qs, symmetric: bool = False):
        """X with A X + X Aᵀ + Q = 0 for each Q of ``Qs`` (one factorisation of
        the Kronecker sum I ⊗ A + A ⊗ I, vec stacking columns; with
        ``symmetric`` Qs, on the n(n+1)/2 unknowns of the lower triangle), and
        whether A is asymptotically stable: the solution for Q = I is positive
        definite (Lyapunov's theorem)."""
        n = A.shape[0]
        eye = ca.DM.eye(n)
        K = ca.kron(eye, A) + ca.kron(A, eye)
        D = _duplication(n) if symmetric else ca.DM.eye(n * n)   # vec X = D (unknowns)
        pick = D.T > 0 if symmetric else D                        # the equations of the unknowns
        rhs = ca.horzcat(*[ca.vec(Q) for Q in [*Qs, eye]])
        X = ca.mtimes(D, ca.solve(ca.mtimes(ca.DM(pick), ca.mtimes(K, D)), -ca.mtimes(ca.DM(pick), rhs)))
        Xs = [ca.reshape(X[:, i], n, n) for i in range(len(Qs) + 1)]
        return Xs[:-1], _positive_definite(Xs[-1])

    def expm(self, M):
        return expm_pade(M, self.squarings)


class _Numeric:
    """numpy backend, designs stacked on the first axis: SciPy's Bartels–Stewart
    Lyapunov solver and matrix exponential (the batch path of larger models)."""

    @staticmethod
    def mm(a, b):
        return a @ b

    @staticmethod
    def T(a):
        return np.swapaxes(a, -1, -2)

    solve = staticmethod(np.linalg.solve)
    absolute = staticmethod(np.abs)

    @staticmethod
    def pairs(a, i):
        return a[..., i::2]

    @staticmethod
    def rowdot(a, b):
        return np.sum(a * b, axis=-1)

    @staticmethod
    def times(x, tau):
        return x * np.reshape(tau, (-1,) + (1,) * (np.ndim(x) - 1))

    @staticmethod
    def lyap(A, Qs, symmetric: bool = False):
        """Solutions per design (NaN where A is not asymptotically stable) and the stable flags."""
        from scipy.linalg import solve_continuous_lyapunov
        stable = np.max(np.linalg.eigvals(A).real, axis=-1) < 0
        Xs = [np.full(A.shape, np.nan) for _ in Qs]
        for i in np.flatnonzero(stable):
            for X, Q in zip(Xs, Qs):
                X[i] = solve_continuous_lyapunov(A[i], -Q[i])
        return Xs, stable

    @staticmethod
    def expm(M):
        """e^M of each matrix (:func:`expm_pade`, vectorised over the stack, the
        scaling set by the largest norm: SciPy's ``expm`` computes the same
        approximant one matrix at a time, 100 times slower here)."""
        return expm_pade(M, squarings_for(np.max(np.abs(M).sum(axis=-2))), np.linalg.solve)


def _duplication(n: int) -> ca.DM:
    """Duplication matrix: vec X = D vech X for symmetric X (n² × n(n+1)/2, column-major)."""
    pairs = [(i, j) for j in range(n) for i in range(j, n)]
    D = np.zeros((n * n, len(pairs)))
    for k, (i, j) in enumerate(pairs):
        D[i + j * n, k] = D[j + i * n, k] = 1.0
    return ca.DM(D)


def _positive_definite(X):
    """True (CasADi 1) when the symmetric part of X has a Cholesky factorisation (pivots > 0)."""
    X = 0.5 * (X + X.T)
    ok = 1
    while X.shape[0] > 0:
        d = X[0, 0]
        ok = ca.logic_and(ok, d > 0)
        X = X[1:, 1:] - ca.mtimes(X[1:, 0], X[0, 1:]) / d
    return ok


def _covariance(ops, A, L, C, E, tau, front, rear):
    """Unit-intensity stationary quantities of ``x' = A x + L w``, ``y = C x + E w``.

    Returns (variances of the rows of C, covariance P of x̃, stable flag,
    white feedthrough, static gain of a raised track relative to the wheels'
    gains); the last two must be 0 (checked by the caller). ``front``/``rear``
    (nw × n_tracks) map wheels to tracks; ``tau`` is the rear delay (s).
    """
    mm, T = ops.mm, ops.T
    Lz, Lv, Ez, Ev = (ops.pairs(m, i) for m in (L, E) for i in (0, 1))
    S = -ops.solve(A, Lz)                    # static response to each wheel's road displacement
    Bv = Lv - S                              # x̃' = A x̃ + Bv v_wheels
    G = mm(C, S) + Ez                        # y = C x̃ + G z_wheels + Ev v_wheels
    Bf, Br, gf = mm(Bv, front), mm(Bv, rear), mm(G, front)
    static = (gf + mm(G, rear)) / (1 + ops.absolute(gf))
    feed = mm(Ev, front + rear)
    if not rear.any():
        (P,), stable = ops.lyap(A, [mm(Bf, T(Bf))], symmetric=True)
        return ops.rowdot(mm(C, P), C), P, stable, feed, static
    (P0, X), stable = ops.lyap(A, [mm(Bf, T(Bf)) + mm(Br, T(Br)), mm(Bf, T(Br))])
    Ed = ops.expm(ops.times(A, tau))
    EX = mm(Ed, X)
    P = P0 + EX + T(EX)                      # E[x̃ x̃ᵀ]/W: front/rear cross terms at lag τ
    M = ops.solve(A, mm(Ed, Bf) - Bf)        # E[x̃ d]/W = A⁻¹ (e^{Aτ} − I) B_f, d = z − z(t − τ)
    var = ops.rowdot(mm(C, P), C) + 2 * ops.rowdot(mm(C, M), gf) + ops.times(ops.rowdot(gf, gf), tau)
    return var, P, stable, feed, static


def _wk_modes():
    """Poles μ (one per conjugate pair, Im μ > 0), the weights κ of
    var(a_w) = Σ_pairs 4 Re(κ q) + D² var(a) − 4 D Σ_pairs Re(r q) and the
    residues r of the analog Wk (see :func:`_weighted_variance`)."""
    Aw, Bw, Cw, Dw = wk_state_space()
    mu, V = np.linalg.eig(Aw)
    r = (Cw @ V).ravel() * np.linalg.solve(V, Bw).ravel()
    kappa = r * np.sum(np.conj(r)[None, :] / (mu[:, None] + np.conj(mu)[None, :]), axis=1)
    upper = mu.imag > 0
    if 2 * upper.sum() != mu.size:
        raise RuntimeError("the Wk filter is expected to have complex poles only")
    return mu[upper], kappa[upper], r[upper], float(Dw[0, 0])


def _weighted_variance(A, P, c):
    """var(Wk a) / W for a = c x̃ with stationary covariance P (x̃ driven by
    white noise, no delay): with ξ_i' = μ_i ξ_i + a the Wk partial fractions,
    E[ξ_i a] = q_i = −c P (μ_i I + Aᵀ)⁻¹ cᵀ and var(Σ r_i ξ_i + D a) =
    −2 Re Σ κ_i q_i − 2 D Re Σ r_i q_i + D² c P cᵀ, κ_i = r_i Σ_j r̄_j/(μ_i + μ̄_j)."""
    n = A.shape[0]
    eye = ca.DM.eye(n)
    cP = ca.mtimes(c, P)
    mu, kappa, r, D = _wk_modes()
    var = D * D * ca.mtimes(cP, c.T)
    for m, k, ri in zip(mu, kappa, r):
        block = ca.vertcat(ca.horzcat(m.real * eye + A.T, -m.imag * eye),
                           ca.horzcat(m.imag * eye, m.real * eye + A.T))
        y = ca.solve(block, ca.vertcat(c.T, ca.DM.zeros(n, 1)))
        qr, qi = -ca.mtimes(cP, y[:n]), -ca.mtimes(cP, y[n:])   # q = qr + j qi
        w = k + D * ri
        var = var - 4 * (w.real * qr - w.imag * qi)              # pairs: 2 Re(w q) + 2 Re(w̄ q̄)
    return var


# -- matrix exponential (scaling and squaring, Higham 2005) --------------------------------------
PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
          129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
          40840800.0, 960960.0, 16380.0, 182.0, 1.0)
"""Coefficients of the [13/13] Padé approximant of exp (Higham 2005, "The scaling and
squaring method for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4))."""

THETA13 = 5.371920351148152
"""Largest 1-norm for which the [13/13] approximant is accurate to double precision (Higham 2005)."""

SQUARING_MARGIN = 3
"""Extra squarings of :func:`variance_function`'s exponential beyond those its
default parameters need: the scaling is fixed in the expression graph, so it
stays accurate up to ‖Aτ‖₁ 2^3 = 8 times the default's (each extra squaring
costs some accuracy; a batch uses the norm of its own designs)."""


def expm_pade(M, squarings: int, solve=ca.solve):
    """e^M by the [13/13] Padé approximant of M/2^s, squared s times: M a
    CasADi matrix (with ``solve = casadi.solve``) or a numpy stack (…, n, n)
    (with ``numpy.linalg.solve``)."""
    b = PADE13
    A = M / 2.0 ** squarings
    I = np.eye(M.shape[-1])
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * I)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * I
    R = solve(V - U, V + U)
    for _ in range(squarings):
        R = R @ R
    return R


def squarings_for(norm: float) -> int:
    """Squarings s of :func:`expm_pade` that bring a 1-norm ``norm`` to at most THETA13."""
    return max(0, int(np.ceil(np.log2(max(norm, 1e-300) / THETA13))))


# -- plans: what depends on (model, road layout, keys) only --------------------------------------
class _Plan:
    """The stationary computation of ``keys`` for ``model`` on roads like
    ``road`` (same tracks mode).

    Groups of rows share one state space: the model's own outputs, and per
    Wk-weighted output the model with the Wk states appended
    (:func:`susopt.excitation.comfort.with_weighting`), except on the fast path (small
    models without delay: fully symbolic SX, compiled for batches) where the
    weighted variance comes from the plain covariance by the Wk partial
    fractions (:func:`_weighted_variance`).
    """

    def __init__(self, model: Model, road: Iso8608, keys: Sequence[str]):
        self.keys = check(model, road, keys)
        self.model = model
        layout = LAYOUTS[model.kind]
        tracks = [0 if road.tracks_mode == "identical" else t for t, _ in layout.wheels]
        self.front = np.zeros((len(tracks), max(tracks) + 1))
        self.rear = np.zeros_like(self.front)
        for w, (track, (_, delayed)) in enumerate(zip(tracks, layout.wheels)):
            (self.rear if delayed else self.front)[w, track] = 1.0
        self.delay = layout.delay if self.rear.any() else None
        _check_layout(model, layout, road)
        self.fast = model.x.numel() <= SX_MAX_STATES and self.delay is None
        outputs = {k: model.roles[ROLE[k][0]] for k in self.keys}
        weighted = tuple(dict.fromkeys(n for k in self.keys if ROLE[k][1] for n in outputs[k]))
        fractions = weighted if self.fast else ()
        plain = tuple(dict.fromkeys([n for k in self.keys if not ROLE[k][1] for n in outputs[k]]
                                    + list(fractions)))
        self.groups = ([(model, plain, fractions)] if plain else []) + [
            (with_weighting(model, (n,)), (f"{n}_weighted",), ()) for n in weighted if n not in fractions]
        self.parts = [_parts(m, rows) for m, rows, _ in self.groups]
        self.rows = [r for _, rows, _ in self.groups for r in rows] + [f"{n}_weighted" for n in fractions]
        self.key_rows = {k: [self.rows.index(f"{n}_weighted" if ROLE[k][1] else n) for n in outputs[k]]
                         for k in self.keys}
        self._functions = {}
        self.compiled = None  # the compiled map of CHUNK designs (fast path), built on first use

    def delays(self, values, speed):
        """Rear delay τ (s); 0 without delayed wheels."""
        return 0.0 * speed if self.delay is None else self.delay(SimpleNamespace(speed=speed), values)

    def squarings(self, P, speed, margin: int = 0) -> int:
        """Squarings of the symbolic exponential for the largest ‖A τ‖₁ over
        the designs (rows of P) and groups, plus ``margin``."""
        if self.delay is None:
            return 0
        values = {n: P[:, i] for i, n in enumerate(self.model.param_names)}
        tau = np.broadcast_to(self.delays(values, speed), (P.shape[0],))
        norm = max(float(np.max(np.abs(_unstack(parts.map(P.shape[0])(P.T)[0], P.shape[0])).sum(axis=1).max(axis=1)
                                * tau)) for parts in self.parts)
        return squarings_for(norm) + margin

    def function(self, squarings: int = 0) -> ca.Function:
        """CasADi ``(p, speed, roughness) -> (variances of self.rows, NaN unless
        A is asymptotically stable; checks: feedthrough and raised-track
        gains, 0 when the rows have a stationary variance)``: SX on the fast
        path, else MX."""
        if squarings not in self._functions:
            sym, ops = (ca.SX if self.fast else ca.MX), _Symbolic(squarings)
            p, speed, roughness = sym.sym("p", self.model.p.numel()), sym.sym("speed"), sym.sym("roughness")
            tau = self.delays({n: p[i] for i, n in enumerate(self.model.param_names)}, speed)
            variances, extra, stable, checks = [], [], 1, []
            for (_, rows, fractions), parts in zip(self.groups, self.parts):
                A, L, C, E = parts(p)
                var, P, ok, feed, static = _covariance(ops, A, L, C, E, tau, self.front, self.rear)
                white = ca.sum2(feed * feed) > 0          # the white road velocity itself: infinite
                variances.append(ca.if_else(white, np.inf * ca.DM.ones(var.shape), var))
                extra += [_weighted_variance(A, P, C[rows.index(n), :]) for n in fractions]
                stable = ca.logic_and(stable, ok)
                checks += [ca.vec(feed), ca.vec(static)]
            var = ca.vertcat(*variances, *extra) * intensity(None, speed, roughness)
            var = ca.if_else(stable, var, np.nan * ca.DM.ones(var.shape))
            self._functions[squarings] = ca.Function(
                "stationary", [p, speed, roughness], [ca.densify(var), ca.densify(ca.vertcat(*checks))],
                ["p", "speed", "roughness"], ["variances", "checks"])
        return self._functions[squarings]

    def numeric(self, P, speed, roughness) -> tuple[np.ndarray, np.ndarray]:
        """Variances (n_rows × N; NaN where A is not asymptotically stable) and
        the checks (N × n_checks) by the numpy backend."""
        N = P.shape[0]
        tau = np.broadcast_to(self.delays({n: P[:, i] for i, n in enumerate(self.model.param_names)}, speed),
                              (N,))
        variances, checks = [], []
        for parts in self.parts:
            A, L, C, E = (_unstack(m, N) for m in parts.map(N)(P.T))
            var, _, _, feed, static = _covariance(_Numeric, A, L, C, E, tau, self.front, self.rear)
            variances.append(var)
            checks += [feed.reshape(N, -1), static.reshape(N, -1)]
        var = np.concatenate(variances, axis=1) * intensity(None, speed, roughness)[:, None]
        return var.T, np.concatenate(checks, axis=1)


def _check_layout(model: Model, layout: Layout, road: Iso8608):
    """Refuse a model whose road input differs from ``layout`` (e.g. built
    with ``delay=False``): its excitation of a harmonic on the left track,
    at the default parameters, must be e^{−jωτ} on the delayed left wheels,
    1 on the other left wheels and 0 on the right ones."""
    from .frequency import Harmonic

    omega, values = 2 * np.pi, model.defaults
    w = model.excitation_samples(Harmonic(speed=road.speed, omega=np.array([omega]), sides=(1.0, 0.0)),
                                 np.zeros(1), values)
    tau = layout.delay(road, values) if layout.delay else 0.0
    expected = [(track == 0) * np.exp(-1j * omega * tau * delayed) for track, delayed in layout.wheels]
    if not np.allclose(np.ravel(w[0::2]), expected, rtol=0, atol=1e-12):
        raise StationaryError(f"stationary metrics: this {model.kind}'s road input differs from the "
                              "standard wheel layout (built with delay=False?)")


def _parts(model: Model, rows: tuple[str, ...]) -> ca.Function:
    """SX Function ``p -> (A, L, C, E)`` of the output ``rows``, in the state
    scaled by D: x = D x_b, D = diag(d) with powers of 2 d from
    ``scipy.linalg.matrix_balance`` of A at the default parameters (exact in
    floating point; it evens out positions, velocities and Wk states for the
    Kronecker solve and the exponential)."""
    from scipy.linalg import matrix_balance
    d = matrix_balance(model.state_space()["A"], permute=False, separate=True)[1][0]
    zero = [ca.DM.zeros(v.numel()) for v in (model.x, model.u, model.w)]
    A, _, L, C, _, E = model._state_space(*zero, model.p)
    idx = [model.output_index(r) for r in rows]
    Di, D = ca.diag(1 / d), ca.diag(d)
    return ca.Function("stationary_parts", [model.p],
                       [ca.mtimes(Di, ca.mtimes(A, D)), ca.mtimes(Di, L), ca.mtimes(C[idx, :], D), E[idx, :]])


def _unstack(m, N: int) -> np.ndarray:
    """(r, c·N) horizontal stack of a mapped output -> (N, r, c)."""
    a = np.array(m, dtype=float)
    return a.reshape(a.shape[0], N, -1).transpose(1, 0, 2)


_PLANS: dict = {}


def _plan(model: Model, road: Iso8608, keys) -> _Plan:
    """Cached :class:`_Plan` (keyed by the model object, tracks mode and keys)."""
    key = (id(model), getattr(road, "tracks_mode", None), tuple(keys))
    if key not in _PLANS or _PLANS[key].model is not model:
        _PLANS[key] = _Plan(model, road, keys)
    return _PLANS[key]


def _check_rows(plan: _Plan, checks: np.ndarray):
    """Refuse rows that carry the white road velocity (infinite variance) or
    follow a raised track statically (no stationary variance): a property of
    the model's outputs (tyre damping is refused before, with its own message)."""
    if np.max(np.abs(np.nan_to_num(checks, nan=1.0)), initial=0.0) > 1e-9:
        raise StationaryError(f"{', '.join(plan.keys)}: the outputs of this {plan.model.kind} have no "
                              "finite stationary variance (the white road velocity or the road "
                              "displacement reaches them directly)")


# -- public evaluators ---------------------------------------------------------------------------
def batch(model: Model, road: Iso8608, keys: Sequence[str], P, speed=None, roughness=None) -> dict:
    """Metrics ``keys`` of many designs: ``P`` (n_designs × n_params, model
    parameter order), optional per-design ``speed`` (m/s) and ``roughness``
    Gd(n0) (m³). Returns key -> array (n_designs,) of RMS values (worst
    output of the role), NaN where a design is not asymptotically stable.

    Small models without delay (the quarter car) run a compiled, fully
    symbolic function in chunks of ``CHUNK`` designs; the others SciPy's
    solvers design by design on stacked matrices."""
    plan = _plan(model, road, keys)
    P = np.atleast_2d(np.asarray(P, dtype=float))
    N = P.shape[0]
    speed = np.broadcast_to(np.asarray(road.speed if speed is None else speed, dtype=float), (N,))
    roughness = np.broadcast_to(np.asarray(road.roughness if roughness is None else roughness,
                                           dtype=float), (N,))
    if not plan.keys:
        return {}
    _refuse_tire_damping(plan.keys, [P[:, i] for i, n in enumerate(model.param_names)
                                            if n.endswith("tire_damping")])
    if plan.fast:
        var, checks = _run_compiled(plan, P, speed, roughness)
    else:
        var, checks = plan.numeric(P, speed, roughness)
    _check_rows(plan, checks)
    return {k: np.sqrt(np.max(var[plan.key_rows[k]], axis=0)) for k in plan.keys}


def _run_compiled(plan: _Plan, P, speed, roughness):
    """Outputs of ``plan.function()`` for every design (columns): below
    ``COMPILE_MIN`` designs its map in the CasADi VM, else its compiled map of
    ``CHUNK`` designs (built once per plan; the last chunk padded with
    repeated designs)."""
    from ..sim.compile import Evaluator, compiled

    f, N = plan.function(), P.shape[0]
    if N < COMPILE_MIN:
        mapped = f.map(N)
    else:
        if plan.compiled is None:
            plan.compiled = compiled(f.map(CHUNK))
        mapped = plan.compiled
    chunk = mapped.size2_in(0)
    run = Evaluator(mapped, copy=False)
    outs = [np.empty((f.size1_out(i), N)) for i in range(f.n_out())]
    for start in range(0, N, chunk):
        stop = min(start + chunk, N)
        cols = np.arange(start, start + chunk) % N
        for out, res in zip(outs, run(P[cols].T, speed[cols], roughness[cols])):
            out[:, start:stop] = res[:, :stop - start]
    return outs[0], outs[1].T


def metrics(model: Model, params: Mapping[str, float] | None, road: Iso8608,
            keys: Sequence[str] | None = None) -> dict[str, float]:
    """Stationary metrics ``keys`` (default: :func:`available` at ``params``) of one design."""
    keys = available(model, params) if keys is None else keys
    out = batch(model, road, keys, model.param_vector(params)[None, :])
    return {k: float(v[0]) for k, v in out.items()}


def report(model: Model, params: Mapping[str, float] | None, road) -> dict[str, float]:
    """The stationary metrics that apply to one run (for ``susopt simulate``):
    :func:`available` keys on an ISO 8608 road with waviness 2 for a linear
    vehicle model, else {} (nothing to report, no error)."""
    if not isinstance(road, Iso8608) or road.waviness != 2.0 or not available(model) or not is_linear(model):
        return {}
    return metrics(model, params, road)


def variance_function(model: Model, road: Iso8608, keys: Sequence[str], speed_input: bool = False) -> ca.Function:
    """CasADi Function ``p [, speed] -> one column of variances per key`` (the
    role's outputs in role order; the metric is the square root of the
    largest), exact and differentiable (Lyapunov and exponential in the
    graph; NaN where A is not asymptotically stable). ``speed`` (m/s) is an
    input with ``speed_input``, else the road's. The exponential's scaling is
    fixed from the default parameters with ``SQUARING_MARGIN``. A tyre load
    ratio whose tyre has damping > 0 has the variance +inf (exact: the white
    road velocity reaches the tyre force directly)."""
    plan = _plan(model, road, keys)
    P0 = model.param_vector()[None, :]
    f = plan.function(plan.squarings(P0, np.array([road.speed]), SQUARING_MARGIN))
    _check_rows(plan, np.array(f(P0[0], road.speed, road.roughness)[1]))
    p = ca.MX.sym("p", model.p.numel())
    speed = ca.MX.sym("speed") if speed_input else road.speed
    var = f(p, speed, road.roughness)[0]
    inputs = [p, speed] if speed_input else [p]
    return ca.Function("stationary_variance", inputs, [var[plan.key_rows[k]] for k in plan.keys],
                       ["p", "speed"][:len(inputs)], list(plan.keys))

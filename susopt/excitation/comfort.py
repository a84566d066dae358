"""ISO 2631-1 whole-body vibration: the Wk frequency weighting and comfort labels.

Wk (vertical acceleration, seated or standing) is the product of four
analog sections with the parameters of ISO 2631-1:1997 Annex A / ISO 8041
(``WK``), s the Laplace variable and ω_i = 2π f_i:

- band-limiting high-pass  s² / (s² + ω1 s/Q1 + ω1²)
- band-limiting low-pass   ω2² / (s² + ω2 s/Q2 + ω2²)
- acceleration–velocity transition  (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²)
- upward step              (s² + ω5 s/Q5 + ω5²) / (s² + ω6 s/Q6 + ω6²)

(gain K = 1). :func:`wk_gain` evaluates the analog weighting;
:func:`wk_state_space` realises it as an 8-state linear system and
:func:`with_weighting` appends those states to a Model (a smooth weighted
output for NLPs: rollouts integrate it with the model);
:func:`weight` filters a sampled acceleration with the bilinear (Tustin)
transform of each section, cascaded as second-order sections, as in the
ISO 8041 reference implementation (one ``bilinear`` per section), starting
at rest; the cascade runs as an exact block recursion in numpy (no
``scipy.signal`` import on the way to every metric). Shocks (§6.3): the
vibration dose value :func:`vdv`, the running RMS :func:`running_rms` and its
maximum :func:`mtvv` (τ = 1 s), the :func:`crest_factor`. Comfort labels
follow ISO 2631-1:1997 Annex C (public transport), whose bands overlap, and
are given only where the basic RMS method applies (:func:`shock_reason`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

WK = {"f1": 0.4, "q1": 1 / np.sqrt(2), "f2": 100.0, "q2": 1 / np.sqrt(2), "f3": 12.5, "f4": 12.5,
      "q4": 0.63, "f5": 2.37, "q5": 0.91, "f6": 3.35, "q6": 0.91, "k": 1.0}
"""Wk parameters: corner frequencies f (Hz), quality factors Q, gain k."""

COMFORT = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, np.inf, "extremely uncomfortable"),
)
"""ISO 2631-1 Annex C bands of the weighted RMS acceleration (m/s²): [low, high) and reaction."""

TAU = 1.0
"""Integration time τ (s) of the running RMS of ISO 2631-1 §6.3.1 (the standard's recommended value)."""

CREST_LIMIT = 9.0
"""Largest crest factor for which the basic RMS method is sufficient (ISO 2631-1 §6.2.1)."""
MTVV_RATIO = 1.5
"""ISO 2631-1 §6.3.3 (eq. 6): above this MTVV/a_w the additional methods are needed."""
VDV_RATIO = 1.75
"""ISO 2631-1 §6.3.3 (eq. 7): above this VDV/(a_w T^(1/4)) the additional methods are needed."""


def wk_sections(params: dict = WK) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four analog sections as (numerator, denominator) in s, highest power first."""
    w = {k: 2 * np.pi * params[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    return [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w["f1"] / params["q1"], w["f1"] ** 2])),
        (np.array([0.0, 0.0, w["f2"] ** 2]), np.array([1.0, w["f2"] / params["q2"], w["f2"] ** 2])),
        (np.array([0.0, 1 / w["f3"], 1.0]), np.array([1 / w["f4"] ** 2, 1 / (params["q4"] * w["f4"]), 1.0])),
        (np.array([1.0, w["f5"] / params["q5"], w["f5"] ** 2]),
         np.array([1.0, w["f6"] / params["q6"], w["f6"] ** 2])),
    ]


def wk_response(frequency) -> np.ndarray:
    """Complex analog Wk response at ``frequency`` (Hz)."""
    s = 2j * np.pi * np.asarray(frequency, dtype=float)
    out = WK["k"] * np.ones_like(s)
    for num, den in wk_sections():
        out = out * np.polyval(num, s) / np.polyval(den, s)
    return out


def wk_gain(frequency) -> np.ndarray:
    """|Wk| at ``frequency`` (Hz), the weighting factor of ISO 2631-1 Table 3."""
    return np.abs(wk_response(frequency))


def _tustin(num, den, dt: float):
    """Bilinear (Tustin) transform s = (2/dt)(z − 1)/(z + 1) of a second-order
    analog section (coefficients highest power first): digital (b, a), a[0] = 1."""
    k = 2.0 / dt
    def z(c):
        c2, c1, c0 = c
        return np.array([c2 * k * k + c1 * k + c0, 2.0 * (c0 - c2 * k * k), c2 * k * k - c1 * k + c0])
    b, a = z(num), z(den)
    return b / a[0], a / a[0]


def wk_sos(dt: float) -> np.ndarray:
    """Digital Wk as second-order sections [b0 b1 b2 1 a1 a2] for the sample period ``dt`` (s)."""
    sos = np.array([np.concatenate(_tustin(num, den, dt)) for num, den in wk_sections()])
    sos[0, :3] *= WK["k"]
    return sos


def _series(sections):
    """State space (A, B, C, D) of SISO sections in series (first one first)."""
    A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1)
    for a, b, c, d in sections:
        n, m = A.shape[0], a.shape[0]
        A = np.block([[A, np.zeros((n, m))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    return A, B, C, D


def _filter(A, B, C, D, u: np.ndarray, block: int = 64) -> np.ndarray:
    """y_k of x_(k+1) = A x_k + B u_k, y_k = C x_k + D u_k from x_0 = 0, along
    the last axis of ``u``. Exact block recursion: within a block of ``block``
    samples the response is the impulse-response (Toeplitz) product plus the
    free response of the block's initial state, so only one small matrix
    step per block runs in Python."""
    n, N, L = A.shape[0], u.shape[-1], block
    nb = -(-N // L)
    U = np.zeros(u.shape[:-1] + (nb * L,))
    U[..., :N] = u
    U = U.reshape(u.shape[:-1] + (nb, L))
    powers = [np.eye(n)]
    for _ in range(L):
        powers.append(A @ powers[-1])
    h = np.array([D[0, 0]] + [(C @ powers[i - 1] @ B)[0, 0] for i in range(1, L)])
    idx = np.arange(L)
    lag = idx[:, None] - idx[None, :]
    toeplitz = np.where(lag >= 0, h[np.clip(lag, 0, None)], 0.0)
    observe = np.vstack([C @ powers[i] for i in range(L)])            # (L, n)
    reach = np.hstack([powers[L - 1 - j] @ B for j in range(L)])       # (n, L)
    forced, drive = U @ toeplitz.T, U @ reach.T
    X = np.empty(u.shape[:-1] + (nb, n))
    x = np.zeros(u.shape[:-1] + (n,))
    for i in range(nb):
        X[..., i, :] = x
        x = x @ powers[L].T + drive[..., i, :]
    return (forced + X @ observe.T).reshape(u.shape[:-1] + (nb * L,))[..., :N]


def wk_digital(dt: float):
    """(A, B, C, D) of the digital Wk: the sections of :func:`wk_sos`, each in
    transposed direct form II (as ``scipy.signal.sosfilt``), in series."""
    sections = []
    for b0, b1, b2, _, a1, a2 in wk_sos(dt):
        sections.append((np.array([[-a1, 1.0], [-a2, 0.0]]), np.array([[b1 - a1 * b0], [b2 - a2 * b0]]),
                         np.array([[1.0, 0.0]]), np.array([[b0]])))
    return _series(sections)


def weight(acceleration, dt: float, axis: int = -1) -> np.ndarray:
    """Wk-weighted acceleration (m/s²) of samples every ``dt`` (s) along ``axis``, from rest."""
    u = np.moveaxis(np.asarray(acceleration, dtype=float), axis, -1)
    return np.moveaxis(_filter(*wk_digital(dt), u), -1, axis)


def weighted_rms(acceleration, dt: float, axis: int = -1):
    """a_w: RMS of the Wk-weighted acceleration (m/s²) along ``axis``."""
    aw = weight(acceleration, dt, axis)
    return np.sqrt(np.mean(aw * aw, axis=axis))


def vdv(weighted, dt: float, axis: int = -1):
    """Vibration dose value (ISO 2631-1 §6.3.2, eq. 5) of a Wk-weighted
    acceleration sampled every ``dt`` (s): (∫ a_w⁴ dt)^(1/4), the integral the
    sum over the samples times dt; m/s^1.75."""
    aw = np.asarray(weighted, dtype=float)
    return (dt * np.sum(aw ** 4, axis=axis)) ** 0.25


def window_samples(dt: float, tau: float = TAU) -> int:
    """Samples of the running-RMS window: round(τ/dt), at least 1."""
    return max(1, int(round(tau / dt)))


def running_rms(weighted, dt: float, tau: float = TAU, axis: int = -1) -> np.ndarray:
    """The running RMS of ISO 2631-1 §6.3.1 (eq. 2, linear integration) at
    every sample: sqrt of the sum of the last n = round(τ/dt) squares over n,
    the signal zero before the first sample."""
    aw = np.moveaxis(np.asarray(weighted, dtype=float), axis, -1)
    n = window_samples(dt, tau)
    total = np.cumsum(aw * aw, axis=-1)
    ahead = np.zeros_like(total)
    ahead[..., n:] = total[..., :-n] if n < total.shape[-1] else 0.0
    return np.moveaxis(np.sqrt(np.maximum(total - ahead, 0.0) / n), -1, axis)


def mtvv(weighted, dt: float, tau: float = TAU, axis: int = -1):
    """Maximum transient vibration value (ISO 2631-1 §6.3.1, eq. 4): the
    largest running RMS (:func:`running_rms`, τ = 1 s) of a Wk-weighted
    acceleration; m/s²."""
    return np.max(running_rms(weighted, dt, tau, axis), axis=axis)


def crest_factor(weighted, axis: int = -1):
    """max abs(a_w) / rms(a_w) of a Wk-weighted acceleration (ISO 2631-1 §6.2.1)."""
    aw = np.asarray(weighted, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.max(np.abs(aw), axis=axis) / np.sqrt(np.mean(aw * aw, axis=axis))


def comfort_label(aw: float) -> str:
    """ISO 2631-1 Annex C reaction to the weighted RMS ``aw`` (m/s²); in the
    overlaps of the standard's bands both reactions, e.g. "a little
    uncomfortable to fairly uncomfortable"."""
    if not np.isfinite(aw):
        return "undefined"
    labels = [name for low, high, name in COMFORT if low <= aw < high]
    return labels[0] if len(labels) == 1 else f"{labels[0]} to {labels[-1]}"


def shock_reason(metrics: dict, prefix: str = "", duration: float | None = None) -> str | None:
    """Why the basic RMS method of ISO 2631-1 does not suffice for the
    metrics dict (``prefix``: "" for the body, "seat_"), or None: a crest
    factor above :data:`CREST_LIMIT` (§6.2.1), or one of the ratios of §6.3.3
    above its value, MTVV/a_w > :data:`MTVV_RATIO` or VDV/(a_w T^(1/4)) >
    :data:`VDV_RATIO` (T = ``duration``, s, the measured time; not checked
    without it)."""
    get = {k: metrics.get(f"{prefix}{k}") for k in ("crest_factor", "rms_weighted_acceleration",
                                                     "vdv_weighted_acceleration", "mtvv_weighted_acceleration")}
    aw = get["rms_weighted_acceleration"]
    checks = [("crest factor", get["crest_factor"], CREST_LIMIT)]
    if aw is not None and aw > 0:
        if get["mtvv_weighted_acceleration"] is not None:
            checks.append(("MTVV/a_w", get["mtvv_weighted_acceleration"] / aw, MTVV_RATIO))
        if get["vdv_weighted_acceleration"] is not None and duration:
            checks.append(("VDV/(a_w T^1/4)", get["vdv_weighted_acceleration"] / (aw * duration ** 0.25), VDV_RATIO))
    broken = [f"{name} {value:.3g} > {limit:g}" for name, value, limit in checks if value is not None and value > limit]
    return "; ".join(broken) or None


def shock_label(metrics: dict, prefix: str = "", duration: float | None = None) -> str | None:
    """The label in place of the RMS reaction when :func:`shock_reason`
    finds the basic method insufficient (naming the VDV and MTVV, the
    measures of §6.3), else None."""
    reason = shock_reason(metrics, prefix, duration)
    if reason is None:
        return None
    rated = [f"{name} {metrics[key]:.3g} {unit}" for name, key, unit in
             (("VDV", f"{prefix}vdv_weighted_acceleration", "m/s^1.75"),
              ("MTVV", f"{prefix}mtvv_weighted_acceleration", "m/s²")) if key in metrics]
    return (f"not rated by the RMS ({reason}: the basic method of ISO 2631-1 §6.2 does not suffice for this "
            "shock); the measures are VDV and MTVV (§6.3)" + (f": {', '.join(rated)}" if rated else ""))


def labels(metrics: dict, duration: float | None = None) -> dict[str, str]:
    """Comfort labels of a metrics dict (``susopt.metrics.registry.summary``):
    ``comfort`` for the body and ``seat_comfort`` for the seat, where present:
    the ISO 2631-1 Annex C reaction to the weighted RMS where the basic method
    applies, else :func:`shock_label` (``duration``: the measured time, s)."""
    out = {}
    for key, label, prefix in (("rms_weighted_acceleration", "comfort", ""),
                               ("seat_rms_weighted_acceleration", "seat_comfort", "seat_")):
        if key in metrics:
            out[label] = shock_label(metrics, prefix, duration) or comfort_label(metrics[key])
    return out


def wk_state_space() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A, B, C, D (8 states, SISO) of the analog Wk: the four sections in series,
    each in controllable canonical form (as ``scipy.signal.tf2ss``). Its fastest poles (the 100 Hz band
    limit, 628 rad/s) bound RK4's step to about 4 ms."""
    sections = []
    for num, den in wk_sections():
        (n2, n1, n0), (_, d1, d0) = num / den[0], den / den[0]
        sections.append((np.array([[-d1, -d0], [1.0, 0.0]]), np.array([[1.0], [0.0]]),
                         np.array([[n1 - n2 * d1, n0 - n2 * d0]]), np.array([[n2]])))
    A, B, C, D = _series(sections)
    return A, B, WK["k"] * C, WK["k"] * D


def with_weighting(model, outputs=None):
    """``model`` with Wk filter states driven by each output of ``outputs``
    (default: the ``acceleration`` and ``seat_acceleration`` roles) and the
    weighted signals as outputs ``<name>_weighted`` (m/s², role
    ``weighted_acceleration`` and ``seat_weighted_acceleration``). The filter
    starts at rest; the weighted RMS of a rollout approximates
    :func:`weighted_rms` of the plain output (both discretise the same analog
    Wk: RK4 here, the bilinear transform there)."""
    from ..models.base import Model

    roles = dict(model.roles)
    if outputs is None:
        outputs = tuple(n for r in ("acceleration", "seat_acceleration") for n in roles.get(r, ()))
    A, B, C, D = (ca.DM(m) for m in wk_state_space())
    nf = A.shape[0]
    states, rhs, extra = list(model.states), [model.rhs], {}
    xs = [model.x]
    for name in outputs:
        xf = ca.vertcat(*[ca.SX.sym(f"x.{name}_wk{i}") for i in range(nf)])
        y = model.outputs[name]
        xs.append(xf)
        states += [f"{name}_wk{i}" for i in range(nf)]
        rhs.append(ca.mtimes(A, xf) + ca.mtimes(B, y))
        extra[f"{name}_weighted"] = ca.mtimes(C, xf)[0] + D[0, 0] * y
    for role in ("acceleration", "seat_acceleration"):
        names = tuple(f"{n}_weighted" for n in roles.get(role, ()) if n in outputs)
        if names:
            roles[role.replace("acceleration", "weighted_acceleration")] = names
    x0 = np.concatenate([model.initial_state, np.zeros(nf * len(outputs))])
    weighted = Model(model.kind, tuple(states), model.inputs, model.disturbances, model.params,
                     ca.vertcat(*xs), model.u, model.w, model.p, ca.vertcat(*rhs),
                     {**model.outputs, **extra}, roles, model.excitation_samples, x0, model.description)
    return weighted

"""Metric forms: one object per form, each with its three definitions.

A metric (:mod:`susopt.metrics.registry`) is a model role (whose outputs it
measures), a unit and a *form*: the family of its computation. Each form is
one :class:`Form` object here, holding

(a) its numpy definition on a role's outputs (:meth:`Form.values`: outputs
    ``(n_outputs, ..., n_t)`` on the simulation grid, values per output) and
    how the outputs' values combine into the metric (:meth:`Form.worst`);
(b) its streamed accumulator for the sweep kernel (:mod:`susopt.kernels.streaming`):
    the initial values of its slots (:meth:`Form.initial`), the CasADi SX
    update of the slots by one sample (:meth:`Form.fold`) and the values
    from the slots after the last sample (:meth:`Form.finish`);
(c) its NLP reformulation for the tuner (:mod:`susopt.jobs.tune.nlp`): the
    attribute :attr:`Form.nlp` names the kind of block the tuner builds for
    it (``"epigraph"``: one row per sample, ``g(y_k)/s − γ <= 0``;
    ``"smooth"``: one smooth row; ``"settling"``: the band-crossing rows;
    ``"variance"``: epigraph rows over stationary variances) and the form
    gives the expressions of those rows (:meth:`Peak.epigraph`,
    :meth:`Rms.smooth`, :meth:`Settling.crossing`, …); a form the tuner
    cannot reformulate has ``nlp = None`` and says why in
    :attr:`Form.not_tunable`.

:data:`FORMS` holds them by name; :func:`get` of an unknown name is a
``ValueError``, never a fallback. Adding a form is adding one object here
(and :func:`register_form`); the registry, the streaming driver and the
tuner read everything from it. Forms still to come fit this shape: a
one-sided peak is a :class:`Peak` over a signed transform (``g(y) = −y``:
max(−y, 0), the running max from 0); a minimum is the epigraph of max(−y)
whose lower limit is an upper bound on γ; VDV and crest factor are forms
on the ``"wk"`` :attr:`Form.signal` like :class:`WeightedRms`.

Numbers: the streamed values differ from numpy only in the rounding of
sums (sequential against pairwise: relative 1e-15); the tests compare them
at 1e-12.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..errors import hint
from ..excitation import comfort

MASK = 1e6
"""Offset (band units, r = (y − y_final)/(band · A)) that takes a sample out
of a max in the settling rows: ``r − MASK · (1 − on)`` with ``on`` 0 or 1.
Far beyond any r a response reaches, so a masked sample never wins; finite,
because −inf · 0 would make every kept sample NaN."""


STATIONARY_ROADS = ("iso8608",)
"""Excitations without a settling time (stationary random roads)."""


@dataclass(frozen=True)
class GridContext:
    """What a form reads besides the outputs: the time grid ``t`` (s), its
    step ``dt`` (s), the excitation ``onset`` (s), the settling ``band``
    (fraction of A), and per primary displacement its final value ``final``
    and band reference ``amplitude`` (units of the displacement; shape
    ``(n_displacements, ...)`` in :meth:`Form.values`, ``(n_designs,)`` of
    the one displacement in :meth:`Form.finish`)."""

    t: np.ndarray
    dt: float
    final: np.ndarray
    amplitude: np.ndarray
    onset: float = 0.0
    band: float = 0.02

    @property
    def limit(self) -> np.ndarray:
        """Band half-width band · abs(A) (units of the displacement)."""
        return self.band * np.abs(self.amplitude)


@dataclass(frozen=True)
class StreamSample:
    """One sample as the streamed update sees it (CasADi SX): its index
    ``k``, the sample period ``dt`` (s), and for a primary displacement its
    final value ``final`` and band half-width ``limit`` (None for other
    outputs)."""

    k: ca.SX
    dt: float
    final: ca.SX | None = None
    limit: ca.SX | None = None


class Form:
    """One metric form (see the module doc). Subclasses set :attr:`name`,
    :attr:`doc` and the definitions; the base gives the worst-output rule
    and the refusals of a form without a trajectory or an NLP."""

    name: str = ""
    doc: str = ""
    trajectory = True
    """Computed from a trajectory's outputs (False: stationary, from the Lyapunov equation)."""
    context = False
    """Reads the primary displacement's final value and band (its outputs must be displacements)."""
    signal = "output"
    """The signal the NLP rows read: ``"output"`` (the model output) or
    ``"wk"`` (the output after the ISO 2631-1 Wk weighting, which the tuner's
    rollout filters together with its derivatives)."""
    nlp: str | None = None
    """The tuner's block kind (module doc), None when not tunable."""
    not_tunable = ""
    """Why the tuner cannot use the form (when :attr:`nlp` is None): one line."""
    sides: tuple[str, ...] = ("max",)
    """The sides of a limit (:mod:`susopt.metrics.limits`: ``"min"``, ``"max"``)
    the NLP holds exactly: an upper limit on a maximum is a bound on its
    epigraph variable, a lower limit on a minimum too (the epigraph of
    max(−y)); a lower limit on a maximum is a choice between samples (not
    smooth, not held); a smooth form takes both."""
    not_minimised = ""
    """Why the form cannot be an objective term (minimised), or "" when it can."""
    floor = 0.0
    """Epigraph forms: the least value, and the lower bound of the epigraph
    variable (in units of the metric's scale): 0 for a peak or an RMS, −inf
    for a signed extreme."""
    sign = 1.0
    """Epigraph forms: the metric is ``sign`` × the epigraph's max: −1 for a
    minimum, min y = −max(−y)."""
    summarised = True
    """In every :func:`susopt.metrics.registry.summary` and a sweep's default
    metrics. False: on request only (``summary(..., every=True)``, a sweep's
    ``metrics`` list, the tuner), for a streamed accumulator of many slots (the
    MTVV) or one whose sweep value cannot equal the single run's to round-off
    (the crest factor, a ratio carrying the Wk filter's relative round-off)."""

    def reported_for(self, excitation_kind: str) -> bool:
        """Whether a trajectory under an excitation of ``excitation_kind``
        reports the form (every trajectory form, by default)."""
        return self.trajectory

    # -- (a) numpy -------------------------------------------------------------
    def values(self, y, grid: GridContext) -> np.ndarray:
        """The form of each output of ``y`` (n_outputs, ..., n_t): (n_outputs, ...)."""
        raise NotImplementedError

    def worst(self, per_output) -> np.ndarray:
        """The reported value from the values per output (first axis): the largest."""
        return np.max(np.asarray(per_output, dtype=float), axis=0)

    # -- (b) streamed ----------------------------------------------------------
    def initial(self, dt: float) -> list[float]:
        """Initial values of the form's accumulator slots (``dt``: sample period, s)."""
        raise ValueError(f"the {self.name} form has no trajectory to stream")

    def fold(self, slots: list, y: ca.SX, sample: StreamSample) -> list:
        """The slots after folding in the output sample ``y`` (SX)."""
        raise ValueError(f"the {self.name} form has no trajectory to stream")

    def finish(self, slots: np.ndarray, squares: np.ndarray, grid: GridContext) -> np.ndarray:
        """Values (n_designs,) from the slots (n_designs × slots) after the
        last sample of ``grid.t``; ``squares`` is the output's streamed sum of
        y_k² (NaN when a sample was NaN: the NaN flag of the other forms)."""
        raise ValueError(f"the {self.name} form has no trajectory to stream")


@dataclass(frozen=True)
class Pointwise:
    """A pointwise function g of an output, in numpy and in CasADi, with its
    text and ``levels``: c -> the values of y where g(y) = c (a limit's lines)."""

    text: str
    numpy: Callable
    casadi: Callable
    levels: Callable


ABS = Pointwise("abs(y)", np.abs, ca.fabs, lambda c: (c, -c))
NEGATIVE = Pointwise("−y", np.negative, lambda y: -y, lambda c: (-c,))
SIGNED = Pointwise("y", np.positive, lambda y: y, lambda c: (c,))


class Peak(Form):
    """max(0, max over the samples of g(y_k)) (``peak``: g = abs, where the
    floor 0 changes nothing; a one-sided peak, max(−y, 0) or max(y, 0), is
    a Peak with g(y) = −y or y).

    Streamed: the running max of g(y_k) from the floor 0 (a NaN sample,
    which ``fmax`` skips, is restored from the sum of squares). NLP: the
    epigraph g(y_k)/s − γ <= 0 on every sample with γ >= 0 (min γ is the peak
    exactly; an upper limit is an upper bound on γ).
    """

    nlp = "epigraph"

    def __init__(self, name: str = "peak", of: Pointwise = ABS):
        self.name, self.of = name, of
        self.doc = f"max(0, max over the samples of {of.text})"

    def values(self, y, grid=None):
        return self.sign * np.maximum(np.max(self.of.numpy(y), axis=-1), self.floor)

    def initial(self, dt):
        return [self.floor]

    def fold(self, slots, y, sample):
        return [ca.fmax(slots[0], self.of.casadi(y))]

    def finish(self, slots, squares, grid):
        return np.where(np.isnan(squares), np.nan, self.sign * slots[:, 0])

    def epigraph(self, y):
        """g(y) of the samples ``y`` (CasADi): the epigraph rows' left side, unscaled."""
        return self.of.casadi(y)


class Maximum(Peak):
    """The signed maximum over the samples, max y_k (no floor): the epigraph
    of :class:`Peak` with g(y) = y and γ free below."""

    floor = -np.inf

    def __init__(self, name: str = "maximum"):
        super().__init__(name, SIGNED)
        self.doc = "max over the samples of y (signed)"


class Minimum(Peak):
    """The minimum over the samples, min y_k = −max(−y_k), the worst output
    the smallest. Streamed: the running max of −y from −inf. NLP: the epigraph
    of max(−y) (rows −y_k/s − γ <= 0, γ free below); a lower limit L on the
    minimum is the upper bound −L/s on γ, exact. An upper limit on a
    minimum (some sample below it) is not held, nor is a minimum minimised."""

    floor, sign, sides = -np.inf, -1.0, ("min",)
    not_minimised = ("is a minimum: limit it from below in the constraints (`{ min = ... }`); "
                     "minimising it would lower it")

    def __init__(self, name: str = "minimum"):
        super().__init__(name, NEGATIVE)
        self.doc = "min over the samples of y (signed)"

    def worst(self, per_output):
        """The smallest over the outputs."""
        return np.min(np.asarray(per_output, dtype=float), axis=0)


class Rms(Form):
    """Root mean square over the samples: sqrt(mean_k y_k²).

    Streamed: the output's sum of squares (no slot of its own). NLP: the
    smooth row sqrt(Σ_k y_k² / M) (M samples), the largest over the outputs.
    """

    name, doc, nlp = "rms", "sqrt(mean over the samples of y²)", "smooth"
    sides = ("min", "max")

    def values(self, y, grid=None):
        return np.sqrt(np.mean(np.square(y), axis=-1))

    def initial(self, dt):
        return []

    def fold(self, slots, y, sample):
        return []

    def finish(self, slots, squares, grid):
        return np.sqrt(squares / len(grid.t))

    def smooth(self, y, dt: float):
        """sqrt(Σ_k y_k² / M) of each row of ``y`` (CasADi, rows × M samples; ``dt`` unused)."""
        return ca.sqrt(ca.sum2(y ** 2) / y.size2())


@lru_cache(maxsize=8)
def _wk_sections(dt: float) -> tuple:
    """The digital Wk second-order sections (:func:`susopt.excitation.comfort.wk_sos`) as tuples."""
    return tuple(tuple(row) for row in comfort.wk_sos(dt))


def wk_fold(states: list, u: ca.SX, dt: float) -> tuple[list, ca.SX]:
    """One sample ``u`` through the digital Wk filter: the sections of
    :func:`susopt.excitation.comfort.wk_sos` in transposed direct form II, two
    states each (``states``, from rest: zeros). Returns (new states, the
    weighted sample)."""
    new = []
    for q, (b0, b1, b2, _, a1, a2) in enumerate(_wk_sections(dt)):
        s1, s2 = states[2 * q], states[2 * q + 1]
        out = b0 * u + s1
        new += [b1 * u - a1 * out + s2, b2 * u - a2 * out]
        u = out
    return new, u


class WeightedRms(Rms):
    """RMS after the ISO 2631-1 Wk weighting (:func:`susopt.excitation.comfort.weight`).

    Streamed: the Wk filter run sample by sample (:func:`wk_fold`), then the
    sum of squares of its output. NLP: the smooth RMS row on the weighted
    output (the filter is linear: filtering the rollout's value, Jacobian
    and Hessian rows is the exact expansion of the weighted output).
    """

    name, doc, signal = "weighted_rms", "RMS of the ISO 2631-1 Wk-weighted output", "wk"

    def values(self, y, grid):
        return comfort.weighted_rms(y, grid.dt)

    def initial(self, dt):
        return [0.0] * (2 * len(_wk_sections(dt)) + 1)  # filter states, sum of squares

    def fold(self, slots, y, sample):
        states, weighted = wk_fold(slots[:-1], y, sample.dt)
        return [*states, slots[-1] + weighted * weighted]

    def finish(self, slots, squares, grid):
        return np.sqrt(slots[:, -1] / len(grid.t))


class Vdv(Form):
    """The vibration dose value of ISO 2631-1 §6.3.2 on the Wk-weighted
    output (:func:`susopt.excitation.comfort.vdv`): (dt Σ_k y_w,k⁴)^(1/4),
    m/s^1.75 for an acceleration.

    Streamed: the Wk filter (:func:`wk_fold`), then the sum of y_w⁴. NLP: one
    smooth row (dt Σ y_w⁴)^(1/4) on the weighted rollout (the filter is
    linear, as for :class:`WeightedRms`); both limit sides exact.
    """

    name, signal, nlp, sides = "vdv", "wk", "smooth", ("min", "max")
    doc = "(dt × sum over the samples of y_w⁴)^(1/4) of the ISO 2631-1 Wk-weighted output y_w"

    def values(self, y, grid):
        return comfort.vdv(comfort.weight(y, grid.dt), grid.dt)

    def initial(self, dt):
        return [0.0] * (2 * len(_wk_sections(dt)) + 1)  # filter states, sum of fourth powers

    def fold(self, slots, y, sample):
        states, weighted = wk_fold(slots[:-1], y, sample.dt)
        square = weighted * weighted
        return [*states, slots[-1] + square * square]

    def finish(self, slots, squares, grid):
        return (grid.dt * slots[:, -1]) ** 0.25

    def smooth(self, y, dt: float):
        """(dt Σ_k y_k⁴)^(1/4) of each row of ``y`` (CasADi, rows × samples)."""
        return (dt * ca.sum2(y ** 4)) ** 0.25


class Mtvv(Form):
    """The maximum transient vibration value of ISO 2631-1 §6.3.1 on the
    Wk-weighted output (:func:`susopt.excitation.comfort.mtvv`): the largest
    running RMS over the last τ = 1 s (n = round(τ/dt) samples, the signal
    zero before the start), m/s² for an acceleration.

    Streamed: the Wk filter, the last n squares (oldest first: O(n) slots,
    recorded on request only), their running sum and its
    running maximum. NLP: the epigraph sqrt(W_k/n)/s − γ <= 0 of the window
    sums W_k over the samples (:meth:`running`); an upper limit is a bound on γ.
    """

    name, signal, nlp = "mtvv", "wk", "running"
    doc = "max over the samples of the running RMS of the ISO 2631-1 Wk-weighted output over the last 1 s"
    summarised = False

    def values(self, y, grid):
        return comfort.mtvv(comfort.weight(y, grid.dt), grid.dt)

    def initial(self, dt):
        n = comfort.window_samples(dt)
        return [0.0] * (2 * len(_wk_sections(dt)) + n + 2)  # filter, last n squares, window sum, its max

    def fold(self, slots, y, sample):
        n = comfort.window_samples(sample.dt)
        q = len(slots) - n - 2
        states, weighted = wk_fold(slots[:q], y, sample.dt)
        window, total, top = slots[q:q + n], slots[q + n], slots[q + n + 1]
        square = weighted * weighted
        total = total + square - window[0]
        return [*states, *window[1:], square, total, ca.fmax(top, total)]

    def finish(self, slots, squares, grid):
        """sqrt(max/n); NaN when a sample, or the window sum (a NaN never leaves it), is NaN."""
        n = comfort.window_samples(grid.dt)
        return np.where(np.isnan(squares) | np.isnan(slots[:, -2]), np.nan, np.sqrt(slots[:, -1] / n))

    @staticmethod
    def running(y, dt: float, first: int):
        """sqrt(W_k/n) for the samples k >= max(first + n − 1, 0), clipped to the
        last sample (CasADi column): W_k the sum of the last n squares of the
        column ``y``. ``first``: the first sample the signal can be nonzero;
        while the window fills from it W_k does not decrease, so the earlier
        samples never hold the maximum (and their W, 0 before the signal
        starts, would have no derivative under the root)."""
        n, m = comfort.window_samples(dt), y.numel()
        total = ca.cumsum(y ** 2)
        start = min(max(first + n - 1, 0), m - 1)
        if start >= n:
            ahead = total[start - n:m - n]
        else:  # windows that begin before the first sample: the signal is 0 there
            ahead = ca.vertcat(ca.DM.zeros(min(n, m) - start), total[0:max(m - n, 0)])
        return ca.sqrt((total[start:] - ahead) / n)


class CrestFactor(Form):
    """max abs(y_w) / rms(y_w) of the Wk-weighted output (ISO 2631-1 §6.2.1:
    above 9 the basic RMS method is not sufficient). Streamed: the Wk
    filter, the running max of abs(y_w) and the sum of y_w². Reported, not tunable."""

    name, signal, summarised = "crest_factor", "wk", False
    doc = "max abs(y_w) / rms(y_w) of the ISO 2631-1 Wk-weighted output y_w"
    not_tunable = ("crest_factor is reported, not tunable: it says which comfort measure applies; "
                   "tune rms_weighted_acceleration, vdv_weighted_acceleration or mtvv_weighted_acceleration")

    def values(self, y, grid):
        return comfort.crest_factor(comfort.weight(y, grid.dt))

    def initial(self, dt):
        return [0.0] * (2 * len(_wk_sections(dt)) + 2)  # filter states, max abs, sum of squares

    def fold(self, slots, y, sample):
        states, weighted = wk_fold(slots[:-2], y, sample.dt)
        return [*states, ca.fmax(slots[-2], ca.fabs(weighted)), slots[-1] + weighted * weighted]

    def finish(self, slots, squares, grid):
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = slots[:, -2] / np.sqrt(slots[:, -1] / len(grid.t))
        return np.where(np.isnan(squares), np.nan, ratio)


def settling_time(t, y, final=0.0, amplitude=1.0, onset=0.0, band=0.02):
    """Time from ``onset`` to the last instant y lies outside the band.

    The band is abs(y − final) <= band · amplitude (absolute: ``amplitude`` is
    the step or bump height, or abs(initial displacement)). The last sample
    k outside the band and the next one are joined by a straight line and the
    instant it crosses the band edge is the settling instant; the result is
    that instant minus ``onset``, 0 if the response never leaves the band
    after the onset, and NaN if it is still outside the band at the last
    sample. Works along the last axis of ``y`` (``final`` and ``amplitude``
    broadcast against the leading axes).
    """
    y = np.asarray(y, dtype=float)
    final = np.asarray(final, dtype=float)[..., None]
    limit = band * np.abs(np.asarray(amplitude, dtype=float))[..., None]
    error = y - final
    outside = ~(np.abs(error) <= limit)  # NaN (a diverged run) counts as outside
    n = y.shape[-1]
    last = np.where(outside.any(axis=-1), n - 1 - np.argmax(outside[..., ::-1], axis=-1), -1)
    kk = np.clip(last, 0, n - 2)[..., None]
    e0 = np.take_along_axis(error, kk, -1)[..., 0]
    e1 = np.take_along_axis(error, kk + 1, -1)[..., 0]
    return settling_from(t, last, e0, e1, limit[..., 0], onset)


def settling_from(t, last, e0, e1, limit, onset=0.0):
    """The settling time of :func:`settling_time` from the index ``last`` of
    the last sample outside the band (−1: none), the errors y − final there
    (``e0``) and at the next sample (``e1``), and the band half-width
    ``limit`` (band · abs(amplitude)); the sweep kernel streams these four."""
    t = np.asarray(t, dtype=float)
    last, e0, e1, limit = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (last, e0, e1, limit)))
    n = len(t)
    k = np.clip(last, 0, n - 2).astype(int)
    edge = np.sign(e0) * limit
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.clip((e0 - edge) / (e0 - e1), 0.0, 1.0)
    instant = t[k] + frac * (t[k + 1] - t[k])
    result = np.where(last >= 0, np.maximum(instant - onset, 0.0), 0.0)
    result = np.where(last == n - 1, np.nan, result)
    return result[()] if result.ndim == 0 else result


@dataclass(frozen=True)
class LobeWindow:
    """The settling NLP's lobe window (CasADi scalars, solve parameters):
    samples ``start`` to ``stop`` (indices) of one ``sign`` of r."""

    sign: object
    start: object
    stop: object


class Settling(Form):
    """Time from the onset to the last band crossing (:func:`settling_time`).

    Streamed: the index of the last sample outside the band and the errors
    y − y_final there and at the next sample, then :func:`settling_from`.
    NLP (exact on the grid, by enumeration of the lobe holding the last band
    exit): with r_k = (y_k − y_final)/(band · A), :meth:`crossing` on a lobe
    window, :meth:`lobe_excess` (the lobe keeps its exit) and
    :meth:`at_limit` (r at onset + T inside the band for a limit T); the
    tuner adds |r_k| <= 1 after the window.
    """

    name, context, nlp = "settling", True, "settling"
    doc = "time from the onset to the last instant abs(y − y_final) > band · A, interpolated"

    def reported_for(self, excitation_kind):
        """Not on stationary random roads (:data:`STATIONARY_ROADS`): they never settle."""
        return excitation_kind not in STATIONARY_ROADS

    def values(self, y, grid):
        return settling_time(grid.t, y, grid.final, grid.amplitude, grid.onset, grid.band)

    def worst(self, per_output):
        """The largest; NaN when any output's is (still outside the band at the end)."""
        per_output = np.asarray(per_output, dtype=float)
        return np.where(np.isnan(per_output).any(axis=0), np.nan, np.max(per_output, axis=0))

    def initial(self, dt):
        return [-1.0, 0.0, 0.0]  # last index outside (none), e0, e1

    def fold(self, slots, y, sample):
        error = y - sample.final
        inside = ca.fabs(error) <= sample.limit  # NaN: outside
        last, e0, e1 = slots
        return [ca.if_else(inside, last, sample.k), ca.if_else(inside, e0, error),
                ca.if_else(last == sample.k - 1, error, e1)]

    def finish(self, slots, squares, grid):
        return settling_from(grid.t, slots[:, 0], slots[:, 1], slots[:, 2], grid.limit, grid.onset)

    @staticmethod
    def band_ratio(y, final, amplitude, band: float):
        """r = (y − final)/(band · A) (CasADi): |r| > 1 is outside the band."""
        return (y - final) / (band * amplitude)

    @staticmethod
    def crossing(r_e, r_d, lobe: LobeWindow, t: np.ndarray, dt: float, onset: float):
        """The settling time (s) on the lobe window: the crossing of the line
        from the window's last sample K with |r_K| > 1 to K + 1,
        t_K + dt (σ r_K − 1)/(σ r_K − σ r_(K+1)) − onset with σ = sign r_K
        (the extreme sample of the lobe when no sample is outside). ``r_e``:
        r expanded in the design (the value), ``r_d``: r at the iterate
        (the choice of K, no derivative). Returns (crossing, the 0/1 column
        of the lobe's extreme samples)."""
        k = ca.DM(np.arange(len(t)))
        window = (k >= lobe.start) * (k <= lobe.stop)
        out = (ca.fabs(r_d) > 1) * window  # either sign: an opposite exit inside counts too
        masked = lobe.sign * r_d - MASK * (1 - window)
        top = masked == ca.mmax(masked)
        K_top = ca.mmax(k * top)  # the lobe's extreme sample: K when no sample is outside
        K = ca.if_else(ca.sum1(out) > 0, ca.mmax(k * out), K_top)
        one, nxt = (k == K), (k == K + 1)
        rK, rK1 = ca.dot(one, r_e), ca.dot(nxt, r_e)
        side = ca.if_else(ca.sum1(out) > 0, ca.sign(ca.dot(one, r_d)), lobe.sign)
        den_d = side * (ca.dot(one, r_d) - ca.dot(nxt, r_d))
        valid = den_d > 0
        cross = ca.dot(one, ca.DM(t)) + dt * valid * (side * rK - 1) / (side * (rK - rK1) + 1 - valid) - onset
        return cross, top

    @staticmethod
    def lobe_excess(r_e, top, sign):
        """How far the lobe's extreme sample lies outside the band, σ r_top − 1
        (a row >= the lobe margin keeps the lobe's exit)."""
        return sign * ca.dot(top, r_e) / ca.sum1(top) - 1

    @staticmethod
    def at_limit(r_e, sample, fraction):
        """r at onset + T, linear between samples ``sample`` and ``sample`` + 1
        (``fraction`` of the step along): inside the band (|·| <= 1) for a limit T."""
        k = ca.DM(np.arange(r_e.numel()))
        return (1 - fraction) * ca.dot(k == sample, r_e) + fraction * ca.dot(k == sample + 1, r_e)


def overshoot(y, final, axis=-1):
    """Step overshoot in %: 100 · (max y − final)/abs(final), measured in the
    direction of the step and 0 when y never passes ``final``."""
    final = np.asarray(final, dtype=float)
    direction = np.sign(final)
    over = np.max(np.asarray(y) * direction[..., None], axis=axis) - np.abs(final)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.maximum(100.0 * over / np.abs(final), 0.0)


class Overshoot(Form):
    """Step overshoot in % (:func:`overshoot`). Streamed: the running max of
    y_k · sign(y_final). Reported, not tunable."""

    name, context = "overshoot", True
    doc = "100 · (max y − y_final) / abs(y_final), in the direction of the step"
    not_tunable = "overshoot is reported, not tunable: limit peak_displacement or settling_time instead"

    def reported_for(self, excitation_kind):
        """Step inputs only."""
        return excitation_kind == "step"

    def values(self, y, grid):
        return overshoot(y, grid.final)

    def initial(self, dt):
        return [-np.inf]

    def fold(self, slots, y, sample):
        return [ca.fmax(slots[0], y * ca.sign(sample.final))]

    def finish(self, slots, squares, grid):
        final = np.abs(grid.final)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(np.isnan(squares), np.nan, np.maximum(100.0 * (slots[:, 0] - final) / final, 0.0))


def lift_off_time(tire_force, dt: float, axis=-1):
    """Time (s) a wheel is off the ground: dt × the number of grid samples
    with zero (or negative) total tyre force."""
    return dt * np.sum(np.asarray(tire_force) <= 0.0, axis=axis)


class LiftOff(Form):
    """dt × the number of samples with y <= 0 (:func:`lift_off_time`).
    Streamed: the count. Reported, not tunable."""

    name, doc = "lift_off", "dt × the number of samples with y <= 0"
    not_tunable = ("tire_lift_off_time is reported, not tunable (a count of samples has no derivative): "
                   "limit min_tire_load_ratio from below instead")

    def values(self, y, grid):
        return lift_off_time(y, grid.dt)

    def initial(self, dt):
        return [0.0]

    def fold(self, slots, y, sample):
        return [slots[0] + (y <= 0)]

    def finish(self, slots, squares, grid):
        return grid.dt * slots[:, 0]


class Stationary(Form):
    """RMS of the stationary response to an ISO 8608 road: sqrt of each
    output's variance from the Lyapunov equation of the linear model
    (:mod:`susopt.analysis.stationary` computes the variances; no trajectory,
    not streamed). NLP: epigraph rows sqrt(var)/s − γ <= 0 over the outputs."""

    name, trajectory, nlp = "stationary", False, "variance"
    doc = "sqrt of the stationary output variance on an ISO 8608 road"

    def values(self, variances, grid=None):
        """sqrt of the output variances (n_outputs, ...)."""
        return np.sqrt(variances)

    @staticmethod
    def epigraph(variances):
        """sqrt(var) of the output variances (CasADi): the epigraph rows' left side, unscaled."""
        return ca.sqrt(variances)


FORMS: dict[str, Form] = {}
"""Form name -> :class:`Form`."""


def register_form(form: Form) -> Form:
    """Add ``form`` to :data:`FORMS` (a name registered twice is an error)."""
    if not form.name or form.name in FORMS:
        raise ValueError(f"metric form {form.name!r} is {'registered already' if form.name else 'unnamed'}")
    if form.nlp is None and not form.not_tunable:
        raise ValueError(f"metric form {form.name!r}: a form without an NLP reformulation must say why")
    FORMS[form.name] = form
    return form


def get(name: str) -> Form:
    """The form ``name``; ``ValueError`` for an unknown one."""
    try:
        return FORMS[name]
    except KeyError:
        raise ValueError(f"unknown metric form {name!r}{hint(name, FORMS)}") from None


for _form in (Peak(), Peak("negative_peak", NEGATIVE), Peak("positive_peak", SIGNED), Maximum(), Minimum(),
              Rms(), WeightedRms(), Vdv(), Mtvv(), CrestFactor(), Settling(), Overshoot(), Stationary(), LiftOff()):
    register_form(_form)

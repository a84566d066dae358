"""Excitations: road profiles (m) for vehicle models, forces (N) for the SDOF.

Every excitation is a signal s(t) with its rate ds/dt, evaluated on numpy
arrays of time (s). ``height`` is the step or bump height (the sine's
amplitude), in m for roads and N for forces. ``onset`` is the time the
excitation begins (settling time is measured from it), ``breakpoints`` are the
times where the signal is not smooth (a variable-step reference solver is
restarted there) and ``feature_time`` is the duration of its shortest feature
(a bump, a sine period), which the time step must resolve. ``speed`` (m/s) is
the vehicle speed: it sets the bump duration and the wheelbase delay.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

KINDS = ("none", "step", "bump", "three_bump", "sine", "iso8608")


@dataclass(frozen=True)
class Excitation:
    """Zero signal; the base of every excitation."""

    kind: str = "none"
    height: float = 0.0
    start: float = 0.0
    speed: float = 10.0

    @property
    def onset(self) -> float:
        return self.start if self.kind != "none" else 0.0

    @property
    def final(self) -> float:
        """Value of the signal as t -> infinity (the step height, else 0)."""
        return 0.0

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return ()

    @property
    def feature_time(self) -> float | None:
        return None

    def value(self, t):
        return np.zeros_like(np.asarray(t, dtype=float))

    def rate(self, t):
        return np.zeros_like(np.asarray(t, dtype=float))


@dataclass(frozen=True)
class Step(Excitation):
    """s(t) = height for t >= start, else 0. Its rate is a Dirac pulse at
    ``start``, which is not sampled: a tyre damper sees the step as a jump in
    displacement only."""

    kind: str = "step"

    @property
    def final(self) -> float:
        return self.height

    @property
    def breakpoints(self):
        return (self.start,)

    def value(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(t >= self.start, self.height, 0.0)


@dataclass(frozen=True)
class Bump(Excitation):
    """Cosine bumps: s = height/2 · (1 − cos(2π x/length)) over each bump,
    x = speed · (t − start) the distance travelled since the onset.

    ``count`` bumps follow each other with ``gap`` metres of flat road between
    them (``count = 1`` is the ``bump`` road; ``three_bump`` has three).
    """

    kind: str = "bump"
    length: float = 2.0
    count: int = 1
    gap: float = 0.0

    def _bump_starts(self) -> np.ndarray:
        return self.start + np.arange(self.count) * (self.length + self.gap) / self.speed

    @property
    def breakpoints(self):
        duration = self.length / self.speed
        starts = self._bump_starts()
        points = sorted(np.concatenate([starts, starts + duration]).tolist())
        # without a gap, a bump's end and the next start may differ by rounding only: keep one
        return tuple(b for i, b in enumerate(points) if i == 0 or b - points[i - 1] > 1e-12 * max(1.0, abs(b)))

    @property
    def feature_time(self) -> float:
        return self.length / self.speed

    def _phase(self, t):
        """Phase 2π x/length inside a bump (NaN outside)."""
        t = np.asarray(t, dtype=float)
        duration = self.length / self.speed
        phase = np.full(t.shape, np.nan)
        for t0 in self._bump_starts():
            inside = (t >= t0) & (t <= t0 + duration)
            phase = np.where(inside, 2 * np.pi * (t - t0) / duration, phase)
        return phase

    def value(self, t):
        phase = self._phase(t)
        return np.where(np.isnan(phase), 0.0, 0.5 * self.height * (1 - np.cos(np.nan_to_num(phase))))

    def rate(self, t):
        phase = self._phase(t)
        omega = 2 * np.pi * self.speed / self.length
        return np.where(np.isnan(phase), 0.0, 0.5 * self.height * omega * np.sin(np.nan_to_num(phase)))


@dataclass(frozen=True)
class Sine(Excitation):
    """s(t) = height · sin(2π frequency (t − start)) for t >= start, else 0."""

    kind: str = "sine"
    frequency: float = 1.0

    @property
    def breakpoints(self):
        return (self.start,)

    @property
    def feature_time(self) -> float:
        return 1.0 / self.frequency

    def value(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(t >= self.start, self.height * np.sin(2 * np.pi * self.frequency * (t - self.start)), 0.0)

    def rate(self, t):
        t = np.asarray(t, dtype=float)
        w = 2 * np.pi * self.frequency
        return np.where(t >= self.start, self.height * w * np.cos(w * (t - self.start)), 0.0)


def make(kind: str, **values) -> Excitation:
    """Excitation of ``kind`` (one of ``KINDS``) from keyword values (defaults:
    height 0.05 m, start 0 s, speed 10 m/s, length 2 m, frequency 1 Hz)."""
    if kind not in _MAKERS:
        raise ValueError(f"unknown excitation kind {kind!r}")
    return _MAKERS[kind](**values)


def _deterministic(cls, **fixed):
    def make_one(height=0.05, start=0.0, speed=10.0, **values):
        return cls(height=height, start=start, speed=speed, **fixed, **values)
    return make_one


_MAKERS = {
    "none": lambda **values: Excitation(),  # no signal: height, start, ... do not apply
    "step": _deterministic(Step),
    "bump": _deterministic(Bump, kind="bump", count=1),
    "three_bump": _deterministic(Bump, kind="three_bump", count=3),
    "sine": _deterministic(Sine),
    "iso8608": lambda **values: Iso8608(**values),
}
"""Road kind -> constructor from config values (a road is one class and one entry here)."""


# -- ISO 8608 random road profiles -----------------------------------------------------------

ISO8608_N0 = 0.1
"""Reference spatial frequency n0 of ISO 8608, cycles/m."""

ISO8608_CLASSES = {c: 16e-6 * 4.0 ** i for i, c in enumerate("ABCDEFGH")}
"""Gd(n0) in m^3 of the classes A-H (geometric mean of each class: A 16e-6 ... H 262144e-6)."""


@dataclass(frozen=True)
class Iso8608(Excitation):
    """ISO 8608 random road: displacement PSD Gd(n) = Gd(n0) (n/n0)^-waviness.

    Method (sum of sinusoids with random phases, Shinozuka): the profile of
    one track is h(x) = sum_k A_k cos(2 pi n_k x + phi_k) over the harmonics
    n_k = k/distance within [min_frequency, max_frequency] (cycles/m), with
    A_k = sqrt(2 Gd(n_k) / distance) and phases phi_k uniform on [0, 2 pi)
    drawn by ``numpy.random.default_rng([seed, track])``. The sum is
    evaluated once by an inverse FFT on a grid of spacing 1/(16 max_frequency)
    (values and slopes), and between grid points by cubic Hermite
    interpolation (relative error below 1e-4 for the shortest wavelength).
    The profile is periodic with period ``distance`` (m). Its realised
    spectrum on that period is Gd(n) exactly; its RMS is ``height``.

    The vehicle's front wheels are at x = speed (t - start); the road is 0
    for x < 0 and faded in with a raised cosine over ``fade_in`` metres.
    ``road_class`` is "A".."H" (Gd(n0) from ``ISO8608_CLASSES``). With
    ``tracks = "independent"`` the right wheels run on a second profile
    (track 1) of the same class; with "identical" both sides see track 0.
    """

    kind: str = "iso8608"
    road_class: str = "C"
    seed: int = 0
    distance: float = 10000.0
    min_frequency: float = 0.011
    max_frequency: float = 10.0
    waviness: float = 2.0
    fade_in: float = 5.0
    tracks_mode: str = "identical"
    track: int = 0
    gd0: float = 0.0
    """Gd(n0) in m^3 overriding the class's value when > 0 (``[road] roughness``)."""

    def __post_init__(self):
        if self.road_class not in ISO8608_CLASSES:
            raise ValueError(f"unknown ISO 8608 class {self.road_class!r}; expected one of A..H")
        if self.tracks_mode not in ("identical", "independent"):
            raise ValueError(f"tracks must be 'identical' or 'independent', got {self.tracks_mode!r}")
        if not 0 < self.min_frequency < self.max_frequency:
            raise ValueError("need 0 < min_frequency < max_frequency (cycles/m)")
        n = self._harmonics()[0]
        object.__setattr__(self, "height", float(np.sqrt(np.sum(self.psd(n)) / self.distance)))

    @property
    def roughness(self) -> float:
        """Gd(n0), m^3: ``gd0`` when set, else the class's geometric mean."""
        return self.gd0 if self.gd0 > 0 else ISO8608_CLASSES[self.road_class]

    def psd(self, n):
        """The target displacement PSD Gd(n), m^3, at spatial frequencies n (cycles/m)."""
        return self.roughness * (np.asarray(n, dtype=float) / ISO8608_N0) ** (-self.waviness)

    def tracks(self) -> tuple["Iso8608", "Iso8608"]:
        """The left and right wheel tracks (the same profile unless independent)."""
        return _tracks(self)

    def _harmonics(self):
        k = np.arange(int(np.ceil(self.min_frequency * self.distance)),
                      int(np.floor(self.max_frequency * self.distance)) + 1)
        return k / self.distance, k

    def grid(self):
        """The track's grid (built once per road, cached): spacing dx (m), heights
        h (m) and slopes dh/dx at x = i·dx, i = 0 .. n − 1 (one period), which
        :meth:`profile` interpolates."""
        return _iso8608_grid(self.roughness, self.waviness, self.min_frequency,
                             self.max_frequency, self.distance, self.seed, self.track)

    def profile(self, x):
        """Track height h(x) (m) and slope dh/dx at distances x (m), before the fade-in."""
        dx, h, slope = self.grid()
        n_grid = h.size
        s = np.mod(np.asarray(x, dtype=float), self.distance) / dx
        i = np.minimum(np.floor(s).astype(int), n_grid - 1)
        s = s - i
        j = (i + 1) % n_grid
        y0, y1, m0, m1 = h[i], h[j], slope[i] * dx, slope[j] * dx
        s2, s3 = s * s, s * s * s
        value = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * m1
        deriv = ((6 * s2 - 6 * s) * (y0 - y1) + (3 * s2 - 4 * s + 1) * m0 + (3 * s2 - 2 * s) * m1) / dx
        return value, deriv

    def _window(self, x):
        """Fade-in r(x) and dr/dx: 0 before the start, raised cosine over fade_in, then 1."""
        if self.fade_in <= 0:
            return (x >= 0).astype(float), np.zeros_like(x)
        ramp = np.clip(x / self.fade_in, 0.0, 1.0)
        inside = (x > 0) & (x < self.fade_in)
        r = 0.5 * (1 - np.cos(np.pi * ramp))
        dr = np.where(inside, 0.5 * np.pi / self.fade_in * np.sin(np.pi * ramp), 0.0)
        return r, dr

    def _signal(self, t):
        x = self.speed * (np.asarray(t, dtype=float) - self.start)
        h, dh = self.profile(np.maximum(x, 0.0))
        r, dr = self._window(x)
        return h, dh, r, dr

    def value(self, t):
        h, _, r, _ = self._signal(t)
        return h * r

    def rate(self, t):
        h, dh, r, dr = self._signal(t)
        return self.speed * (dh * r + h * dr)


@lru_cache(maxsize=16)
def _tracks(road: Iso8608) -> tuple[Iso8608, Iso8608]:
    """Left and right tracks of ``road``, built once (each new profile object
    sums its spectrum: a reference solver asks for them at every step)."""
    right = replace(road, track=1) if road.tracks_mode == "independent" else road
    return replace(road, track=0), right


@lru_cache(maxsize=4)
def _iso8608_grid(roughness, waviness, n_min, n_max, distance, seed, track):
    """Grid spacing (m), heights (m) and slopes of one periodic track, by inverse FFT."""
    n_grid = 2 * int(np.ceil(8 * n_max * distance))
    dx = distance / n_grid
    k = np.arange(n_grid // 2 + 1)
    n = k / distance
    band = (n >= n_min) & (n <= n_max)
    amplitude = np.zeros(k.size)
    amplitude[band] = np.sqrt(2 * roughness * (n[band] / ISO8608_N0) ** (-waviness) / distance)
    phase = np.random.default_rng([int(seed), int(track)]).uniform(0.0, 2 * np.pi, k.size)
    coeff = 0.5 * n_grid * amplitude * np.exp(1j * phase)
    h = np.fft.irfft(coeff, n_grid)
    slope = np.fft.irfft(2j * np.pi * n * coeff, n_grid)
    return dx, h, slope

"""Sampling plans for sweeps, and Sobol sensitivity indices.

A plan is a deterministic list of designs (rows) over named variables; rows
are produced in slices (``plan.rows(start, stop)``) so that a chunked sweep
never holds more than one chunk of a grid in memory.

- :class:`Grid`: full factorial of each variable's values, last variable
  fastest.
- :class:`OneAtATime`: each variable through its values with the others at the
  baseline, variable after variable.
- :class:`LatinHypercube`: ``samples`` points, uniform in [min, max]
  (scipy.stats.qmc.LatinHypercube's points, seeded, without importing scipy.stats).
- :class:`SobolPlan`: Saltelli's scheme for first-order and total Sobol
  indices from a scrambled Sobol sequence (scipy.stats.qmc.Sobol, seeded):
  blocks A, B and AB_i (A with column i from B), ``samples`` rows each, in that
  order: samples · (d + 2) rows in all. :func:`sobol_indices` turns the model
  values on these rows into S1 and ST with bootstrap confidence intervals
  (scipy.stats.sobol_indices on the precomputed values, scipy.stats.bootstrap),
  from at least :data:`SOBOL_MIN_SAMPLES` base rows, with an
  :class:`~susopt.errors.AccuracyWarning` when an interval is wider than
  ± :data:`SOBOL_CONF_WARN`.

scipy and pandas are imported inside the functions that use them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import AccuracyWarning

METHODS = ("grid", "oat", "lhs", "sobol")

SOBOL_MIN_SAMPLES = 16
"""Fewest base rows N of Sobol indices. Below it the bootstrap cannot measure
their error: N rows have only C(2N − 1, N) distinct resamples (35 for N = 4),
and from 2 rows an additive function x0 + 2 x1 (S1 = 0.2, 0.8) gets S1 = 0.55,
1.52 with intervals of ± 0.18 that miss both."""

SOBOL_CONF_WARN = 0.1
"""Confidence half-width of an index (a share of the variance) above which
:func:`sobol_indices` warns that more base rows are needed (the width falls as 1/√N)."""


@dataclass(frozen=True)
class SampledVariable:
    """A swept parameter: explicit ``values`` (grid, oat) or a range
    [``low``, ``high``] (lhs, sobol); ``values`` is None for a range."""

    name: str
    low: float
    high: float
    values: tuple[float, ...] | None = None


class Plan:
    """Base: ``names`` of the variables, ``size`` rows, ``rows(start, stop)``."""

    method = ""

    def __init__(self, variables: list[SampledVariable]):
        self.variables = list(variables)
        self.names = [v.name for v in self.variables]

    size: int

    def rows(self, start: int, stop: int) -> np.ndarray:
        raise NotImplementedError

    def frame(self):
        """Every row, as a pandas DataFrame (small plans, tests and plots)."""
        import pandas as pd
        return pd.DataFrame(self.rows(0, self.size), columns=self.names)


class Grid(Plan):
    """Full factorial, row-major (the last variable varies fastest)."""

    method = "grid"

    def __init__(self, variables):
        super().__init__(variables)
        self.axes = [np.asarray(v.values, dtype=float) for v in self.variables]
        self.shape = tuple(len(a) for a in self.axes)
        self.size = int(np.prod(self.shape))

    def rows(self, start, stop):
        index = np.unravel_index(np.arange(start, min(stop, self.size)), self.shape)
        return np.column_stack([a[i] for a, i in zip(self.axes, index)]) if self.axes else np.zeros((0, 0))


class OneAtATime(Plan):
    """Each variable through its values, the others at ``baseline``
    (dict name -> value); block i holds variable i's values."""

    method = "oat"

    def __init__(self, variables, baseline: dict[str, float]):
        super().__init__(variables)
        base = np.array([baseline[n] for n in self.names])
        blocks = []
        for i, v in enumerate(self.variables):
            block = np.tile(base, (len(v.values), 1))
            block[:, i] = v.values
            blocks.append(block)
        self._rows = np.vstack(blocks)
        self.size = len(self._rows)
        self.blocks = np.repeat(np.arange(len(self.variables)), [len(v.values) for v in self.variables])
        """Index of the varied variable of each row."""

    def rows(self, start, stop):
        return self._rows[start:stop]


class LatinHypercube(Plan):
    """``samples`` Latin-hypercube points, uniform over the ranges: the
    points of ``scipy.stats.qmc.LatinHypercube(d, rng=default_rng(seed))``
    (scrambled, strength 1, no optimisation) scaled by ``qmc.scale``."""

    method = "lhs"

    def __init__(self, variables, samples: int, seed: int = 0):
        super().__init__(variables)
        self.size = int(samples)
        self._rows = _scale(latin_hypercube(self.size, len(self.variables), seed), self.variables)

    def rows(self, start, stop):
        return self._rows[start:stop]


def latin_hypercube(n: int, d: int, seed: int = 0) -> np.ndarray:
    """n × d points in [0, 1): in every column one point per stratum
    [(i − 1)/n, i/n), uniform inside it, strata in random order.

    The algorithm and random stream of ``scipy.stats.qmc.LatinHypercube``
    (``_random_lhs``: uniforms for the offsets, then one shuffle per column),
    so the points are scipy's bit for bit (tested); written here because
    importing ``scipy.stats`` costs 0.8 s, a third of a whole 10,000-design
    ``susopt sweep`` on two cores."""
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(size=(n, d))
    strata = np.tile(np.arange(1, n + 1), (d, 1))
    for i in range(d):
        rng.shuffle(strata[i, :])
    return (strata.T - offsets) / n


class SobolPlan(Plan):
    """Saltelli's design: A, B, AB_1 .. AB_d, each ``samples`` rows
    (``samples`` a power of two, for the balance of the Sobol sequence)."""

    method = "sobol"

    def __init__(self, variables, samples: int, seed: int = 0):
        super().__init__(variables)
        d = len(self.variables)
        from scipy.stats import qmc
        self.samples = int(samples)
        base = qmc.Sobol(d=2 * d, scramble=True, seed=seed).random(self.samples)
        a, b = _scale(base[:, :d], self.variables), _scale(base[:, d:], self.variables)
        blocks = [a, b]
        for i in range(d):
            ab = a.copy()
            ab[:, i] = b[:, i]
            blocks.append(ab)
        self._rows = np.vstack(blocks)
        self.size = len(self._rows)

    def rows(self, start, stop):
        return self._rows[start:stop]


def _scale(unit: np.ndarray, variables) -> np.ndarray:
    """Points of the unit cube onto the ranges (``qmc.scale``'s arithmetic: low + unit · (high − low))."""
    low = np.array([v.low for v in variables])
    high = np.array([v.high for v in variables])
    return unit * (high - low) + low if len(variables) else unit


def check_sobol_samples(samples: int) -> str | None:
    """A problem with ``samples`` base rows for Sobol indices, or None."""
    if samples >= SOBOL_MIN_SAMPLES:
        return None
    return (f"Sobol indices need at least {SOBOL_MIN_SAMPLES} base rows, got {samples}: from fewer, the indices "
            "and their bootstrap intervals are meaningless (e.g. S1 above 1)")


def sobol_indices(values: np.ndarray, d: int, resamples: int = 999, confidence: float = 0.95,
                  seed: int = 0) -> dict[str, np.ndarray]:
    """First-order and total Sobol indices from model values on a
    :class:`SobolPlan` (``values`` of length samples · (d + 2) in plan order,
    or a 2-D array with one column per model output).

    The indices are ``scipy.stats.sobol_indices`` on the precomputed values
    (its dict form: the sweep evaluates the designs in its own chunks):
    Saltelli et al. (2010), "Variance based sensitivity analysis of model
    output", Table 2 (b) for S1 and Jansen's (f) for ST, on values centred on
    their mean (Sobol' & Levitan 1999; scipy does it). The confidence half-widths
    are z · the standard error of ``scipy.stats.bootstrap`` over ``resamples``
    resamples of the base rows (z for ``confidence``, two-sided: SALib's
    convention). ``bootstrap`` is called directly, not through
    ``SobolResult.bootstrap``: only it takes a seed (sobol.csv is reproducible),
    and scipy's BCa jackknife needs n − 1 rows, which ``sobol_indices``
    refuses (n must be a power of two). Returns arrays ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` of
    shape (d,) or (outputs, d); NaN for an output with a non-finite value.
    Raises ValueError below :data:`SOBOL_MIN_SAMPLES` base rows; warns
    (:class:`~susopt.errors.AccuracyWarning`) when a half-width exceeds
    :data:`SOBOL_CONF_WARN`.
    """
    from scipy.stats import bootstrap, norm, sobol_indices as scipy_sobol

    values = np.asarray(values, dtype=float)
    flat = values.ndim == 1
    values = values.reshape(len(values), -1)
    n = len(values) // (d + 2)
    if n * (d + 2) != len(values) or n < 1:
        raise ValueError(f"{len(values)} values do not fit a Sobol plan with d = {d}")
    if check_sobol_samples(n):
        raise ValueError(check_sobol_samples(n))
    s = values.shape[1]
    out = {key: np.full((s, d), np.nan) for key in ("S1", "S1_conf", "ST", "ST_conf")}
    ok = np.isfinite(values).all(axis=0)
    if ok.any():
        v = values[:, ok]
        f_a, f_b = v[:n].T, v[n:2 * n].T
        f_ab = v[2 * n:].reshape(d, n, -1).transpose(0, 2, 1)
        est = scipy_sobol(func={"f_A": f_a, "f_B": f_b, "f_AB": f_ab}, n=n)

        def statistic(idx):
            r = scipy_sobol(func={"f_A": f_a[:, idx], "f_B": f_b[:, idx], "f_AB": f_ab[..., idx]}, n=len(idx))
            return np.stack([r.first_order, r.total_order])

        with np.errstate(invalid="ignore", divide="ignore"):
            boot = bootstrap([np.arange(n)], statistic, method="percentile", n_resamples=resamples,
                             confidence_level=confidence,  # random_state: scipy < 1.15 has no rng=
                             random_state=np.random.default_rng(seed))
        half = norm.ppf(0.5 + confidence / 2) * boot.standard_error
        out["S1"][ok], out["ST"][ok] = est.first_order, est.total_order
        out["S1_conf"][ok], out["ST_conf"][ok] = half[0], half[1]
        _warn_wide(np.concatenate([half[0].ravel(), half[1].ravel()]), n)
    return {key: a[0] if flat else a for key, a in out.items()}


def _warn_wide(half_widths: np.ndarray, n: int) -> None:
    """An AccuracyWarning when a confidence half-width exceeds :data:`SOBOL_CONF_WARN`."""
    finite = half_widths[np.isfinite(half_widths)]
    if finite.size and finite.max() > SOBOL_CONF_WARN:
        warnings.warn(f"Sobol indices from {n} base rows are uncertain: 95 % intervals up to ± {finite.max():.2g} "
                      f"(S1_conf, ST_conf), more than ± {SOBOL_CONF_WARN:g}; 4 times the base rows "
                      "(sweep.samples) halve them", AccuracyWarning, stacklevel=3)

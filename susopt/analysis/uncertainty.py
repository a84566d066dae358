"""Parameter spreads: sampling, covering points, first-order moments and yield statistics.

A :class:`Population` is a set of uncertain model parameters (:class:`Spread`),
each normal (a standard deviation, absolute or a fraction of the parameter's
value in the design being evaluated, or an identified estimate with its
standard error) or uniform on a range, the normal ones possibly correlated
(correlation matrix ``C``). Everything is expressed in one standard space: a
sample is a vector ξ of independent standard normals, u = L ξ with L the
Cholesky factor of C (so u is standard normal with correlation C), and
parameter j takes

- normal: x_j = μ_j + s_j u_j (μ_j the design's value or the estimate, s_j
  the standard deviation at that design);
- uniform on [a, b]: x_j = a + (b − a) Φ(u_j), Φ the standard normal CDF
  (the Rosenblatt transform: x_j is uniform on [a, b]; uniform parameters are
  uncorrelated).

Using the same ξ for two designs (baseline and tuned) compares them on the
same population members (common random numbers). Sampling is
``scipy.stats.norm.rvs`` with a seeded ``numpy.random.Generator``; the
uniform map is ``scipy.stats.uniform.ppf`` of ``scipy.stats.norm.cdf``.

Covering points (:meth:`Population.points`) are points of ξ on the sphere of
radius r = sqrt(χ²_d⁻¹(level)), the boundary of the ``level`` confidence
ellipsoid of a normal population, mapped as above: the sigma points (the
centre and ±r along each axis of ξ, 2d + 1 points) or the corners (the
centre and the 2^d points r (±1, …, ±1)/√d).

Statistics: :func:`wilson` (the Wilson score interval of a proportion,
``scipy.stats.binomtest(...).proportion_ci(method="wilson")``) and
:func:`describe` (mean, standard deviation and the percentiles of
:data:`QUANTILES`).

scipy is imported inside the functions that use it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

KINDS = ("normal", "uniform")
POINT_SETS = ("sigma", "corners")
"""Covering point sets of :meth:`Population.points`."""
QUANTILES = {"p01": 0.01, "p05": 0.05, "p50": 0.50, "p95": 0.95, "p99": 0.99}
"""Percentiles of :func:`describe` (name -> probability)."""


@dataclass(frozen=True)
class Spread:
    """One uncertain parameter ``name``.

    ``kind = "normal"``: standard deviation ``std`` (absolute, the
    parameter's unit) plus ``relative`` times the absolute value of the
    parameter in the design being evaluated (one of the two is 0), about
    ``mean`` (an identified estimate) or, when ``mean`` is None, about the
    design's value. ``kind = "uniform"``: uniform on [``low``, ``high``]."""

    name: str
    kind: str = "normal"
    std: float = 0.0
    relative: float = 0.0
    low: float = float("nan")
    high: float = float("nan")
    mean: float | None = None

    def describe(self) -> str:
        """The spread as the config writes it (for reports and messages)."""
        if self.kind == "uniform":
            return f"uniform on [{self.low:g}, {self.high:g}]"
        spread = f"{100 * self.relative:g} %" if self.relative else f"{self.std:g}"
        return f"normal, std {spread}" + (f" about {self.mean:g}" if self.mean is not None else "")


@dataclass(frozen=True)
class Population:
    """Uncertain parameters ``spreads`` with the correlation matrix
    ``correlation`` of their standard-space coordinates u (d × d, identity
    by default; entries between a uniform parameter and another are 0).
    ``source``: where the spreads come from (text for reports)."""

    spreads: tuple[Spread, ...]
    correlation: np.ndarray | None = None
    source: str = ""
    factor: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        d = len(self.spreads)
        C = np.eye(d) if self.correlation is None else np.asarray(self.correlation, float)
        if C.shape != (d, d) or not np.allclose(C, C.T, rtol=0, atol=1e-12):
            raise ValueError(f"the correlation matrix must be symmetric {d} x {d}")
        object.__setattr__(self, "correlation", C)
        object.__setattr__(self, "factor", np.linalg.cholesky(C))  # LinAlgError unless positive definite

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.spreads)

    def __len__(self) -> int:
        return len(self.spreads)

    # -- at a design ---------------------------------------------------------------------
    def centre(self, design: dict) -> np.ndarray:
        """The parameters' means (d,) at ``design`` (parameter name -> value):
        the estimate, else the design's value; a uniform one its mid-range."""
        return np.array([(s.low + s.high) / 2 if s.kind == "uniform" else
                         (design[s.name] if s.mean is None else s.mean) for s in self.spreads], float)

    def std(self, design: dict) -> np.ndarray:
        """The parameters' standard deviations (d,) at ``design``: std +
        relative·abs(value) (normal), (high − low)/√12 (uniform)."""
        return np.array([(s.high - s.low) / np.sqrt(12.0) if s.kind == "uniform" else
                         s.std + s.relative * abs(design[s.name] if s.mean is None else s.mean)
                         for s in self.spreads], float)

    def covariance(self, design: dict) -> np.ndarray:
        """Covariance of the parameters (d × d) at ``design``: diag(std) C diag(std)."""
        s = self.std(design)
        return s[:, None] * self.correlation * s[None, :]

    # -- standard space -------------------------------------------------------------------
    def standard(self, samples: int, seed: int) -> np.ndarray:
        """``samples`` × d independent standard normals ξ, seeded
        (``scipy.stats.norm.rvs`` with ``numpy.random.default_rng(seed)``)."""
        from scipy.stats import norm
        return norm.rvs(size=(int(samples), len(self)), random_state=np.random.default_rng(seed))

    def values(self, design: dict, xi: np.ndarray) -> np.ndarray:
        """Parameter values (n × d) of the standard points ``xi`` (n × d) at ``design`` (module doc)."""
        from scipy.stats import norm, uniform
        xi = np.atleast_2d(np.asarray(xi, float))
        u = xi @ self.factor.T
        centre, std = self.centre(design), self.std(design)
        out = centre + std * u
        for j, s in enumerate(self.spreads):
            if s.kind == "uniform":
                out[:, j] = uniform.ppf(norm.cdf(u[:, j]), loc=s.low, scale=s.high - s.low)
        return out

    def sample(self, design: dict, samples: int, seed: int) -> np.ndarray:
        """``samples`` parameter vectors (samples × d) at ``design``: :meth:`values` of :meth:`standard`."""
        return self.values(design, self.standard(samples, seed))

    def points(self, kind: str = "sigma", level: float = 0.95) -> tuple[np.ndarray, list[str]]:
        """Covering points in the standard space (n × d) and their labels: the
        centre, then ``"sigma"``: ±r along each axis (``+name``, ``-name``),
        or ``"corners"``: r (±1, …, ±1)/√d (signs as ``+a-b``), with
        r = sqrt(χ²_d⁻¹(``level``))."""
        from scipy.stats import chi2
        d = len(self)
        r = float(np.sqrt(chi2.ppf(level, d)))
        rows, labels = [np.zeros(d)], ["centre"]
        if kind == "sigma":
            for j, name in enumerate(self.names):
                for sign in (1.0, -1.0):
                    rows.append(sign * r * np.eye(d)[j])
                    labels.append(f"{'+' if sign > 0 else '-'}{name}")
        elif kind == "corners":
            signs = np.array(np.meshgrid(*[[1.0, -1.0]] * d, indexing="ij")).reshape(d, -1).T
            for s in signs:
                rows.append(r * s / np.sqrt(d))
                labels.append("".join(f"{'+' if v > 0 else '-'}{n}" for v, n in zip(s, self.names)))
        else:
            raise ValueError(f"unknown point set {kind!r}; expected one of {POINT_SETS}")
        return np.array(rows), labels

    def radius(self, level: float) -> float:
        """r = sqrt(χ²_d⁻¹(level)): the radius of the covering points in the standard space."""
        from scipy.stats import chi2
        return float(np.sqrt(chi2.ppf(level, len(self))))


def first_order_std(gradient: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """First-order standard deviation sqrt(gᵀ Σ g) of quantities with
    gradients ``gradient`` (..., d) in the parameters of covariance Σ (d × d)."""
    g = np.asarray(gradient, float)
    return np.sqrt(np.einsum("...i,ij,...j->...", g, covariance, g))


def normal_quantile(probability: float) -> float:
    """z with Φ(z) = ``probability`` (``scipy.stats.norm.ppf``): the k of a one-sided chance constraint."""
    from scipy.stats import norm
    return float(norm.ppf(probability))


def wilson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of the proportion successes/trials
    (``scipy.stats.binomtest(...).proportion_ci(method="wilson")``)."""
    from scipy.stats import binomtest
    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def describe(values: np.ndarray) -> dict:
    """Mean, standard deviation (ddof 1) and the :data:`QUANTILES` (numpy's
    linear interpolation) of the finite ``values``; ``nan``: how many are not finite."""
    values = np.asarray(values, float)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {"mean": float("nan"), "std": float("nan"), **{k: float("nan") for k in QUANTILES},
                "nan": int(values.size)}
    quantiles = np.quantile(finite, list(QUANTILES.values()))
    return {"mean": float(finite.mean()), "std": float(finite.std(ddof=1)) if finite.size > 1 else 0.0,
            **{k: float(q) for k, q in zip(QUANTILES, quantiles)}, "nan": int(values.size - finite.size)}

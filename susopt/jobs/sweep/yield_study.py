"""``susopt sweep`` with ``method = "monte_carlo"``: the yield of the config's design over a population.

The config's design is evaluated at the seeded samples of
``[sweep.uncertainty]`` with the batch kernel
(:func:`susopt.analysis.montecarlo.evaluate`); the yield is the fraction of
samples meeting every ``[sweep.constraints]`` limit, with its 95 % Wilson
interval. Writes ``sweep.csv`` (one row per sample: the uncertain parameters,
then the metrics), ``sweep.json`` (``yield``, ``yield_ci95``, per metric
mean, standard deviation and percentiles, the population) and
``uncertainty.png`` (the histograms with the limits drawn).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from ...metrics import registry as _metrics
from ...models import elements
from ...output import plots
from ...output.results import Result
from .spec import TABLE_EXCESS, YieldSpec

DESIGN = "design"
"""The one design of a yield study (its name in the Monte-Carlo samples)."""


@dataclass
class YieldResult(Result):
    """What :func:`susopt.sweep` returns for a yield study: the ``summary``
    (yield, interval, statistics), the Monte-Carlo ``samples``
    (:class:`susopt.analysis.montecarlo.MonteCarlo`), the ``units`` and the
    wall time ``elapsed`` (s). Nothing is written until :meth:`save`."""

    name: str
    spec: YieldSpec
    summary: dict
    samples: object = field(repr=False)
    units: dict
    elapsed: float
    files: list = field(default_factory=list)

    command = "sweep"

    @property
    def points(self) -> int:
        return self.samples.samples

    computed = points
    resumed_chunks = 0

    @property
    def rate(self) -> float:
        """Samples evaluated per second."""
        return self.points / self.elapsed if self.elapsed > 0 else float("nan")

    @property
    def nan(self) -> dict:
        """Metric -> samples where it is NaN (only those with any)."""
        return {m: s["nan"] for m, s in self.summary["metrics"].items() if s["nan"]}

    def headline(self) -> str:
        """One line: the yield with its interval, or the metrics' spread without limits."""
        s = self.summary
        if not self.spec.constraints:
            return f"{self.points} samples; no [sweep.constraints]: every sample counts (yield 1)"
        low, high = s["yield_ci95"]
        limits = ", ".join(f"{m} {v.text()}" for m, v in self.spec.constraints.items())
        return (f"yield {100 * s['yield']:.2f} % (95 % Wilson interval {100 * low:.2f} to {100 * high:.2f} %) of "
                f"{self.points} samples meeting {limits}")

    def as_dict(self) -> dict:
        return {"name": self.name, "method": self.spec.method, **self.summary,
                "constraints": {m: v.as_json() for m, v in self.spec.constraints.items()}, "population": self.spec.uncertainty.summary(),
                "elapsed": self.elapsed, "units": self.units}

    def to_frame(self):
        """sweep.csv: ``sample``, the uncertain parameters, then the metrics."""
        return self.samples.frame(prefix=False)

    def plot(self) -> dict:
        """``uncertainty``: per metric the histogram of the samples, the limits drawn."""
        s = self.summary
        low, high = s["yield_ci95"]
        label = f"yield {100 * s['yield']:.2f} % [{100 * low:.2f}, {100 * high:.2f}]"
        columns = {DESIGN: {m: self.samples.column(DESIGN, m) for m in self.samples.metrics}}
        title = f"{self.name}: {self.points} samples of {', '.join(self.samples.names)}"
        return {"uncertainty": plots.histograms(columns, self.spec.constraints, self.units, {DESIGN: label}, title)}

    def _write(self, folder) -> None:
        """sweep.csv and sweep.json."""
        folder.csv("sweep.csv", self.to_frame())
        folder.json("sweep.json", self.as_dict())


def run(config, spec: YieldSpec) -> YieldResult:
    """The yield study of ``config`` (module doc)."""
    from ...analysis import montecarlo
    u = spec.uncertainty
    t0 = time.perf_counter()
    mc = montecarlo.evaluate(config.simulation(compile=False), config.params, {DESIGN: {}}, u.population, u.samples,
                             u.seed, spec.metrics, spec.constraints, {}, config.band)
    elapsed = time.perf_counter() - t0
    if TABLE_EXCESS in spec.metrics:
        elements.warn_designs_left(mc.column(DESIGN, TABLE_EXCESS))
    units = {n: config.model.param(n).unit for n in u.names}
    units.update({m: _metrics.unit(m) for m in spec.metrics})
    return YieldResult(config.name, spec, mc.summary(DESIGN), mc, units, elapsed)

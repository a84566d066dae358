"""Monte-Carlo evaluation of a population of designs with the sweep kernel: yield and metric statistics.

:func:`evaluate` draws a :class:`susopt.analysis.uncertainty.Population`'s
standard samples ξ once (seeded), maps them at each design (a percentage
spread is of the parameter's value in that design: the same ξ gives the same
population member for every design, common random numbers) and evaluates
every sample with the compiled batch kernel (:class:`SampleEvaluator`: the
model's RK4 or Euler step as vector C and the metric accumulators of
:mod:`susopt.kernels.streaming`, equal to single
:meth:`susopt.sim.simulation.Simulation.run` metrics to round-off; the
stationary metrics from the Lyapunov equation per sample,
:func:`susopt.analysis.stationary.batch`).

Per design (:meth:`MonteCarlo.summary`): the yield (the fraction of samples
meeting every limit; a NaN metric misses its limit) with its 95 % Wilson
interval, each metric's mean, standard deviation and percentiles, and per
chance constraint the fraction of samples within its limit. A chance
constraint is met when that fraction reaches its probability (equivalently:
the metric's empirical ``probability``-quantile,
``numpy.quantile(method="inverted_cdf")``, is within the limit).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..kernels import simd
from ..kernels.batch import Contexts, Kernel
from ..kernels.streaming import Streams
from ..metrics import registry as _metrics
from ..metrics.limits import Limit
from .uncertainty import describe, wilson


def is_stationary(metric: str) -> bool:
    """Whether ``metric`` is a stationary random-road metric (from the Lyapunov equation)."""
    return _metrics.REGISTRY[metric].formula.nlp == "variance"


class SampleEvaluator:
    """The metrics ``keys`` of many parameter vectors of ``simulation``'s
    model on its grid and road (``band``: the settling band), up to
    ``designs`` per kernel call (the kernel's lanes and threads sized for them)."""

    def __init__(self, simulation, keys, band: float, designs: int):
        self.sim, self.model, self.band = simulation, simulation.model, band
        self.keys = tuple(keys)
        self.time_keys = [k for k in self.keys if not is_stationary(k)]
        self.kernel = self.contexts = None
        if self.time_keys:
            lanes = simd.LANES
            threads = max(1, min(os.cpu_count() or 1, -(-designs // lanes)))
            per_thread = lanes * -(-designs // (threads * lanes))
            self.kernel = Kernel(self.model, simulation.n_steps, simulation.method,
                                 Streams(self.model, self.time_keys, simulation.dt), threads, per_thread)

    def __call__(self, P: np.ndarray, params: dict, simulation=None) -> np.ndarray:
        """Metric values (n × keys) of the full parameter vectors ``P`` (n ×
        n_p, derived entries included); ``params``: the design's parameter
        dict (the road input and the band's context are set from it);
        ``simulation``: the same model and grid on another road (default:
        the simulation given at construction)."""
        sim = self.sim if simulation is None else simulation
        out = np.empty((len(P), len(self.keys)))
        if self.kernel is not None:
            out[:, [self.keys.index(k) for k in self.time_keys]] = self._time(P, params, sim)
        stationary = [k for k in self.keys if is_stationary(k)]
        if stationary:
            from .stationary import batch
            values = batch(self.model, sim.excitation, stationary, P)
            for k in stationary:
                out[:, self.keys.index(k)] = values[k]
        return out

    def _time(self, P: np.ndarray, params: dict, sim) -> np.ndarray:
        """The time-domain metrics of ``P`` on ``sim``'s road, :attr:`kernel`'s capacity per call (the last padded)."""
        kernel, model = self.kernel, self.model
        streams, cap = kernel.streams, kernel.capacity
        kernel.set_disturbance(sim.disturbance(params), model.initial_state, sim.dt)
        if sim is not self.sim:  # another road: its own settling contexts
            contexts = Contexts(model, sim.excitation, model.initial_state, cap, params)
        else:  # the road input does not move with the parameters: one for every design
            if self.contexts is None:
                self.contexts = Contexts(model, sim.excitation, model.initial_state, cap, params)
            contexts = self.contexts
        out = np.empty((len(P), len(self.time_keys)))
        for start in range(0, len(P), cap):
            part = P[start:start + cap]
            n = len(part)
            full = np.vstack([part, np.repeat(part[-1:], cap - n, axis=0)])
            final, amplitude = contexts(full, n)
            R = kernel(full, streams.context(final, amplitude, self.band), n)
            out[start:start + n] = streams.finish(R[:n], sim.t, final[:n], amplitude[:n], sim.excitation.onset,
                                                  self.band)
        return out


@dataclass
class MonteCarlo:
    """The samples of one check: ``names`` (the uncertain parameters),
    ``metrics``, and per design (e.g. ``"baseline"``, ``"tuned"``) the
    parameter values ``parameters[design]`` (samples × names) and metric
    values ``values[design]`` (samples × metrics); ``limits`` metric ->
    :class:`susopt.metrics.limits.Limit`, ``chance`` metric -> probability (of its upper limit); ``first_order``: per
    design the first-order moments (:func:`susopt.analysis.first_order.moments`)."""

    names: tuple
    metrics: tuple
    parameters: dict
    values: dict
    limits: dict
    chance: dict
    first_order: dict = field(default_factory=dict)

    @property
    def samples(self) -> int:
        return len(next(iter(self.values.values())))

    def column(self, design: str, metric: str) -> np.ndarray:
        return self.values[design][:, self.metrics.index(metric)]

    def meets(self, design: str) -> np.ndarray:
        """Per sample: every limit met (a NaN metric misses its limit)."""
        ok = np.ones(self.samples, bool)
        for metric, limit in self.limits.items():
            ok &= limit.holds(self.column(design, metric))
        return ok

    def summary(self, design: str) -> dict:
        """``yield``, ``yield_ci95`` (Wilson), ``samples``, per metric its
        statistics (:func:`susopt.analysis.uncertainty.describe`) and, where
        it has one, its first-order ``first_order_mean`` and ``first_order_std``
        (:mod:`susopt.analysis.first_order`), per chance constraint :meth:`chance_check`."""
        ok = self.meets(design)
        first = self.first_order.get(design, {})
        out = {"yield": float(ok.mean()), "yield_ci95": list(wilson(int(ok.sum()), self.samples)),
               "samples": self.samples,
               "metrics": {m: {**describe(self.column(design, m)),
                               **({"first_order_mean": first[m]["mean"], "first_order_std": first[m]["std"]}
                                  if m in first else {})} for m in self.metrics}}
        if self.chance:
            out["chance_constraints"] = {m: self.chance_check(design, m) for m in self.chance}
        return out

    def chance_check(self, design: str, metric: str) -> dict:
        """The fraction of samples with ``metric`` within its limit, its 95 %
        Wilson interval, the empirical ``probability``-quantile and whether the
        fraction reaches the probability."""
        values, limit, p = self.column(design, metric), self.limits[metric].upper, self.chance[metric]
        with np.errstate(invalid="ignore"):
            within = int(np.sum(values <= limit))
        finite = values[np.isfinite(values)]
        quantile = float(np.quantile(finite, p, method="inverted_cdf")) if finite.size == len(values) else np.inf
        fraction = within / len(values)
        return {"limit": limit, "probability": p, "monte_carlo": fraction, "ci95": list(wilson(within, len(values))),
                "quantile": quantile, "met": bool(fraction >= p)}

    def frame(self, prefix: bool = True):
        """One row per sample as a DataFrame: ``sample``, each uncertain
        parameter (``<design>.<name>`` where the designs' values differ),
        then ``<design>.<metric>`` (``prefix=False`` with one design: the
        metric names alone)."""
        import pandas as pd
        columns = {"sample": np.arange(self.samples)}
        designs = list(self.values)
        for j, name in enumerate(self.names):
            first = self.parameters[designs[0]][:, j]
            if all(np.array_equal(first, self.parameters[d][:, j]) for d in designs):
                columns[name] = first
            else:
                columns.update({f"{d}.{name}": self.parameters[d][:, j] for d in designs})
        for d in designs:
            columns.update({(f"{d}.{m}" if prefix or len(designs) > 1 else m): self.column(d, m)
                            for m in self.metrics})
        return pd.DataFrame(columns)


def evaluate(simulation, model_params: dict, designs: dict, population, samples: int, seed: int, metrics,
             limits: dict, chance: dict, band: float) -> MonteCarlo:
    """Evaluate ``samples`` members (``seed``) of ``population`` at each
    design of ``designs`` (name -> parameter overrides of ``model_params``)
    on ``simulation``: the metric values of every sample, measured with the
    kernel (module doc), and the first-order moments of the smooth metrics
    at each design. ``limits``: metric -> :class:`susopt.metrics.limits.Limit`
    (a number: an upper limit); ``chance``: metric -> probability (of an upper limit)."""
    from .first_order import moments
    xi = population.standard(samples, seed)
    evaluator = SampleEvaluator(simulation, metrics, band, len(xi))
    model = simulation.model
    columns = [model.param_names.index(n) for n in population.names]
    parameters, values, first = {}, {}, {}
    for name, design in designs.items():
        design = {**model_params, **design}
        parameters[name] = population.values(design, xi)
        P = np.tile(model.param_vector(design), (len(xi), 1))
        P[:, columns] = parameters[name]
        values[name] = evaluator(model.complete(P), design)
        first[name] = moments(simulation, population, design, metrics)
    limits = {m: v if isinstance(v, Limit) else Limit(upper=float(v)) for m, v in limits.items()}
    return MonteCarlo(population.names, tuple(metrics), parameters, values, limits, dict(chance), first)

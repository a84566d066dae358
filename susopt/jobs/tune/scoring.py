"""Many designs of a tune scored at once, through the sweep kernel.

The coarse search of :func:`susopt.jobs.tune.run.tune` ranks ``samples``
candidate designs by the problem's metrics. :class:`Scorer` computes them as
one batch of the vectorised kernel (:class:`susopt.kernels.batch.Kernel`
folding the accumulators of :class:`susopt.kernels.streaming.Streams`, the
settling contexts from :class:`susopt.kernels.batch.Contexts`): the metric
definitions of a single :meth:`susopt.sim.simulation.Simulation.run` with
:meth:`~susopt.sim.simulation.Trajectory.metrics`, equal to them to 1e-12
(only the rounding of the sums differs), in milliseconds for the batch.
Stationary metrics (no trajectory) come from the Lyapunov equation per design.
"""

from __future__ import annotations

import os

import numpy as np

from ...kernels import simd
from ...kernels.batch import Contexts, Kernel
from ...kernels.streaming import Streams
from . import nlp as _nlp


def on_road(simulation, overrides: dict):
    """``simulation`` on its road with the keys ``overrides`` changed: a
    shallow copy sharing the compiled rollout (building a Simulation costs
    0.2 s, a run 1 ms), its disturbance cache emptied."""
    import copy
    import dataclasses
    other = copy.copy(simulation)
    other.excitation = dataclasses.replace(simulation.excitation, **overrides)
    other._disturbance_cache = (None, None)
    return other


class Scorer:
    """The metrics ``keys`` of batches of up to ``designs`` designs of
    ``simulation``'s model on its grid (any road, :meth:`__call__`), ``band``
    the settling band (fraction of the reference)."""

    def __init__(self, simulation, keys, band: float, designs: int):
        self.model, self.band = simulation.model, band
        self.keys = tuple(keys)
        self.time_keys = [k for k in self.keys if k not in _nlp.STATIONARY]
        self.kernel = None
        if self.time_keys:
            lanes = simd.LANES
            threads = max(1, min(os.cpu_count() or 1, -(-designs // lanes)))
            per_thread = lanes * -(-designs // (threads * lanes))
            self.kernel = Kernel(self.model, simulation.n_steps, simulation.method,
                                 Streams(self.model, self.time_keys, simulation.dt), threads, per_thread)

    def __call__(self, simulation, params: dict, names, values) -> list[dict]:
        """Metric dicts of the designs ``values`` (n × len(names), values of
        the parameters ``names``) on ``simulation`` (this model and grid, its
        road) with the other parameters at ``params``; a road key among the
        names moves the road (:data:`susopt.jobs.tune.nlp.ROAD`): one batch per road."""
        values = np.atleast_2d(np.asarray(values, float))
        road = [i for i, n in enumerate(names) if n in _nlp.ROAD]
        model_cols = [i for i in range(len(names)) if i not in road]
        out = [None] * len(values)
        roads, group = (np.unique(values[:, road], axis=0, return_inverse=True) if road
                        else (np.zeros((1, 0)), np.zeros(len(values), int)))
        for g, setting in enumerate(roads):
            rows = np.flatnonzero(np.ravel(group) == g)
            sim = on_road(simulation, {names[i].split(".", 1)[1]: v for i, v in zip(road, setting)}) if road \
                else simulation
            P = np.tile(self.model.param_vector(params), (len(rows), 1))
            P[:, [self.model.param_names.index(names[i]) for i in model_cols]] = values[np.ix_(rows, model_cols)]
            P = self.model.complete(P)  # derived parameters (static equilibrium) per design
            for r, metrics in zip(rows, self._batch(sim, params, P)):
                out[r] = metrics
        return out

    def _batch(self, sim, params: dict, P: np.ndarray) -> list[dict]:
        """Metric dicts of the full parameter vectors ``P`` on ``sim``'s road."""
        columns = {}
        if self.kernel is not None:
            columns.update(zip(self.time_keys, self._time_metrics(sim, params, P).T))
        for key in self.keys:
            if key in _nlp.STATIONARY:
                from ...analysis.stationary import metrics as stationary
                columns[key] = np.array([stationary(self.model, dict(zip(self.model.param_names, p)),
                                                    sim.excitation, [key])[key] for p in P])
        return [{k: float(columns[k][i]) for k in self.keys} for i in range(len(P))]

    def _time_metrics(self, sim, params: dict, P: np.ndarray) -> np.ndarray:
        """The time-domain metrics (n × time keys) of ``P``, capacity designs per kernel call."""
        kernel, model = self.kernel, self.model
        streams, cap = kernel.streams, kernel.capacity
        kernel.set_disturbance(sim.disturbance(params), model.initial_state, sim.dt)
        contexts = Contexts(model, sim.excitation, model.initial_state, cap, params)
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

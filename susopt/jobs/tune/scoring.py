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
The batch is :class:`susopt.analysis.montecarlo.SampleEvaluator`, the
evaluator of the Monte-Carlo check; this module groups the designs by road.
"""

from __future__ import annotations

import numpy as np

from ...analysis.montecarlo import SampleEvaluator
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
        self.model = simulation.model
        self.keys = tuple(keys)
        self.evaluator = SampleEvaluator(simulation, self.keys, band, designs)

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
        return [dict(zip(self.keys, map(float, row))) for row in self.evaluator(P, params, sim)]

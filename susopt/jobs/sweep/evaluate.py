"""The compiled evaluation of a config's ``[sweep]`` designs (:class:`Sweep`)."""

from __future__ import annotations

import os

import numpy as np

from ...kernels.batch import Contexts, Kernel
from ...kernels.conditions import DesignRoads
from ...kernels.streaming import Streams
from .spec import ROAD, SweepSpec, is_stationary, section


class Sweep:
    """The compiled evaluation of a config's [sweep]: ``evaluate(rows)``
    returns the metric values (n × n_metrics) of designs given as values of
    the sweep variables (n × n_variables), the other parameters at the
    config's values. Time-domain metrics come from the compiled rollout
    (``kernel``; none is built for a sweep of stationary metrics only), the
    stationary ones from ``susopt.analysis.stationary.batch`` (exact, per design).
    With road variables every design runs on its own road inside the kernel
    (``road``: :class:`susopt.kernels.conditions.DesignRoads`)."""

    def __init__(self, config, threads: int | None = None, spec: SweepSpec | None = None, kernel=None):
        self.config = config
        self.spec = spec or section(config)
        model = config.model
        self.simulation = sim = config.simulation(compile=False)
        self.t, self.dt = sim.t, sim.dt
        self.time_metrics = [m for m in self.spec.metrics if not is_stationary(m)]
        self.stationary_metrics = [m for m in self.spec.metrics if is_stationary(m)]
        self._time_cols = [self.spec.metrics.index(m) for m in self.time_metrics]
        self._stat_cols = [self.spec.metrics.index(m) for m in self.stationary_metrics]
        self.base = model.param_vector(config.params)
        self.model_vars = [i for i, v in enumerate(self.spec.variables) if not v.name.startswith(ROAD)]
        self.road_vars = [i for i, v in enumerate(self.spec.variables) if v.name.startswith(ROAD)]
        self.columns = [model.param_names.index(self.spec.variables[i].name) for i in self.model_vars]
        names = [v.name for v in self.spec.variables]
        self.road_fields = [names[i][len(ROAD):] for i in self.road_vars]
        self._speed = names.index(ROAD + "speed") if ROAD + "speed" in names else None
        self._roughness = names.index(ROAD + "roughness") if ROAD + "roughness" in names else None
        self.kernel = self.contexts = self.road = None
        if not self.time_metrics:
            return
        threads = max(1, int(threads or os.cpu_count() or 1))
        self.road = DesignRoads(model, config.excitation, sim.t[-1]) if self.road_vars else None
        key = (threads, tuple(self.time_metrics), self.road.signature if self.road else None)
        if kernel is None or kernel.key != key:
            kernel = Kernel(model, sim.n_steps, sim.method, Streams(model, self.time_metrics, sim.dt), threads,
                            road=self.road)
        self.kernel = kernel  # shared by the scenarios: each sets its road in stream()
        self.disturbance = None if self.road else sim.disturbance(config.params)
        self.contexts = Contexts(model, config.excitation, model.initial_state, self.kernel.capacity,
                                 config.params)

    @property
    def capacity(self) -> int:
        return self.kernel.capacity if self.kernel else 4096

    def params(self, rows: np.ndarray) -> np.ndarray:
        """Full parameter vectors (n × n_p) of designs ``rows``."""
        P = np.tile(self.base, (len(rows), 1))
        P[:, self.columns] = rows[:, self.model_vars]
        return self.config.model.complete(P)  # derived parameters (static equilibrium) per design

    def evaluate(self, rows: np.ndarray) -> np.ndarray:
        """Metric values (n × n_metrics) of the designs ``rows`` (n × n_variables)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.spec.variables))
        return next(self.stream([(0, rows)]))[1] if len(rows) else np.zeros((0, len(self.spec.metrics)))

    def stream(self, chunks):
        """Evaluate ``chunks`` (iterable of (key, rows)), yielding (key, values) in order."""
        if not self.time_metrics:
            for key, rows in chunks:
                yield key, self._stationary(rows)
            return
        if not self.stationary_metrics:
            yield from self._stream_time(chunks)
            return
        held = {}

        def remember():
            for key, rows in chunks:
                held[key] = rows
                yield key, rows

        for key, values in self._stream_time(remember()):
            rows = held.pop(key)
            full = np.empty((len(rows), len(self.spec.metrics)))
            full[:, self._time_cols] = values
            full[:, self._stat_cols] = self._stationary(rows)
            yield key, full

    def _stationary(self, rows) -> np.ndarray:
        """The stationary metrics (n × n_stationary) of the designs ``rows``
        (``road.speed`` and ``road.roughness`` per design when they are variables)."""
        from ...analysis import stationary
        speed = None if self._speed is None else rows[:, self._speed]
        roughness = None if self._roughness is None else rows[:, self._roughness]
        values = stationary.batch(self.config.model, self.config.excitation, self.stationary_metrics,
                                  self.params(rows), speed=speed, roughness=roughness)
        return np.column_stack([values[k] for k in self.stationary_metrics]) if len(rows) else \
            np.zeros((0, len(self.stationary_metrics)))

    def _stream_time(self, chunks):
        """:meth:`stream` of the time-domain metrics (the compiled kernel),
        ``capacity`` designs per kernel call (the last call padded)."""
        cap, x0 = self.capacity, self.config.model.initial_state
        if self.road:
            self.kernel.set_road(self.road, x0, self.dt)
        else:
            self.kernel.set_disturbance(self.disturbance, x0, self.dt)
        for key, rows in chunks:
            values = np.empty((len(rows), len(self.time_metrics)))
            for start in range(0, len(rows), cap):
                values[start:start + cap] = self._measure(rows[start:start + cap])
            yield key, values

    def _measure(self, rows: np.ndarray) -> np.ndarray:
        """The time-domain metrics of at most ``capacity`` designs ``rows``
        (padding lanes repeat the last design and are not reported)."""
        n, pad = len(rows), self.capacity - len(rows)
        P = self.params(rows)
        P = np.vstack([P, np.repeat(P[-1:], pad, axis=0)])
        streams, exc, band = self.kernel.streams, self.config.excitation, self.config.band
        if self.road is None:
            final, amplitude = self.contexts(P, n)
            R = self.kernel(P, streams.context(final, amplitude, band), n)
            return streams.finish(R[:n], self.t, final[:n], amplitude[:n], exc.onset, band)
        Q = self.road.values(n, self.road_fields, rows[:, self.road_vars])
        Q = np.vstack([Q, np.repeat(Q[-1:], pad, axis=0)])
        final, amplitude = self.contexts(P, n, final=self.road.final(Q), height=self.road.height(Q))
        R = self.kernel(P, streams.context(final, amplitude, band), n, Q)
        return streams.finish(R[:n], self.t, final[:n], amplitude[:n], self.road.onset(Q[:n]), band)

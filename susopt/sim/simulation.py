"""Simulation: a model driven by an excitation on a fixed time grid.

:class:`Simulation` builds the rollout Function (``susopt.sim.integrate.rollout``)
once, compiles it (``susopt.sim.compile``) and evaluates it for any parameter
values; :meth:`Simulation.run` returns a :class:`Trajectory` whose
:meth:`~Trajectory.metrics` are the metrics of :mod:`susopt.metrics.registry`.

    >>> import susopt
    >>> sim = susopt.Simulation(susopt.models.build("quarter_car"),
    ...                         susopt.roads.make("bump", height=0.05, start=0.5),
    ...                         t_end=5.0, dt=1e-3)
    >>> sim.run({"damping": 2000.0}).metrics()["peak_displacement"]  # doctest: +SKIP

A simulation carries base parameter values (``params``): the model's defaults
when built by hand, the config's ``[model.params]`` when made by
:meth:`susopt.config.load.Config.simulation`. Every ``params`` argument of its
methods overrides some of them on top of that base. :meth:`Simulation.plant`
gives the same model, road and grid as a plant a script steps itself
(:mod:`susopt.sim.plant`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from ..errors import AccuracyWarning
from ..excitation.roads import Excitation, Step
from ..metrics import registry as _metrics
from ..models.base import Model
from .compile import Evaluator, compiled
from .integrate import rollout, stability_limit, stage_samples, stage_times
from .plant import SteppedPlant


@dataclass(frozen=True)
class MetricContext:
    """What the settling-time and overshoot definitions need to know.

    ``final`` and ``amplitude`` (one entry per primary displacement) are the
    final value and band reference A; ``onset`` is the excitation onset (s).
    """

    kind: str
    displacement: tuple[str, ...]
    final: np.ndarray
    amplitude: np.ndarray
    onset: float


def band_reference(kind: str, final, initial, height_response):
    """Band reference A of the settling-time definition (docs/metrics.md): abs(initial
    displacement) for a free response, abs(final − initial) for a step, and for
    bumps and sines abs(steady response to a constant input of the excitation's
    height), ``height_response()`` (evaluated only then)."""
    if kind == "none":
        return np.abs(initial)
    if kind == "step":
        return np.abs(final - initial)
    return np.abs(height_response())


class Simulation:
    """``model`` driven by ``excitation`` from 0 to ``t_end`` (s) in steps ``dt`` (s),
    with the base parameter values ``params`` (default: the model's defaults).

    The grid ``times`` is t_k = k·dt, k = 0..N with N = ceil(t_end/dt) (``n_steps``).
    ``method`` is ``"rk4"`` or ``"euler"``. ``function`` is the CasADi rollout
    ``(x0, U, W, p, h) -> (X, Y)`` for NLPs and sweeps to reuse; runs go
    through its compiled twin.
    """

    def __init__(self, model: Model, excitation: Excitation | None = None, t_end: float = 5.0,
                 dt: float = 1e-3, method: str = "rk4", compile: bool = True,
                 params: Mapping[str, float] | None = None):
        self.model = model
        self.excitation = excitation if excitation is not None else Excitation()
        self.t_end = float(t_end)
        self.dt = float(dt)
        self.method = method
        self.n_steps = int(np.ceil(t_end / dt - 1e-9))
        self.times = self.dt * np.arange(self.n_steps + 1)
        self.params = model.param_dict(params)
        self._compile = compile
        self._disturbance_cache = (None, None)
        if self.excitation.kind == "step" and abs(self.excitation.start / self.dt
                                                  - round(self.excitation.start / self.dt)) > 1e-9:
            warnings.warn(f"the step at {self.excitation.start:g} s falls between grid points "
                          f"(dt = {self.dt:g} s): the integrator is first order across it; "
                          "start it on a multiple of dt for full accuracy", AccuracyWarning, stacklevel=2)

    @property
    def t(self) -> np.ndarray:
        """The time grid (s), the same array as ``times``."""
        return self.times

    def param_dict(self, params: Mapping[str, float] | None = None) -> dict[str, float]:
        """Every parameter value of a run: the base ``self.params`` overridden by ``params``
        (derived parameters recomputed)."""
        return self.model.param_dict({**self.params, **(params or {})})

    @cached_property
    def function(self):
        """The rollout Function (built on first use: a sweep needs only the grid and the road)."""
        return rollout(self.model, self.n_steps, self.method)

    @cached_property
    def _evaluate(self) -> Evaluator:
        return Evaluator(compiled(self.function) if self._compile else self.function)

    def disturbance(self, params: Mapping[str, float] | None = None) -> np.ndarray:
        """W for the rollout: the disturbance at the stage times of every step,
        shape (3 n_w, N) (see :func:`susopt.sim.integrate.stage_times`)."""
        return self._disturbance(self.param_dict(params))

    def _disturbance(self, values: dict[str, float]) -> np.ndarray:
        """:meth:`disturbance` at complete parameter ``values`` (a :meth:`param_dict`)."""
        key = tuple(values.values())
        if self._disturbance_cache[0] != key:  # the road depends on geometry and speed only
            times = stage_times(self.t[:-1], self.dt).ravel()
            samples = self.model.excitation_samples(self.excitation, times, values)
            self._disturbance_cache = (key, stage_samples(samples))
        return self._disturbance_cache[1]

    def plant(self, params: Mapping[str, float] | None = None):
        """A :class:`susopt.sim.plant.SteppedPlant` of this simulation (its model, road,
        grid and method) at ``params`` on top of ``self.params``, for a script that
        steps it: ``reset(x0)``, ``step(u, w) -> outputs``, ``t``."""
        return SteppedPlant(self, params, compile=self._compile)

    def stability_limit(self, params: Mapping[str, float] | None = None) -> float:
        """Largest stable dt (s) of this method for the model's modes."""
        return stability_limit(self.model.eigenvalues(self.param_dict(params)), self.method)

    def run(self, params: Mapping[str, float] | None = None, x0: Sequence[float] | None = None,
            forces: np.ndarray | None = None) -> "Trajectory":
        """Simulate with parameter overrides ``params`` (on top of ``self.params``),
        initial state ``x0`` (default: the model's) and actuator forces (n_u × N,
        N; default 0)."""
        model = self.model
        values = self.param_dict(params)
        x0 = model.initial_state if x0 is None else np.asarray(x0, dtype=float)
        U = np.zeros((model.u.numel(), self.n_steps)) if forces is None else forces
        W = self._disturbance(values)
        X, Y = self._evaluate(x0, U, W, np.fromiter(values.values(), float, len(values)), self.dt)
        nw = model.w.numel()
        return Trajectory(self, values, X, Y, np.hstack([W[:nw], W[2 * nw:, -1:]]))

    def context(self, params: Mapping[str, float] | None = None, x0=None) -> MetricContext:
        """Final values and band references of the primary displacements."""
        model = self.model
        params = self.param_dict(params)
        names = model.roles["displacement"]
        idx = [model.output_index(n) for n in names]
        x0 = model.initial_state if x0 is None else np.asarray(x0, dtype=float)
        exc = self.excitation
        final = self._steady_output(exc.final, params)[idx]
        amplitude = band_reference(exc.kind, final, self._output_at(x0, params)[idx],
                                   lambda: self._steady_output(exc.height, params)[idx])
        return MetricContext(exc.kind, names, final, amplitude, exc.onset)

    def _steady_output(self, value: float, params) -> np.ndarray:
        """Outputs at the equilibrium under a constant excitation ``value``."""
        model = self.model
        w = model.excitation_samples(Step(height=value, start=0.0), np.array([1e9]),
                                     model.param_dict(params))[:, 0]
        ss = model.state_space(params)
        x = np.linalg.solve(ss["A"], -ss["L"] @ w)
        return ss["C"] @ x + ss["E"] @ w

    def _output_at(self, x, params) -> np.ndarray:
        model = self.model
        return np.array(model.h(x, np.zeros(model.u.numel()), np.zeros(model.w.numel()),
                                model.param_vector(params))).ravel()


class Trajectory:
    """States ``X`` (n_x × (N+1)), outputs ``Y`` (n_y × (N+1)) and disturbance
    ``W`` (n_w × (N+1)) of one run on the grid ``t`` (s)."""

    def __init__(self, simulation: Simulation, params: dict, X, Y, W):
        self.simulation, self.model, self.params = simulation, simulation.model, params
        self.t, self.X, self.Y, self.W = simulation.t, X, Y, W

    @cached_property
    def context(self) -> MetricContext:
        return self.simulation.context(self.params, self.X[:, 0])

    def output(self, names) -> np.ndarray:
        """One output by name (1-D), or several stacked (2-D)."""
        if isinstance(names, str):
            return self.Y[self.model.output_index(names)]
        return np.vstack([self.Y[self.model.output_index(n)] for n in names])

    def state(self, name: str) -> np.ndarray:
        return self.X[self.model.states.index(name)]

    def metrics(self, band: float = _metrics.BAND, every: bool = False) -> dict:
        """:func:`susopt.metrics.registry.summary` (``every``: with the MTVV and crest factor)."""
        return _metrics.summary(self, band, every)

    def frame(self):
        """``t``, every state, the disturbance columns, then the other outputs (pandas DataFrame)."""
        import pandas as pd
        model = self.model
        cols = {"t": self.t}
        cols.update(zip(model.states, self.X))
        cols.update(zip(model.disturbances, self.W))
        cols.update((n, y) for n, y in zip(model.output_names, self.Y) if n not in cols)
        return pd.DataFrame(cols)

"""The plant of a simulation, stepped by a script: ``reset``, ``step``, the time grid.

A controller script closes its own loop on :class:`SteppedPlant`
(:meth:`susopt.sim.simulation.Simulation.plant`)::

    plant = susopt.load("configs/quarter_car.toml").simulation().plant()
    y = plant.reset()                       # outputs at t = 0
    for _ in range(plant.n_steps):          # to t_end
        force = -2000.0 * y["body_velocity"]   # any law: here an active skyhook
        y = plant.step(force)               # one dt: the outputs at plant.t

Each :meth:`~SteppedPlant.step` is one step of the simulation's integrator (RK4
or Euler, its ``dt``) with the actuator input held over the step and, unless
given, the disturbance of the simulation's road at the stage times, sampled as
:meth:`Simulation.run` samples it: a loop of steps with zero force is that run
(to rounding; the tests hold it to 1e-12).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from .compile import Evaluator, compiled
from .integrate import stage_samples, stage_times, step_function


class SteppedPlant:
    """The model of ``simulation`` at the parameters ``params`` (on top of the
    simulation's), advanced one step of ``dt`` (s) per :meth:`step`.

    ``t`` (s) and ``k`` are the time and step index reached, ``x`` the state
    there; ``times`` is the simulation's grid t_k = k dt, k = 0..``n_steps``
    (``t_end`` its end; stepping beyond it continues the road). ``inputs``, ``disturbances``, ``outputs``
    and ``states`` are the model's names, in the order of the vectors.
    """

    def __init__(self, simulation, params: Mapping[str, float] | None = None, compile: bool = True):
        self.simulation = simulation
        self.model = model = simulation.model
        self.params = simulation.param_dict(params)
        self.dt, self.t_end, self.times, self.method = simulation.dt, simulation.t_end, simulation.times, \
            simulation.method
        self.n_steps = simulation.n_steps
        self.inputs, self.disturbances = tuple(model.inputs), tuple(model.disturbances)
        self.outputs, self.states = tuple(model.output_names), tuple(model.states)
        self._p = np.fromiter(self.params.values(), float, len(self.params))
        self._road = simulation.disturbance(params)  # 3 n_w × N: the run's samples
        make = compiled if compile else (lambda f: f)
        self._advance = Evaluator(make(_step_outputs(model, simulation.method)))
        self._outputs = Evaluator(make(model.h))
        self.reset()

    @property
    def t(self) -> float:
        """The time reached (s): ``k · dt``, as on the grid ``times``."""
        return self.dt * self.k

    @property
    def x(self) -> np.ndarray:
        """The state reached (a copy; names in ``states``)."""
        return self._x.copy()

    def reset(self, x0: Sequence[float] | None = None) -> dict[str, float]:
        """Back to t = 0 at the state ``x0`` (default: the model's initial state);
        returns the outputs there (zero force, the road at t = 0)."""
        model = self.model
        self._x = np.array(model.initial_state if x0 is None else x0, dtype=float).ravel()
        if self._x.size != len(self.states):
            raise ValueError(f"x0 has {self._x.size} values; the {model.kind} model has "
                             f"{len(self.states)} states {self.states}")
        self.k = 0
        zero = np.zeros(len(self.inputs))
        return self._named(self._outputs(self._x, zero, self._sample(0), self._p)[0])

    def step(self, u=None, w=None) -> dict[str, float]:
        """Advance one step ``dt`` with the actuator input ``u`` held over it and
        return the outputs at the new time.

        ``u``: the actuator forces (N), one per name of ``inputs`` (a sequence, a
        number for one input, or a mapping name -> value, missing names 0;
        default 0). ``w``: the disturbance over the step: None (the simulation's
        road), one value per name of ``disturbances`` held over the step, or an
        array n_w × 3 at the stage times t, t + dt/2 and t + dt. The outputs are
        the model's at the new state with ``u`` and the disturbance at t + dt.
        """
        stages, after = self._disturbance(w)
        force = self._force(u)
        x_next, y = self._advance(self._x, force, stages, self._p, self.dt, after)
        self._x = x_next.ravel()
        self.k += 1
        return self._named(y)

    def road(self, times) -> np.ndarray:
        """The simulation's road (the model's disturbance, n_w × len(times)) at ``times`` (s):
        e.g. a controller's preview."""
        return self.model.excitation_samples(self.simulation.excitation, np.atleast_1d(np.asarray(times, float)),
                                             self.params)

    # -- helpers ---------------------------------------------------------------------
    def _named(self, y) -> dict[str, float]:
        return dict(zip(self.outputs, np.ravel(y).tolist()))

    def _force(self, u) -> np.ndarray:
        n = len(self.inputs)
        if u is None:
            return np.zeros(n)
        if isinstance(u, Mapping):
            unknown = sorted(set(u) - set(self.inputs))
            if unknown:
                raise KeyError(f"no input {unknown[0]!r}; the {self.model.kind} model has {self.inputs}")
            return np.array([float(u.get(name, 0.0)) for name in self.inputs])
        force = np.asarray(u, dtype=float).ravel()
        if force.size != n:
            raise ValueError(f"u has {force.size} values; the {self.model.kind} model has {n} inputs {self.inputs}")
        return force

    def _sample(self, k: int) -> np.ndarray:
        """The road at t_k (n_w): the run's sample on the grid, else the road's value."""
        nw = len(self.disturbances)
        if k < self._road.shape[1]:
            return self._road[:nw, k]
        return self.road([self.dt * k])[:, 0]

    def _disturbance(self, w) -> tuple[np.ndarray, np.ndarray]:
        """Stage samples (3 n_w) of the coming step and the disturbance after it (n_w)."""
        nw, k = len(self.disturbances), self.k
        if w is None:
            if k < self._road.shape[1]:
                stages = self._road[:, k]
            else:
                times = stage_times(self.dt * k, self.dt).ravel()
                stages = stage_samples(self.road(times)).ravel()
            return stages, self._sample(k + 1)
        w = np.asarray(w, dtype=float)
        if w.shape in ((nw,), (nw, 1)):
            w = np.repeat(w.reshape(nw, 1), 3, axis=1)
        if w.shape != (nw, 3):
            raise ValueError(f"w must hold {nw} values {self.disturbances} (held over the step) or be "
                             f"{nw} x 3 (at t, t + dt/2, t + dt), got shape {w.shape}")
        return w.T.ravel(), w[:, 2]


def _step_outputs(model, method: str) -> ca.Function:
    """``(x, u, w[3 n_w], p, h, w_next) -> (x_next, y_next)``: one step of the rollout's
    integrator and the outputs at its end (the rollout's own Functions, called)."""
    nx, nu, nw, npar = model.x.numel(), model.u.numel(), model.w.numel(), model.p.numel()
    x, u, p, h = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("p", npar), ca.MX.sym("h")
    w, w_next = ca.MX.sym("w", 3 * nw), ca.MX.sym("w_next", nw)
    x_next = step_function(model, method)(x, u, w, p, h)
    y = model.h(x_next, u, w_next, p)
    return ca.Function(f"{model.kind}_{method}_plant_step", [x, u, w, p, h, w_next],
                       [ca.densify(x_next), ca.densify(y)], ["x", "u", "w", "p", "h", "w_next"], ["x_next", "y"])

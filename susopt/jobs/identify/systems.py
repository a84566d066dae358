"""Systems that can be identified: damper component models and vehicle models.

A :class:`System` is ``dx/dt = f(x, d, r, p)`` with outputs ``y = g(x, d, r, p)``:
``x`` states, ``d`` the measured inputs (interpolated linearly between
samples), ``r`` their rates (the derivative of that interpolant), ``p`` the
named parameters (:class:`susopt.models.Param`, SI units).

Component models of a damper on a test rig (inputs ``displacement`` (m),
``velocity`` (m/s), ``voltage`` (V); output ``force`` (N); the sign
convention and the equations of :mod:`susopt.models.dampers`: extension
positive, the force positive resisting extension as a rig load cell reads it):

- ``mr_damper``: the Spencer, Dyke, Sain & Carlson (1997) phenomenological
  model (:func:`susopt.models.dampers.spencer`), states z, y, u;
- ``bingham``: the Bingham model (:func:`susopt.models.dampers.bingham_force`)
  with the same first-order voltage filter, state u (the names and meaning of
  :class:`susopt.controllers.MRDamper`, whose command is the coil input).

Vehicle models (:mod:`susopt.models`) take the measured road displacement per
wheel (``road`` or ``road_front``, ``road_rear``, ``road_front_left``, ...)
and the actuator forces (``force``, ``force_front``, ...) as inputs; the road
velocity is the rate of the interpolated road.

Each system is integrated as the :class:`~susopt.models.base.Model`
:attr:`System.model` (disturbance w = [d; r]) by
:func:`susopt.sim.sensitivity.first_order_rollout`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import casadi as ca
import numpy as np

from ...models import REGISTRY as VEHICLES, build as build_vehicle
from ...models.base import Model, Param, symbols
from ...models.dampers import BINGHAM, SPENCER, bingham_force, coil_rate, spencer


@dataclass(eq=False)
class System:
    """An ODE with measured inputs; see the module docstring.

    ``initial_state(d0)`` gives the state at the first sample from the
    inputs there; ``optional`` inputs may be absent from the data (``velocity``
    of a damper: then the rate of the displacement is used).
    """

    kind: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    params: tuple[Param, ...]
    x: ca.SX
    d: ca.SX
    r: ca.SX
    p: ca.SX
    rhs: ca.SX
    outputs: dict[str, ca.SX]
    initial_state: Callable[[np.ndarray, np.ndarray], np.ndarray]
    optional: tuple[str, ...] = ()
    damper: bool = False

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(q.name for q in self.params)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(self.outputs)

    @property
    def defaults(self) -> dict[str, float]:
        return {q.name: q.default for q in self.params}

    def param(self, name: str) -> Param:
        return self.params[self.param_names.index(name)]

    @cached_property
    def model(self) -> Model:
        """The system as a Model without held inputs: disturbance w = [d; r]
        (the measured inputs, then their rates), the same x, p, rhs and outputs."""
        rates = tuple(f"{name}_rate" for name in self.inputs)
        return Model(kind=self.kind, states=self.states, inputs=(), disturbances=self.inputs + rates,
                     params=self.params, x=self.x, u=ca.SX(0, 1), w=ca.vertcat(self.d, self.r), p=self.p,
                     rhs=self.rhs, outputs=self.outputs, roles={}, initial_state=np.zeros(len(self.states)),
                     description=f"{self.kind} with measured inputs")


DAMPER_INPUTS = ("displacement", "velocity", "voltage")


def _damper_symbols(params):
    d = symbols("d", DAMPER_INPUTS)
    r = symbols("r", DAMPER_INPUTS)
    p = symbols("p", [q.name for q in params])
    return d, r, p, dict(zip((q.name for q in params), (p[i] for i in range(len(params)))))


def velocity_of(d, r, measured: bool):
    """Stroke velocity: the measured column, or the rate of the displacement."""
    return d[1] if measured else r[0]


def mr_damper(measured_velocity: bool = True) -> System:
    """The Spencer et al. (1997) modified Bouc-Wen model; states z (m), y (m), u (V)."""
    d, r, p, P = _damper_symbols(SPENCER)
    x = symbols("x", ("z", "y", "u"))
    rates, force = spencer((x[0], x[1], x[2]), d[0], velocity_of(d, r, measured_velocity), d[2], P)

    def initial(d0, r0):  # at rest on the Bouc-Wen branch, piston at the stroke, filter settled
        return np.array([0.0, d0[0], d0[2]])

    return System("mr_damper", ("z", "y", "u"), DAMPER_INPUTS, SPENCER, x, d, r, p,
                  ca.vertcat(*rates), {"force": force}, initial, optional=("velocity",), damper=True)


def bingham(measured_velocity: bool = True) -> System:
    """Bingham damper with a smoothed Coulomb term; state u (V, filtered voltage)."""
    d, r, p, P = _damper_symbols(BINGHAM)
    x = symbols("x", ("u",))
    u = x[0]
    force = bingham_force(velocity_of(d, r, measured_velocity), u, P["c0_a"], P["c0_b"], P["fc_a"], P["fc_b"],
                          P["v_ref"], P["f0"])

    def initial(d0, r0):
        return np.array([d0[2]])

    return System("bingham", ("u",), DAMPER_INPUTS, BINGHAM, x, d, r, p, coil_rate(u, d[2], P["eta"]),
                  {"force": force}, initial, optional=("velocity",), damper=True)


COMPONENTS = {"mr_damper": mr_damper, "bingham": bingham}


def vehicle(kind: str) -> System:
    """A vehicle model of :mod:`susopt.models` with measured road and actuator inputs."""
    model = build_vehicle(kind)
    roads = [n for n in model.disturbances if "velocity" not in n]
    names = tuple(roads) + tuple(model.inputs)
    d, r = symbols("d", names), symbols("r", names)
    w = []
    for name in model.disturbances:  # road_x and road_velocity_x in the model's order
        if "velocity" in name:
            w.append(r[names.index(name.replace("road_velocity", "road"))])
        else:
            w.append(d[names.index(name)])
    w = ca.vertcat(*w)
    u = ca.vertcat(*[d[names.index(n)] for n in model.inputs])
    rhs = model.f(model.x, u, w, model.p)
    y = model.h(model.x, u, w, model.p)
    outputs = {n: y[i] for i, n in enumerate(model.output_names)}
    x0 = model.initial_state.copy()
    return System(kind, model.states, names, model.params, model.x, d, r, model.p, rhs, outputs,
                  lambda d0, r0: x0.copy(), optional=tuple(model.inputs))


KINDS = (*COMPONENTS, *(k for k in VEHICLES if k != "sdof"))


def build(kind: str, measured_velocity: bool = True) -> System:
    """The system ``kind`` (a damper component or a vehicle model)."""
    if kind in COMPONENTS:
        return COMPONENTS[kind](measured_velocity)
    return vehicle(kind)

"""First-order moments of the metrics over a parameter spread, from exact parameter sensitivities.

To first order in the uncertain parameters q (covariance Σ,
:meth:`susopt.analysis.uncertainty.Population.covariance`) a metric m has
mean m(q̄) and standard deviation σ = sqrt(gᵀ Σ g), g = dm/dq at the design.

**Exact sensitivities.** :func:`sensitivity_model` appends S = dx/dq to the
model's states, dS/dt = ∂f/∂x S + ∂f/∂p ∂p/∂q (p the parameter vector with
its derived entries, ∂p/∂q through the static equilibrium), and the outputs
dy/dq = ∂h/∂x S + ∂h/∂p ∂p/∂q (named ``<output>|<parameter>``). An explicit
Runge–Kutta step of this system is the derivative of the same step of the
model (the stages of S are the stages' derivatives), so dy/dq is exact for
the discrete rollout.

**The metrics' gradients** (:func:`moments`):

- peak, max_k g(y_k) (g = abs, y or −y; the worst output of the role): by
  Danskin's theorem the peak moves with its argmax sample k*, g = g'(y_k*)
  dy_k*/dq (|g'| = 1);
- RMS, sqrt(mean y²): g = Σ_k y_k dy_k/dq / (M rms); the Wk-weighted RMS the
  same on the filtered output and its filtered derivatives (the filter is linear);
- stationary (ISO 8608 road, linear model): sqrt(var) with d var/dq by
  automatic differentiation of the Lyapunov solution.

Settling time and the other non-smooth metrics have no first-order moment
(their value jumps between lobes of the response): they are left out.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..metrics import registry as _metrics
from ..models.base import Model

SEPARATOR = "|"
"""Between an output's name and a parameter's in the name of a sensitivity output (``travel|sprung_mass``)."""
SMOOTH = ("epigraph", "smooth", "variance")
"""The NLP forms of the metrics that have a first-order moment (peak, RMS, stationary)."""


def sensitivity_model(model: Model, names) -> Model:
    """``model`` with the sensitivities S = dx/dq of the parameters ``names``
    appended to its states and dy/dq to its outputs (``<output>|<parameter>``);
    the same parameters, roles and road (module doc)."""
    q = [model.param_names.index(n) for n in names]
    nx, nq = model.x.numel(), len(q)
    S = ca.SX.sym("S", nx, nq)
    dp = ca.jacobian(model.complete(model.p), model.p)[:, q]  # dp/dq through the static equilibrium

    def derivative(expr):
        return ca.mtimes(ca.jacobian(expr, model.x), S) + ca.mtimes(ca.jacobian(expr, model.p), dp)

    outputs = dict(model.outputs)
    for name, expr in model.outputs.items():
        dy = derivative(expr)
        outputs.update({f"{name}{SEPARATOR}{n}": dy[:, j] for j, n in enumerate(names)})
    states = model.states + tuple(f"{s}{SEPARATOR}{n}" for n in names for s in model.states)
    return Model(f"{model.kind}_d{nq}", states, model.inputs, model.disturbances, model.params,
                 ca.vertcat(model.x, ca.vec(S)), model.u, model.w, model.p,
                 ca.vertcat(model.rhs, ca.vec(derivative(model.rhs))), outputs, model.roles,
                 model.excitation_samples, np.concatenate([model.initial_state, np.zeros(nx * nq)]),
                 model.description, model.static, model.nonlinear)


def has_moment(metric: str) -> bool:
    """Whether ``metric`` has a first-order moment (module doc)."""
    return _metrics.REGISTRY[metric].formula.nlp in SMOOTH


def moments(simulation, population, design: dict, metrics) -> dict:
    """Metric -> {"mean": its value at the population's centre at ``design``
    (a full parameter dict; the centre: the design's values, identified
    estimates, mid-ranges), "std": its first-order standard deviation} over
    ``population`` for the metrics of ``metrics`` that have one;
    ``simulation``: the grid, road and integrator (of the plain model). One
    simulation of :func:`sensitivity_model`."""
    from ..sim.simulation import Simulation
    names = population.names
    design = {**design, **dict(zip(names, map(float, population.centre(design))))}
    model = sensitivity_model(simulation.model, names)
    sim = Simulation(model, simulation.excitation, simulation.t_end, simulation.dt, simulation.method, compile=False)
    trajectory = sim.run(design)
    cov = population.covariance(design)
    out = {}
    for key in metrics:
        if not has_moment(key):
            continue
        metric = _metrics.REGISTRY[key]
        if metric.formula.nlp == "variance":
            value, grad = _stationary(simulation, key, names, design)
        else:
            value, grad = max((_gradient(metric, trajectory, name, names) for name in model.roles[metric.role]),
                              key=lambda pair: pair[0])
        out[key] = {"mean": float(value), "std": float(np.sqrt(grad @ cov @ grad))}
    return out


def _gradient(metric, trajectory, name: str, names):
    """(value, d value/dq) of a peak or RMS ``metric`` of the output ``name``."""
    form = metric.formula
    y = trajectory.output(name)
    G = np.vstack([trajectory.output(f"{name}{SEPARATOR}{n}") for n in names])
    if form.signal == "wk":
        from ..excitation.comfort import weight
        dt = trajectory.simulation.dt
        y, G = weight(y, dt), weight(G, dt, axis=-1)
    if form.nlp == "epigraph":
        g = form.of.numpy(y)
        k = int(np.argmax(g))
        step = 1e-6 * max(abs(y[k]), 1e-300)
        slope = (form.of.numpy(np.array(y[k] + step)) - form.of.numpy(np.array(y[k] - step))) / (2 * step)
        return max(float(g[k]), 0.0), float(np.round(slope)) * G[:, k]
    rms = float(np.sqrt(np.mean(y ** 2)))
    return rms, G @ y / (len(y) * rms) if rms > 0 else np.zeros(len(names))


def _stationary(simulation, key: str, names, design: dict):
    """(value, d value/dq) of a stationary metric: the worst output's sqrt(var)."""
    from . import stationary
    model = simulation.model
    var = stationary.variance_function(model, simulation.excitation, [key])
    p = ca.MX.sym("p", model.p.numel())
    q = [model.param_names.index(n) for n in names]
    v = var(p)
    values, jac = ca.Function("stationary_moments", [p], [v, ca.jacobian(v, p)[:, q]])(model.param_vector(design))
    values, jac = np.array(values).ravel(), np.array(jac)
    i = int(np.argmax(values))
    rms = float(np.sqrt(values[i]))
    return rms, jac[i] / (2 * rms)

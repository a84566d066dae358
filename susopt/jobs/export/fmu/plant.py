"""The plant FMU of a config: its model, parameters, integrator and step.

Variables (value references in this order):

- every model parameter as a ``parameter`` named as in the config
  (``sprung_mass``, ``damper.rebound_scale``, …), start value the config's;
  ``tunable`` unless the static equilibrium depends on it (the derived
  parameters are fixed after initialization, so changing such a parameter
  needs a restart: ``fixed``);
- the derived parameters (``static.*``, the static equilibrium of the
  nonlinear models) as ``calculatedParameter``, recomputed in C from the
  others whenever one of them is set;
- the initial state as ``fixed`` parameters ``initial.<state>``;
- inputs: the actuator forces (``force``, ``force_front``, …, N) and the
  road under each wheel (``road_height``/``road_rate``, ``_front``/``_rear``,
  ``_fl``/``_fr``/``_rl``/``_rr``; :func:`susopt.jobs.export.fmu.names.input_name`);
- outputs: every named model output (and any state not among them), with
  their direct dependencies on the inputs; the outputs that are an input
  (``force``) are that input variable.

``doStep`` integrates with the config's method and dt (``c/plant.c``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ....models.base import PLAUSIBLE
from ....sim.integrate import step_function
from .build import FMUSpec, work_sizes
from .description import Variable
from .names import input_name, output_unit, plain_unit

K_PARAM, K_DERIVED, K_INITIAL, K_INPUT, K_OUTPUT = range(5)
"""Kind codes of ``c/plant.c``."""

DISTURBANCE_UNITS = {"road_height": "m", "road_rate": "m/s"}


def _label(name: str) -> str:
    return name.replace("_", " ").replace(".", ": ")


def derived_indices(model) -> list[int]:
    """Positions of the derived parameters (the static equilibrium) in the parameter vector."""
    return [i for i, q in enumerate(model.params) if q.minimum == "derived"]


def derived_expression(model):
    """The derived parameters as SX expressions of the parameter vector (``Model.complete``)."""
    return model.complete(model.p)[derived_indices(model)]


def static_dependencies(model) -> set[str]:
    """Names of the parameters the derived ones (the static equilibrium) depend on."""
    if not derived_indices(model):
        return set()
    sparsity = ca.jacobian(derived_expression(model), model.p).sparsity()
    columns = {j for j in range(sparsity.size2()) if sparsity.colind()[j + 1] > sparsity.colind()[j]}
    return {model.param_names[j] for j in columns}


def _parameter(q, value: float, fixed: bool, note: str = "") -> Variable:
    limit = PLAUSIBLE.get(q.unit, np.inf)
    low = 0.0 if q.minimum in ("positive", "nonnegative") else -limit
    restart = " (fixed: the static equilibrium depends on it)" if fixed else ""
    return Variable(q.name, "parameter", "fixed" if fixed else "tunable", q.description + note + restart,
                    plain_unit(q.unit), float(value), "exact", low, limit, q.minimum == "positive")


def _disturbance_unit(name: str) -> str:
    """m for a road height, m/s for its rate, N for an sdof forcing."""
    return next((unit for base, unit in DISTURBANCE_UNITS.items() if name.startswith(base)), "N")


def plant_spec(model, params: dict, method: str, dt: float, t_end: float, name: str, description: str,
               inputs: tuple[tuple[str, str, str], ...] | None = None, notes: dict | None = None) -> FMUSpec:
    """The :class:`FMUSpec` of the plant ``model`` at parameter values ``params``
    (name -> value), integrated by ``method`` at ``dt`` (s). ``inputs``: the
    FMU names, units and descriptions of the model's actuator inputs
    (default: forces in N); ``notes``: parameter name -> text added to its
    description."""
    notes = notes or {}
    inputs = inputs or tuple((n, "N", f"{_label(n)}: actuator force (positive pushes the body up and the "
                              "wheel down)") for n in model.inputs)
    p_values = model.complete(np.array([float(params.get(q.name, q.default)) for q in model.params]))
    fixed = static_dependencies(model)
    variables, codes = [], []
    derived = derived_indices(model)
    for i, q in enumerate(model.params):
        if i in derived:
            variables.append(Variable(q.name, "calculatedParameter", "fixed", q.description, plain_unit(q.unit),
                                      initial="calculated"))
            codes.append((K_DERIVED, i))
        else:
            variables.append(_parameter(q, p_values[i], q.name in fixed, notes.get(q.name, "")))
            codes.append((K_PARAM, i))
    for i, state in enumerate(model.states):
        variables.append(Variable(f"initial.{state}", "parameter", "fixed", f"initial {_label(state)}",
                                  plain_unit(output_unit(state)), float(model.initial_state[i]), "exact"))
        codes.append((K_INITIAL, i))
    input_names = [n for n, _, _ in inputs] + [input_name(d) for d in model.disturbances]
    for j, (n, unit, text) in enumerate(inputs):
        variables.append(Variable(n, "input", "continuous", text, plain_unit(unit), 0.0))
        codes.append((K_INPUT, j))
    for j, d in enumerate(model.disturbances):
        n = input_name(d)
        what = "road height under the wheel" if "height" in n else "rate of the road height" if "rate" in n \
            else "external force"
        variables.append(Variable(n, "input", "continuous", f"{what} ({_label(d)})",
                                  _disturbance_unit(n), 0.0))
        codes.append((K_INPUT, len(inputs) + j))
    y, names = _outputs(model, set(input_names))
    knowns = ca.vertcat(model.u, model.w)
    sparsity = ca.jacobian(y, knowns).sparsity()
    for i, n in enumerate(names):
        depends = tuple(input_names[j] for j in _row(sparsity, i))
        variables.append(Variable(n, "output", "continuous", _label(n), plain_unit(output_unit(n)),
                                  initial="calculated", depends=depends))
        codes.append((K_OUTPUT, i))
    functions = _functions(model, y, method)
    defines = {"DT": float(dt), "N_X": model.x.numel(), "N_U": model.u.numel(), "N_W": model.w.numel(),
               "N_P": model.p.numel(), "N_Y": y.numel(), "N_IN": model.u.numel() + model.w.numel(),
               "N_DERIVED": len(derived), "N_DERIVED_ARRAY": max(len(derived), 1), **work_sizes(functions)}
    arrays = {"P_START": ("double", list(p_values)), "X0_START": ("double", list(model.initial_state)),
              "DERIVED": ("int", derived)}
    return FMUSpec(name, description, "plant", variables, codes, functions, defines, arrays,
                {"startTime": 0.0, "stopTime": float(t_end), "stepSize": float(dt)},
                COSIMULATION_PLANT)


def _row(sparsity, i: int) -> list[int]:
    """Column indices of the structural nonzeros of row ``i``."""
    rows, cols = sparsity.get_triplet()
    return sorted(c for r, c in zip(rows, cols) if r == i)


def _outputs(model, inputs: set[str]):
    """Output expression and names: the named outputs, then any state not
    among them; an output named as an input (``force``: the input itself) is
    the input variable."""
    names = [n for n in model.output_names if n not in inputs]
    exprs = [model.outputs[n] for n in names]
    states = [s for s in model.states if s not in model.outputs]
    exprs += [model.x[model.states.index(s)] for s in states]
    return ca.vertcat(*exprs), names + states


def _functions(model, y, method: str) -> list[ca.Function]:
    """``susopt_step`` (x, u, w at the stage times, p, h) -> x_next (susopt's
    own step), ``susopt_outputs`` (x, u, w, p) -> y and, for nonlinear
    models, ``susopt_static`` p -> the derived parameters."""
    step = step_function(model, method)
    args = step.sx_in()
    out = [ca.Function("susopt_step", args, step.call(args)),
           ca.Function("susopt_outputs", [model.x, model.u, model.w, model.p], [y])]
    if derived_indices(model):
        out.append(ca.Function("susopt_static", [model.p], [derived_expression(model)]))
    return out


COSIMULATION_PLANT = {
    "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
    "canInterpolateInputs": "true", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
    "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}
"""``<CoSimulation>`` attributes of the plant FMU."""


def from_config(config, name: str | None = None) -> FMUSpec:
    """The plant FMU of a loaded config (its model, parameters, method, dt)."""
    model = config.model
    return plant_spec(model, config.params, config.method, config.dt, config.t_end, name or config.name,
                      f"{model.description} (susopt, {config.method.upper()} at dt = {config.dt:g} s)")

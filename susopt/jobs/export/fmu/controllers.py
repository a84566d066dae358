"""Controller FMUs of a config's ``[controllers.NAME]``, and the plant their
semi-active devices need.

- A controller with a symbolic law (passive, skyhook, groundhook, hybrid, MR
  damper, LQR, sliding mode; ``c/law.c``): inputs the measured plant state
  (named as the plant FMU's state outputs) and, where the law uses it, the
  road under each wheel; outputs ``force`` per actuator and, for semi-active
  devices, ``command`` (the damping coefficient in N s/m or the coil current
  in A); the law's gains are tunable parameters (``K[i,j]`` for a gain matrix).
- An MPC (``c/mpc.c``): inputs its measurements (its estimator's sensors,
  named as the plant FMU's outputs, or the full state) and the road preview
  (``road_height``, ``road_rate`` at this sample and ``preview.road_height[k]``
  … k samples ahead); output the force applied over the coming sample (the
  command computed ``delay`` samples earlier, saturated). Its C is the C of
  ``susopt export --controller`` (:func:`susopt.jobs.export.result.write_c`).
- A semi-active device acts at the plant's own rate (its force −c·v uses the
  stroke velocity at every integration stage), so it belongs to the plant:
  for such a controller the export also writes ``<config name>_<controller>``,
  the plant with the device inside, whose inputs are the commands and whose
  replaced passive dampers are 0 (as in ``susopt control``).

The sample time is the communication step (``c/sampled.h``).
"""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from ....errors import ConfigError, hint
from .build import FMUSpec, work_sizes
from .description import Variable
from .names import input_name, output_unit, plain_unit
from .plant import plant_spec

K_THETA, K_MEASURED, K_ROAD, K_FORCE, K_COMMAND = range(5)
"""Kind codes of ``c/law.c``."""
M_MEASURED, M_ROAD, M_FORCE = range(3)
"""Kind codes of ``c/mpc.c``."""

GAIN_BOUNDS = {"sky_gain": (0.0, np.inf, False), "ground_gain": (0.0, np.inf, False), "alpha": (0.0, 1.0, False),
               "k1": (0.0, np.inf, True), "k2": (0.0, np.inf, True)}
"""Admissible range (low, high, strict low) of the law parameters, as their config keys check them."""

STATE_GAIN_UNITS = {"m": "N/m", "m/s": "N s/m", "rad": "N/rad", "rad/s": "N s/rad"}
"""Unit of a state-feedback gain by the unit of its state."""

COSIMULATION_CONTROLLER = {
    "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
    "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
    "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}
"""``<CoSimulation>`` attributes of the controller FMUs."""


def specs(config, name: str) -> list[FMUSpec]:
    """The FMUs of the controller ``name`` of ``config``: the controller, and
    for a semi-active device its plant."""
    from ....controllers import MPC, ClosedLoop, section
    controllers = {c.name: c for c in section(config)}
    if name not in controllers:
        raise ConfigError(config.path, "controllers", f"--controller {name!r} names no controller of the "
                          "config" + hint(name or "", controllers))
    ctrl = controllers[name]
    loop = ClosedLoop(ctrl, config.simulation(compile=False), config.params)  # binds the controller
    out = [mpc_spec(ctrl, loop, config) if isinstance(ctrl, MPC) else law_spec(ctrl, loop, config)]
    if ctrl.actuator.semi_active:
        out.append(device_plant_spec(ctrl, loop, config))
    return out


def _command_name(force: str) -> str:
    return "command" + force.removeprefix("force")


def _label(name: str) -> str:
    return name.replace("_", " ")


def _outputs(ctrl, model, depends) -> tuple[list[Variable], list[tuple[int, int]]]:
    """The force (and command) outputs of a controller FMU."""
    variables, codes = [], []
    for i, n in enumerate(model.inputs):
        variables.append(Variable(n, "output", "discrete", f"{_label(n)}: actuator force (positive pushes the "
                                  "body up and the wheel down), held between samples", "N", initial="calculated",
                                  depends=depends))
        codes.append((K_FORCE, i))
    if ctrl.actuator.semi_active:
        for i, n in enumerate(model.inputs):
            variables.append(Variable(_command_name(n), "output", "discrete",
                                      f"command of the {ctrl.kind} device ({ctrl.actuator.command_unit}), the "
                                      f"input {_command_name(n)} of its plant", plain_unit(ctrl.actuator.command_unit),
                                      initial="calculated", depends=depends))
            codes.append((K_COMMAND, i))
    return variables, codes


def _gain_units() -> dict[str, str]:
    """Unit of every law parameter the controller kinds register as tunable."""
    from ....controllers import KINDS
    return {param: unit for kind in KINDS.values() for param, unit in kind.tunable.values()}


def _theta_variables(ctrl, model) -> tuple[list[Variable], list[tuple[int, int]]]:
    """The law's tunable parameters: scalars by name, matrices as ``NAME[i,j]`` (1-based)."""
    units = _gain_units()
    theta = ctrl.theta()
    variables, codes = [], []
    for name, (where, shape) in ctrl.theta_layout().items():
        rows = shape[0] if len(shape) == 2 else 1
        for k in range(where.start, where.stop):
            offset = k - where.start
            if len(shape) == 2:
                i, j = offset % rows, offset // rows
                label = f"{name}[{i + 1},{j + 1}]"
                unit = STATE_GAIN_UNITS[output_unit(model.states[j])]
                text = f"gain from {_label(model.states[j])} to {_label(model.inputs[i])}"
                low, high, strict = -np.inf, np.inf, False
            else:
                label, unit = name, units[name]
                text = f"{_label(name)} of the {ctrl.kind} law"
                low, high, strict = GAIN_BOUNDS.get(name, (-np.inf, np.inf, False))
            variables.append(Variable(label, "parameter", "tunable", text + " (applies from the next sample)",
                                      plain_unit(unit), float(theta[k]), "exact", low, high, strict))
            codes.append((K_THETA, k))
    return variables, codes


def _measured(names, kind_code: int) -> tuple[list[Variable], list[tuple[int, int]]]:
    variables = [Variable(n, "input", "continuous", f"measured {_label(n)}", plain_unit(output_unit(n)), 0.0)
                 for n in names]
    return variables, [(kind_code, i) for i in range(len(names))]


def _road(model, count: int, kind_code: int, first: int, dt: float):
    """Road inputs at this sample and ``count - 1`` samples ahead."""
    variables, codes = [], []
    for i in range(count):
        for j, d in enumerate(model.disturbances):
            n = input_name(d)
            unit = "m/s" if n.startswith("road_rate") else "m"
            label, when = (n, "at this sample") if i == 0 else (f"preview.{n}[{i}]", f"{i} samples "
                                                               f"({i * dt:g} s) ahead")
            variables.append(Variable(label, "input", "continuous", f"{_label(n)} {when}", unit, 0.0))
            codes.append((kind_code, first + i * len(model.disturbances) + j))
    return variables, codes


def law_spec(ctrl, loop, config) -> FMUSpec:
    """The FMU of a controller with a symbolic law (module doc)."""
    plant = loop.plant
    model = plant.model
    law, start = ctrl.law(), ctrl.start()
    nx, nw, nu = model.x.numel(), model.w.numel(), plant.n_u
    xc, x, w, theta = (ca.SX.sym(n, law.size1_in(i)) for i, n in enumerate(("xc", "x", "w", "theta")))
    uses_road = ca.depends_on(ca.vertcat(*law.call([xc, x, w, theta])), w)
    cmd = ca.SX.sym("cmd", nu)
    velocity = ca.substitute(ca.substitute(plant.stroke_velocity, model.p, ca.DM(plant.p)), model.x, x)
    functions = [ca.Function("susopt_law", [xc, x, w, theta], law.call([xc, x, w, theta])),
                 ca.Function("susopt_start", [x], start.call([x])),
                 ca.Function("susopt_actuator", [cmd, x], [ctrl.actuator.force(cmd, velocity)])]
    variables, codes = _theta_variables(ctrl, model)
    more = [_measured(model.states, K_MEASURED)]
    if uses_road:
        more.append(_road(model, 1, K_ROAD, nx, ctrl.dt))
    for v, c in more:
        variables += v
        codes += c
    inputs = tuple(v.name for v in variables if v.causality == "input")
    v, c = _outputs(ctrl, model, inputs)
    n_theta = ctrl.theta().size
    defines = {"DT": float(ctrl.dt), "N_X": nx, "N_W": nw, "N_W_ARRAY": max(nw, 1), "N_U": nu,
               "N_ROAD_INPUTS": nw if uses_road else 0, "N_IN": nx + (nw if uses_road else 0),
               "N_THETA_ARRAY": max(n_theta, 1), "N_XC_ARRAY": max(ctrl.n_state, 1), **work_sizes(functions)}
    return FMUSpec(ctrl.name, _description(ctrl), "law", variables + v, codes + c, functions, defines,
                {"THETA_START": ("double", list(ctrl.theta()))}, _experiment(ctrl, config), COSIMULATION_CONTROLLER)


def _description(ctrl) -> str:
    device = "semi-active" if ctrl.actuator.semi_active else "active"
    return f"{ctrl.kind} controller {ctrl.name!r} ({device}), sampled every {ctrl.dt:g} s (susopt)"


def _experiment(ctrl, config) -> dict:
    return {"startTime": 0.0, "stopTime": float(config.t_end), "stepSize": float(ctrl.dt)}


def mpc_spec(ctrl, loop, config) -> FMUSpec:
    """The FMU of an MPC (module doc)."""
    from ..result import write_c
    model = loop.plant.model
    measured = list(ctrl.sensors) or list(model.states)
    variables, codes = _measured(measured, M_MEASURED)
    v, c = _road(model, ctrl.n_road, M_ROAD, len(measured), ctrl.dt)
    variables, codes = variables + v, codes + c
    nu = ctrl.layout["nu"]
    delayed = ctrl.delay > 0  # the force applied now was computed earlier: no direct feedthrough
    depends = () if delayed else tuple(x.name for x in variables)
    for i, n in enumerate(model.inputs):
        variables.append(Variable(n, "output", "discrete", f"{_label(n)}: actuator force applied until the next "
                                  f"sample (computed {ctrl.delay} samples earlier)", "N", initial="calculated",
                                  depends=depends))
        codes.append((M_FORCE, i))
    commands = ca.SX.sym("command", nu)
    force = ca.Function("susopt_force", [commands], [ctrl.actuator.force(commands, ca.SX.zeros(nu))])
    n_road = ctrl.discrete.L0.shape[1] * ctrl.n_road
    n_est = ctrl.post.size1_in(2)
    defines = {"DT": float(ctrl.dt), "DELAY": ctrl.delay, "COMMANDS": ctrl.state_layout["estimate"]
               + ctrl.state_layout["road"], "N_MEAS": len(measured), "N_IN": len(measured) + n_road, "N_U": nu,
               "N_S_ARRAY": max(ctrl.n_state, 1), "N_E_ARRAY": max(n_est, 1), "N_QPX": ctrl.qp["A"].shape[1],
               "N_QPC": ctrl.qp["A"].shape[0], **work_sizes([ctrl.pre, ctrl.post, ctrl.shift, force])}

    def extra(folder: Path) -> list[str]:
        return _osqp_sources(ctrl, folder, write_c)

    return FMUSpec(ctrl.name, _description(ctrl) + f", horizon {ctrl.N}, delay {ctrl.delay}", "mpc", variables,
                codes, [force], defines, {}, _experiment(ctrl, config), COSIMULATION_CONTROLLER, extra)


_GLOBAL = re.compile(r"^[A-Za-z_]\w*\s+([A-Za-z_]\w*)\s*(?:\[\s*\d+\s*\])?\s*[=;]", re.M)
"""A file-scope definition of OSQP's generated workspace.c (``OSQPFloat work_x_val[274] = {``)."""


def _osqp_sources(ctrl, folder: Path, write_c) -> list[str]:
    """The MPC's C (:func:`susopt.jobs.export.result.write_c`) flattened into
    ``folder`` (``workspace.c`` as ``workspace.inc``, included by ``mpc.c``),
    and ``osqp_globals.h``: every global of the workspace with its size, which
    an instance saves and restores. Returns the C files to compile."""
    with tempfile.TemporaryDirectory() as tmp:
        write_c(ctrl, Path(tmp), export_symbols=False)
        root = Path(tmp, "osqp")
        headers = [*root.glob("inc/*/*.h"), root / "osqp_configure.h", root / "workspace.h",
                   Path(tmp, "controller_fns.h")]
        sources = [*sorted(root.glob("src/*.c")), Path(tmp, "controller_fns.c")]
        names = [p.name for p in headers + sources] + ["workspace.inc"]
        if len(set(names)) != len(names):
            raise RuntimeError("OSQP's generated sources have clashing file names")
        for item in headers + sources:
            shutil.copy(item, folder / item.name)
        workspace = (root / "workspace.c").read_text()
    (folder / "workspace.inc").write_text(workspace)
    entries = [f"  {{(void*)&{n}, sizeof({n})}}," for n in _GLOBAL.findall(workspace)]
    (folder / "osqp_globals.h").write_text(
        "/* Every global of OSQP's generated workspace (workspace.inc) and its size (written by susopt). */\n"
        "static const struct { void* p; size_t n; } OSQP_GLOBALS[] = {\n" + "\n".join(entries) + "\n};\n"
        "#define N_OSQP_GLOBALS (sizeof(OSQP_GLOBALS) / sizeof(OSQP_GLOBALS[0]))\n")
    return [p.name for p in sources]


def device_plant_spec(ctrl, loop, config) -> FMUSpec:
    """The plant with the semi-active device of ``ctrl`` inside (module doc)."""
    model, plant = loop.commanded_model, loop.plant
    unit = ctrl.actuator.command_unit
    inputs = tuple((_command_name(n), unit, f"command of the {ctrl.name} device ({unit}): the controller's "
                    f"{_command_name(n)}") for n in model.inputs)
    notes = {r: f" (0 in this plant: the {ctrl.name} device replaces it)" for r in ctrl.replaces}
    return plant_spec(model, plant.params, config.method, config.dt, config.t_end, f"{config.name}_{ctrl.name}",
                      f"{model.description}, with the {ctrl.kind} device of the controller {ctrl.name!r} "
                      f"(susopt, {config.method.upper()} at dt = {config.dt:g} s)", inputs, notes)

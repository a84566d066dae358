"""`susopt export --fmu`: FMI 2.0 co-simulation FMUs checked by FMPy, a tool not written here.

What is compared:

- plant FMUs: FMPy's ``simulate_fmu`` runs the FMU with a communication step of
  one dt over the config's road, given as an input table (the road at every
  communication point) plus, for each step, the road's first and second time
  derivatives, those of the quadratic through the road at t, t + dt/2 and
  t + dt⁻, the samples susopt's RK4 takes (an FMI master that can interpolate
  inputs passes them with ``fmi2SetRealInputDerivatives``). Every output FMPy
  records at t_k equals ``susopt simulate``'s at t_k to 1e-9 of the output's
  largest magnitude. Without derivatives the FMU holds the road over the
  step, and then equals susopt's own rollout fed the held road;
- controller FMUs: a plain FMPy co-simulation loop (plant FMU stepped every dt,
  controller FMU every sample with its measurement read from the plant FMU
  and, for the MPC, the noise susopt's closed loop adds) equals
  ``susopt control`` (the plant outputs on the whole grid and the commands)
  to 1e-6.
"""

import re
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import susopt
from susopt.controllers import ClosedLoop, section
from susopt.jobs.control import closed_loops
from susopt.jobs.export.fmu.build import platform_folder
from susopt.jobs.export.fmu.names import input_name
from susopt.sim.compile import compiler

QUARTER = """
name = "qc"
[model]
kind = "quarter_car"
[model.params]
sprung_mass = 320.0
damping = 1400.0
tire_damping = 150.0
[road]
kind = "bump"
height = 0.05
start = 0.1
[simulation]
t_end = 1.0
dt = 0.001
"""

HALF = """
name = "hc"
[model]
kind = "half_car"
[model.params]
sprung_mass = 1100.0
front_spring_stiffness = 30000.0
rear_tire_damping = 200.0
[road]
kind = "bump"
height = 0.02
speed = 15.0
start = 0.05
[simulation]
t_end = 1.0
dt = 0.001
"""

FULL = """
name = "fc"
[model]
kind = "full_car"
[model.params]
roll_inertia = 1400.0
front_anti_roll_stiffness = 20000.0
seat_y = 0.3
[road]
kind = "iso8608"
class = "C"
seed = 3
speed = 20.0
tracks = "independent"
[simulation]
t_end = 1.0
dt = 0.001
"""

SDOF = """
name = "oscillator"
[model]
kind = "sdof"
[model.params]
mass = 2.0
stiffness = 35.0
[model.initial]
displacement = 0.05
[forcing]
kind = "sine"
amplitude = 1.5
frequency = 2.0
[simulation]
t_end = 2.0
dt = 0.001
"""

CONTROL = """
name = "qcc"
[model]
kind = "quarter_car"
[model.params]
sprung_mass = 330.0
[road]
kind = "bump"
height = 0.05
start = 0.1
[simulation]
t_end = 0.8
dt = 0.001
[controllers]
force_limit = 2500.0
[controllers.passive]
[controllers.skyhook]
gain = 6000.0
[controllers.skyhook_on_off]
kind = "skyhook"
mode = "on_off"
[controllers.groundhook]
semi_active = false
gain = 2000.0
[controllers.hybrid]
alpha = 0.7
[controllers.mr_damper]
sky_gain = 6000.0
[controllers.lqr]
dt = 0.01
[controllers.smc]
sky_gain = 6000.0
"""

HALF_CONTROL = HALF.replace('name = "hc"', 'name = "hcc"') + """
[controllers.lqr]
dt = 0.005
[controllers.skyhook]
gain = 8000.0
"""

MPC = """
name = "qcm"
[model]
kind = "quarter_car"
[model.params]
sprung_mass = 350.0
[road]
kind = "bump"
height = 0.05
start = 0.1
[simulation]
t_end = 0.6
dt = 0.001
[controllers.mpc]
horizon = 30
delay = 1
[controllers.mpc.weights]
body_acceleration = 1.0
suspension_travel = 1.0e4
force = 1.0e-6
force_rate = 1.0e-9
[controllers.mpc.constraints]
force = 2000.0
force_rate = 1.0e5
suspension_travel = 0.07
[controllers.mpc.estimator]
sensors = ["body_acceleration", "suspension_travel"]
noise = { body_acceleration = 0.05, suspension_travel = 0.0005 }
seed = 1
"""

_BUILT = {}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """``fmus(config, controller=None) -> (loaded config, {name: path})``, each export built once."""
    folder = tmp_path_factory.mktemp("fmus")

    def get(source, controller=None):
        key = (source, controller)
        if key not in _BUILT:
            path = folder / f"case{len(_BUILT)}.toml"
            if source.endswith(".toml"):
                shutil.copy(source, path)
            else:
                path.write_text(source)
            config = susopt.load(path)
            result = susopt.export(config, controller, fmu=True)
            out = result.save(folder / f"out{len(_BUILT)}")
            _BUILT[key] = (config, {name: out / f"{name}.fmu" for name in result.fmus})
        return _BUILT[key]

    return get


def road_derivatives(W, nw, dt):
    """First and second time derivatives of the quadratic through the stage
    samples w(t), w(t + dt/2), w(t + dt⁻) of every step (n_w × N each)."""
    w0, wm, w1 = W[:nw], W[nw:2 * nw], W[2 * nw:]
    return (4 * wm - 3 * w0 - w1) / dt, 4 * (w0 - 2 * wm + w1) / dt ** 2


class FMU2Interpolating(FMU2Slave):
    """FMPy's co-simulation slave driven by a master that also passes the
    road's time derivatives over each communication step (FMI 2.0
    ``canInterpolateInputs``). FMPy only loads an ``FMU2*`` class's functions."""

    def set_road(self, vrs, d1, d2, dt):
        self.road = (list(vrs) * 2, [1] * len(vrs) + [2] * len(vrs), d1, d2, dt)

    def doStep(self, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint=True):
        vrs, order, d1, d2, dt = self.road
        k = round(currentCommunicationPoint / dt)
        self.setRealInputDerivatives(vrs, order, [*d1[:, k], *d2[:, k]])
        return super().doStep(currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)


def slave(path, cls=FMU2Slave, name="instance", initialize=True):
    """(FMPy slave of the FMU at ``path``, instantiated; name -> value reference; model description)."""
    md = read_model_description(path)
    fmu = cls(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName=name)
    fmu.instantiate()
    if initialize:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, md


def names(md, causality):
    return [v.name for v in md.modelVariables if v.causality == causality]


def road_table(config, sim, md, held_steps=1):
    """The input table of ``simulate_fmu``: the road at every communication
    point (every ``held_steps`` dt), the actuator forces zero."""
    model = config.model
    nw = model.w.numel()
    t = sim.t[:-1:held_steps]
    W = sim.disturbance(config.params)[:nw, ::held_steps]
    table = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names(md, "input")])
    table["time"] = t
    for i, d in enumerate(model.disturbances):
        table[input_name(d)] = W[i]
    return table


def relative_error(a, b):
    return float(np.abs(np.asarray(a) - b).max() / max(np.abs(b).max(), 1e-300))


# -- plant FMUs ---------------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore:settling_time")
@pytest.mark.parametrize("source", [QUARTER, HALF, FULL, SDOF, "configs/bmw_e90_front_corner.toml"],
                         ids=["quarter_car", "half_car", "full_car", "sdof", "bmw_e90_corner"])
def test_plant_fmu_equals_susopt_simulate(fmus, source):
    config, paths = fmus(source)
    path = paths[config.name]
    assert validate_fmu(str(path)) == []
    reference = susopt.simulate(config).trajectory
    sim, model = reference.simulation, config.model
    fmu, vr, md = slave(path, FMU2Interpolating, initialize=False)
    W = sim.disturbance(config.params)
    fmu.set_road([vr[input_name(d)] for d in model.disturbances], *road_derivatives(W, model.w.numel(), config.dt),
                 config.dt)
    outputs = names(md, "output")
    result = simulate_fmu(str(path), fmu_instance=fmu, fmi_type="CoSimulation", input=road_table(config, sim, md),
                          output=outputs, output_interval=config.dt, stop_time=sim.t[-1])
    assert np.allclose(result["time"], sim.t, rtol=0, atol=1e-12)
    errors = {n: relative_error(result[n], reference.output(n)) for n in outputs}
    assert max(errors.values()) <= 1e-9, errors
    assert set(outputs) >= set(model.output_names) - set(model.inputs)


def test_plant_parameters_are_the_config_s_and_tunable(fmus):
    config, paths = fmus(QUARTER)
    md = read_model_description(paths["qc"])
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert {n: start[n] for n in config.params} == config.params
    assert all(v.variability == "tunable" for v in md.modelVariables if v.name in config.params)
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["damping"] == "N s/m" and units["body_acceleration"] == "m/s^2" and units["road_rate"] == "m/s"
    # a parameter set through FMI is the one susopt simulates with
    sim = config.simulation()
    values = {**config.params, "damping": 2600.0, "tire_stiffness": 2.1e5}
    reference = sim.run(values)
    fmu, vr, _ = slave(paths["qc"], FMU2Interpolating, initialize=False)
    W = sim.disturbance(values)
    fmu.set_road([vr["road_height"], vr["road_rate"]], *road_derivatives(W, 2, config.dt), config.dt)
    result = simulate_fmu(str(paths["qc"]), fmu_instance=fmu, fmi_type="CoSimulation",
                          input=road_table(config, sim, md), start_values={"damping": 2600.0, "tire_stiffness": 2.1e5},
                          output=["body_displacement", "tire_force"], output_interval=config.dt, stop_time=sim.t[-1])
    assert relative_error(result["body_displacement"], reference.output("body_displacement")) <= 1e-9
    assert relative_error(result["tire_force"], reference.output("tire_force")) <= 1e-9


@pytest.mark.parametrize("held", [1, 5])
def test_plant_holds_the_road_without_derivatives(fmus, held):
    """Plain simulate_fmu (no derivatives, communication step of ``held`` dt):
    the FMU holds the road over each communication step, exactly as susopt's
    own rollout fed that held road."""
    config, paths = fmus(QUARTER)
    sim, model = config.simulation(), config.model
    md = read_model_description(paths["qc"])
    outputs = ["body_displacement", "suspension_travel", "wheel_velocity", "tire_force"]
    result = simulate_fmu(str(paths["qc"]), input=road_table(config, sim, md, held), output=outputs,
                          output_interval=held * config.dt, stop_time=sim.t[-1])
    held_road = np.repeat(sim.disturbance(config.params)[:2, ::held], held, axis=1)[:, :sim.n_steps]
    p = model.param_vector(config.params)
    X, Y = (np.array(v) for v in sim.function(model.initial_state, np.zeros((1, sim.n_steps)),
                                               np.vstack([held_road] * 3), p, config.dt))
    X, Y = X[:, ::held], Y[:, ::held]
    for n in outputs[:3]:  # the state outputs
        assert relative_error(result[n], Y[model.output_index(n)]) <= 1e-9
    # FMPy reads the outputs after each step, before it sets the next input: they see the held road
    road_before = np.hstack([held_road[:, :1], held_road[:, ::held][:, :X.shape[1] - 1]])
    tire = np.array(model.h.map(X.shape[1])(X, np.zeros((1, X.shape[1])), road_before, p))
    assert relative_error(result["tire_force"], tire[model.output_index("tire_force")]) <= 1e-9


def test_nonlinear_plant_recomputes_its_static_equilibrium(fmus):
    config, paths = fmus("configs/bmw_e90_front_corner.toml")
    path = paths[config.name]
    md = read_model_description(path)
    variability = {v.name: (v.causality, v.variability) for v in md.modelVariables}
    assert variability["static.body_displacement"] == ("calculatedParameter", "fixed")
    assert variability["sprung_mass"] == ("parameter", "fixed")  # the static equilibrium depends on it
    assert variability["damper.rebound_scale"] == ("parameter", "tunable")
    fmu, vr, _ = slave(path, initialize=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["sprung_mass"]], [600.0])
    fmu.exitInitializationMode()
    expected = config.model.param_dict({**config.params, "sprung_mass": 600.0})
    got = fmu.getReal([vr["static.body_displacement"], vr["static.wheel_displacement"]])
    assert np.allclose(got, [expected["static.body_displacement"], expected["static.wheel_displacement"]],
                       rtol=1e-12, atol=1e-15)
    for k in range(200):  # no road: the heavier car rests at its own equilibrium
        fmu.doStep(k * config.dt, config.dt)
    assert np.abs(fmu.getReal([vr["body_displacement"], vr["wheel_velocity"]])).max() < 1e-12
    with pytest.raises(FMICallException):  # fixed after initialization
        fmu.setReal([vr["sprung_mass"]], [620.0])


# -- controller FMUs ----------------------------------------------------------------------------
def cosimulate(config, controller, plant_path, controller_path):
    """Plant FMU + controller FMU in a plain FMPy loop, timed as ``susopt
    control``: at a sample instant the controller gets the plant's outputs
    (with the force applied before the instant; the MPC's sensors with the
    seeded noise of the closed loop) and the road, its force or command is
    applied from the instant on. Returns (outputs n_y × (N+1), commands, output names)."""
    sim = config.simulation(compile=False)
    loop = ClosedLoop(controller, sim, config.params)
    model, dt, m, n = config.model, config.dt, loop.m, sim.n_steps
    plant, pvr, pmd = slave(plant_path, name="plant")
    ctrl, cvr, cmd = slave(controller_path, name="controller")
    nw = model.w.numel()
    W = sim.disturbance(loop.plant.params)
    d1, d2 = road_derivatives(W, nw, dt)
    half, Wc = loop.disturbances()
    road = [pvr[input_name(d)] for d in model.disturbances]
    inputs = names(cmd, "input")
    measured = [i for i in inputs if not i.startswith(("road_", "preview."))]
    previews = [i for i in inputs if i not in measured]
    outs = names(cmd, "output")
    applied = [o for o in outs if o.startswith("command")] or outs
    actuators = [i for i in names(pmd, "input") if not i.startswith("road_")]
    outputs = names(pmd, "output")
    sensors = list(getattr(controller, "sensors", ()))
    rng = np.random.default_rng(controller.estimator.seed) if sensors else None
    Y, commands = np.zeros((len(outputs), n + 1)), []
    for k in range(n):
        plant.setReal(road, list(W[:nw, k]))
        plant.setRealInputDerivatives(road * 2, [1] * nw + [2] * nw, [*d1[:, k], *d2[:, k]])
        if k % m == 0:
            j = k // m
            y = np.array(plant.getReal([pvr[i] for i in measured]))
            if sensors:
                y = y + controller.noise * rng.standard_normal(y.size)
            preview = list(Wc[:, j:j + len(previews) // nw].ravel(order="F")) if previews else []
            ctrl.setReal([cvr[i] for i in measured + previews], [*y, *preview])
            u = ctrl.getReal([cvr[o] for o in applied])
            commands.append(ctrl.getReal([cvr[o] for o in outs]))
            ctrl.doStep(j * controller.dt, controller.dt)
            plant.setReal([pvr[a] for a in actuators], u)
        Y[:, k] = plant.getReal([pvr[o] for o in outputs])
        plant.doStep(k * dt, dt)
    plant.setReal(road, list(half[:, 2 * n]))
    Y[:, n] = plant.getReal([pvr[o] for o in outputs])
    return Y, np.array(commands).T, outputs


CONTROLLERS = [(CONTROL, k) for k in ("passive", "skyhook", "skyhook_on_off", "groundhook", "hybrid", "mr_damper",
                                      "lqr", "smc")] + [(HALF_CONTROL, "lqr"), (HALF_CONTROL, "skyhook"), (MPC, "mpc")]


@pytest.mark.parametrize("source,name", CONTROLLERS, ids=[f"{s.split()[2]}-{n}" for s, n in CONTROLLERS])
def test_controller_fmu_in_closed_loop_equals_susopt_control(fmus, source, name):
    config, paths = fmus(source, name)
    controller = {c.name: c for c in section(config)}[name]
    semi = controller.actuator.semi_active
    plant_name = f"{config.name}_{name}"
    assert set(paths) == ({name, plant_name} if semi else {name})
    for path in paths.values():
        assert validate_fmu(str(path)) == []
    plant_path = paths[plant_name] if semi else fmus(source)[1][config.name]
    reference = closed_loops(config, [controller])[0]
    Y, commands, outputs = cosimulate(config, controller, plant_path, paths[name])
    errors = {o: relative_error(Y[i], reference.trajectory.output(o)) for i, o in enumerate(outputs)
              if np.abs(reference.trajectory.output(o)).max() > 0}
    assert max(errors.values()) <= 1e-6, errors
    nu, m = config.model.u.numel(), round(controller.dt / config.dt)
    samples = reference.commands.shape[1]
    # the force output: the actuator force at each sample instant (semi-active: at the measured stroke velocity)
    assert commands.shape[1] == samples
    assert relative_error(commands[:nu], reference.forces[:, ::m][:, :samples]) <= 1e-6
    if semi:  # the command output is the command susopt applied
        assert relative_error(commands[nu:], reference.commands) <= 1e-6


def test_controller_variables(fmus):
    config, paths = fmus(CONTROL, "lqr")
    md = read_model_description(paths["lqr"])
    by_name = {v.name: v for v in md.modelVariables}
    assert names(md, "input") == list(config.model.states)  # the plant FMU's state outputs
    assert names(md, "output") == ["force"] and by_name["force"].variability == "discrete"
    K = [n for n in by_name if n.startswith("K[")]
    assert K == [f"K[1,{j}]" for j in range(1, 5)] and by_name["K[1,1]"].variability == "tunable"
    assert by_name["K[1,1]"].unit == "N/m" and by_name["K[1,2]"].unit == "N s/m"
    assert float(md.defaultExperiment.stepSize) == 0.01
    config, paths = fmus(MPC, "mpc")
    md = read_model_description(paths["mpc"])
    inputs = names(md, "input")
    assert inputs[:2] == ["body_acceleration", "suspension_travel"]
    assert inputs[2:4] == ["road_height", "road_rate"] and inputs[-1] == "preview.road_rate[31]"
    assert md.outputs[0].dependencies == []  # delay 1: the force does not depend on this sample's inputs
    config, paths = fmus(CONTROL, "mr_damper")
    md = read_model_description(paths["qcc_mr_damper"])
    by_name = {v.name: v for v in md.modelVariables}
    assert names(md, "input") == ["command", "road_height", "road_rate"] and by_name["command"].unit == "A"
    assert float(by_name["damping"].start) == 0.0 and "replaces" in by_name["damping"].description


# -- FMI mechanics ---------------------------------------------------------------------------------
def run_steps(fmu, vr, start, count, dt, inputs):
    out = []
    for k in range(start, start + count):
        fmu.setReal(list(inputs), [np.sin(0.01 * k)] * len(inputs))
        fmu.doStep(k * dt, dt)
        out.append(fmu.getReal(list(vr)))
    return np.array(out)


@pytest.mark.parametrize("kind", ["plant", "mpc"])
def test_reset_and_fmu_state_round_trip(fmus, kind):
    if kind == "plant":
        config, paths = fmus("configs/bmw_e90_front_corner.toml")
        path, dt = paths[config.name], config.dt
        fmu, vr, _ = slave(path)
        inputs = [vr["road_height"]]
        watch = [vr[n] for n in ("body_displacement", "tire_force")]
    else:
        config, paths = fmus(MPC, "mpc")
        path, dt = paths["mpc"], 0.01
        fmu, vr, _ = slave(path)
        inputs = [vr[n] for n in ("body_acceleration", "suspension_travel", "road_height")]
        watch = [vr["force"]]
    first = run_steps(fmu, watch, 0, 20, dt, inputs)
    state = fmu.getFMUstate()
    serialised = fmu.serializeFMUstate(state)
    later = run_steps(fmu, watch, 20, 20, dt, inputs)
    fmu.setFMUstate(state)
    assert np.array_equal(run_steps(fmu, watch, 20, 20, dt, inputs), later)
    restored = fmu.deSerializeFMUstate(serialised)
    fmu.setFMUstate(restored)
    assert np.array_equal(run_steps(fmu, watch, 20, 20, dt, inputs), later)
    fmu.freeFMUstate(state)
    fmu.freeFMUstate(restored)
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    assert np.array_equal(run_steps(fmu, watch, 0, 20, dt, inputs), first)
    assert np.abs(later).max() > 0
    if kind == "mpc":  # a second instance interleaved with the first: each keeps its own solver workspace
        other, _, _ = slave(path, name="other")
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        both = [np.concatenate([run_steps(f, watch, k, 1, dt, inputs) for f in (fmu, other)], axis=1)
                for k in range(20)]
        assert np.array_equal(np.vstack(both), np.hstack([first, first]))


def test_bad_calls_are_error_statuses(fmus):
    config, paths = fmus(QUARTER)
    fmu, vr, _ = slave(paths["qc"])
    fmu.doStep(0.0, 3 * config.dt)  # a whole number of steps
    fmu.doStep(3 * config.dt, config.dt * (1 + 1e-10))  # within the time tolerance
    with pytest.raises(FMICallException) as info:
        fmu.doStep(4 * config.dt, 1.5 * config.dt)
    assert info.value.status == 3  # fmi2Error
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.doStep(0.5, config.dt)  # not the FMU's time
    fmu.reset()
    with pytest.raises(FMICallException) as info:
        fmu.setReal([vr["sprung_mass"]], [-3.0])
    assert info.value.status == 2  # fmi2Discard: refused, the value kept
    assert fmu.getReal([vr["sprung_mass"]]) == [320.0]
    config, paths = fmus(CONTROL, "lqr")
    ctrl, _, _ = slave(paths["lqr"])
    ctrl.doStep(0.0, 0.005)  # half a sample
    with pytest.raises(FMICallException):
        ctrl.doStep(0.005, 0.01)  # would cross the sample instant at 0.01 s


def test_sources_rebuild_the_binary(fmus, tmp_path):
    _, paths = fmus(HALF)
    folder = tmp_path / "fmu"
    with zipfile.ZipFile(paths["hc"]) as archive:
        archive.extractall(folder)
    readme = (folder / "sources" / "README.md").read_text()
    command = re.search(r"^    (cc .*)$", readme, re.M).group(1)
    assert "-march=native" not in command and "-O2" in command
    platform, suffix = platform_folder()
    binary = folder / "binaries" / platform / f"hc{suffix}"
    original = binary.read_bytes()
    binary.unlink()
    subprocess.run(command.replace("cc ", f"{compiler()} ", 1), shell=True, cwd=folder / "sources", check=True,
                   capture_output=True)  # the compiler the export used
    shutil.move(folder / "sources" / binary.name, binary)
    assert binary.read_bytes() == original  # the same sources and flags give the same binary
    result = simulate_fmu(str(folder), output=["pitch"], stop_time=0.1, output_interval=0.001)
    assert len(result) == 101


# -- names and the command line ------------------------------------------------------------------
def test_cli_writes_the_fmus(write_toml, run_cli, tmp_path):
    code, out, err = run_cli("export", write_toml(QUARTER), "--fmu")
    assert code == 0, err
    assert (tmp_path / "out" / "qc.fmu").is_file() and "qc.fmu" in out
    code, _, err = run_cli("export", write_toml(QUARTER))
    assert code == 2 and "--controller" in err and "--fmu" in err and "\n" not in err.strip()


@pytest.mark.parametrize("edit,key", [
    (lambda t: t.replace('name = "qc"', 'name = "my-car"'), "name"),
    (lambda t: t.replace('name = "qc"', 'name = "2cars"'), "name"),
])
def test_names_that_cannot_name_an_fmu_are_refused(write_toml, run_cli, edit, key):
    code, _, err = run_cli("export", write_toml(edit(QUARTER)), "--fmu")
    assert code == 2 and f": {key}: " in err and "letters, digits and underscores" in err
    assert "\n" not in err.strip()


def test_controller_and_variable_names_are_checked(write_toml, run_cli):
    text = CONTROL + '\n[controllers."sky hook"]\nkind = "skyhook"\n'
    code, _, err = run_cli("export", write_toml(text), "--fmu", "--controller", "sky hook")
    assert code == 2 and "controllers.sky hook" in err and "\n" not in err.strip()
    axes = SDOF.replace('kind = "sdof"', 'kind = "sdof"\naxes = ["x", "é"]')
    code, _, err = run_cli("export", write_toml(axes), "--fmu")
    assert code == 2 and "not an FMI variable name" in err and "\n" not in err.strip()

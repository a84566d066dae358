"""Size, memory and time budgets, checked before any work.

Every command refuses, in one line naming the key (exit 2) and before it
computes anything, work that would exhaust the machine or run for longer than
the user agreed to wait:

- sizes: :data:`MAX_STEPS` steps of one time grid, :data:`MAX_TABLE_POINTS`
  points of a force-element table, :data:`MAX_DEPTH` levels of nesting and
  :data:`MAX_FILE_BYTES` bytes of a config file;
- memory: :func:`memory_budget` bytes of arrays (default :data:`MEMORY`,
  2 GiB; the environment variable ``SUSOPT_MEMORY_BUDGET``, bytes, sets it);
- time: :func:`time_budget` seconds of estimated work (default :data:`TIME`,
  10 minutes; ``SUSOPT_TIME_BUDGET``, seconds, sets it). Both are read from
  the environment, not from the config: a config cannot raise its own limit.

The time of a command is *estimated*, not measured: each job counts its
rollouts, steps, designs, solver iterations and solves and prices them with
the per-operation costs of :data:`COSTS`, measured by
``benchmarks/bench_budget.py`` on the reference machine (2 cores, x86-64,
shared). A rollout step costs in proportion to the CasADi instructions of the
model's integrator step and outputs (:func:`model_step`), so a large table or a
full car costs what it costs. The estimates are upper-side (iteration limits,
no compile cache) and are meant to tell a 10-second job from a 30-minute one,
not to predict a wall time to the second; the benchmark prints estimate and
measured time side by side for every command.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

MEMORY = 2 * 2**30
"""Default memory budget: largest array memory one command may allocate, bytes (2 GiB)."""

TIME = 600.0
"""Default time budget: longest estimated work of one command, s (10 minutes)."""

MAX_STEPS = 2_000_000
"""Most integration steps of one time grid (e.g. 2,000 s at dt = 1 ms)."""

MAX_TABLE_POINTS = 1000
"""Most points of one force-element table (each kink adds four operations to
every evaluation of the model; 1000 points make a step about 25 times dearer)."""

MAX_DEPTH = 32
"""Most levels of nested tables and arrays in a config file."""

MAX_FILE_BYTES = 16 * 2**20
"""Largest config file read, bytes (16 MiB)."""


@dataclass(frozen=True)
class Costs:
    """Per-operation costs (s, bytes), measured by ``benchmarks/bench_budget.py``.

    - ``vm_op`` / ``compiled_op``: one CasADi instruction of a step (integrator
      and outputs) on CasADi's virtual machine / in compiled C, per step;
    - ``build_input``: building a rollout's expression graph (``mapaccum``), per
      input row of the step Function and per step: the graph grows with the
      horizon; its memory: ``graph_input_bytes`` per input row and
      ``graph_op_bytes`` per instruction, per step;
    - ``compile_op``: compiling a Function to C, per instruction, plus ``compile_fixed``;
    - ``road_sample``: one sample of an ISO 8608 road per wheel (the
      deterministic roads: ``signal_sample``);
    - ``csv_value``: one value written to a CSV file;
    - ``kernel_op``: the sweep's vector C kernel, per instruction, design and
      step, on one core;
    - ``qp_op``: one OSQP iteration per nonzero of an MPC's QP, with
      ``qp_iterations`` iterations per solve;
    - ``step_overhead``: one step of a Python loop (a closed-loop controller
      sample), ``controller_fixed`` setting one controller up (its functions,
      DARE, QP);
    - ``kernel_fixed``: generating and compiling a sweep's vector kernel;
    - ``figures``: drawing a command's figures and writing its files;
    - ``dop853_radian``: the variable-step reference of a nonlinear model
      (SciPy's DOP853 at rtol 1e-12, restarted at every kink), per radian of
      its fastest mode over the horizon;
    - ``ipopt_iterations``: IPOPT iterations counted per tuning solve (the
      configs' mean is about 40; IPOPT stops at 200);
    - ``lm_iterations``: Levenberg-Marquardt iterations counted per start of
      ``susopt identify`` (the records converge in 10–20; ``max_iterations``
      when smaller), ``lm_evaluations`` record simulations per iteration (trial
      steps included), ``substeps`` RK4 substeps per record sample (adaptive:
      8 on the MR damper record);
    - ``lyapunov_op``: a stationary variance (Lyapunov equation) of one
      design, per cube of its states (the model's and the Wk filter's);
    - ``exponential_op``: validate's exact exponential reference, per square
      of the states and per step (besides its road samples at six Gauss nodes).
    """

    vm_op: float = 2.0e-8
    compiled_op: float = 3.0e-9
    build_input: float = 2.2e-6
    graph_input_bytes: float = 100.0
    graph_op_bytes: float = 2.5
    compile_op: float = 4.0e-3
    compile_fixed: float = 2.0
    road_sample: float = 5.0e-7
    signal_sample: float = 1.0e-7
    csv_value: float = 3.0e-6
    kernel_op: float = 1.0e-9
    qp_op: float = 2.0e-8
    qp_iterations: int = 50
    step_overhead: float = 1.0e-4
    controller_fixed: float = 1.5
    kernel_fixed: float = 5.0
    figures: float = 3.0
    dop853_radian: float = 0.3
    ipopt_iterations: int = 60
    lm_iterations: int = 30
    lm_evaluations: float = 1.5
    substeps: int = 8
    lyapunov_op: float = 1.0e-8
    exponential_op: float = 1.0e-8


COSTS = Costs()
"""The costs every estimate uses."""


def _env_budget(name: str, default: float, unit: str) -> float:
    text = os.environ.get(name)
    if text is None or not text.strip():
        return default
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise ConfigError(name, "", f"must be a number of {unit} > 0, got {text!r}")
    return value


def memory_budget() -> float:
    """Memory budget, bytes: ``SUSOPT_MEMORY_BUDGET`` or :data:`MEMORY`."""
    return _env_budget("SUSOPT_MEMORY_BUDGET", MEMORY, "bytes")


def time_budget() -> float:
    """Time budget, s: ``SUSOPT_TIME_BUDGET`` or :data:`TIME`."""
    return _env_budget("SUSOPT_TIME_BUDGET", TIME, "seconds")


def gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB"


def duration(seconds: float) -> str:
    """``seconds`` as text: 42 s, 12 min, 3.5 h."""
    if seconds < 120:
        return f"{seconds:.3g} s"
    if seconds < 7200:
        return f"{seconds / 60:.3g} min"
    return f"{seconds / 3600:.3g} h"


def check_steps(t_end: float, dt: float, file, key: str = "simulation.dt"):
    """Refuse a time grid of more than :data:`MAX_STEPS` steps."""
    steps = t_end / dt
    if steps > MAX_STEPS:
        raise ConfigError(file, key, f"t_end / dt = {steps:.3g} steps, beyond the limit of {MAX_STEPS:,}; "
                          f"use a shorter t_end or dt >= {t_end / MAX_STEPS:.3g} s")


# -- estimates -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Work:
    """Estimated ``seconds`` and peak array ``nbytes`` of some work; ``what``
    says what was counted (it ends up in the message)."""

    seconds: float
    nbytes: float = 0.0
    what: str = ""

    def __add__(self, other: Work) -> Work:
        what = "; ".join(w for w in (self.what, other.what) if w)
        return Work(self.seconds + other.seconds, max(self.nbytes, other.nbytes), what)


@dataclass(frozen=True)
class StepSize:
    """The size of one step Function: its CasADi instructions (``ops``), those
    of the outputs evaluated beside it (``out_ops``) and the sum of its input
    sizes (``inputs``: the rows a rollout's graph slices per step)."""

    ops: int
    out_ops: int
    inputs: int

    @classmethod
    def of(cls, step, outputs=None) -> StepSize:
        return cls(step.n_instructions(), outputs.n_instructions() if outputs is not None else 0,
                   sum(step.numel_in(i) for i in range(step.n_in())))


def model_step(model, method: str = "rk4") -> StepSize:
    """:class:`StepSize` of ``model``'s integrator step and outputs (counted once per model and method)."""
    from ..sim.integrate import step_function
    counted = model.__dict__.setdefault("_budget_steps", {})
    if method not in counted:
        counted[method] = StepSize.of(step_function(model, method), model.h)
    return counted[method]


def graph(step: StepSize, steps: float) -> tuple[float, float]:
    """(seconds, bytes) of building the expression graph of a rollout of
    ``steps`` steps of ``step`` (``mapaccum``: it grows with the horizon)."""
    return (steps * step.inputs * COSTS.build_input,
            steps * (step.inputs * COSTS.graph_input_bytes + step.ops * COSTS.graph_op_bytes))


def road_seconds(model, excitation, steps: float) -> float:
    """Sampling the disturbance of ``steps`` steps (three stage times per step, every wheel)."""
    per = COSTS.road_sample if excitation.kind == "iso8608" else COSTS.signal_sample
    return 3 * steps * max(1, model.w.numel() // 2) * per


def rollout(model, method: str, steps: float, runs: float = 1, compiled: bool = True,
            excitation=None, what: str = "") -> Work:
    """``runs`` evaluations of a rollout of ``steps`` steps, its graph built
    once (:func:`graph`), compiled once (``compiled``) and the disturbance of
    ``excitation`` sampled once. Memory: the graph and one run's states,
    outputs and disturbance (three copies: arrays, frame, text)."""
    step = model_step(model, method)
    seconds = runs * steps * (COSTS.compiled_op if compiled else COSTS.vm_op) * (step.ops + step.out_ops)
    build_seconds, graph_bytes = graph(step, steps)
    seconds += build_seconds
    if compiled:
        seconds += COSTS.compile_fixed + COSTS.compile_op * (step.ops + step.out_ops)
    if excitation is not None:
        seconds += road_seconds(model, excitation, steps)
    rows = model.x.numel() + len(model.output_names) + 3 * model.w.numel() + model.u.numel()
    return Work(seconds, graph_bytes + 3 * 8.0 * rows * (steps + 1), what)


def n_steps(t_end: float, dt: float) -> int:
    """Steps of the grid 0 .. t_end in steps dt (as :class:`susopt.sim.simulation.Simulation`)."""
    return max(1, math.ceil(t_end / dt - 1e-9))


def simulate(config) -> Work:
    """``susopt simulate``: one compiled rollout and its trajectory.csv."""
    model, steps = config.model, n_steps(config.t_end, config.dt)
    work = rollout(model, config.method, steps, excitation=config.excitation,
                   what=f"one rollout of {steps:,} steps")
    values = (steps + 1) * (model.x.numel() + len(model.output_names) + model.w.numel())
    return Work(work.seconds + values * COSTS.csv_value + COSTS.figures, work.nbytes,
                work.what + " and its trajectory")


def validate(config, dts, exact: bool) -> Work:
    """``susopt validate`` on the ladder ``dts``: RK4 and Euler at every step
    (compiled rollouts of the finest step's length for models of more than four
    states, else on the VM over t_end), and the reference on the finest grid:
    the exact exponential (``exact``: a linear model, breakpoints on the grid)
    or DOP853 (priced per radian of the fastest mode: :data:`COSTS` ``dop853_radian``)."""
    model, fine = config.model, n_steps(config.t_end, dts[-1])
    compiled = model.x.numel() > 4
    work = Work(0.0)
    for dt in dts:
        steps = fine if compiled else n_steps(config.t_end, dt)
        work = work + rollout(model, "rk4", steps, compiled=compiled, excitation=config.excitation)
        work = work + rollout(model, "euler", steps, compiled=compiled, excitation=config.excitation)
    nx = model.x.numel()
    if exact:
        reference = 4 * road_seconds(model, config.excitation, fine) + fine * nx * nx * COSTS.exponential_op
    else:
        omega = float(np.abs(model.eigenvalues(config.params)).max())
        reference = config.t_end * omega * COSTS.dop853_radian
    nbytes = work.nbytes + 8.0 * fine * (6 * nx + len(model.roles["displacement"]))
    return Work(work.seconds + reference + COSTS.figures, nbytes,
                f"{2 * len(dts)} rollouts of up to {fine:,} steps and the {'exact' if exact else 'DOP853'} "
                f"reference on {fine:,} steps")


def closed_loops(config, controllers) -> Work:
    """``susopt control``: every controller in closed loop on the config's grid,
    one Python step per controller sample; an MPC solves one QP per sample
    (:data:`COSTS` ``qp_op`` per nonzero and iteration)."""
    model, steps = config.model, n_steps(config.t_end, config.dt)
    step = model_step(model, config.method)
    nx, nu = model.x.numel(), max(1, model.u.numel())
    seconds, nbytes, solves = 0.0, 0.0, 0
    for controller in controllers:
        samples = steps / max(1, round(controller.dt / config.dt))
        horizon = getattr(controller, "N", 0)
        qp = horizon * nx * (nx + nu) * COSTS.qp_op * COSTS.qp_iterations
        solves += samples if horizon else 0
        seconds += samples * (COSTS.step_overhead + qp) + steps * COSTS.vm_op * (step.ops + step.out_ops)
        seconds += COSTS.controller_fixed
        seconds += road_seconds(model, config.excitation, steps)
        nbytes += 3 * 8.0 * (steps + 1) * (nx + len(model.output_names) + 2 * nu)
    return Work(seconds + COSTS.figures, nbytes, f"{len(controllers)} closed loop(s) of {steps:,} steps"
                + (f", {solves:,.0f} QP solves" if solves else ""))


def tune(config, cases: int, variables: int, samples: int, solves: int) -> Work:
    """``susopt tune`` of ``variables`` model parameters over ``cases``
    scenarios: the coarse search (``samples`` compiled rollouts per case), then
    ``solves`` IPOPT runs (starts and Pareto points) of
    :data:`COSTS` ``ipopt_iterations`` iterations, each a second-order
    sensitivity rollout per case."""
    from ..sim.sensitivity import sensitivity_step
    model, steps = config.model, n_steps(config.t_end, config.dt)
    search = rollout(model, config.method, steps, runs=samples * cases, excitation=config.excitation)
    outputs = list(range(min(4, len(model.output_names))))
    fstep, fout = sensitivity_step(model, variables, outputs, config.method)
    step = StepSize.of(fstep, fout)
    iterations = solves * COSTS.ipopt_iterations * cases
    build_seconds, graph_bytes = graph(step, steps)
    seconds = (iterations * steps * (step.ops + step.out_ops) * COSTS.compiled_op + cases * build_seconds
               + COSTS.compile_fixed + COSTS.compile_op * (step.ops + step.out_ops))
    rows = fstep.numel_out(0) + fout.numel_out(0)
    nbytes = graph_bytes + 3 * 8.0 * rows * (steps + 1)
    return search + Work(seconds + COSTS.figures, nbytes, f"{samples * cases:,} candidate rollouts and {iterations:,} IPOPT "
                         f"iterations (at {COSTS.ipopt_iterations} per solve) of {steps:,} steps")


def closed_loop_tune(config, controller, runs: int) -> Work:
    """Tuning a controller's parameters: ``runs`` closed loops (starts × evaluations)."""
    one = closed_loops(config, [controller])
    fixed = COSTS.controller_fixed + COSTS.figures
    return Work((one.seconds - fixed) * runs + fixed, one.nbytes,
                f"{runs:,} closed loops of {n_steps(config.t_end, config.dt):,} steps")


def identify(rhs_ops: int, states: int, samples: int, variables: int, starts: int, iterations: int) -> Work:
    """``susopt identify``: ``starts`` Levenberg-Marquardt runs of ``iterations``
    iterations (at most :data:`COSTS` ``lm_iterations`` are counted: the
    estimator stops at convergence), each ``lm_evaluations`` compiled
    simulations of the record (``samples`` samples, ``substeps`` RK4 substeps
    each) with the forward sensitivities of ``variables`` parameters (a
    right-hand side of ``rhs_ops`` instructions per stage and sensitivity)."""
    evaluations = starts * min(iterations, COSTS.lm_iterations) * COSTS.lm_evaluations
    per_sample = COSTS.substeps * 4 * rhs_ops * (1 + variables + states)
    seconds = evaluations * samples * per_sample * COSTS.compiled_op + COSTS.compile_fixed + \
        COSTS.compile_op * 4 * rhs_ops * (1 + variables + states)
    nbytes = 3 * 8.0 * samples * states * (1 + variables + states)
    return Work(seconds + COSTS.figures, nbytes, f"{evaluations:,.0f} simulations of {samples:,} samples with "
                f"{variables} sensitivities (at {COSTS.substeps} substeps per sample)")


def check(work: Work, file, key: str, advice: str) -> None:
    """Refuse ``work`` estimated beyond :func:`time_budget` or :func:`memory_budget`
    (one line naming ``key``, what was counted and ``advice``)."""
    limit, memory = time_budget(), memory_budget()
    if work.seconds > limit:
        raise ConfigError(file, key, f"estimated {duration(work.seconds)} of work ({work.what}), beyond the time "
                          f"budget of {duration(limit)} (SUSOPT_TIME_BUDGET, s); {advice}")
    if work.nbytes > memory:
        raise ConfigError(file, key, f"estimated {gib(work.nbytes)} of arrays ({work.what}), beyond the memory "
                          f"budget of {gib(memory)} (SUSOPT_MEMORY_BUDGET, bytes); {advice}")


def cores() -> int:
    """Cores this process may run on (its CPU affinity, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def workers(requested: int | None) -> int | None:
    """``requested`` worker threads capped to :func:`cores`, with a
    :class:`~susopt.errors.PerformanceWarning` when capped (None: the default, all cores)."""
    if requested is None:
        return None
    available = cores()
    if requested > available:
        import warnings

        from ..errors import PerformanceWarning
        warnings.warn(f"{requested} workers requested, this machine gives {available} core(s): using "
                      f"{available} (more threads than cores only add memory)", PerformanceWarning, stacklevel=2)
        return available
    return requested

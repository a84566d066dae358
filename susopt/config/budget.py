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
model's integrator step and outputs (:func:`step_ops`), so a large table or a
full car costs what it costs. The estimates are upper-side (iteration limits,
no compile cache) and are meant to tell a 10-second job from a 30-minute one,
not to predict a wall time to the second; the benchmark prints estimate and
measured time side by side for every command.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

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
    """Per-operation costs, s, measured by ``benchmarks/bench_budget.py``.

    ``vm_op`` / ``compiled_op``: one CasADi instruction of a step (integrator
    and outputs) on CasADi's virtual machine / in compiled C, per step;
    ``build_op``: building a rollout's expression graph (``mapaccum``), per
    instruction of the step and per step (it grows with the horizon);
    ``compile_op``: compiling a Function to C, per instruction (plus
    ``compile_fixed``); ``road_sample``: one sample of an ISO 8608 road per
    wheel (deterministic roads: ``signal_sample``); ``csv_value``: one value
    written to a CSV file; ``kernel_op``: the sweep's vector C kernel, per
    instruction, design and step on one core; ``rhs_call``: one right-hand-side
    evaluation of the variable-step reference (Python callback);
    ``qp_op``: one OSQP iteration per nonzero of the MPC's QP, with
    ``qp_iterations`` iterations per solve; ``step_overhead``: the fixed cost of a
    step of a Python loop (a closed-loop controller sample)."""

    vm_op: float = 2.0e-8
    compiled_op: float = 3.0e-9
    build_op: float = 2.0e-7
    compile_op: float = 4.0e-3
    compile_fixed: float = 2.0
    road_sample: float = 1.0e-6
    signal_sample: float = 1.0e-7
    csv_value: float = 1.0e-6
    kernel_op: float = 1.0e-9
    rhs_call: float = 5.0e-5
    qp_op: float = 2.0e-8
    qp_iterations: int = 50
    step_overhead: float = 3.0e-5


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

    def __add__(self, other: "Work") -> "Work":
        what = "; ".join(w for w in (self.what, other.what) if w)
        return Work(self.seconds + other.seconds, max(self.nbytes, other.nbytes), what)


def step_ops(model, method: str = "rk4") -> tuple[int, int]:
    """CasADi instructions of one integrator step of ``model`` and of its
    outputs (counted once per model and method)."""
    from ..sim.integrate import step_function
    counted = model.__dict__.setdefault("_step_ops", {})
    if method not in counted:
        counted[method] = (step_function(model, method).n_instructions(), model.h.n_instructions())
    return counted[method]


def road_seconds(model, excitation, steps: float) -> float:
    """Sampling the disturbance of ``steps`` steps (three stage times per step, every wheel)."""
    per = COSTS.road_sample if excitation.kind == "iso8608" else COSTS.signal_sample
    return 3 * steps * max(1, model.w.numel() // 2) * per


def rollout(model, method: str, steps: float, runs: float = 1, compiled: bool = True,
            build: bool = True, what: str = "") -> Work:
    """``runs`` rollouts of ``steps`` steps: building the graph (``build``),
    compiling it (``compiled``), sampling the road and evaluating; the memory
    of one run's states, outputs and disturbance (three copies: arrays,
    frame, text)."""
    ops, out_ops = step_ops(model, method)
    per_step = (COSTS.compiled_op if compiled else COSTS.vm_op) * (ops + out_ops)
    seconds = runs * steps * per_step
    if build:
        seconds += steps * ops * COSTS.build_op
    if compiled:
        seconds += COSTS.compile_fixed + COSTS.compile_op * (ops + out_ops)
    rows = model.x.numel() + len(model.output_names) + 3 * model.w.numel() + model.u.numel()
    return Work(seconds, 3 * 8.0 * rows * (steps + 1), what)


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

"""The limits of a ``[tune]`` table checked when it is parsed (by
:mod:`susopt.jobs.tune.spec`): the time and memory budget of the whole tune,
design boxes without implausible corners, stationary metrics every design of
the box can have. Each raises :class:`susopt.errors.ConfigError` naming the key."""

from __future__ import annotations

from ...config import budget
from ...config.model import box_problem
from . import nlp as _nlp


def check_stationary_box(table, config, variables, metrics) -> None:
    """Refuse a stationary metric that some design of the box cannot have (the
    tyre-load ratio with a tyre damping variable above 0)."""
    from ...analysis import stationary
    box = {k: v for k, v in variables.items() if k in config.model.param_names}
    for metric in metrics:
        if metric in _nlp.STATIONARY:
            why = stationary.unavailable(config.model, config.excitation, None, metric, box)
            if why:
                damped = next((n for n in box if n.endswith("tire_damping")), None)
                raise table.error(f"variables.{damped}" if damped else "objective", why)


def check_time(table, config, variables, scenarios, starts, samples, pareto, controller, evaluations,
               controller_variables) -> None:
    """Refuse a tune estimated beyond the time or memory budget
    (:mod:`susopt.config.budget`), naming the key that sets its size. A
    controller tune counts one closed loop per candidate and per local
    evaluation: ``max_evaluations`` per start derivative-free, the IPOPT
    iterations of :data:`susopt.config.budget.COSTS` through a smooth law."""
    from . import closed_loop as control_tuning
    if controller:
        ctrl = {c.name: c for c in control_tuning.controllers_of(config)}[controller]
        smooth = (ctrl.law() is not None and ctrl.kind not in control_tuning.NONSMOOTH
                  and all(v.kind == "law" for v in controller_variables.values()))
        local = budget.COSTS.ipopt_iterations if smooth else evaluations
        work = budget.closed_loop_tune(config, ctrl, samples + starts * local)
        key = "max_evaluations" if not smooth else "starts"
        advice = "use fewer starts or evaluations, or a shorter t_end"
    else:
        solves = starts + (pareto[1] if pareto else 0)
        work = budget.tune(config, max(1, len(scenarios)), len(variables), samples, solves)
        key, advice = "starts", "use fewer starts, samples or scenarios, or a shorter t_end"
    budget.check(work, table.file, table.key(key), advice)


def check_plausible(sub, config, variables, where: str = "") -> None:
    """Refuse a design box with an implausible corner (the seat outside the
    body, a suspension sinking under its weight: :func:`susopt.config.model.box_problem`)."""
    found = box_problem(config.model, config.params, variables) if variables else None
    if found is not None:
        raise sub.error(found[0], found[1] + where)

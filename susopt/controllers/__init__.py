"""Active and semi-active controllers in closed loop; ``susopt control``.

Python API::

    import susopt
    result = susopt.control("configs/control_quarter_car.toml")   # every [controllers.*]
    result.metrics                 # pandas frame: one row per controller
    result.save("results/control") # metrics.csv, trajectories.csv, comparison.png, control.json

    from susopt.controllers import ClosedLoop, MPC
    config = susopt.load("configs/control_quarter_car.toml")
    run = ClosedLoop(MPC(force_limit=2500.0, travel_limit=0.08), config.simulation(compile=False),
                     config.params).run()
    run.metrics()                  # the metrics + max_force, energy, solve times
    comparison_figure([run])       # plots without a config

``parse(table, config)`` reads the ``[controllers]`` table: one sub-table per
controller, its kind one of :data:`KINDS` (each registered with its keys by its
own module, :mod:`susopt.controllers.registry`).
"""

from __future__ import annotations

import sys

from ..errors import SolverError
# importing each controller module registers its kind
from .base import Active, Actuator, ClosedLoop, Controller, Plant, Result, VariableDamper
from .estimator import Kalman
from .linear import DiscretePlant
from .lqr import LQR
from .mpc import MPC, Bound, Cost
from .mr_damper import MRDamper, MRSkyhook
from .passive import Passive
from .registry import KINDS, SHARED, Context, ParamError, passive_dampers, read
from .report import FILES, ControlResult, comparison_figure, metrics_frame, trajectories_frame
from .skyhook import Hook, groundhook, hybrid, skyhook
from .smc import SuperTwisting

__all__ = ["Active", "Actuator", "Bound", "ClosedLoop", "ControlResult", "Controller", "Cost", "DiscretePlant",
           "FILES", "Hook", "KINDS", "Kalman", "LQR", "MPC", "MRDamper", "MRSkyhook", "ParamError", "Passive",
           "Plant", "Result", "SuperTwisting", "VariableDamper", "cli", "comparison_figure", "control",
           "groundhook", "hybrid", "metrics_frame", "parse", "passive_dampers", "run", "section", "skyhook",
           "trajectories_frame"]


def parse(table, config) -> list[Controller]:
    """Controllers of the ``[controllers]`` table, in file order (unbound)."""
    from ..schema import positive
    model = config.model
    if len(model.roles.get("travel", ())) != len(model.inputs):
        raise table.error("", f"controllers need a vehicle model with one suspension travel per actuator; "
                          f"{model.kind} has none")
    shared = {k: table.get(k, None, check=positive) for k in SHARED}
    names = [k for k in table.data if k not in SHARED]
    if not names:
        raise table.error("", "needs at least one controller table, e.g. [controllers.passive]")
    context = Context(model, dict(config.params), config.dt, config.t_end, config.excitation)
    out = [read(table.table(name), name, context, shared) for name in names]
    table.finish()
    return out


# -- running -------------------------------------------------------------------------
def _config(config):
    """A loaded config from a Config, a path or a dict of tables."""
    from ..config import load
    return load(config)


def section(config) -> list[Controller]:
    """The parsed ``[controllers]`` table of ``config`` (required)."""
    return config.section("controllers", parse, "susopt control")


def run(config, controllers=None) -> list[Result]:
    """Run every controller (default: the config's) on the config's road."""
    config = _config(config)
    controllers = controllers if controllers is not None else section(config)
    sim = config.simulation(compile=False)
    return [ClosedLoop(c, sim, config.params).run() for c in controllers]


def control(config, controllers=None) -> ControlResult:
    """``susopt control`` as a call: every controller of ``config`` (a path,
    a dict of tables or a loaded config; or ``controllers``, a list of
    :class:`Controller`) in closed loop on its road. Writes nothing."""
    config = _config(config)
    return ControlResult(run(config, controllers), config.band, config.name)


def cli(config, out, args) -> int:
    """``susopt control CONFIG [--out DIR]``: load -> :func:`control` -> save."""
    result = control(config)
    result.save(out)  # written even when a solve failed: the exit code says so
    frame = result.metrics
    cols = [c for c in ("controller", "peak_displacement", "peak_displacement_change_pct", "settling_time",
                        "max_suspension_travel", "max_force", "solve_time_median") if c in frame]
    print(frame[cols].to_string(index=False), file=sys.stdout)
    print(f"wrote {', '.join(str(out / f) for f in FILES)}")
    if result.failed:
        name, status = result.failed[0]
        raise SolverError(f"{len(result.failed)} QP solves did not converge (first: {name}: {status}); "
                          f"outputs written to {out}", status)
    return 0

"""``susopt control``: every controller of a config in closed loop on its road.

    import susopt
    result = susopt.control("configs/control_quarter_car.toml")   # every [controllers.*]
    result.metrics                 # pandas frame: one row per controller
    result.save("results/control") # metrics.csv, trajectories.csv, comparison.png, control.json
"""

from __future__ import annotations

import warnings

from ...config import budget, load
from ...controllers import ClosedLoop, ClosedLoopRun, section
from ...errors import PhysicsWarning
from ...models import elements
from .result import ControlResult


def closed_loops(config, controllers=None) -> list[ClosedLoopRun]:
    """Run every controller (default: the config's) on the config's road."""
    config = load(config)
    controllers = controllers if controllers is not None else section(config)
    budget.check(budget.closed_loops(config, controllers), config.path, "simulation.t_end",
                 "use a shorter t_end, fewer controllers or a shorter MPC horizon")
    sim = config.simulation(compile=False)
    return [ClosedLoop(c, sim, config.params).run() for c in controllers]


def control(config, controllers=None) -> ControlResult:
    """``susopt control`` as a call: every controller of ``config`` (a path,
    a dict of tables or a loaded config; or ``controllers``, a list of
    :class:`~susopt.controllers.Controller`) in closed loop on its road. Writes nothing."""
    config = load(config)
    runs = closed_loops(config, controllers)
    elements.warn_left_tables({run.controller.name: run.trajectory for run in runs})
    result = ControlResult(runs, config.band, config.name)
    for note in result.worse:
        warnings.warn(note, PhysicsWarning, stacklevel=2)
    for name, lifted in result.summary()["wheel_lift_off"].items():
        if lifted:
            row = result.metrics.set_index("controller").loc[name]
            warnings.warn(f"{name}: a wheel leaves the road (min_tire_load_ratio = {row['min_tire_load_ratio']:.3g})",
                          PhysicsWarning, stacklevel=2)
    return result

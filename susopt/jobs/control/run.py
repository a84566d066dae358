"""``susopt control``: every controller of a config in closed loop on its road.

    import susopt
    result = susopt.control("configs/control_quarter_car.toml")   # every [controllers.*]
    result.metrics                 # pandas frame: one row per controller
    result.save("results/control") # metrics.csv, trajectories.csv, comparison.png, control.json
"""

from __future__ import annotations

from ...config import load
from ...controllers import ClosedLoop, ClosedLoopRun, section
from ...models import elements
from .result import ControlResult


def closed_loops(config, controllers=None) -> list[ClosedLoopRun]:
    """Run every controller (default: the config's) on the config's road."""
    config = load(config)
    controllers = controllers if controllers is not None else section(config)
    sim = config.simulation(compile=False)
    return [ClosedLoop(c, sim, config.params).run() for c in controllers]


def control(config, controllers=None) -> ControlResult:
    """``susopt control`` as a call: every controller of ``config`` (a path,
    a dict of tables or a loaded config; or ``controllers``, a list of
    :class:`~susopt.controllers.Controller`) in closed loop on its road. Writes nothing."""
    config = load(config)
    runs = closed_loops(config, controllers)
    elements.warn_left_tables({run.controller.name: run.trajectory for run in runs})
    return ControlResult(runs, config.band, config.name)

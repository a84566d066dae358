"""``susopt export CONFIG --controller NAME [--out DIR]``: the MPC as dependency-free C.

:func:`export` returns an :class:`Export`; its ``save(out)`` writes into ``out``:

- ``osqp/``: the QP data and the OSQP solver (OSQP's own code generation,
  embedded mode 2: l and u change per step; the mode carries the KKT
  refactorisation that OSQP's adaptive step size ρ needs);
- ``controller_fns.c/.h``: the controller's ``pre`` (estimator, delay
  compensation, QP bounds), ``post`` (first move clipped to the force and rate
  bounds, next controller state) and ``shift`` (warm start) functions, CasADi's
  code generation of the very functions the Python controller calls
  (:mod:`susopt.controllers.mpc`);
- ``main.c``: a harness that reads ``test_vectors.csv`` (one row per controller
  step: the measurement, the road preview, then the Python ``force``), runs
  one controller step per row and prints the force(s) per line
  (``%.17g``, comma-separated for several actuators);
- ``test_vectors.csv``: recorded from the Python closed loop of the config
  (with its sensors' seeded noise);
- ``README.md``: the one gcc command that builds ``./NAME``.

Only :class:`susopt.controllers.MPC` has a C form. The controller's name
becomes the executable's file name and a word of the build command, so it
must be an :data:`susopt.output.names.IDENTIFIER` (refused with one line
otherwise); the harness checks ``test_vectors.csv`` before the first step
(:data:`~.templates.HARNESS`).
"""

from __future__ import annotations

from ...config import budget, load
from ...controllers import MPC, ClosedLoop, section
from ...errors import ConfigError, hint
from ...output.names import check_identifier
from .fmu import export_fmu
from .result import Export, test_vectors


def export(config, controller: str | None = None, *, fmu: bool = False):
    """``susopt export`` as a call: the config's controller ``controller`` (a
    name of its ``[controllers]``) run in closed loop on the config's road, its
    test vectors recorded; ``.save(out)`` writes the C (an :class:`Export`; only
    MPC controllers have a C form). With ``fmu``, the FMI 2.0 co-simulation FMUs
    instead (:func:`.fmu.export_fmu`: the plant, or the controller ``controller``).
    ``config``: a path, a dict of tables or a loaded config."""
    if fmu:
        return export_fmu(config, controller)
    config = load(config)
    if controller is None:
        raise ConfigError(config.path, "", "susopt export needs --controller NAME (the MPC to write as C), "
                          "or --fmu (FMUs of the plant or a controller)")
    controllers = {c.name: c for c in section(config, "susopt export")}
    if controller not in controllers:
        raise ConfigError(config.path, "controllers", f"--controller {controller!r} names no controller of the "
                          "config" + hint(controller or "", controllers))
    problem = check_identifier(controller, "an exported controller")
    if problem:  # it becomes the executable's file name and a word of the build command
        raise ConfigError(config.path, f"controllers.{controller}", problem)
    ctrl = controllers[controller]
    if not isinstance(ctrl, MPC):
        raise ConfigError(config.path, f"controllers.{controller}", f"a {ctrl.kind} controller has no C form; "
                          "only mpc controllers export")
    budget.check(budget.closed_loops(config, [ctrl]), config.path, "simulation.t_end",
                 "use a shorter t_end (the test vectors need no long run) or a shorter horizon")
    run = ClosedLoop(ctrl, config.simulation(compile=False), config.params).run()
    return Export(ctrl, controller, test_vectors(ctrl, run), run)

"""susopt: suspension design workbench on CasADi.

Every command of the CLI is one call that returns a result and writes
nothing until ``result.save(out)``::

    import susopt
    result = susopt.simulate("configs/quarter_car.toml")   # a path, a dict of tables or a Config
    result.metrics["peak_displacement"]
    result.plot()            # name -> matplotlib Figure
    result.save("results/qc")

``simulate``, ``validate``, ``frequency``, ``tune``, ``sweep``, ``control``,
``identify`` and ``export`` mirror the commands of the same names (one package
each under :mod:`susopt.jobs`). Importing susopt is cheap: the modules behind
these names (and pandas, SciPy, matplotlib) load on first use, and no
matplotlib backend is ever selected here.
"""

from importlib import import_module

from .errors import (
    AccuracyWarning,
    ConfigError,
    DataError,
    LinearisationWarning,
    OutputBusy,
    OutputError,
    PerformanceWarning,
    PhysicsWarning,
    ResumeWarning,
    SolverError,
    SolverWarning,
    SusoptError,
    SusoptWarning,
)
from .version import __version__

_LAZY = {
    # the commands
    "simulate": ("jobs.simulate", "simulate"),
    "validate": ("jobs.validate", "validate"),
    "frequency": ("jobs.frequency", "frequency"),
    "tune": ("jobs.tune", "tune"),
    "sweep": ("jobs.sweep", "sweep"),
    "control": ("jobs.control", "control"),
    "identify": ("jobs.identify", "identify"),
    "export": ("jobs.export", "export"),
    # building blocks
    "load": ("config", "load"),
    "Config": ("config", "Config"),
    "Simulation": ("sim", "Simulation"),
    "Trajectory": ("sim", "Trajectory"),
    "TuneResult": ("jobs.tune", "TuneResult"),
    "controllers": ("controllers", None),
    "metrics": ("metrics", None),
    "models": ("models", None),
    "roads": ("excitation.roads", None),
    "comfort": ("excitation.comfort", None),
}
"""Public name -> (module, attribute; None for the module itself), imported on first use."""

__all__ = ["AccuracyWarning", "ConfigError", "DataError", "LinearisationWarning", "OutputBusy", "OutputError",
           "PerformanceWarning", "PhysicsWarning", "ResumeWarning", "SolverError", "SolverWarning", "SusoptError",
           "SusoptWarning", "__version__", *_LAZY]


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'susopt' has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = import_module(f".{module}", __name__)
    value = getattr(value, attribute) if attribute else value
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))

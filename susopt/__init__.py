"""susopt: suspension design workbench on CasADi.

Every command of the CLI is one call that returns a result and writes
nothing until ``result.save(out)``::

    import susopt
    result = susopt.simulate("configs/quarter_car.toml")   # a path, a dict of tables or a Config
    result.metrics["peak_displacement"]
    result.plot()            # name -> matplotlib Figure
    result.save("results/qc")

``simulate``, ``validate``, ``frequency``, ``tune``, ``sweep``, ``control``,
``identify`` and ``export`` mirror the commands of the same names. Importing susopt is
cheap: the modules behind these names (and pandas, SciPy, matplotlib) load
on first use, and no matplotlib backend is ever selected here.
"""

from importlib import import_module

from .errors import ConfigError, SolverError

__version__ = "0.1.0"

_LAZY = {
    # the commands
    "simulate": ("simulation", "simulate"),
    "validate": ("validation", "validate"),
    "frequency": ("freqresp", "frequency"),
    "tune": ("tuning", "tune"),
    "sweep": ("sweeps", "sweep"),
    "control": ("controllers", "control"),
    "identify": ("identification", "identify"),
    "export": ("controllers.ccode", "export"),
    # building blocks
    "load": ("config", "load"),
    "Config": ("config", "Config"),
    "Simulation": ("simulation", "Simulation"),
    "Trajectory": ("simulation", "Trajectory"),
    "TuneResult": ("tuning", "TuneResult"),
    "metrics": ("metrics", None),
    "models": ("models", None),
    "roads": ("roads", None),
}
"""Public name -> (module, attribute; None for the module itself), imported on first use."""

__all__ = ["ConfigError", "SolverError", *_LAZY]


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

"""FMI 2.0 co-simulation FMUs of a config's plant and of its controllers.

``susopt export CONFIG --fmu [--controller NAME] [--out DIR]`` as a call::

    import susopt
    result = susopt.export("configs/quarter_car.toml", fmu=True)        # the plant
    result.to_frame()                                                    # its variables
    result.save("results/fmu")                                           # results/fmu/quarter_car.fmu
    susopt.export("configs/control_quarter_car.toml", "lqr", fmu=True)  # a controller

:func:`export_fmu` builds every FMU (C sources, a portable binary compiled with
the machine's C compiler, ``modelDescription.xml``) when it is called;
``save(out)`` writes ``out/NAME.fmu``. The plant FMU (:mod:`susopt.jobs.export.fmu.plant`)
is named by the config's ``name``, a controller FMU
(:mod:`susopt.jobs.export.fmu.controllers`) by the controller's; a semi-active
controller also writes its plant ``<config name>_<controller>.fmu``. Names
that become file names and C identifiers must match
:data:`susopt.output.names.IDENTIFIER`; variable names the FMI ``structured``
convention (:data:`susopt.jobs.export.fmu.names.VARIABLE`).
"""

from __future__ import annotations

from ....output.results import Result

__all__ = ["FMUExport", "export_fmu"]


class FMUExport(Result):
    """The FMUs of one export: ``fmus`` (name -> the ``.fmu`` archive, bytes)
    and ``specs`` (name -> :class:`susopt.jobs.export.fmu.build.FMUSpec`, the variables)."""

    command = "export"

    def __init__(self, config, specs: dict, fmus: dict[str, bytes]):
        self.config, self.specs, self.fmus = config, specs, fmus

    def to_frame(self):
        """Every FMU's variables: fmu, name, causality, variability, unit, start, description."""
        import pandas as pd
        frames = [spec.frame().assign(fmu=name) for name, spec in self.specs.items()]
        frame = pd.concat(frames, ignore_index=True)
        return frame[["fmu", *[c for c in frame.columns if c != "fmu"]]]

    def _write(self, folder) -> None:
        for name, data in self.fmus.items():
            folder.path(f"{name}.fmu").write_bytes(data)


def export_fmu(config, controller: str | None = None) -> FMUExport:
    """The plant FMU of ``config`` (a path, a dict of tables or a loaded
    config), or with ``controller`` (a name of its ``[controllers]``) that
    controller's FMU (and the plant of a semi-active device). Raises
    :class:`susopt.errors.ConfigError` for names that cannot name an FMU or
    its variables, and without a C compiler."""
    from ....config import load
    from ....errors import ConfigError
    from ....output.names import check_identifier
    from . import controllers, plant
    from .build import build
    from .names import check_variable_name
    config = load(config)
    if controller is None:
        problem = check_identifier(config.name, "an FMU")
        if problem:
            raise ConfigError(config.path, "name", problem + " (set `name` in the config)")
        specs = [plant.from_config(config)]
    else:
        problem = check_identifier(controller, "an FMU")
        if problem:
            raise ConfigError(config.path, f"controllers.{controller}", problem)
        specs = controllers.specs(config, controller)
    for spec in specs:
        problem = check_identifier(spec.name, "an FMU")
        if problem:  # the plant of a semi-active device: config name + controller name
            raise ConfigError(config.path, "name", problem)
        bad = next((v.name for v in spec.variables if check_variable_name(v.name)), None)
        if bad is not None:
            raise ConfigError(config.path, "model", check_variable_name(bad))
    return FMUExport(config, {s.name: s for s in specs}, {s.name: build(s, config.path) for s in specs})

"""The result of ``susopt identify``: numbers as attributes, files on ``save``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...output.results import Result
from .figures import fit_figure, output_unit
from .params import toml_text

FILES = ("identified.json", "fit.csv", "validation.csv", "fit.png", "params.toml")


@dataclass
class IdentifyResult(Result):
    """Estimated parameters with their uncertainty, and the fit statistics.

    ``parameters``: name -> {value, std_error, ci95, std_error_robust,
    ci95_robust} of the estimated ones (``std_error`` assumes white residuals,
    ``std_error_robust`` allows for autocorrelated ones:
    :mod:`susopt.jobs.identify.uncertainty`); ``values``: every model parameter
    (SI); ``covariance``/``correlation`` (white noise) and
    ``covariance_robust``/``correlation_robust`` over ``names``;
    ``uncertainty``: the block that ``[tune.uncertainty] from =`` reads;
    ``fit``/``validation``: output -> rmse, nrmse, r2, ...; ``wall_time`` (s);
    ``damper``: the [damper] table for ``susopt control``.
    """

    config: object
    status: str
    converged: bool
    values: dict
    parameters: dict
    names: list
    covariance: np.ndarray
    correlation: np.ndarray
    poorly_identified: list
    fit: dict
    validation: dict | None
    wall_time: float
    estimator: dict
    fit_simulated: np.ndarray
    validation_simulated: np.ndarray | None
    damper: dict | None
    covariance_robust: np.ndarray
    correlation_robust: np.ndarray
    uncertainty: dict

    # -- tables -----------------------------------------------------------------
    def to_frame(self):
        """One row per estimated parameter: value, std_error, ci95, the robust ones, bounds, unit."""
        import pandas as pd
        system = self.config.system
        rows = []
        for v in self.config.variables:
            p = self.parameters[v.name]
            rows.append({"parameter": v.name, "value": p["value"], "std_error": p["std_error"],
                         "ci95_low": p["ci95"][0], "ci95_high": p["ci95"][1],
                         "std_error_robust": p["std_error_robust"], "ci95_robust_low": p["ci95_robust"][0],
                         "ci95_robust_high": p["ci95_robust"][1], "lower": v.lower,
                         "upper": v.upper, "unit": system.param(v.name).unit})
        return pd.DataFrame(rows)

    def record_frame(self, which: str = "fit"):
        """t, the inputs, then measured/simulated/residual per output, over the window."""
        import pandas as pd
        record = self.config.record if which == "fit" else self.config.validation
        sim = self.fit_simulated if which == "fit" else self.validation_simulated
        m = record.mask
        cols = {"t": record.t[m]}
        cols.update((k, v[m]) for k, v in record.inputs.items())
        for k, c in enumerate(self.config.outputs):
            meas = record.outputs[c.name][m]
            cols[f"{c.name}.measured"] = meas
            cols[f"{c.name}.simulated"] = sim[k][m]
            cols[f"{c.name}.residual"] = sim[k][m] - meas
        return pd.DataFrame(cols)

    def as_dict(self) -> dict:
        system = self.config.system
        units = {"wall_time": "s", "window": "s"}
        units.update({f"parameters.{n}": system.param(n).unit for n in self.names})
        units.update({f"uncertainty.covariance.{a}.{b}": _product(system.param(a).unit, system.param(b).unit)
                      for a in self.names for b in self.names})
        units["uncertainty.bandwidth"] = "samples"
        units.update({f"{part}.{c.name}.{s}": output_unit(c.name) for part in ("fit", "validation")
                      for c in self.config.outputs for s in ("rmse", "bias", "max_abs_error")})
        units.update({"nrmse": "-", "r2": "-", "correlation": "-"})
        record = self.config.record
        return {
            "status": self.status, "converged": self.converged, "model": system.kind,
            "parameters": self.parameters,
            "fixed": {n: v for n, v in self.values.items() if n not in self.parameters},
            "correlation": {a: {b: self.correlation[i, j] for j, b in enumerate(self.names)}
                            for i, a in enumerate(self.names)},
            "covariance": {a: {b: self.covariance[i, j] for j, b in enumerate(self.names)}
                           for i, a in enumerate(self.names)},
            "correlation_robust": {a: {b: self.correlation_robust[i, j] for j, b in enumerate(self.names)}
                                   for i, a in enumerate(self.names)},
            "uncertainty": self.uncertainty,
            "poorly_identified": self.poorly_identified, "fit": self.fit, "validation": self.validation,
            "wall_time": self.wall_time, "estimator": self.estimator,
            "data": {"file": str(record.path), "window": list(record.window),
                     "samples": int(record.mask.sum()),
                     "validation_file": str(self.config.validation.path) if self.config.validation else None,
                     "validation_window": list(self.config.validation.window) if self.config.validation else None},
            "damper": self.damper, "units": units,
        }

    # -- files ------------------------------------------------------------------
    command = "identify"

    def _write(self, folder) -> None:
        """identified.json, fit.csv, validation.csv (with a validation record), params.toml; the figure: fit.png."""
        folder.json("identified.json", self.as_dict())
        folder.csv("fit.csv", self.record_frame("fit"))
        if self.config.validation is not None:
            folder.csv("validation.csv", self.record_frame("validation"))
        folder.text("params.toml", toml_text(self))

    def plot(self) -> dict:
        """{"fit.png": figure}: measured and simulated outputs, residuals; for a
        damper the force-velocity and force-displacement loops."""
        return {"fit.png": fit_figure(self)}


def _product(a: str, b: str) -> str:
    """The unit of a covariance entry: the product of the two parameters' units ("-": none)."""
    units = [u if " " not in u and "/" not in u else f"({u})" for u in (a, b) if u not in ("-", "")]
    if len(units) == 2 and units[0] == units[1]:
        return f"{units[0]}^2"
    return " ".join(units) or "-"

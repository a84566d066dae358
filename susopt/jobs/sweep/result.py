"""The result of ``susopt sweep``: sweep.csv, sensitivity.csv (sobol.csv), sweep.json and the figures."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...output.results import Result
from .conditions import aggregate
from .spec import SweepSpec


@dataclass
class SweepResult(Result):
    """What :func:`sweep` computed, in memory; ``save(out)`` writes the CLI's files.

    ``table`` (designs × ``columns``): the variables, the metrics and the
    flags ``wheel_lift_off`` (``min_tire_load_ratio`` <= 0) and ``feasible``
    (every [sweep.constraints] limit met), as in sweep.csv. ``best``: column
    -> value of the design with the smallest ``best_metric`` among the
    feasible ones (empty if none); ``nan``: metric -> number of designs with a
    NaN value (a settling time still outside the band at the end).
    """

    name: str
    spec: SweepSpec
    units: dict[str, str]
    table: np.ndarray
    best: dict
    sensitivity_columns: dict
    sobol_columns: dict | None
    nan: dict[str, int]
    config_hash: str
    computed: int
    resumed_chunks: int
    elapsed: float
    workers: int | None
    scheduler: str | None
    lanes: int | None
    conditions: object = None
    """The :class:`susopt.jobs.sweep.conditions.ConditionStudy` of a sweep with road
    variables or scenarios, else None."""
    files: list[str] = field(default_factory=list)

    @property
    def columns(self) -> list[str]:
        return self.spec.columns

    @property
    def points(self) -> int:
        return len(self.table)

    @property
    def rate(self) -> float:
        """Designs computed per second (NaN if none were)."""
        return self.computed / self.elapsed if self.elapsed > 0 and self.computed else float("nan")

    def column(self, name: str) -> np.ndarray:
        return self.table[:, self.columns.index(name)]

    def to_frame(self):
        """sweep.csv as a pandas DataFrame (from memory)."""
        import pandas as pd
        frame = pd.DataFrame(self.table, columns=self.columns)
        for flag in ("wheel_lift_off", "feasible"):
            if flag in frame:
                frame[flag] = frame[flag].astype(bool)
        return frame

    @property
    def sensitivity(self):
        """sensitivity.csv as a pandas DataFrame."""
        import pandas as pd
        return pd.DataFrame(self.sensitivity_columns)

    @property
    def sobol(self):
        """sobol.csv as a pandas DataFrame (method sobol), else None."""
        import pandas as pd
        return None if self.sobol_columns is None else pd.DataFrame(self.sobol_columns)

    def summary(self) -> dict:
        """The content of sweep.json."""
        spec = self.spec
        counts = {}
        if spec.lift_off:
            counts["lift_off_designs"] = int(self.column("wheel_lift_off").sum())
        if spec.constraints:
            counts["feasible_designs"] = int(self.column("feasible").sum())
        units = {**{c: self.units[c] for c in self.columns}, "elapsed_s": "s", "designs_per_s": "1/s",
                 **{f"constraints.{m}": self.units[m] for m in spec.constraints}}
        return {"name": self.name, "config_hash": self.config_hash, "method": spec.method,
                "points": self.points, "chunk": spec.chunk, "chunks": -(-self.points // spec.chunk),
                "resumed_chunks": self.resumed_chunks, "computed": self.computed, "elapsed_s": self.elapsed,
                "designs_per_s": self.rate, "workers": self.workers, "scheduler": self.scheduler,
                "lanes": self.lanes, "columns": self.columns, "best_metric": spec.best,
                "constraints": {m: limit.as_json() for m, limit in spec.constraints.items()},
                "best": self.best or None, **self._conditions(), **counts,
                "scenarios": [{"name": s.name, "weight": s.weight, "params": s.params, "road": s.road}
                              for s in spec.scenarios], "aggregate": spec.aggregate if spec.scenarios else None,
                "nan": self.nan, "units": units}

    def headline(self, shown: int = 4) -> str:
        """One line on the best design (the CLI's summary): with road
        variables the best over the worst condition and the best of the first
        ``shown`` conditions (the rest in sweep.json's ``best_per_condition``)."""
        spec, best, study = self.spec, self.best, self.conditions
        roads = study.variables if study is not None else []
        if not best:
            return f"no design has a finite {spec.best}" + (" and meets the constraints" if spec.constraints else "") + (
                " in every condition" if roads else "")
        design = ", ".join(f"{v.name} = {best[v.name]:.6g}" for v in spec.variables if v.name not in roads)
        lift = " (a wheel lifts off)" if best.get("wheel_lift_off") else ""
        if not roads:
            return f"best {spec.best} = {best[spec.best]:.6g} at {design}{lift}"
        worst = ", ".join(f"{n} = {best[n]:.6g}" for n in roads)
        line = (f"best {spec.best} over the worst condition = {best[spec.best]:.6g} at {design or 'the config design'}"
                f" (worst at {worst}){lift}")
        if not study.design_variables:
            return line
        items = []
        for entry in study.per_condition[:shown]:
            where = ", ".join(f"{k} = {v:.6g}" if k != "scenario" else v for k, v in entry["condition"].items())
            found = entry["best"]
            items.append(f"{where}: " + (", ".join(f"{k} = {v:.6g}" for k, v in found["design"].items())
                                         + f" ({found['metrics'][spec.best]:.6g})" if found else "none feasible"))
        more = len(study.per_condition) - shown
        return line + "; best per condition: " + "; ".join(items) + (f"; {more} more in sweep.json" if more > 0 else "")

    def aggregate(self, values: np.ndarray) -> np.ndarray:
        """``values`` (scenarios × ...) combined over the scenarios as the sweep's ``aggregate`` says."""
        return aggregate(self.spec, values)

    def _conditions(self) -> dict:
        """sweep.json's condition entries (a sweep with road variables or scenarios)."""
        if self.conditions is None:
            return {}
        study = self.conditions
        return {"best_over": "worst condition" if study.variables else spec_aggregate(self.spec),
                "conditions": study.summary(),
                "best_over_worst_condition": study.robust, "best_per_condition": study.per_condition}

    def plot(self) -> dict:
        """The figures of :meth:`save` (name -> matplotlib Figure), not saved."""
        from . import figures as sweep_plots
        return sweep_plots.figures(self)

    command = "sweep"

    def _write(self, folder):
        """sweep.csv, sensitivity.csv (sobol.csv) and sweep.json."""
        flags = {c for c in ("wheel_lift_off", "feasible") if c in self.columns}
        _write_csv(folder.path("sweep.csv"), self.columns, self.table.T, flags)
        _write_csv(folder.path("sensitivity.csv"), list(self.sensitivity_columns),
                   list(self.sensitivity_columns.values()))
        if self.sobol_columns is not None:
            _write_csv(folder.path("sobol.csv"), list(self.sobol_columns), list(self.sobol_columns.values()))
        folder.json("sweep.json", self.summary())

    def _write_figures(self, folder):
        """heatmap.png, curves.png or scatter.png, tornado.png (sobol.png)."""
        from . import figures as sweep_plots
        for name, fig in self.plot().items():
            sweep_plots.save(fig, folder.path(f"{name}.png"))


def spec_aggregate(spec) -> str:
    """How the best design combines the scenarios: "worst condition" or "mean over the scenarios"."""
    return "worst condition" if spec.aggregate == "worst" else "mean over the scenarios"


def _write_csv(path: Path, header: list[str], columns, flags=frozenset()):
    """CSV of ``columns`` (one sequence per header name): floats at full
    precision (shortest round-trip repr), NaN as an empty field, flag columns
    as True/False (what pandas writes), without pandas: 4 times faster than
    ``DataFrame.to_csv`` on a 10,000-design table, and no pandas import."""
    cells = []
    for name, col in zip(header, columns):
        col = np.asarray(col)
        if name in flags:
            cells.append(np.where(col > 0, "True", "False").tolist())
        elif col.dtype.kind == "f":
            cells.append(["" if x != x else repr(x) for x in col.tolist()])
        else:
            cells.append([str(x) for x in col.tolist()])
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        fh.writelines(",".join(row) + "\n" for row in zip(*cells))

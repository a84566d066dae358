"""The result of ``susopt control``: metrics, trajectories and the comparison plot.

:class:`ControlResult` holds the closed-loop runs (:class:`susopt.controllers.ClosedLoopRun`,
one per controller); nothing is written until :meth:`ControlResult.save`, which
writes exactly the files of the CLI: ``metrics.csv`` (one row per controller),
``trajectories.csv``, ``comparison.png`` and ``control.json`` (the metrics per
controller, QP solver statuses and a ``units`` map). The plot draws the force and
travel limits from the controllers themselves, so controllers built in Python
plot without a config.
"""

from __future__ import annotations

import numpy as np

from ...metrics.registry import wheel_lift_off
from ...output.results import Result
from .figures import comparison_figure, limits

EXTRA_UNITS = {"peak_displacement_change_pct": "%", "energy_used": "J", "energy_dissipated": "J",
               "solve_time_median": "s", "solve_time_p95": "s", "solve_time_max": "s"}
"""Units of the closed-loop columns beyond the model metrics."""

FILES = ("metrics.csv", "trajectories.csv", "comparison.png", "control.json")
"""What :meth:`ControlResult.save` writes."""


def units() -> dict[str, str]:
    """Unit of every column of ``metrics.csv``."""
    from ...metrics.registry import REGISTRY
    return {**{k: m.unit for k, m in REGISTRY.items()}, **EXTRA_UNITS}


def metrics_frame(results, band: float | None = None):
    """One row per controller: name, kind, the metrics; plus the change of
    peak displacement against the first passive controller (%)."""
    import pandas as pd
    rows = [{"controller": r.controller.name, "kind": r.controller.kind, **r.metrics(band)} for r in results]
    frame = pd.DataFrame(rows)
    passive = frame.index[frame["kind"] == "passive"]
    if len(passive):
        base = frame.loc[passive[0], "peak_displacement"]
        frame.insert(3, "peak_displacement_change_pct", 100.0 * (frame["peak_displacement"] / base - 1.0))
    return frame


COMPARED = ("peak_acceleration", "rms_weighted_acceleration", "vdv_weighted_acceleration")
"""Metrics in which a rig-identified damper is compared with the passive car."""


def identified_models(results) -> list[str]:
    """What the controllers with a rig-identified damper (``identified``) use, one line each."""
    return [f"{r.controller.name}: the damper is {r.controller.identified}" for r in results
            if getattr(r.controller, "identified", None) is not None]


def worse_than_passive(results, frame) -> list[str]:
    """Where a rig-identified damper makes the car worse than the first
    passive controller in a metric of :data:`COMPARED`, one line per controller."""
    passive = frame.index[frame["kind"] == "passive"]
    if not len(passive):
        return []
    base, name, notes = frame.loc[passive[0]], frame.loc[passive[0], "controller"], []
    for i, r in enumerate(results):
        if getattr(r.controller, "identified", None) is None:
            continue
        worse = [f"{m} {frame.loc[i, m]:.3g} against {base[m]:.3g} {units()[m]}" for m in COMPARED
                 if m in frame and frame.loc[i, m] > base[m]]
        if worse:
            notes.append(f"{r.controller.name}: the rig-identified damper makes the car worse than the passive "
                         f"{name!r}: " + ", ".join(worse))
    return notes


def held_commands(result) -> np.ndarray:
    """Commands held on the simulation grid (n_u × (N+1))."""
    n = result.trajectory.t.size
    m = int(round(result.controller.dt / result.trajectory.simulation.dt))
    return result.commands[:, np.minimum(np.arange(n) // m, result.commands.shape[1] - 1)]


def trajectories_frame(results):
    """``t``, the road, then per controller ``<name>.<output>`` (outputs with
    the actual actuator forces), ``<name>.<input>`` (force, N) and
    ``<name>.command.<input>`` (the held command in the actuator's unit)."""
    import pandas as pd
    first = results[0].trajectory
    model = first.model
    cols = {"t": first.t}
    cols.update(zip(model.disturbances, first.W))
    for r in results:
        name, tr = r.controller.name, r.trajectory
        cols.update((f"{name}.{n}", y) for n, y in zip(model.output_names, tr.Y))
        cols.update((f"{name}.{n}", f) for n, f in zip(model.inputs, r.forces) if n not in model.output_names)
        cols.update((f"{name}.command.{n}", c) for n, c in zip(model.inputs, held_commands(r)))
    return pd.DataFrame(cols)


def failures(results) -> list[tuple[str, str]]:
    """(controller, status) of every QP solve that did not converge."""
    return [(r.controller.name, s) for r in results for s in getattr(r.controller, "statuses", [])
            if s not in USABLE]


USABLE = ("solved", "solved inaccurate", "maximum iterations reached")
"""QP statuses whose solution the MPC applies (the last iterate at the iteration
limit: its first move is clipped to the hard bounds)."""


class ControlResult(Result):
    """Closed-loop runs of several controllers on one plant and road.

    ``runs``: one :class:`susopt.controllers.ClosedLoopRun` per controller;
    ``metrics``: the metrics frame (one row per controller); ``status``:
    "solved" or the first failed QP status; ``failed``: (controller, status)
    of every failed QP solve; ``name``: a label for titles; ``notes``: the
    damper models of rig-identified dampers (:func:`identified_models`) and
    ``worse``, where they do worse than the passive car (:func:`worse_than_passive`).
    """

    command = "control"

    def __init__(self, runs, band: float | None = None, name: str = "control"):
        self.runs, self.band, self.name = list(runs), band, name
        self.metrics = metrics_frame(self.runs, band)
        self.failed = failures(self.runs)
        self.status = "solved" if not self.failed else self.failed[0][1]
        self.worse = worse_than_passive(self.runs, self.metrics)
        self.notes = identified_models(self.runs) + self.worse

    def to_frame(self):
        """The trajectories (columns as in ``trajectories.csv``)."""
        return trajectories_frame(self.runs)

    def plot(self) -> dict:
        """{"comparison": the comparison figure} (not saved)."""
        kind = self.runs[0].trajectory.simulation.excitation.kind
        return {"comparison": comparison_figure(self.runs, f"{self.name}: controllers in closed loop ({kind} road)")}

    def summary(self) -> dict:
        """``control.json``: per controller its metrics and QP statuses, with units."""
        rows = self.metrics.to_dict(orient="records")
        return {"name": self.name, "status": self.status,
                "controllers": {row["controller"]: {k: v for k, v in row.items() if k != "controller"}
                                for row in rows},
                "limits": {r.controller.name: limits(r.controller) for r in self.runs},
                "failed_solves": len(self.failed), "notes": self.notes,
                "wheel_lift_off": {r.controller.name: wheel_lift_off(row) for r, row in zip(self.runs, rows)
                                   if "min_tire_load_ratio" in row},
                "iteration_limited_solves": {r.controller.name: sum(s == "maximum iterations reached" for s in
                                                                    getattr(r.controller, "statuses", []))
                                             for r in self.runs if r.controller.optimisation},
                "units": {**units(), "limits.force": "N", "limits.suspension_travel": "m"}}

    def _write(self, folder) -> None:
        folder.csv("metrics.csv", self.metrics)
        folder.csv("trajectories.csv", self.to_frame())
        folder.json("control.json", self.summary())

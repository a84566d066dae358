"""The result of ``susopt control``: metrics, trajectories and the comparison plot.

:class:`ControlResult` holds the closed-loop runs (:class:`susopt.controllers.Result`,
one per controller); nothing is written until :meth:`ControlResult.save`, which
writes exactly the files of the CLI: ``metrics.csv`` (one row per controller),
``trajectories.csv``, ``comparison.png`` and ``control.json`` (the metrics per
controller, QP solver statuses and a ``units`` map). The plot draws the force and
travel limits from the controllers themselves, so controllers built in Python
plot without a config.
"""

from __future__ import annotations

import numpy as np

from ..results import Result

EXTRA_UNITS = {"peak_displacement_change_pct": "%", "energy_used": "J", "energy_dissipated": "J",
               "solve_time_median": "s", "solve_time_p95": "s", "solve_time_max": "s"}
"""Units of the closed-loop columns beyond the model metrics."""

FILES = ("metrics.csv", "trajectories.csv", "comparison.png", "control.json")
"""What :meth:`ControlResult.save` writes."""


def units() -> dict[str, str]:
    """Unit of every column of ``metrics.csv``."""
    from ..metrics import REGISTRY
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


def limits(controller) -> dict[str, float]:
    """The force (N) and travel (m) limits a controller holds, where finite."""
    out = {}
    force = getattr(controller.actuator, "limit", np.inf)
    if np.isfinite(force):
        out["force"] = float(force)
    travel = (getattr(controller, "limits", None) or {}).get("suspension_travel")
    if travel is not None and np.isfinite(travel):
        out["suspension_travel"] = float(travel)
    return out


def comparison_figure(results, title: str | None = None):
    """Road, then four panels against time: primary displacement, body
    acceleration, suspension travel and actuator force (worst corner), one
    line per controller; the travel and force limits of the controllers dashed,
    labelled with the controllers that hold them."""
    import matplotlib.pyplot as plt
    first = results[0].trajectory
    roles = first.model.roles
    panels = [(roles["displacement"], "body displacement (mm)", 1e3),
              (roles.get("acceleration", ()), "body acceleration (m/s²)", 1.0),
              (roles.get("travel", ()), "suspension travel (mm)", 1e3)]
    fig, axes = plt.subplots(5, 1, figsize=(9, 11), sharex=True, gridspec_kw={"height_ratios": [1, 2, 2, 2, 2]})
    axes[0].plot(first.t, 1e3 * first.W[0], "k", lw=1)
    axes[0].set_ylabel("road (mm)")
    owners: dict[tuple[str, float], list[str]] = {}
    for r in results:
        tr = r.trajectory
        line = None
        for ax, (names, label, scale) in zip(axes[1:], panels):
            if names:
                y = tr.output(names).reshape(len(names), -1)
                line, = ax.plot(tr.t, scale * y[np.argmax(np.abs(y).max(axis=1))], label=r.controller.name,
                                lw=1.2)
                ax.set_ylabel(label)
        axes[4].plot(tr.t, r.forces[np.argmax(np.abs(r.forces).max(axis=1))], label=r.controller.name, lw=1.2,
                     color=None if line is None else line.get_color())
        for key, value in limits(r.controller).items():
            owners.setdefault((key, value), []).append(r.controller.name)
    for (key, value), names in owners.items():
        ax, scale, unit = (axes[4], 1.0, "N") if key == "force" else (axes[3], 1e3, "m")
        for s in (1, -1):
            ax.axhline(s * scale * value, color="grey", ls="--", lw=0.8)
        ax.annotate(f"{key.replace('_', ' ')} limit {value:g} {unit} ({', '.join(names)})",
                    (0.005, scale * value), xycoords=("axes fraction", "data"), fontsize=7, color="grey",
                    va="top", xytext=(0, -2), textcoords="offset points")
    axes[4].set_ylabel("actuator force (N)")
    axes[4].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 7), fontsize=8,
               bbox_to_anchor=(0.5, 0.965))
    fig.suptitle(title or f"controllers in closed loop ({first.simulation.excitation.kind} road)", y=0.985)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig


def failures(results) -> list[tuple[str, str]]:
    """(controller, status) of every QP solve that did not converge."""
    return [(r.controller.name, s) for r in results for s in getattr(r.controller, "statuses", [])
            if s not in USABLE]


USABLE = ("solved", "solved inaccurate", "maximum iterations reached")
"""QP statuses whose solution the MPC applies (the last iterate at the iteration
limit: its first move is clipped to the hard bounds)."""


class ControlResult(Result):
    """Closed-loop runs of several controllers on one plant and road.

    ``runs``: one :class:`susopt.controllers.Result` per controller;
    ``metrics``: the metrics frame (one row per controller); ``status``:
    "solved" or the first failed QP status; ``failed``: (controller, status)
    of every failed QP solve; ``name``: a label for titles.
    """

    command = "control"

    def __init__(self, runs, band: float | None = None, name: str = "control"):
        self.runs, self.band, self.name = list(runs), band, name
        self.metrics = metrics_frame(self.runs, band)
        self.failed = failures(self.runs)
        self.status = "solved" if not self.failed else self.failed[0][1]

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
                "failed_solves": len(self.failed),
                "iteration_limited_solves": {r.controller.name: sum(s == "maximum iterations reached" for s in
                                                                    getattr(r.controller, "statuses", []))
                                             for r in self.runs if r.controller.optimisation},
                "units": {**units(), "limits.force": "N", "limits.suspension_travel": "m"}}

    def _write(self, folder) -> None:
        folder.csv("metrics.csv", self.metrics)
        folder.csv("trajectories.csv", self.to_frame())
        folder.json("control.json", self.summary())

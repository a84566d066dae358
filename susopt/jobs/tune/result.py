"""The result of ``susopt tune``: result.json, trajectory.csv (pareto.csv, uncertainty.csv) and the figures."""

from __future__ import annotations

from dataclasses import dataclass, field

from ...output.results import Result
from .figures import comparison_figure, pareto_figure, uncertainty_figure


@dataclass
class TuneResult(Result):
    """What :func:`tune` returns: the numbers of ``result.json`` as attributes
    (:meth:`as_dict`), the baseline and tuned trajectories, the per-start
    records and the Pareto front; under ``[tune.uncertainty]`` the
    ``uncertainty`` block (the Monte-Carlo check) and its ``samples``
    (:class:`susopt.analysis.montecarlo.MonteCarlo`). Nothing is written until :meth:`save`.

    ``status``: ``optimal``, ``infeasible`` or ``not_converged``
    (:data:`susopt.jobs.tune.run.STATUSES`); ``solver_status``: the solver's
    own status of the reported design's last solve (IPOPT's words)."""

    status: str
    solver_status: str
    variables: dict
    baseline: dict
    tuned: dict
    objective: dict
    solver: dict
    constraints: dict
    starts: list
    pareto: list | None
    units: dict = field(default_factory=dict)
    scenarios: dict | None = None
    trajectories: dict = field(repr=False, default_factory=dict)
    figure_options: dict = field(repr=False, default_factory=dict)
    uncertainty: dict | None = None
    samples: object = field(repr=False, default=None)

    @property
    def feasible(self) -> bool:
        return all(c["satisfied"] for c in self.constraints.values()) and not self.unmet_chance()

    def unmet_chance(self) -> list[str]:
        """One line per chance constraint the Monte-Carlo check of the tuned design does not meet."""
        chance = (self.uncertainty or {}).get("tuned", {}).get("chance_constraints", {})
        return [f"P({m} <= {c['limit']:g}) = {c['monte_carlo']:.4g} (95 % Wilson interval {c['ci95'][0]:.4g} to "
                f"{c['ci95'][1]:.4g}) < {c['probability']:g} (tune.constraints.{m})"
                for m, c in chance.items() if not c["met"]]

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("status", "solver_status", "variables", "baseline", "tuned",
                                             "objective", "solver", "constraints", "starts")}
        if self.pareto is not None:
            out["pareto"] = self.pareto
        if self.scenarios is not None:
            out["aggregate"] = self.figure_options["aggregate"]
            out["scenarios"] = self.scenarios
        if self.uncertainty is not None:
            out["uncertainty"] = self.uncertainty
        out["units"] = self.units
        return out

    def to_frame(self):
        """Baseline and tuned trajectories side by side (``trajectory.csv``):
        column ``t``, then ``baseline.<column>`` and ``tuned.<column>`` (with
        scenarios ``<scenario>.baseline.<column>``, ``<scenario>.tuned.<column>``;
        the qualifier-dot scheme of every command's tables)."""
        import pandas as pd
        frames = {label.replace(": ", "."): traj.frame() for label, traj in self.trajectories.items()}
        first = next(iter(frames.values()))
        return pd.concat([first[["t"]], *(f.drop(columns="t").add_prefix(f"{label}.") for label, f in frames.items())],
                         axis=1)

    def pareto_frame(self):
        """The Pareto front (``pareto.csv``), or None without a front."""
        import pandas as pd
        return None if self.pareto is None else pd.DataFrame(self.pareto)

    def plot(self) -> dict:
        """Figures (not saved): ``comparison``, with a front ``pareto``, under
        ``[tune.uncertainty]`` ``uncertainty`` (the Monte-Carlo histograms)."""
        figures = {"comparison": comparison_figure(self)}
        if self.pareto:
            figures["pareto"] = pareto_figure(self)
        if self.samples is not None:
            figures["uncertainty"] = uncertainty_figure(self.samples, self.uncertainty)
        return figures

    command = "tune"

    def _write(self, folder) -> None:
        """result.json, trajectory.csv (pareto.csv, uncertainty.csv); the figures: comparison.png (pareto.png,
        uncertainty.png)."""
        folder.json("result.json", self.as_dict())
        folder.csv("trajectory.csv", self.to_frame())
        if self.pareto:
            folder.csv("pareto.csv", self.pareto_frame())
        if self.samples is not None:
            folder.csv("uncertainty.csv", self.samples.frame())

"""Robust tuning problems: the worst case over covering points, and mean + k σ.

``[tune] robust = "worst"`` (:class:`PointsProblem`): the objective and every
limit hold at the covering points of the ``[tune.uncertainty]`` population
(:meth:`susopt.analysis.uncertainty.Population.points`: the sigma points or
the corners of the ``level`` ellipsoid, and its centre), each point one
scenario of the tuner's NLP with its own rollout, the objective the largest
over the points (an epigraph, exact and smooth where two points tie). A point
moves the uncertain parameters from the design: a parameter that is not a
design variable takes the point's value; a design variable with a spread
(its tolerance) is held at the point's offset from the design's value —
scale (1 + r u) for a percentage r, offset s u for an absolute std s — through
the NLP's case maps, so that its derivatives stay exact.

``robust = "moments"`` and chance constraints: :mod:`susopt.jobs.tune.moments`.

After every tune under ``[tune.uncertainty]`` (robust or nominal) :func:`check`
evaluates the population at the baseline and the tuned design with the sweep
kernel (:mod:`susopt.analysis.montecarlo`).
"""

from __future__ import annotations

import numpy as np

from ...config.scenarios import Scenario
from .problem import ScenarioProblem, TuningProblem

CENTRE = "centre"
"""The label of the population's centre among the covering points."""


class PointsProblem(ScenarioProblem):
    """``robust = "worst"``: a :class:`~susopt.jobs.tune.problem.ScenarioProblem`
    whose scenarios are the covering points (labels :attr:`labels`, standard
    coordinates :attr:`xi`), aggregated by their worst. Metrics and
    trajectories are dicts point label -> value; :meth:`summary` and
    :meth:`nominal` give the centre's (the nominal design)."""

    FORMULATION = "single shooting over the covering points (worst case), second-order sensitivity rollouts"

    def __init__(self, simulation, params, spec, band: float, file="<api>"):
        import dataclasses
        robust = spec.robust
        self.population = robust.uncertainty.population
        self.xi, self.labels = self.population.points(robust.points, robust.level)
        cases = tuple(Scenario(label, excitation=simulation.excitation) for label in self.labels)
        spec = dataclasses.replace(spec, scenarios=cases, aggregate="worst")
        TuningProblem.__init__(self, simulation, params, spec, band, file)
        self.cases = cases
        self.omega = np.full(len(cases), 1.0 / len(cases))
        self.sims = {c.name: simulation for c in cases}  # one road: the compiled rollout is shared

    def point_values(self, params: dict) -> dict:
        """Point label -> the uncertain parameters' values (name -> value) at the design ``params``."""
        values = self.population.values(params, self.xi)
        return {label: dict(zip(self.population.names, map(float, row))) for label, row in zip(self.labels, values)}

    def case_params(self, params) -> dict:
        """Point label -> the full parameter dict of design ``params`` at that point."""
        return {label: {**params, **values} for label, values in self.point_values(params).items()}

    def case_limits(self, limits) -> dict:
        return {label: dict(limits) for label in self.labels}

    def evaluate(self, params, full: bool = False):
        values, trajectories = {}, {}
        for label, case in self.case_params(params).items():
            values[label], trajectories[label] = self._run(self.sim, case, full)
        return values, trajectories

    def summary(self, metrics) -> dict:
        """The nominal design's metrics (the centre point)."""
        return metrics[CENTRE]

    def nominal(self, trajectory):
        return trajectory[CENTRE]

    def case_maps(self) -> list:
        """Per point (offset, scale) over the parameter vector (:class:`susopt.jobs.tune.nlp.TuningNLP`):
        a design variable with a spread is offset + scale ∘ its design value."""
        names = self.model.param_names
        u = self.xi @ self.population.factor.T
        maps = []
        for row in u:
            offset, scale = np.zeros(len(names)), np.ones(len(names))
            for j, spread in enumerate(self.population.spreads):
                if spread.name in self.names:
                    i = names.index(spread.name)
                    offset[i], scale[i] = spread.std * row[j], 1.0 + spread.relative * row[j]
            maps.append((offset, scale))
        return maps

    @property
    def nlp(self):
        if self._nlp is None:
            from . import nlp as _nlp
            bases = self.case_params(self.params)
            cases = [(self.sim, bases[label]) for label in self.labels]
            self._nlp = _nlp.TuningNLP(self.sim, cases[0][1], self.names, self.lower, self.upper, self.metrics,
                                       self.scales, self.band, window=self._window(),
                                       fine=[self.fine[label] for label in self.labels], scenarios=cases,
                                       aggregate="worst", case_maps=self.case_maps())
        return self._nlp

    def points_report(self, tuned_params: dict, baseline, tuned) -> dict:
        """The ``points`` of result.json's uncertainty block: the point set,
        its level and radius, and per point its standard coordinates, the
        parameter values at the tuned design and the baseline and tuned metrics."""
        robust = self.spec.robust
        values = self.point_values(tuned_params)
        return {"kind": robust.points, "level": robust.level, "radius": self.population.radius(robust.level),
                "points": [{"label": label, "standard": dict(zip(self.population.names, map(float, xi))),
                            "parameters": values[label], "baseline": baseline[label], "tuned": tuned[label]}
                           for label, xi in zip(self.labels, self.xi)]}


def problem(simulation, params, spec, band: float, file):
    """The robust tuning problem of ``spec``: ``robust = "worst"`` a
    :class:`PointsProblem`, ``"moments"`` (or chance constraints without a
    mode) a :class:`susopt.jobs.tune.moments.MomentsProblem`; None when the
    design is nominal."""
    robust = spec.robust
    if robust is None or (robust.mode is None and not robust.chance):
        return None
    if robust.mode == "worst":
        return PointsProblem(simulation, params, spec, band, file)
    from .moments import MomentsProblem
    return MomentsProblem(simulation, params, spec, band, file)


def check(problem_, spec, baseline_params: dict, tuned_params: dict):
    """(block, montecarlo): the ``uncertainty`` block of result.json and the
    :class:`susopt.analysis.montecarlo.MonteCarlo` samples of the Monte-Carlo
    check of the baseline and the tuned design (the metrics of the objective
    and the limits, and every chance constraint)."""
    from ...analysis import montecarlo
    robust = spec.robust
    u = robust.uncertainty
    metrics = tuple(dict.fromkeys([*spec.objective, *spec.constraints]))
    designs = {"baseline": baseline_params, "tuned": tuned_params}
    simulation = getattr(problem_, "plain", problem_.sim)  # the moments' problem simulates a sensitivity model
    mc = montecarlo.evaluate(simulation, problem_.params, designs, u.population, u.samples, u.seed, metrics,
                             spec.constraints, robust.chance, problem_.band)
    block = {"robust": robust.mode, "population": u.summary(),
             "baseline": mc.summary("baseline"), "tuned": mc.summary("tuned")}
    return block, mc


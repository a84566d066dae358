"""``[tune] robust = "moments"`` and chance constraints: each metric on mean + κ σ, in one NLP with exact derivatives.

The moments are first order in the uncertain parameters q
(:mod:`susopt.analysis.first_order`): mean = the metric at the population's
centre, σ² = gᵀ Σ g with g = d metric / d q. The tuner's NLP
(:class:`MomentsNLP`, a :class:`susopt.jobs.tune.nlp.TuningNLP`) rolls out
:func:`susopt.analysis.first_order.sensitivity_model` of the model, whose
outputs include dy/dq; its second-order sensitivity rollout in the design z
then gives y and dy/dq with their exact first and second derivatives in z,
and σ's gradient and Hessian in z are exact too. Σ follows the design: a
percentage spread of a design variable is of its value at the iterate.

**The terms** (:class:`Term`): an objective term or plain limit on mean + k σ
(κ = k with ``robust = "moments"``, 0 without it), a chance constraint
``{ max = L, probability = p }`` as mean + z_p σ <= L (z_p = Φ⁻¹(p)).

- peak (max_k g(y_k), g = abs, y or −y): max over the samples of
  g(y_k) + κ σ_k, σ_k the first-order standard deviation of y_k (|g'| = 1):
  one epigraph row per sample, so the value stays smooth where the argmax
  jumps (at a single dominant peak it is the peak's own mean + κ σ; where a
  second local peak is nearly as high but more sensitive, it takes over);
- RMS: rms + κ σ, d rms/dq = Σ_k y_k dy_k/dq / (M rms) (the Wk-weighted form
  on the filtered output and its filtered derivatives);
- stationary (ISO 8608 road, linear model): max_i sqrt(var_i) + κ σ_i over
  the role's outputs, d var_i/dq by automatic differentiation of the
  Lyapunov solution of the plain model (:func:`stationary_moments`).

σ is sqrt(σ² + :data:`FLOOR`²): a sample whose derivatives vanish (at rest
before the road input) keeps finite derivatives. Settling time is not tuned
on moments (refused in the spec).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...analysis.first_order import SEPARATOR, sensitivity_model
from ...analysis.uncertainty import normal_quantile
from ...metrics import registry as _metrics
from . import nlp as _nlp
from .problem import TuningProblem

FLOOR = 1e-12
"""σ floor, in the metric's unit: σ = sqrt(gᵀ Σ g + FLOOR²)."""


@dataclass(frozen=True)
class Term:
    """One robust value: ``metric`` on mean + ``kappa`` σ, named ``key`` in the
    problem's metric dicts; ``use``: ``"main"`` (objective term or plain
    limit) or ``"chance"`` (``probability``)."""

    key: str
    metric: str
    kappa: float
    use: str
    probability: float | None = None


def terms(spec) -> dict:
    """Term key -> :class:`Term` of a ``[tune]`` spec: one per metric of the
    objective or of the plain limits (κ = k with robust = "moments", else 0),
    one per chance constraint (κ = z_p)."""
    robust, out = spec.robust, {}
    k = robust.k if robust.mode == "moments" else 0.0
    for m in dict.fromkeys([*spec.objective, *spec.constraints]):
        if m in spec.objective or m not in robust.chance:
            key = f"{m}@mean+{k:g}sigma"
            out[key] = Term(key, m, k, "main")
        if m in robust.chance:
            p = robust.chance[m]
            key = f"{m}@p={p:g}"
            out[key] = Term(key, m, normal_quantile(p), "chance", p)
    return out


def keyed(spec, terms_: dict):
    """``spec`` with its objective and limits keyed by term (a chance
    constraint's limit on its term, a plain limit on the main term)."""
    main = {t.metric: key for key, t in terms_.items() if t.use == "main"}
    chance = {t.metric: key for key, t in terms_.items() if t.use == "chance"}
    return dataclasses.replace(spec, objective={main[m]: w for m, w in spec.objective.items()},
                               constraints={chance.get(m, main.get(m)): v for m, v in spec.constraints.items()})


def covariance(population, p, names) -> ca.MX:
    """Σ (CasADi) of the ``population`` at the parameter vector ``p``
    (symbolic; ``names`` its entries): the standard deviations of percentage
    spreads follow the parameter's value."""
    s = []
    for spread, std in zip(population.spreads, population.std({n: 0.0 for n in population.names})):
        if spread.kind == "normal" and spread.relative and spread.mean is None:
            s.append(spread.std + spread.relative * ca.fabs(p[names.index(spread.name)]))
        else:
            s.append(ca.MX(float(std)))
    s = ca.vertcat(*s)
    return ca.mtimes(ca.mtimes(ca.diag(s), ca.DM(population.correlation)), ca.diag(s))


class _TermBlock:
    """Shared by the moment blocks: the term, its metric's form and role, the
    rows of an output and of its sensitivities in the recorded outputs."""

    def _setup(self, nlp, term: Term, scenario: int):
        self.term, self.metric, self.scenario = term, term.key, scenario
        self.form = _metrics.REGISTRY[term.metric].formula
        self.role = _metrics.REGISTRY[term.metric].role

    def signals(self, nlp, case, name: str):
        """(y, G): the expanded rows of output ``name`` (1 × M) and of its dy/dq (n_q × M)."""
        model, signal = nlp.model, self.form.signal
        y = case.Y_e[case.rows[signal, model.output_index(name)], :]
        G = ca.vertcat(*[case.Y_e[case.rows[signal, model.output_index(f"{name}{SEPARATOR}{q}")], :]
                         for q in nlp.population.names])
        return y, G


class MomentPeakBlock(_TermBlock, _nlp.PeakBlock):
    """Epigraph rows (g(y_k) + κ σ_k)/s − γ <= 0 on every sample of every output of the role."""

    def __init__(self, nlp, term, scenario):
        self._setup(nlp, term, scenario)
        self.variable = nlp.variables.add(f"gamma:{scenario}:{term.key}", 1)

    def build(self, nlp, case):
        gamma, cov = nlp.sym.ve[self.variable], nlp.covariance(case)
        self.n_samples = nlp.n_samples
        self.outputs = {}
        for name in nlp.model.roles[self.role]:
            index = np.flatnonzero(case.fine[name]) if name in case.fine else np.arange(nlp.n_samples)
            y, G = self.signals(nlp, case, name)
            y, G = y[:, index.tolist()], G[:, index.tolist()]
            sigma = ca.sqrt(ca.sum1(G * ca.mtimes(cov, G)) + FLOOR ** 2)
            value = (self.form.epigraph(y) + self.term.kappa * sigma).T / nlp.parameter(f"scale:{self.metric}") - gamma
            self.outputs[name] = (nlp.rows.append(f"moment-peak:{case.index}:{self.metric}:{name}", value), index)
        return nlp.parameter(f"weight:{self.metric}") * gamma


class MomentRmsBlock(_TermBlock, _nlp.RmsBlock):
    """One smooth row (rms + κ σ_rms)/s, the largest over the role's outputs."""

    def __init__(self, nlp, term, scenario):
        self._setup(nlp, term, scenario)

    def build(self, nlp, case):
        cov, M, values = nlp.covariance(case), nlp.n_samples, []
        for name in nlp.model.roles[self.role]:
            y, G = self.signals(nlp, case, name)
            rms = ca.sqrt(ca.sumsqr(y) / M)
            grad = ca.mtimes(G, y.T) / (M * rms)
            values.append(rms + self.term.kappa * ca.sqrt(ca.bilin(cov, grad, grad) + FLOOR ** 2))
        value = ca.mmax(ca.vertcat(*values)) / nlp.parameter(f"scale:{self.metric}")
        self.rows = nlp.rows.append(f"moment-rms:{case.index}:{self.metric}", value)
        return nlp.parameter(f"weight:{self.metric}") * value


def stationary_moments(model, excitation, metric: str, names, p, cov, kappa: float):
    """sqrt(var_i) + κ σ_i (CasADi column over the role's outputs) of the
    stationary ``metric`` of the plain ``model`` at the parameter vector
    ``p`` (symbolic or numeric), σ_i to first order in the parameters
    ``names`` of covariance ``cov``."""
    from ...analysis import stationary
    variance = stationary.variance_function(model, excitation, [metric])
    P = ca.MX.sym("p", model.p.numel())
    q = [model.param_names.index(n) for n in names]
    v = variance(P)
    moments = ca.Function("stationary_moments", [P], [v, ca.jacobian(v, P)[:, q]])
    var, jac = moments(p)
    rms = ca.sqrt(var)
    grad = jac / ca.repmat(2 * rms, 1, len(q))
    sigma = ca.sqrt(ca.sum2(ca.mtimes(grad, cov) * grad) + FLOOR ** 2)
    return rms + kappa * sigma


class MomentStationaryBlock(_TermBlock, _nlp.EpigraphBlock):
    """Epigraph rows (sqrt(var_i) + κ σ_i)/s − γ <= 0, one per output of a stationary metric."""

    def __init__(self, nlp, term, scenario):
        self._setup(nlp, term, scenario)
        self.variable = nlp.variables.add(f"gamma:{scenario}:{term.key}", 1)

    def build(self, nlp, case):
        gamma, p = nlp.sym.ve[self.variable], case.p + ca.mtimes(case.D, nlp.sym.ez)
        value = stationary_moments(nlp.plain_model, case.sim.excitation, self.term.metric, nlp.population.names,
                                   p, nlp.covariance(case), self.term.kappa)
        self.rows = nlp.rows.append(f"moment-stationary:{case.index}:{self.metric}",
                                    value / nlp.parameter(f"scale:{self.metric}") - gamma)
        return nlp.parameter(f"weight:{self.metric}") * gamma

    def row_bounds(self, setting):
        yield self.rows, -np.inf, 0.0


MOMENT_BLOCKS = {"epigraph": MomentPeakBlock, "variance": MomentStationaryBlock, "smooth": MomentRmsBlock}
"""The moment block of each form's NLP kind (peak, stationary and RMS forms)."""


class MomentsNLP(_nlp.TuningNLP):
    """The tuner's NLP over the sensitivity model with one block per term
    (``terms``: key -> :class:`Term`) of the ``population``; ``plain_model``:
    the model without sensitivities (the stationary terms' Lyapunov equation)."""

    def __init__(self, simulation, base, names, lower, upper, terms_: dict, population, plain_model, scales, band,
                 **options):
        self.terms, self.population, self.plain_model = terms_, population, plain_model
        super().__init__(simulation, base, names, lower, upper, tuple(terms_), scales, band, **options)

    def _lay_out(self):
        self.variables, self.parameters, self.rows = _nlp.VectorLayout(), _nlp.VectorLayout(), _nlp.RowLayout()
        self.variables.add("z", self.n_z)
        self.parameters.add("params:0", len(self._parameter_names()))
        for kind in ("weight", "scale"):
            for m in self.metrics:
                self.parameters.add(f"{kind}:{m}", 1)
        kinds = {key: _metrics.REGISTRY[t.metric].formula.nlp for key, t in self.terms.items()}
        self.blocks = [[MOMENT_BLOCKS[kind](self, self.terms[key], 0) for kind in MOMENT_BLOCKS
                        for key in self.terms if kinds[key] == kind]]
        self.worst_block = None
        self.parameters.add("omega:0", 1)

    def _recorded(self):
        """Every output of the terms' roles and its sensitivities (Wk-filtered too for the wk forms)."""
        model, per_term = self.model, {}
        for key, t in self.terms.items():
            if not _metrics.REGISTRY[t.metric].formula.trajectory:
                continue
            names = model.roles[_metrics.REGISTRY[t.metric].role]
            names = [*names, *(f"{n}{SEPARATOR}{q}" for n in names for q in self.population.names)]
            per_term[key] = [model.output_index(n) for n in names]
        outputs = sorted({r for rows in per_term.values() for r in rows})
        filtered = sorted({r for key, rows in per_term.items()
                           if _metrics.REGISTRY[self.terms[key].metric].formula.signal == "wk" for r in rows})
        rows = {("output", r): i for i, r in enumerate(outputs)}
        rows.update({("wk", r): len(outputs) + i for i, r in enumerate(filtered)})
        return outputs, filtered, rows

    def covariance(self, case) -> ca.MX:
        """Σ at the expansion point of the design (:func:`covariance`)."""
        return covariance(self.population, case.p + ca.mtimes(case.D, self.sym.ez), self.model.param_names)


class MomentsProblem(TuningProblem):
    """A tuning problem on the terms of :func:`terms`: the objective and the
    limits keyed by term (:func:`keyed`), every design evaluated by one
    simulation of the sensitivity model (its plain metrics and its terms),
    the NLP a :class:`MomentsNLP`. The population's non-design parameters sit
    at their centre (identified estimates, mid-ranges)."""

    FORMULATION = "single shooting on first-order moments (mean + k sigma), exact sensitivities of the " \
                  "sensitivity-augmented rollout"

    def __init__(self, simulation, params, spec, band: float, file="<api>"):
        from ...sim.simulation import Simulation
        self.population = spec.robust.uncertainty.population
        self.terms = terms(spec)
        centre = dict(zip(self.population.names, map(float, self.population.centre(params))))
        params = {**params, **{n: v for n, v in centre.items() if n not in spec.variables}}
        model = sensitivity_model(simulation.model, self.population.names)
        self.plain = simulation
        sim = Simulation(model, simulation.excitation, simulation.t_end, simulation.dt, simulation.method)
        super().__init__(sim, params, keyed(spec, self.terms), band, file)

    def _run(self, simulation, params, full):
        """Every plain metric and every term of one simulation of the sensitivity model."""
        import warnings

        from ...errors import AccuracyWarning
        trajectory = simulation.run(params)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "settling_time:", AccuracyWarning)  # never settles: ranked last
            values = trajectory.metrics(self.band)
        values.update(self.term_values(trajectory, params))
        return values, trajectory

    def evaluate_many(self, Z) -> list[dict]:
        """The metrics and terms of the scaled designs ``Z``, one simulation of
        the sensitivity model each (the sweep kernel streams plain metrics,
        not the first-order moments of the terms)."""
        return [self.evaluate(self.design(z))[0] for z in np.atleast_2d(np.asarray(Z, float))]

    def nominal(self, trajectory):
        """The plain model's trajectory at the same parameters (without the sensitivity columns)."""
        return self.plain.run(trajectory.params)

    def term_values(self, trajectory, params: dict) -> dict:
        """Term key -> mean + κ σ at the design ``params`` from a trajectory of the sensitivity model."""
        names = self.population.names
        cov = self.population.covariance(params)
        out = {}
        for key, t in self.terms.items():
            metric = _metrics.REGISTRY[t.metric]
            if metric.formula.nlp == "variance":
                value = stationary_moments(self.plain.model, self.sim.excitation, t.metric, names,
                                           self.plain.model.param_vector(params), ca.DM(cov), t.kappa)
                out[key] = float(np.max(np.array(value)))
                continue
            per_output = []
            for name in self.model.roles[metric.role]:
                y = trajectory.output(name)
                G = np.vstack([trajectory.output(f"{name}{SEPARATOR}{n}") for n in names])
                if metric.formula.signal == "wk":
                    from ...excitation.comfort import weight
                    y, G = weight(y, self.sim.dt), weight(G, self.sim.dt, axis=-1)
                if metric.formula.nlp == "epigraph":
                    sigma = np.sqrt(np.einsum("ik,ij,jk->k", G, cov, G) + FLOOR ** 2)
                    per_output.append(np.max(metric.formula.of.numpy(y) + t.kappa * sigma))
                else:
                    rms = np.sqrt(np.mean(y ** 2))
                    grad = G @ y / (len(y) * rms)
                    per_output.append(rms + t.kappa * np.sqrt(grad @ cov @ grad + FLOOR ** 2))
            out[key] = float(max(per_output))
        return out

    def set_scales(self, baseline, candidates):
        super().set_scales(baseline, candidates)
        for key, t in self.terms.items():  # the objective terms' scales under their metric's name too
            if t.use == "main":
                self.scales.setdefault(t.metric, self.scales[key])

    def summary(self, metrics) -> dict:
        """The plain metrics (the terms are reported in the uncertainty block)."""
        return {k: v for k, v in metrics.items() if k not in self.terms}

    def terms_report(self, baseline: dict, tuned: dict) -> dict:
        """``moments`` of result.json's uncertainty block: per term its metric, κ and the baseline and tuned values."""
        return {key: {"metric": t.metric, "kappa": t.kappa, "use": t.use,
                      **({"probability": t.probability} if t.use == "chance" else {}),
                      "baseline": baseline[key], "tuned": tuned[key]} for key, t in self.terms.items()}

    def peak_samples(self, trajectories, level: float = 0.5, widen: int = 10) -> dict:
        """Every sample has its rows (the κ σ envelope's peak may lie away from the response's)."""
        return {}

    @property
    def nlp(self):
        if self._nlp is None:
            self._nlp = MomentsNLP(self.sim, self.params, self.names, self.lower, self.upper, self.terms,
                                   self.population, self.plain.model, self.scales, self.band, window=self._window(),
                                   fine=self.fine)
        return self._nlp

"""One tuning problem: the design box, scoring and ranking of designs, metric
scales, plain evaluation and the IPOPT local solve (with the lobe-by-lobe
settling-time rounds).

:class:`TuningProblem` is shared by :mod:`susopt.jobs.tune.run` (model parameters) and
:mod:`susopt.jobs.tune.closed_loop` (controller parameters, a subclass); it imports
neither. Designs are handled scaled to the unit box, ``z`` in [0, 1]^n.
"""

from __future__ import annotations

import numpy as np

from ...errors import AccuracyWarning, ConfigError
from ...metrics import registry as _metrics
from ...metrics.limits import Limit
from ...models.elements import SMOOTHING as ROUNDING
from . import nlp as _nlp
from .scoring import Scorer, on_road

CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Nelder_Mead_Converged")
FEASIBILITY = 1e-6
"""Relative tolerance on a limit of the re-simulated design."""

MAX_ROUNDS = 6
"""Settling-time objective: at most this many lobe-by-lobe IPOPT runs per start."""

ACTIVE_ROUNDS = 5
"""Peak metrics: at most this many IPOPT runs growing the active set of epigraph rows."""
ACTIVE_LEVEL = 0.5
"""Peak metrics: local maxima of abs(y) above this fraction of the peak start in the active set."""

SMOOTHING = (0.1, 0.01)
"""The homotopy of a model with kinks (tables, stops, lift-off): the NLP sees
its smoothed twin (:func:`smoothed_simulation`) with the kink rounding σ
(:data:`susopt.models.elements.SMOOTHING`) of each step in turn, each solve
warm-started from the last; the last step's IPOPT status is the start's
unless the exact model's NLP then polishes the design (:data:`POLISH_ITER`).
On the exact model alone the kinks make the NLP nonsmooth and IPOPT stalls
(dual infeasibility about 1e-3 for hundreds of iterations); the last σ rounds
a damper kink over 1 mm/s (0.01 × 0.1 m/s), a stop's over 1 % of its first
table segment. Whatever NLP gave the design, it is re-simulated on the exact
model (every reported metric, every limit)."""
POLISH_ITER = 15
"""IPOPT iterations at most of the exact model's NLP from the smoothed
optimum (:meth:`TuningProblem._polish`): where the kinks let it converge (a
kink the optimum does not sit on) it ends in a few; where they do not, IPOPT
would run to its limit (the smoothed optimum is kept)."""
LIMIT_ROUNDS = 4
"""Smoothed NLP: at most this many solves more at the last σ, each with the
limits moved by the exact re-simulation's excess (the smoothed and the exact
metrics differ by O(σ))."""
LIMIT_NEAR = 1e-3
"""Smoothed NLP: a limit the re-simulation meets with more room than this
(relative) is not binding; one met with less is moved out to the limit."""
LIMIT_MARGIN = 0.5
"""A moved limit aims this fraction of :data:`FEASIBILITY` inside the exact one."""


def _extrema(a):
    """abs(a) and the mask of its local maxima along the last axis (2-D ``a``)."""
    return _local_maxima(np.abs(a))


def _excursion(form, y):
    """The values whose local maxima an epigraph form's rows must cover: g(y)
    (``form.of``) for a peak, g(y) − g(y_0) for a signed extreme (its level
    is set by the excursion from the start, e.g. the unloading of a tyre)."""
    g = form.of.numpy(y)
    return g if form.floor == 0 else g - g[..., :1]


def _local_maxima(a):
    """``a`` and the mask of its local maxima along the last axis (2-D ``a``)."""
    top = np.zeros(a.shape, bool)
    top[:, 1:-1] = (a[:, 1:-1] >= a[:, :-2]) & (a[:, 1:-1] >= a[:, 2:])
    return a, top


def _widened(mask, widen: int):
    return np.convolve(mask, np.ones(2 * widen + 1), "same") > 0


def _model_params(params: dict) -> dict:
    """``params`` without the road keys (:data:`susopt.jobs.tune.nlp.ROAD`)."""
    return {k: v for k, v in params.items() if k not in _nlp.ROAD}


def smooths(model) -> bool:
    """Whether ``model`` has kinked force elements the NLP smooths (a
    nonlinear quarter, half or full car)."""
    return bool(model.nonlinear and model.groups)


def smoothed_simulation(simulation, model=None):
    """``simulation``'s grid, road and method on the smoothed twin of its
    model (``model``, else built: the same elements with the rounding
    parameter, ``susopt.models.suspension.build(..., smoothing=True)``)."""
    from ...models import suspension
    from ...sim.simulation import Simulation
    exact = simulation.model
    if model is None:
        model = suspension.build(exact.kind, list(exact.groups.values()), smoothing=True)
        model.initial_state = exact.initial_state
    return Simulation(model, simulation.excitation, float(simulation.t[-1]), simulation.dt, simulation.method)


def _union(a: dict, b: dict) -> dict:
    return {k: a.get(k, False) | b.get(k, False) for k in {*a, *b}}


def _band_ratio(trajectory, band: float) -> np.ndarray:
    """r_k = (y_k − final)/(band · A) of the primary displacement: |r| > 1 is
    outside the settling band."""
    ctx = trajectory.context
    return (trajectory.output(ctx.displacement[0]) - ctx.final[0]) / (band * ctx.amplitude[0])


def _onset_index(simulation) -> int:
    """Last grid index at or before the excitation onset."""
    return int(np.searchsorted(simulation.t, simulation.excitation.onset, side="right") - 1)


def _excess(trajectory, band: float, lobe) -> float:
    """How far the lobe's extreme sample lies outside the band, in band units."""
    r = _band_ratio(trajectory, band)[lobe["start"]:lobe["stop"] + 1]
    return float(np.max(lobe["sign"] * r) - 1)


def _lobe(trajectory, band: float, before: int | None = None):
    """Window of the last band excursion of the primary displacement.

    r_k = (y_k − final)/(band · A); the last sample K (``end``) with
    |r_K| > 1 lies in a lobe of constant sign of r, samples ``start`` to
    ``stop`` (the sign changes around it): its last crossing of the band edge
    is the settling instant. Returns dict(sign, start, end, stop) or None when
    the response never leaves the band, or is still outside it at the end.
    ``before``: consider only the samples before this index (the lobe that
    precedes a given one).
    """
    r = _band_ratio(trajectory, band)
    n = r.size
    r = r[:before]
    outside = np.flatnonzero(np.abs(r) > 1)
    if outside.size == 0 or outside[-1] == n - 1:
        return None
    end = int(outside[-1])
    sign = float(np.sign(r[end]))
    other = np.flatnonzero(np.sign(r) != sign)
    ahead, behind = other[other < end], other[other > end]
    return {"sign": sign, "start": int(ahead[-1] + 1) if ahead.size else 0, "end": end,
            "stop": int(behind[0] - 1) if behind.size else min(r.size, n - 1) - 1}


def measure(trajectory, key: str, band: float) -> float:
    """One metric of a (re-)simulated design: the registry's definition
    (:func:`susopt.metrics.registry.measure`); a stationary metric from the Lyapunov
    equation at the trajectory's parameters and road (:mod:`susopt.analysis.stationary`)."""
    if key in _nlp.STATIONARY:
        from ...analysis.stationary import metrics as stationary
        return float(stationary(trajectory.model, trajectory.params, trajectory.simulation.excitation, [key])[key])
    return _metrics.measure(trajectory, key, band)


class TuningProblem:
    """One tuning problem: simulation, spec, scales, and the NLP built once."""

    SOLVER = "ipopt"
    FORMULATION = "single shooting, second-order sensitivity rollout"

    def __init__(self, simulation, params, spec, band: float, file="<api>"):
        self.sim, self.model, self.spec, self.band = simulation, simulation.model, spec, band
        self.params = simulation.model.param_dict(params)
        self.file = file
        self.names = tuple(spec.variables)
        self.lower = np.array([spec.variables[n][0] for n in self.names])
        self.upper = np.array([spec.variables[n][1] for n in self.names])
        self.metrics = tuple(dict.fromkeys([*spec.objective, *spec.constraints,
                                            *([spec.pareto[0]] if spec.pareto else [])]))
        self._nlp = None
        self.ipopt = spec.ipopt  # [tune.solver]
        self.smoothing = SMOOTHING if smooths(self.model) else ()
        self._twin = None  # the smoothed model, built with the NLP
        self._polishing, self._spare = False, None  # the exact model's NLP while polishing, else kept aside

    def _nlp_simulation(self, simulation):
        """The simulation the NLP rolls out: ``simulation`` itself, or on the
        smoothed twin of the model (:data:`SMOOTHING`); while polishing
        (:meth:`_polish`) the exact one."""
        if not self.smoothing or self._polishing:
            return simulation
        twin = smoothed_simulation(simulation, self._twin)
        self._twin = twin.model
        return twin

    def _nlp_params(self, params, sigma) -> dict:
        """The parameter dict of one NLP solve: ``params`` (with the rounding ``sigma``)."""
        return params if sigma is None else {**params, ROUNDING: sigma}

    def design(self, z) -> dict:
        return {**self.params, **dict(zip(self.names, self.lower + (self.upper - self.lower) * np.asarray(z)))}

    def evaluate(self, params, full: bool = False):
        """Plain simulation of a full parameter dict and its metrics: all of
        :meth:`Trajectory.metrics` when ``full``, else only the problem's
        metrics, computed with the same plain functions (faster for search)."""
        return self._run(self.sim, params, full)

    def evaluate_many(self, Z) -> list[dict]:
        """The problem's metrics of the scaled designs ``Z`` (n × n_z), as
        :meth:`evaluate` gives them (equal to 1e-12), computed in batches
        by the sweep kernel (:class:`susopt.jobs.tune.scoring.Scorer`)."""
        return self._scorer(len(Z))(self.sim, self.params, self.names, self._values(Z))

    def _values(self, Z) -> np.ndarray:
        """The design variables' values (n × n_z) of the scaled designs ``Z``."""
        return self.lower + (self.upper - self.lower) * np.atleast_2d(np.asarray(Z, float))

    def _scorer(self, designs: int) -> Scorer:
        return Scorer(self.sim, self.metrics, self.band, designs)

    def _run(self, simulation, params, full):
        import warnings
        road = {k.split(".", 1)[1]: v for k, v in params.items() if k in _nlp.ROAD}
        if road:  # a road key is a design variable
            simulation, params = on_road(simulation, road), _model_params(params)
        trajectory = simulation.run(params)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "settling_time:", AccuracyWarning)  # never settles: ranked last
            values = trajectory.metrics(self.band, every=True) if full else {}
            values.update({m: measure(trajectory, m, self.band) for m in self.metrics if m not in values})
            return values, trajectory

    def score(self, metrics, weights=None, limits=None):
        """(objective, violation): the weighted sum of metric/scale and the
        largest relative excess over a limit (:meth:`susopt.metrics.limits.Limit.excess`; 0 when feasible)."""
        weights = self.weights if weights is None else weights
        limits = self.spec.constraints if limits is None else limits
        value = sum(w * metrics[m] for m, w in weights.items())
        excess = max([lim.excess(metrics[m]) for m, lim in limits.items()], default=0.0)
        value = value if np.isfinite(value) else np.inf
        excess = max(excess, 0.0) if np.isfinite(excess) else np.inf
        return value, excess

    def better(self, new, old, weights, limits) -> bool:
        """``new`` ranks better than ``old`` by more than round-off (1e-9 relative)."""
        (infeasible_new, a), (infeasible_old, b) = self.rank(new, weights, limits), self.rank(old, weights, limits)
        if infeasible_new != infeasible_old:
            return infeasible_old
        return a < b - 1e-9 * max(abs(b), 1e-300) if np.isfinite(b) else np.isfinite(a)

    def summary(self, metrics) -> dict:
        """The metrics dict the report shows (one scenario: ``metrics`` itself)."""
        return metrics

    def nominal(self, trajectory):
        """The nominal design's trajectory of an evaluation's trajectories (one case: itself)."""
        return trajectory

    def rank(self, metrics, weights=None, limits=None):
        value, excess = self.score(metrics, weights, limits)
        return (excess > FEASIBILITY, excess if excess > FEASIBILITY else value)

    def set_scales(self, baseline, candidates):
        """Each metric's scale: its baseline value (weights are unit-free);
        for a single objective term or a constraint-only metric whose baseline
        is 0 or undefined, the median over the candidates (conditioning only)."""
        self.scales = {}
        for m in self.metrics:
            value = baseline[m]
            if not (np.isfinite(value) and value > 0):
                if m in self.spec.objective and len(self.spec.objective) > 1:
                    raise ConfigError(self.file, f"tune.objective.{m}", f"the baseline design's {m} is "
                                      f"{value!r}: it cannot normalise a weighted term; use it alone or "
                                      "change the baseline parameters")
                pool = np.array([c[m] for c in candidates], float)
                pool = pool[np.isfinite(pool) & (pool > 0)]
                value = float(np.median(pool)) if pool.size else 1.0
            self.scales[m] = float(value)
        self.weights = {m: w / self.scales[m] for m, w in self.spec.objective.items()}

    @property
    def nlp(self) -> _nlp.TuningNLP:
        if self._nlp is None:
            self._nlp = _nlp.TuningNLP(self._nlp_simulation(self.sim), self.params, self.names, self.lower,
                                       self.upper, self.metrics, self.scales, self.band, window=self._window(),
                                       fine=self.fine, ipopt=self.ipopt)
        return self._nlp

    def set_fine(self, trajectories, level: float = 0.5, widen: int = 10):
        """Samples that matter first, from the start designs' responses: for
        peak metrics, the samples that get epigraph rows in the NLP
        (:meth:`peak_samples`; grown when a solve's active set leaves them);
        for settling time, the samples that get a band
        row of their own: those between ``level`` and 1/``level`` times the
        band after the onset (lobes near the band edge), widened by ``widen``
        samples; elsewhere one band row covers several samples (exact too,
        see :func:`susopt.jobs.tune.nlp._extrema`), which keeps IPOPT's linear algebra
        small."""
        self.fine = self.peak_samples(trajectories, level, widen)
        if _nlp.SETTLING in self.metrics:
            r, top = _extrema(np.array([_band_ratio(t, self.band) for t in trajectories]))
            top[:, :_onset_index(self.sim) + 1] = False
            self.fine[_nlp.SETTLING] = _widened((top & (r >= level) & (r <= 1 / level)).any(axis=0), widen)

    def peak_samples(self, trajectories, level: float = 0.5, widen: int = 10) -> dict:
        """Output name -> mask of the samples near the local maxima of abs(y)
        that reach ``level`` times the peak, in any of ``trajectories``,
        widened by ``widen`` samples: where the peak rows of the NLP are on."""
        masks = {}
        for name, form in self._peak_outputs():
            y, top = _local_maxima(_excursion(form, np.array([t.output(name) for t in trajectories])))
            mask = _widened((top & (y >= level * y.max(axis=1, keepdims=True))).any(axis=0), widen)
            masks[name] = masks[name] | mask if name in masks else mask
        return masks

    def _peak_outputs(self) -> list:
        """(output name, form) of every output of the peak (epigraph) metrics."""
        return [(name, _metrics.REGISTRY[m].formula) for m in self.metrics if m in _nlp.PEAK
                for name in self.model.roles[_nlp.PEAK[m]]]

    # -- the active set of peak rows (overridden per scenario by ScenarioProblem) ----------
    def _active(self, trajectory, previous) -> dict:
        """``previous`` grown by the peaks of ``trajectory`` (:meth:`peak_samples`)."""
        return _union(self.peak_samples([trajectory], ACTIVE_LEVEL),
                      {k: v for k, v in previous.items() if k != _nlp.SETTLING})

    def _missed(self, active, trajectory) -> bool:
        """Whether a peak of ``trajectory`` (the largest g(y) of a peak metric's output) lies outside the active set."""
        return any(not active[name][np.argmax(form.of.numpy(trajectory.output(name)))]
                   for name, form in self._peak_outputs() if name in active)

    def _solve_nlp(self, z, weights, limits, metrics, settle, active, sigma=None, warm=None, cap=None) -> dict:
        if not self.nlp.covers(active):  # rows for the grown active set: rebuild (rare)
            self.fine.update(_union({k: v for k, v in self.fine.items() if k != _nlp.SETTLING}, active))
            self._nlp = None
        return self.nlp.solve(z, self._nlp_params(self.params, sigma), weights, limits, metrics, settle, active,
                              warm=warm, cap=cap)

    # -- limits of a smoothed NLP (overridden per scenario by ScenarioProblem) ---------------
    def _nlp_limits(self, limits) -> dict:
        """The limits as :meth:`_solve_nlp` takes them (metric -> upper limit)."""
        return limits

    def _moved_limits(self, nlp_limits, limits, metrics):
        """The NLP's limits ``nlp_limits`` moved by the difference between
        the re-simulated ``metrics`` and the exact ``limits`` (aiming
        :data:`LIMIT_MARGIN` inside) where a limit is missed or met with less
        than :data:`LIMIT_NEAR` but more than :data:`FEASIBILITY` room (a
        binding limit the smoothed NLP holds too tightly); None when every
        limit holds so (the exact metric within [1 − FEASIBILITY, 1] of its
        limit, or further inside)."""
        shift = {}  # (metric, side) -> how far the NLP's limit moves (down for an upper, up for a lower limit)
        for m, lim in limits.items():
            v = metrics[m]
            if lim.upper is not None:
                u = lim.upper
                if not (u * (1 - FEASIBILITY) <= v <= u or v < u * (1 - LIMIT_NEAR)):
                    shift[m, "max"] = v - u * (1 - LIMIT_MARGIN * FEASIBILITY)
            if lim.lower is not None:
                low, a = lim.lower, abs(lim.lower) or 1.0
                if not (low <= v <= low + FEASIBILITY * a or v > low + LIMIT_NEAR * a):
                    shift[m, "min"] = low + LIMIT_MARGIN * FEASIBILITY * a - v
        if not shift or not all(np.isfinite(v) for v in shift.values()):
            return None
        return {m: Limit(None if lim.lower is None else lim.lower + shift.get((m, "min"), 0.0),
                         None if lim.upper is None else lim.upper - shift.get((m, "max"), 0.0))
                for m, lim in nlp_limits.items()}

    def _local(self, z, weights, limits, metrics, settle, active, stats):
        """One local solve from ``z``: the NLP (through the smoothing
        homotopy :data:`SMOOTHING`, each step warm-started from the last, the
        intermediate ones at most :data:`susopt.jobs.tune.nlp.STEP_ITER`
        iterations; then at the last σ with the limits moved until the exact
        re-simulation meets them, :meth:`_moved_limits`); returns (IPOPT's
        result, re-simulated metrics and trajectory). Each NLP run is counted
        in ``stats``; the last one's status is the start's."""
        res, nlp_limits = None, self._nlp_limits(limits)
        steps = self.smoothing or (None,)
        for k, sigma in enumerate(steps):
            res = self._solve_nlp(z if res is None else res["z"], weights, nlp_limits, metrics, settle, active,
                                  sigma, None if res is None else res["warm"],
                                  cap=_nlp.STEP_ITER if k < len(steps) - 1 else None)
            _count(stats, res, sigma)
        last = steps[-1]
        m_new, traj_new = self.evaluate(self.design(res["z"]))
        for _ in range(LIMIT_ROUNDS if self.smoothing else 0):
            nlp_limits = self._moved_limits(nlp_limits, limits, m_new)
            if nlp_limits is None:
                break
            res = self._solve_nlp(res["z"], weights, nlp_limits, metrics, settle, active, last, res["warm"])
            _count(stats, res, last, moved=True)
            m_new, traj_new = self.evaluate(self.design(res["z"]))
        if self.smoothing:
            res, m_new, traj_new = self._polish(res, m_new, traj_new, weights, limits, metrics, settle, active, stats)
        return res, m_new, traj_new

    def _polish(self, res, m_smooth, traj_smooth, weights, limits, metrics, settle, active, stats):
        """The smoothed optimum ``res`` polished on the exact model: at most
        :data:`POLISH_ITER` IPOPT iterations of the exact NLP (its kinks as
        they are) warm-started there. Kept when that solve converges and its
        re-simulation ranks no worse; else the smoothed optimum stays (its
        status the start's). Returns (result, metrics, trajectory)."""
        self._nlp, self._spare, self._polishing = self._spare, self._nlp, True
        try:
            exact = self._solve_nlp(res["z"], weights, self._nlp_limits(limits), metrics, settle, active,
                                    warm=res["warm"], cap=POLISH_ITER)
        finally:
            self._nlp, self._spare, self._polishing = self._spare, self._nlp, False
        m_exact, traj_exact = self.evaluate(self.design(exact["z"]))
        kept = exact["status"] in CONVERGED and self.rank(m_exact, limits=limits) <= self.rank(m_smooth, limits=limits)
        stats["runs"] += 1
        stats["iterations"] += exact["iterations"]
        stats["homotopy"].append({"smoothing": 0.0, "status": exact["status"], "iterations": exact["iterations"],
                                  "kept": bool(kept)})
        if kept:
            stats["status"] = exact["status"]
            return exact, m_exact, traj_exact
        return res, m_smooth, traj_smooth

    def _window(self) -> int:
        """Samples per coarse epigraph row: 0.4 of the shortest oscillation
        period of the model over the box corners, so that two local peaks of
        the same sign hardly ever share a row (1 to 100 samples)."""
        corners = np.array(np.meshgrid(*[[0.0, 1.0]] * len(self.names))).reshape(len(self.names), -1).T
        fastest = max(np.abs(self.model.eigenvalues(_model_params(self.design(c))).imag).max() for c in corners)
        return int(np.clip(2 * np.pi / max(fastest, 1e-12) / self.sim.dt / 2.5, 1, 100))

    def candidates(self) -> np.ndarray:
        """Scaled candidate designs: a grid for up to three variables, else
        ``samples`` points of a seeded Latin hypercube (scipy.stats.qmc's
        points, :func:`susopt.analysis.sampling.latin_hypercube`)."""
        n, count = len(self.names), self.spec.samples
        if n <= 3:
            q = max(2, int(round(count ** (1 / n))))
            axes = [np.linspace(0.0, 1.0, q)] * n
            return np.array(np.meshgrid(*axes, indexing="ij")).reshape(n, -1).T
        from ...analysis.sampling import latin_hypercube
        return latin_hypercube(count, n, seed=0)

    def solve(self, z0, metrics0, trajectory0, weights, limits, known=()):
        """IPOPT from z0; the best re-simulated point and the run statistics.

        A settling-time objective is solved lobe by lobe (:func:`_lobe`): the
        NLP moves the last band crossing along its lobe, keeping the lobe
        outside the band by a margin (``nlp.LOBE_MARGIN``: where a lobe
        vanishes the crossing time has an infinite slope); when the lobe ends
        up at that margin, the earlier lobe is tried with the whole later
        response held inside the band. A run is kept only if the plain metrics
        of its re-simulation rank better; the rounds stop when the point joins
        one of the ``known`` results of earlier starts.
        """
        best = (z0, metrics0, trajectory0)
        stats = {"status": "not run", "iterations": 0, "runs": 0, **({"homotopy": []} if self.smoothing else {})}

        def attempt(settle):
            z, m, traj = best
            scaled = {k: w * self.scales[k] for k, w in weights.items()}  # NLP terms are metric/scale
            active = self._active(traj, self.fine)
            for _ in range(ACTIVE_ROUNDS):
                res, m_new, traj_new = self._local(z, scaled, limits, m, settle, active, stats)
                if not self._missed(active, traj_new):
                    break  # every re-simulated peak lies in the active set: the full problem's solution
                active = self._active(traj_new, active)  # grown; solved again from the start
            if self.better(m_new, best[1], weights, limits):
                return res["z"], m_new, traj_new
            return None

        if _nlp.SETTLING not in weights:
            best = attempt(None) or best
            return best, stats
        flat = {"sign": 1.0, "start": 0, "stop": _onset_index(self.sim), "lobe": False}

        def at_margin(lobe):
            return lobe is not None and _excess(best[2], self.band, lobe) <= 2 * _nlp.LOBE_MARGIN

        window = None  # the lobe of the last run that improved
        for _ in range(MAX_ROUNDS):
            lobe = _lobe(best[2], self.band)
            if lobe is None:
                if best[1][_nlp.SETTLING] == 0:  # never leaves the band: keep it so
                    best = attempt(flat) or best
                break  # (or never settles within the horizon: no crossing to move)
            improved = None
            if not (window and window["start"] <= lobe["end"] <= window["stop"]):
                improved = attempt(lobe)  # (else the crossing stayed on the lobe just optimised)
                if improved:
                    best, window = improved, lobe
                lobe = _lobe(best[2], self.band)
            if at_margin(lobe):  # try the earlier lobe, this one held inside the band
                earlier = _lobe(best[2], self.band, before=lobe["start"]) or flat
                jumped = attempt(earlier)
                if jumped:
                    best, window, improved = jumped, earlier, jumped
            if improved is None or any(np.abs(best[0] - k).max() < 1e-4 for k in known):
                break
        return best, stats


def _count(stats: dict, res: dict, sigma, moved: bool = False) -> None:
    """Add one NLP run ``res`` to the start's ``stats`` (its status is the
    start's until the next run); a smoothed run also to ``stats["homotopy"]``."""
    stats["runs"] += 1
    stats["iterations"] += res["iterations"]
    stats["status"] = res["status"]
    if sigma is not None:
        stats["homotopy"].append({"smoothing": sigma, "status": res["status"], "iterations": res["iterations"],
                                  **({"limits_moved": True} if moved else {})})


class ScenarioProblem(TuningProblem):
    """A tuning problem over several scenarios (``spec.scenarios``): each has
    its own parameter overrides, road and limits; the objective of a design
    is the largest scenario objective (``aggregate = "worst"``) or their
    weighted mean (``"mean"``), and every limit holds in every scenario.

    Metrics are dicts scenario name -> metrics dict, trajectories dicts
    scenario name -> Trajectory; the one NLP (:class:`susopt.jobs.tune.nlp.TuningNLP`
    with ``scenarios``) holds every scenario's rollout.
    """

    FORMULATION = "single shooting over every scenario, second-order sensitivity rollouts"

    def __init__(self, simulation, params, spec, band: float, file="<api>"):
        from ...sim.simulation import Simulation
        super().__init__(simulation, params, spec, band, file)
        self.cases = spec.scenarios
        self.omega = np.array([c.weight for c in self.cases]) / sum(c.weight for c in self.cases)
        self.sims = {c.name: Simulation(self.model, c.excitation, float(simulation.t[-1]), simulation.dt,
                                        simulation.method) for c in self.cases}

    def case_params(self, params) -> dict:
        """Scenario name -> the full parameter dict of design ``params`` in it."""
        return {c.name: {**params, **c.params} for c in self.cases}

    def case_limits(self, limits) -> dict:
        return {c.name: {**limits, **c.constraints} for c in self.cases}

    def evaluate(self, params, full: bool = False):
        values, trajectories = {}, {}
        for c in self.cases:
            values[c.name], trajectories[c.name] = self._run(self.sims[c.name], {**params, **c.params}, full)
        return values, trajectories

    def evaluate_many(self, Z) -> list[dict]:
        """Per design, scenario name -> the problem's metrics (batches of the
        sweep kernel, one road per scenario)."""
        scorer, values = self._scorer(len(Z)), self._values(Z)
        each = {c.name: scorer(self.sims[c.name], {**self.params, **c.params}, self.names, values)
                for c in self.cases}
        return [{c.name: each[c.name][i] for c in self.cases} for i in range(len(values))]

    def scenario_objectives(self, metrics, weights=None) -> dict:
        weights = self.weights if weights is None else weights
        return {c.name: sum(w * metrics[c.name][m] for m, w in weights.items()) for c in self.cases}

    def score(self, metrics, weights=None, limits=None):
        """(objective, violation): the worst or weighted-mean scenario
        objective, and the largest relative excess over a limit in any scenario."""
        limits = self.case_limits(self.spec.constraints if limits is None else limits)
        each = np.array(list(self.scenario_objectives(metrics, weights).values()))
        value = float(each.max() if self.spec.aggregate == "worst" else self.omega @ each)
        excess = max([lim.excess(metrics[c][m]) for c, lims in limits.items() for m, lim in lims.items()], default=0.0)
        value = value if np.isfinite(value) else np.inf
        excess = max(excess, 0.0) if np.isfinite(excess) else np.inf
        return value, excess

    def summary(self, metrics) -> dict:
        """Metric -> its worst value over the scenarios (the report's summary):
        the largest, the smallest of a minimum (``min_tire_load_ratio``)."""
        keys = next(iter(metrics.values()))
        each = {k: [metrics[c.name][k] for c in self.cases] for k in keys}
        return {k: float(_metrics.worst(_metrics.REGISTRY[k], v)) if k in _metrics.REGISTRY else max(v)
                for k, v in each.items()}

    def set_scales(self, baseline, candidates):
        """As :meth:`TuningProblem.set_scales`, on the worst (or weighted mean)
        over the scenarios of each metric."""
        def pool(values):
            each = np.array([values[c.name] for c in self.cases])
            return each.max() if self.spec.aggregate == "worst" else self.omega @ each

        reduce = {m: pool({c.name: baseline[c.name][m] for c in self.cases}) for m in self.metrics}
        flat = [{m: pool({c.name: cand[c.name][m] for c in self.cases}) for m in self.metrics} for cand in candidates]
        super().set_scales(reduce, flat)

    def set_fine(self, trajectories, level: float = 0.5, widen: int = 10):
        self.fine = {c.name: self.peak_samples([t[c.name] for t in trajectories], level, widen) for c in self.cases}

    def _active(self, trajectory, previous) -> dict:
        return {c.name: _union(self.peak_samples([trajectory[c.name]], ACTIVE_LEVEL), previous[c.name])
                for c in self.cases}

    def _missed(self, active, trajectory) -> bool:
        return any(TuningProblem._missed(self, active[c.name], trajectory[c.name]) for c in self.cases)

    def _solve_nlp(self, z, weights, limits, metrics, settle, active, sigma=None, warm=None, cap=None) -> dict:
        names = [c.name for c in self.cases]
        if not self.nlp.covers([active[n] for n in names]):  # rows for the grown active set: rebuild (rare)
            self.fine = {n: _union(self.fine[n], active[n]) for n in names}
            self._nlp = None
        bases = self.case_params(self._nlp_params(self.params, sigma))
        return self.nlp.solve(z, [bases[n] for n in names], weights, [limits[n] for n in names],
                              [metrics[n] for n in names], settle, [active[n] for n in names], self.omega,
                              warm=warm, cap=cap)

    def _nlp_limits(self, limits) -> dict:
        """Scenario name -> its limits (what :meth:`_solve_nlp` takes)."""
        return self.case_limits(limits)

    def _moved_limits(self, nlp_limits, limits, metrics):
        """Per scenario, as :meth:`TuningProblem._moved_limits` (scenario -> limits)."""
        exact = self.case_limits(limits)
        moved = {c: TuningProblem._moved_limits(self, nlp_limits[c], exact[c], metrics[c]) for c in exact}
        if all(v is None for v in moved.values()):
            return None
        return {c: nlp_limits[c] if v is None else v for c, v in moved.items()}

    @property
    def nlp(self) -> _nlp.TuningNLP:
        if self._nlp is None:
            bases = self.case_params(self.params)
            cases = [(self._nlp_simulation(self.sims[c.name]), bases[c.name]) for c in self.cases]
            self._nlp = _nlp.TuningNLP(cases[0][0], cases[0][1], self.names, self.lower, self.upper, self.metrics,
                                       self.scales, self.band, window=self._window(),
                                       fine=[self.fine[c.name] for c in self.cases], scenarios=cases,
                                       aggregate=self.spec.aggregate, ipopt=self.ipopt)
        return self._nlp

"""The tuning NLP: metric rows formulated exactly on the time grid, over the
second-order sensitivity rollout (:mod:`susopt.sim.sensitivity`), handed to IPOPT
as exact ``grad_f``, ``jac_g`` and ``hess_lag`` Functions (:class:`TuningNLP`).

The NLP is a list of named blocks, one per metric and scenario, each built
from its metric's form (:mod:`susopt.metrics.forms`, attribute ``nlp``):
:class:`PeakBlock` (epigraph rows), :class:`StationaryBlock` (epigraph over
stationary variances), :class:`RmsBlock` (a smooth row), :class:`SettlingBlock`
(the band-crossing rows), :class:`RunningBlock` (epigraph over running windows) and, for a worst-case aggregate,
:class:`WorstBlock`. A block adds its variables, rows and objective term
when the NLP is built, and sets its own bounds and parameters at each
solve. Variables, parameters and rows are named slices of their vectors
(:class:`VectorLayout`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...analysis import stationary as _stationary
from ...metrics import registry as _metrics
from ...metrics.forms import MASK, LobeWindow
from ...models.base import Model
from ...sim.sensitivity import sensitivity_rollout

ROAD = ("road.height",)
"""Road keys that can be design variables: the sampled road input is linear in them."""


def road_input(simulation, overrides: dict, params) -> np.ndarray:
    """The rollout's disturbance W (3 n_w × N) of ``simulation`` on its road
    with the keys ``overrides`` changed (e.g. ``{"height": 1.0}``)."""
    import dataclasses

    from ...sim.integrate import stage_samples, stage_times
    excitation = dataclasses.replace(simulation.excitation, **overrides)
    times = stage_times(simulation.t[:-1], simulation.dt).ravel()
    return stage_samples(simulation.model.excitation_samples(excitation, times, simulation.model.param_dict(params)))


def _roles(kind: str) -> dict:
    """Metric key -> role of the registered metrics whose form's NLP block is ``kind``."""
    return {key: m.role for key, m in _metrics.REGISTRY.items() if m.formula.nlp == kind}


PEAK = _roles("epigraph")
"""Peak metrics (epigraph rows on every sample) and the role of their outputs
(role ``force``: the actuator forces of a closed loop, :func:`susopt.jobs.tune.closed_loop.augmented`)."""
RMS = _roles("smooth")
"""Metrics of one smooth row (RMS, Wk-weighted RMS, VDV) and the role of their outputs."""
RUNNING = _roles("running")
"""Metrics of an epigraph over running windows (MTVV) and the role of their outputs."""
(SETTLING,) = _roles("settling")
"""The settling-time metric (its lobe-by-lobe search is per primary displacement)."""
STATIONARY = tuple(_roles("variance"))
"""Stationary random-road metrics (:mod:`susopt.analysis.stationary`): sqrt of the
largest output variance from the Lyapunov equation, exact derivatives by AD."""
METRICS = tuple(PEAK) + tuple(RMS) + tuple(RUNNING) + (SETTLING,)
"""Trajectory metrics the NLP formulates exactly (objective terms and limits, the sides of
:func:`limit_problem`)."""
STEP_ITER = 40
"""IPOPT iterations at most of an intermediate step of the smoothing homotopy
(:data:`susopt.jobs.tune.problem.SMOOTHING`): it only warm-starts the next
step; the last step has ``[tune.solver] max_iter``."""
LOBE_MARGIN = 0.05
"""Settling-time objective: the lobe carrying the last band crossing stays
outside the band by this fraction of the band (its crossing time has an
infinite slope where the lobe vanishes); the earlier lobe is tried instead."""


def available(model: Model) -> tuple[str, ...]:
    """The metrics of :data:`METRICS` that ``model`` has outputs for."""
    return tuple(m for m in METRICS if _metrics.REGISTRY[m].role in model.roles)


def limit_problem(model: Model, name: str, limit) -> str | None:
    """Why the NLP cannot hold ``limit`` (:class:`susopt.metrics.limits.Limit`)
    on the registered metric ``name`` of ``model`` exactly, or None: a side
    its form does not hold (:attr:`susopt.metrics.forms.Form.sides`), or a
    lower limit on the largest smooth value of several outputs (a choice
    between the outputs)."""
    metric = _metrics.REGISTRY[name]
    form = metric.formula
    missing = [side for side in limit.sides if side not in form.sides]
    if missing == ["min"]:
        return (f"a lower limit on {name} is a choice between samples (it holds where any one sample reaches "
                "it), which the tuner cannot hold exactly; limit it from above, or sweep it")
    if missing:
        return (f"an upper limit on {name} (a minimum) is a choice between samples, which the tuner cannot "
                "hold exactly; limit it from below (`{ min = ... }`)")
    if "min" in limit.sides and form.nlp == "smooth" and len(model.roles.get(metric.role, ())) > 1:
        return (f"a lower limit on {name}, the largest over {len(model.roles[metric.role])} outputs, is a choice "
                "between the outputs, which the tuner cannot hold exactly")
    return None


def not_tunable(name: str) -> str | None:
    """Why the registered metric ``name`` cannot be tuned (its form's
    statement, one line), or None when it can or is not a registered metric."""
    metric = _metrics.REGISTRY.get(name)
    return metric.formula.not_tunable if metric is not None and metric.formula.nlp is None else None


class _Symbolic:
    """A CasADi expression that :func:`susopt.sim.simulation.band_reference`'s
    numpy arithmetic (difference, ``np.abs``) keeps symbolic."""

    def __init__(self, expr):
        self.expr = expr

    def __sub__(self, other):
        return _Symbolic(self.expr - other.expr)

    def __abs__(self):
        return ca.fabs(self.expr)


def _context_function(simulation) -> ca.Function:
    """SX Function p -> (final, amplitude) of the primary displacement: the
    symbolic twin of :meth:`susopt.sim.simulation.Simulation.context` (so that the
    settling band may depend on the design, e.g. an SDOF step response),
    from the model linearised at its equilibrium as there."""
    from ...excitation.roads import Step
    from ...sim.simulation import band_reference
    model, exc = simulation.model, simulation.excitation
    (name,) = model.roles["displacement"]
    row = model.output_index(name)
    rest = ca.vertcat(model.x, model.u, model.w)  # the linearisation at the equilibrium (a nonlinear model's too)

    def at_rest(e):
        return ca.substitute(e, rest, ca.DM.zeros(rest.numel()))
    A, L = at_rest(ca.jacobian(model.rhs, model.x)), at_rest(ca.jacobian(model.rhs, model.w))
    y = model.h(model.x, ca.DM.zeros(model.u.numel()), model.w, model.p)[row]
    C, E = at_rest(ca.jacobian(y, model.x)), at_rest(ca.jacobian(y, model.w))

    def steady(value):
        w = model.excitation_samples(Step(height=value, start=0.0), np.array([1e9]), model.defaults)[:, 0]
        return ca.mtimes(C, ca.solve(A, -ca.mtimes(L, w))) + ca.mtimes(E, w)

    x0 = ca.DM(model.initial_state)
    y0 = ca.substitute(ca.substitute(y, model.x, x0), model.w, ca.DM.zeros(model.w.numel()))
    final = steady(exc.final)

    amplitude = band_reference(exc.kind, _Symbolic(final), _Symbolic(y0), lambda: _Symbolic(steady(exc.height)))
    return ca.Function("settling_context", [model.p], [final, amplitude], ["p"], ["final", "amplitude"])


def _groups(fine, length: int):
    """Row groups of the samples: each ``fine`` sample alone, the others in
    consecutive groups of ``length`` (the last one padded by repetition).
    Returns (fine indices, coarse index matrix n_groups × length)."""
    fine = np.asarray(fine, bool)
    coarse = np.flatnonzero(~fine)
    count = -(-coarse.size // length)
    if coarse.size:
        coarse = np.concatenate([coarse, np.full(count * length - coarse.size, coarse[-1])])
    return np.flatnonzero(fine), coarse.reshape(count, length)


def _extrema(data, expr, groups):
    """Exact max rows of ``expr`` (a column over the grid) over the row
    groups (:func:`_groups`): a fine sample is its own row; in a coarse group
    the largest sample is chosen on ``data`` (``expr`` at ε = 0, so the choice
    carries no derivative). Returns (rows, last sample of each row)."""
    fine, coarse = groups
    rows = [expr[fine.tolist()]]
    if coarse.size:
        count, length = coarse.shape
        index = coarse.ravel().tolist()
        d, e = ca.reshape(data[index], length, count), ca.reshape(expr[index], length, count)
        column = ca.MX.sym("c", length)
        colmax = ca.Function("colmax", [column], [ca.mmax(column)]).map(count)
        pick = d == ca.repmat(colmax(d), length, 1)
        rows.append(ca.sum1(pick * e).T / ca.sum1(pick).T)
    return ca.vertcat(*rows), np.concatenate([fine, coarse.max(axis=1)])


class _CachedRollout(ca.Callback):
    """The compiled sensitivity rollout as a Function of p alone, remembering
    its last evaluation: IPOPT asks for f, g, ∇f, ∇g and the Hessian at the
    same iterate, and the rollout is the only costly part of each.

    ``weighted`` (positions in the rollout's outputs) are appended once more,
    filtered by the digital Wk weighting: the filter is linear, so filtering
    the value, Jacobian and Hessian rows gives the exact expansion of the
    weighted output.
    """

    def __init__(self, function, inputs, n_z, weighted=(), dt=None, slot=3):
        super().__init__()
        from ...sim.compile import Evaluator
        self._evaluate, self._inputs, self._slot = Evaluator(function), inputs, slot
        self._nz, self._weighted = n_z, list(weighted)
        self._dt = dt
        no, M = function.size_out(0)
        no += len(self._weighted)
        self._shapes = [(no, M), (no * n_z, M), (no * n_z * n_z, M)]
        self._n_p = function.size1_in(slot)
        self._last, self._value = None, None
        self.construct("cached_sensitivity_rollout", {})

    def _filtered(self, arrays):
        if not self._weighted:
            return arrays
        from ...excitation.comfort import weight
        out = []
        for a, k in zip(arrays, (1, self._nz, self._nz ** 2)):
            rows = a.reshape(k, -1, a.shape[1])  # row i + n_o j -> [j, i]
            extra = weight(rows[:, self._weighted, :], self._dt, axis=-1)
            out.append(np.concatenate([rows, extra], axis=1).reshape(-1, a.shape[1]))
        return out

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return len(self._shapes)

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._n_p, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(*self._shapes[i])

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        p = np.frombuffer(arg[0], dtype=float)
        if self._last is None or not np.array_equal(p, self._last):
            inputs = list(self._inputs)
            inputs[self._slot] = p
            self._value = [a.ravel(order="F") for a in self._filtered(self._evaluate(*inputs))]
            self._last = p.copy()
        for buffer, value in zip(res, self._value):
            np.frombuffer(buffer, dtype=float)[:] = value
        return 0


START_MARGIN = 1.001
"""An epigraph variable γ starts this factor above its start design's value
(the epigraph rows strictly feasible at the start)."""
FREE_CAP = 10.0
"""An epigraph variable of a metric neither weighted nor limited in a solve
is bounded by this multiple of its start value (its rows still hold)."""


class VectorLayout:
    """Names -> consecutive slices of one vector, in the order they are
    added: the NLP's variables, its parameter vector and its rows."""

    def __init__(self):
        self.slices: dict[str, slice] = {}
        self.size = 0

    def add(self, name: str, size: int) -> slice:
        """A new slice of ``size`` entries after the others, named ``name`` (unique)."""
        if name in self.slices:
            raise ValueError(f"{name!r} is laid out already")
        self.slices[name] = slice(self.size, self.size + int(size))
        self.size += int(size)
        return self.slices[name]

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def pack(self, values: dict) -> np.ndarray:
        """The vector with every named slice set from ``values`` (name -> scalar or array)."""
        out = np.empty(self.size)
        for name, where in self.slices.items():
            out[where] = values[name]
        return out


class RowLayout(VectorLayout):
    """The constraint rows g: named groups of rows and their expressions."""

    def __init__(self):
        super().__init__()
        self.expressions: list = []

    def append(self, name: str, expression) -> slice:
        """The rows of ``expression`` (a CasADi column) after the others, named ``name``."""
        self.expressions.append(expression)
        return self.add(name, expression.numel())


@dataclass(frozen=True)
class NLPSymbols:
    """The NLP's symbols: variables ``v`` = [z; γ…], the expansion offsets
    ``ez`` (of z) and ``eg`` (of the other variables), ``ve`` = v + [ez; eg]
    (what the rows read: derivatives are taken in ε at ε = 0) and the
    parameter vector ``P``."""

    v: ca.MX
    ez: ca.MX
    eg: ca.MX
    ve: ca.MX
    P: ca.MX


@dataclass(frozen=True)
class ScenarioRollout:
    """One scenario while its blocks are built: its simulation ``sim``, its
    parameter vector at the box's lower corner ``p_base`` (an NLP parameter)
    and at the design, ``p`` = offset + scale ∘ (p_base + D z) (offset 0 and
    scale 1 but for a case map, :class:`TuningNLP`), which moves by ``D`` ε
    (scale ∘ D) in the expansion directions; the recorded outputs expanded in
    ε, ``Y_e``, and at ε = 0, ``Y_d`` (rows: ``rows``, (signal, model output
    index) -> row; None without trajectory metrics); ``fine``: output name
    (or :data:`SETTLING`) -> mask of the samples that get rows of their own."""

    index: int
    sim: object
    p_base: ca.MX
    p: ca.MX
    D: np.ndarray
    Y_e: ca.MX | None
    Y_d: ca.MX | None
    rows: dict
    fine: dict


@dataclass(frozen=True)
class SolveSetting:
    """The inputs of one solve (:meth:`TuningNLP.solve`): ``weights`` (metric
    -> weight of the term metric/scale), and per scenario ``limits`` (metric
    -> upper limit, metric units), ``starts`` (metrics at the start design)
    and ``active`` (output name -> mask of the samples whose peak rows are
    on, or None); ``settle``: the settling lobe (or None); ``scales``:
    metric -> scale (metric units)."""

    weights: dict
    limits: list
    starts: list
    active: list
    settle: dict | None
    scales: dict


class Block:
    """One named piece of the NLP, for one metric in one scenario.

    At construction a block lays out its variables (:attr:`variable`) and
    its own NLP parameters; :meth:`build` adds its rows and returns its
    objective term; at each solve :meth:`x_bounds`, :meth:`row_bounds` and
    :meth:`parameters` give the bounds of its variables and rows and the
    values of its parameters."""

    variable: slice | None = None

    def __init__(self, nlp: TuningNLP, metric: str, scenario: int):
        self.metric, self.scenario = metric, scenario
        self.form = _metrics.REGISTRY[metric].formula

    def build(self, nlp: TuningNLP, case: ScenarioRollout):
        """Add the rows; the objective term (weight × metric/scale)."""
        raise NotImplementedError

    def x_bounds(self, setting: SolveSetting):
        """(lower, upper, start) of the block's variable."""
        raise NotImplementedError

    def row_bounds(self, setting: SolveSetting):
        """(rows, lower, upper) for each group of the block's rows."""
        raise NotImplementedError

    def parameters(self, setting: SolveSetting) -> dict:
        """Values of the block's own NLP parameters (name -> value)."""
        return {}

    def output_rows(self, nlp: TuningNLP, case: ScenarioRollout) -> list[int]:
        """Rows of Y of the outputs of the metric's role, in its signal."""
        names = nlp.model.roles[_metrics.REGISTRY[self.metric].role]
        return [case.rows[self.form.signal, nlp.model.output_index(n)] for n in names]


def _above(value: float, factor: float) -> float:
    """``value`` moved up by ``factor`` (> 1): factor × value, or value / factor below 0."""
    return factor * value if value >= 0 else value / factor


class EpigraphBlock(Block):
    """A block with an epigraph variable γ (in units of the metric's scale):
    rows value/scale − γ <= 0, objective term weight × γ. The metric is
    ``sign`` × scale × γ (:attr:`susopt.metrics.forms.Form.sign`), so an
    upper limit on a maximum, or a lower limit on a minimum, is an upper bound
    on γ; γ >= the form's floor (0 for a peak, free for a signed extreme)."""

    def __init__(self, nlp, metric, scenario):
        super().__init__(nlp, metric, scenario)
        self.variable = nlp.variables.add(f"gamma:{scenario}:{metric}", 1)

    def cap(self, limit, scale: float) -> float | None:
        """The bound of γ that ``limit`` sets (None: no limit on the epigraph's side)."""
        if limit is None:
            return None
        if self.form.sign > 0:
            return None if limit.upper is None else limit.upper / scale
        return None if limit.lower is None else self.form.sign * limit.lower / scale

    def x_bounds(self, setting):
        m = self.metric
        start = self.form.sign * setting.starts[self.scenario][m] / setting.scales[m]
        cap = self.cap(setting.limits[self.scenario].get(m), setting.scales[m])
        if cap is None:
            cap = np.inf if setting.weights.get(m) else _above(start, FREE_CAP)
        return self.form.floor, cap, min(_above(start, START_MARGIN), cap)


class PeakBlock(EpigraphBlock):
    """A peak metric (the ``epigraph`` forms, :class:`susopt.metrics.forms.Peak`):
    g(y_k)/s − γ <= 0 for every grid sample k and every output of the
    metric's role, so min γ is the peak exactly (kinks where two local peaks
    are equal included; abs(y) is not smooth at y = 0 only, where no row
    binds). Each sample has its own row (sparse: n_z + 1 entries), so the NLP
    is smooth. Rows exist for the samples of the scenario's ``fine`` masks
    (every sample of an output without one): the candidates near the start
    designs' peaks; a solve switches rows off by an infinite upper bound
    outside its ``active`` set, which the caller grows (rebuilding the NLP
    when it leaves the rows, :meth:`covers`) until the re-simulated peaks
    lie in it: then the solution is that of the full problem."""

    def build(self, nlp, case):
        m, gamma = self.metric, nlp.sym.ve[self.variable]
        self.n_samples = nlp.n_samples
        self.outputs: dict[str, tuple[slice, np.ndarray]] = {}  # output name -> (its rows, their samples)
        for name, row in zip(nlp.model.roles[_metrics.REGISTRY[m].role], self.output_rows(nlp, case)):
            index = np.flatnonzero(case.fine[name]) if name in case.fine else np.arange(nlp.n_samples)
            value = self.form.epigraph(case.Y_e[row, index.tolist()].T) / nlp.parameter(f"scale:{m}") - gamma
            self.outputs[name] = (nlp.rows.append(f"peak:{case.index}:{m}:{name}", value), index)
        return nlp.parameter(f"weight:{m}") * gamma

    def row_bounds(self, setting):
        active = setting.active[self.scenario]
        for name, (rows, index) in self.outputs.items():
            on = np.ones(self.n_samples, bool) if active is None or name not in active else active[name]
            yield rows, -np.inf, np.where(on[index], 0.0, np.inf)

    def covers(self, active) -> bool:
        """Whether every sample of the masks ``active`` (output name -> mask) has a row."""
        for name, (_, index) in self.outputs.items():
            if name in active:
                rows = np.zeros(self.n_samples, bool)
                rows[index] = True
                if (active[name] & ~rows).any():
                    return False
        return True


class StationaryBlock(EpigraphBlock):
    """A stationary random-road metric (the ``variance`` form,
    :class:`susopt.metrics.forms.Stationary`): sqrt(var_i)/s − γ <= 0 for each
    output variance var_i from the Lyapunov equation
    (:func:`susopt.analysis.stationary.variance_function`), a few smooth rows."""

    def build(self, nlp, case):
        m, gamma, sym = self.metric, nlp.sym.ve[self.variable], nlp.sym
        variances = _stationary.variance_function(nlp.model, case.sim.excitation, [m])(
            case.p + ca.mtimes(case.D, sym.ez))
        value = self.form.epigraph(variances) / nlp.parameter(f"scale:{m}") - gamma
        self.rows = nlp.rows.append(f"stationary:{case.index}:{m}", value)
        return nlp.parameter(f"weight:{m}") * gamma

    def row_bounds(self, setting):
        yield self.rows, -np.inf, 0.0


class RmsBlock(Block):
    """An RMS metric (the ``smooth`` forms, :class:`susopt.metrics.forms.Rms`):
    one smooth row sqrt(mean_k y_k²)/s, the largest over the role's outputs
    (for the Wk-weighted forms y is the weighted output, filtered in
    :class:`_CachedRollout`; the VDV its own smooth row); a limit gives its
    bounds (a lower one only for a single output, :func:`limit_problem`)."""

    def build(self, nlp, case):
        m = self.metric
        value = self.form.smooth(case.Y_e[self.output_rows(nlp, case), :], case.sim.dt) / nlp.parameter(f"scale:{m}")
        value = ca.mmax(value) if value.numel() > 1 else value
        self.rows = nlp.rows.append(f"rms:{case.index}:{m}", value)
        return nlp.parameter(f"weight:{m}") * value

    def row_bounds(self, setting):
        m, limit = self.metric, setting.limits[self.scenario].get(self.metric)
        lower, upper = (None, None) if limit is None else (limit.lower, limit.upper)
        yield (self.rows, -np.inf if lower is None else lower / setting.scales[m],
               np.inf if upper is None else upper / setting.scales[m])


class SettlingBlock(Block):
    """Settling time (the ``settling`` form, :class:`susopt.metrics.forms.Settling`),
    exact on the grid by enumeration of the lobe that holds the last band
    exit. With r_k = (y_k − final)/(band · A) of the primary displacement and
    a lobe window [start, stop] of one sign (solve parameters), the objective
    is the form's crossing on the window (the definition of
    :func:`susopt.metrics.forms.settling_time`, with the last sample outside
    picked at the iterate). Rows: |r_k| <= 1 on every sample after the
    window (bounds; several samples per row away from the band edge, see
    :func:`_extrema`), the lobe's extreme sample >= ``LOBE_MARGIN`` outside
    the band so the lobe keeps its exit (where it vanishes the metric jumps
    to an earlier lobe; the caller then solves that lobe, see
    :meth:`susopt.jobs.tune.problem.TuningProblem.solve`); and for an upper
    limit T, |r_k| <= 1 for t_k > onset + T plus the interpolated r at
    onset + T inside the band. A band-only solve (``settle["lobe"]`` false)
    switches the objective term off (parameter ``settling.objective``)."""

    PARAMETERS = ("sign", "start", "stop", "first", "limit_sample", "limit_fraction", "objective")
    """The block's NLP parameters: the lobe window (sign of r, first and last
    sample), the band held after sample ``first``, the limit instant
    (sample and fraction of the step) and the objective switch (0 or 1)."""

    def __init__(self, nlp, metric, scenario):
        super().__init__(nlp, metric, scenario)
        for name in self.PARAMETERS:
            nlp.parameters.add(f"settling.{name}", 1)

    def build(self, nlp, case):
        m, sim = self.metric, case.sim
        self.sim, self.n_samples = sim, nlp.n_samples

        def par(name):
            return nlp.parameter(f"settling.{name}")
        r_e, r_d = self._band_ratios(nlp, case)
        lobe = LobeWindow(par("sign"), par("start"), par("stop"))
        cross, top = self.form.crossing(r_e, r_d, lobe, sim.t, sim.dt, sim.excitation.onset)
        after = ca.DM(np.arange(nlp.n_samples)) > par("first")
        groups = _groups(case.fine.get(SETTLING, np.zeros(nlp.n_samples, bool)), nlp.window)
        band_rows, self.band_last = _extrema(ca.fabs(r_d) - MASK * (1 - after), ca.fabs(r_e), groups)
        self.band = nlp.rows.append("settling:band", band_rows)
        self.lobe = nlp.rows.append("settling:lobe", self.form.lobe_excess(r_e, top, lobe.sign))
        self.limit = nlp.rows.append("settling:limit", self.form.at_limit(r_e, par("limit_sample"),
                                                                          par("limit_fraction")))
        return par("objective") * nlp.parameter(f"weight:{m}") * cross / nlp.parameter(f"scale:{m}")

    def _band_ratios(self, nlp, case):
        """r = (y − final)/(band·A) of the primary displacement along the
        grid, expanded in ε (``r_e``) and at ε = 0 (``r_d``, for the selections)."""
        (name,) = nlp.model.roles["displacement"]
        row = case.rows["output", nlp.model.output_index(name)]
        ctx = _context_function(case.sim)
        n = nlp.model.p.numel()  # the settling band depends on the model's parameters only
        final_e, amp_e = ctx((case.p + ca.mtimes(case.D, nlp.sym.ez))[:n])
        final_d, amp_d = ctx(case.p[:n])
        r_e = self.form.band_ratio(case.Y_e[row, :].T, final_e, amp_e, nlp.band)
        r_d = self.form.band_ratio(case.Y_d[row, :].T, final_d, amp_d, nlp.band)
        return r_e, r_d

    def _schedule(self, setting):
        """(parameter values, sample after which the band is held, lobe on) of one solve."""
        limits, settle = setting.limits[self.scenario], setting.settle
        t = self.sim.t - self.sim.excitation.onset
        first, k_lim, theta = self.n_samples, 0, 0.0  # band imposed on samples k > first
        if SETTLING in limits:
            limit = limits[SETTLING].upper
            after = t > limit
            k_lim = max(int(np.argmax(after)) - 1, 0) if after.any() else self.n_samples - 2
            theta = (limit - t[k_lim]) / self.sim.dt
            first = k_lim
        lobe = settle is not None and settle.get("lobe", True)
        window = (0.0, 0.0, 0.0)
        if settle is not None:
            first = min(first, settle["stop"])
            window = (settle["sign"], settle["start"], settle["stop"])
        values = dict(zip(self.PARAMETERS, (*window, first, k_lim, theta, 1.0 if lobe else 0.0)))
        return {f"settling.{k}": v for k, v in values.items()}, first, lobe

    def parameters(self, setting):
        return self._schedule(setting)[0]

    def row_bounds(self, setting):
        _, first, lobe = self._schedule(setting)
        limited = SETTLING in setting.limits[self.scenario]
        yield self.band, -np.inf, np.where(self.band_last > first, 1.0, np.inf)
        yield self.lobe, LOBE_MARGIN if lobe else -np.inf, np.inf
        yield self.limit, -1.0 if limited else -np.inf, 1.0 if limited else np.inf


def first_signal(sim) -> int:
    """The first grid sample whose outputs can differ from 0 in every
    design: 0 from a nonzero initial state, else the step of the first
    nonzero disturbance (its feedthrough); the sample count when there is none."""
    if np.any(sim.model.initial_state != 0):
        return 0
    nonzero = np.flatnonzero(np.any(sim.disturbance() != 0, axis=0))
    return int(nonzero[0]) if nonzero.size else sim.n_steps + 1


class RunningBlock(EpigraphBlock):
    """An epigraph over running windows (the ``running`` form,
    :class:`susopt.metrics.forms.Mtvv`): sqrt(W_k/n)/s − γ <= 0 for the
    running-window sums W_k of the weighted output at every sample from the
    first whose window can hold the maximum (:meth:`susopt.metrics.forms.Mtvv.running`,
    from :func:`first_signal`), every output of the role; min γ is the MTVV
    exactly, an upper limit an upper bound on γ. No rows when the outputs
    are 0 in every design."""

    def build(self, nlp, case):
        m, gamma = self.metric, nlp.sym.ve[self.variable]
        first = first_signal(case.sim)
        parts = [self.form.running(case.Y_e[row, :].T, case.sim.dt, first) for row in self.output_rows(nlp, case)
                 if first < nlp.n_samples]
        value = ca.vertcat(*parts) / nlp.parameter(f"scale:{m}") - gamma if parts else ca.MX(0, 1)
        self.rows = nlp.rows.append(f"running:{case.index}:{m}", value)
        return nlp.parameter(f"weight:{m}") * gamma

    def row_bounds(self, setting):
        yield self.rows, -np.inf, 0.0


class WorstBlock(Block):
    """The worst-case aggregate over scenarios: the epigraph variable t of the
    largest scenario objective, one row J_c − t <= 0 per scenario; the NLP's
    objective is t."""

    def __init__(self, nlp):
        self.metric, self.scenario, self.metrics = None, None, nlp.metrics
        self.variable = nlp.variables.add("worst", 1)
        self.rows: list[slice] = []

    def add_scenario(self, nlp, scenario: int, objective):
        """The row of ``scenario``, whose objective is ``objective``."""
        self.rows.append(nlp.rows.append(f"worst:{scenario}", objective - nlp.sym.ve[self.variable]))

    def build(self, nlp, case=None):
        """The NLP's objective: t."""
        return nlp.sym.ve[self.variable]

    def x_bounds(self, setting):
        objective = [sum(setting.weights.get(m, 0.0) * start[m] / setting.scales[m] for m in self.metrics
                         if m != SETTLING) for start in setting.starts]
        return -np.inf, np.inf, START_MARGIN * max(objective)

    def row_bounds(self, setting):
        for rows in self.rows:
            yield rows, -np.inf, 0.0


BLOCKS = {"epigraph": PeakBlock, "variance": StationaryBlock, "smooth": RmsBlock, "settling": SettlingBlock,
          "running": RunningBlock}
"""The block of each form's NLP kind (:attr:`susopt.metrics.forms.Form.nlp`),
in the order of a scenario's blocks (and of their variables and rows)."""


class TuningNLP:
    """The single-shooting NLP of one tuning problem, built once.

    Variables v = [z; γ…; t]: z ∈ [0, 1]^n_z maps to the design parameters
    p = lower + (upper − lower) z; each epigraph block has its γ (per
    scenario, in units of its metric's scale), a worst-case aggregate its t.
    Every metric in ``metrics`` is one block per scenario (:data:`BLOCKS`,
    by its form); each solve then chooses, through NLP parameters and bounds
    only, its objective weights, its upper limits, the active peak rows and
    (for settling time) its lobe window. The objective is the sum over
    scenarios of ω_c × the scenario's terms (``aggregate = "mean"``) or t.

    Derivatives: the outputs, their Jacobian and Hessian with respect to z come
    from the compiled :func:`sensitivity_rollout`; the metric algebra on top of
    them is differentiated by CasADi on a local second-order expansion
    y(z + ε) = Y + JY ε + ½ HY (ε ⊗ ε), evaluated at ε = 0. IPOPT gets exact
    ``grad_f``, ``jac_g`` and ``hess_lag`` Functions.

    Arguments: ``simulation`` (the grid, and the first scenario) with the
    parameter dict ``base``; ``names``, ``lower``, ``upper``: the design
    variables and their bounds (units of each variable); ``metrics`` and
    their ``scales`` (metric units); ``band``: the settling band (fraction of
    A); ``window``: samples per coarse settling band row (:func:`_groups`);
    ``fine``: output name -> mask of the samples with rows of their own
    (one dict per scenario, or one); ``ipopt``: IPOPT options on top of the
    defaults; ``compile``: compile the sensitivity rollout; ``scenarios``: a
    list of (Simulation, parameter dict); ``aggregate``: ``"mean"`` or
    ``"worst"`` over the scenarios; ``case_maps``: per scenario (offset,
    scale), two arrays over the parameter vector: the scenario's parameters
    are offset + scale ∘ p (a design variable held at a relative or
    absolute offset from the design, e.g. a tolerance; default none).
    """

    def __init__(self, simulation, base, names, lower, upper, metrics, scales, band, window=10,
                 fine=None, ipopt=None, compile=True, scenarios=None, aggregate="mean", case_maps=None):
        self.sim, self.model, self.names = simulation, simulation.model, tuple(names)
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.metrics = tuple(metrics)
        self.scales = {m: float(scales[m]) for m in self.metrics}
        self.band, self.window = band, max(1, int(window))
        cases = list(scenarios or [(simulation, base)])
        self.n_scenarios, self.n_z, self.n_samples = len(cases), len(self.names), simulation.n_steps + 1
        self.worst = aggregate == "worst" and self.n_scenarios > 1
        self.settling = SETTLING in self.metrics
        self._maps = case_maps
        self._design_map()
        self._lay_out()
        fines = list(fine) if isinstance(fine, (list, tuple)) else [fine or {}] * self.n_scenarios
        self._rollouts: list[_CachedRollout] = []
        f, g, symbols, data = self._formulate(cases, fines, compile)
        self._solvers(f, g, symbols, data, ipopt)

    def _design_map(self):
        """D (n_p × n_z): the parameter vector moves by D z from the box's
        lower corner; road keys move the disturbance instead (``_road``)."""
        names = self._parameter_names()
        self._road = [a for a, n in enumerate(self.names) if n in ROAD]  # road keys: the disturbance moves
        self._cols = [a for a in range(self.n_z) if a not in self._road]
        self._idx = [names.index(self.names[a]) for a in self._cols]
        self.D = np.zeros((len(names), self.n_z))
        self.D[self._idx, self._cols] = (self.upper - self.lower)[self._cols]

    def _lay_out(self):
        """The variables, the parameter vector and the blocks (per scenario,
        in :data:`BLOCKS` order; the worst-case block last)."""
        for m in self.metrics:
            if _metrics.REGISTRY[m].formula.nlp is None:
                raise ValueError(not_tunable(m))
        if self.settling and self.n_scenarios > 1:
            raise ValueError("settling_time is tuned for one scenario only (its lobe search is per response)")
        self.variables, self.parameters, self.rows = VectorLayout(), VectorLayout(), RowLayout()
        self.variables.add("z", self.n_z)
        for c in range(self.n_scenarios):
            self.parameters.add(f"params:{c}", len(self._parameter_names()))
        for kind in ("weight", "scale"):
            for m in self.metrics:
                self.parameters.add(f"{kind}:{m}", 1)
        self.blocks = [[cls(self, m, c) for kind, cls in BLOCKS.items() for m in self.metrics
                        if _metrics.REGISTRY[m].formula.nlp == kind] for c in range(self.n_scenarios)]
        self.worst_block = WorstBlock(self) if self.worst else None
        for c in range(self.n_scenarios):
            self.parameters.add(f"omega:{c}", 1)

    def _all_blocks(self) -> list[Block]:
        return [b for blocks in self.blocks for b in blocks] + ([self.worst_block] if self.worst else [])

    def parameter(self, name: str):
        """The NLP parameter ``name`` (a slice of P)."""
        return self.sym.P[self.parameters[name]]

    def _recorded(self):
        """(outputs, filtered, rows): the model output rows the rollout records
        (of every trajectory metric, sorted), those it also returns Wk-filtered
        (of the metrics on the ``wk`` signal), and (signal, output row) -> row of Y."""
        per_metric = {}
        for m in self.metrics:
            metric = _metrics.REGISTRY[m]
            if metric.formula.trajectory:
                per_metric[m] = [self.model.output_index(o) for o in self.model.roles[metric.role]]
        outputs = sorted({r for rows in per_metric.values() for r in rows})
        filtered = sorted({r for m, rows in per_metric.items() if _metrics.REGISTRY[m].formula.signal == "wk"
                           for r in rows})
        rows = {("output", r): i for i, r in enumerate(outputs)}
        rows.update({("wk", r): len(outputs) + i for i, r in enumerate(filtered)})
        return outputs, filtered, rows

    def _formulate(self, cases, fines, compile):
        """(f, g, rollout symbols, their values): every block built, scenario by scenario."""
        n_v, nz = self.variables.size, self.n_z
        v = ca.MX.sym("v", n_v)
        ez, eg = ca.MX.sym("eps_z", nz), ca.MX.sym("eps_gamma", n_v - nz)  # expansion point offsets
        self.sym = NLPSymbols(v, ez, eg, v + ca.vertcat(ez, eg), ca.MX.sym("P", self.parameters.size))
        f, symbols, data = 0, [], []
        for c, (sim, base) in enumerate(cases):
            case = self._scenario(c, sim, base, fines[c], compile, symbols, data)
            J = 0  # this scenario's objective
            for block in self.blocks[c]:
                J += block.build(self, case)
            if self.worst:
                self.worst_block.add_scenario(self, c, J)
            else:
                f += self.parameter(f"omega:{c}") * J
        if self.worst:
            f = self.worst_block.build(self)
        return f, ca.vertcat(*self.rows.expressions), symbols, data

    def _scenario(self, c, sim, base, fine, compile, symbols, data) -> ScenarioRollout:
        """Scenario ``c``: its rollout (appended to ``symbols`` and ``data``)
        and the expansion of its outputs."""
        p_base = self.parameter(f"params:{c}")
        p, D = p_base + ca.mtimes(self.D, self.sym.v[self.variables["z"]]), self.D
        if self._maps is not None:
            offset, scale = (np.asarray(a, float) for a in self._maps[c])
            p, D = offset + scale * p, scale[:, None] * self.D
        outputs, filtered, rows = self._recorded()
        if not outputs:
            return ScenarioRollout(c, sim, p_base, p, D, None, None, rows, fine)
        sens, inputs, slot = self._sensitivity(outputs, base, compile, *([sim] if self.n_scenarios > 1 else []),
                                               **({"D": D} if self._maps is not None else {}))
        rollout = _CachedRollout(sens, inputs, self.n_z, [rows["output", r] for r in filtered], sim.dt, slot)
        self._rollouts.append(rollout)
        no, M, nz, ez = len(rows), self.n_samples, self.n_z, self.sym.ez
        Yd, Jd, Hd = ca.MX.sym(f"Y{c}", no, M), ca.MX.sym(f"JY{c}", no * nz, M), ca.MX.sym(f"HY{c}", no * nz * nz, M)
        symbols += [Yd, Jd, Hd]
        data += list(rollout(p))
        I = ca.DM.eye(no)
        Ye = Yd + ca.mtimes(ca.kron(ez.T, I), Jd) + 0.5 * ca.mtimes(ca.kron(ca.kron(ez, ez).T, I), Hd)
        return ScenarioRollout(c, sim, p_base, p, D, Ye, Yd, rows, fine)

    def _solvers(self, f, g, symbols, data, ipopt):
        """The IPOPT solvers of f and g with exact derivative Functions."""
        sym, nz, n_v = self.sym, self.n_z, self.variables.size
        self.n_g = g.numel()
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.n_g)
        zero_z, zero_g = ca.DM.zeros(nz), ca.DM.zeros(n_v - nz)

        def at(name, exprs, extra=()):
            """The metric algebra at ε = 0 on the rollout data (CasADi's VM:
            compiling it gains under 10 % and costs seconds per new problem)."""
            fn = ca.Function(f"tune_{name}", [sym.v, sym.ez, sym.eg, *symbols, sym.P, *extra], exprs)
            res = fn(sym.v, zero_z, zero_g, *data, sym.P, *extra)
            return list(res) if isinstance(res, (list, tuple)) else [res]

        fx, gx = at("fg", [f, g])
        v, P = sym.v, sym.P
        custom = {
            "grad_f": ca.Function("grad_f", [v, P], at("grad_f", [f, ca.vertcat(ca.gradient(f, sym.ez),
                                                                                  ca.gradient(f, sym.eg))])),
            "jac_g": ca.Function("jac_g", [v, P], at("jac_g", [g, ca.horzcat(ca.jacobian(g, sym.ez),
                                                                              ca.jacobian(g, sym.eg))])),
        }
        if (ipopt or {}).get("ipopt.hessian_approximation", "exact") == "exact":
            # γ enters linearly: the Lagrangian's Hessian lives in the z block
            hess = ca.MX(n_v, n_v)
            hess[:nz, :nz] = ca.hessian(lam_f * f + ca.dot(lam_g, g), sym.ez)[0]
            custom["hess_lag"] = ca.Function("hess_l", [v, P, lam_f, lam_g],
                                             at("hess_l", [ca.triu(hess)], [lam_f, lam_g]))
        # bound_relax_factor 0: limits hold exactly in the re-simulation, not to 1e-8
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-9,
                "ipopt.acceptable_tol": 1e-6, "ipopt.acceptable_iter": 5, "ipopt.bound_relax_factor": 0.0,
                "ipopt.mu_strategy": "adaptive", "ipopt.max_iter": 200, "calc_lam_p": False,
                "no_nlp_grad": True, "error_on_fail": False, "show_eval_warnings": False, **custom}
        opts.update(ipopt or {})
        self._problem = {"x": v, "p": P, "f": fx, "g": gx}
        self._options = opts
        self._made = {}
        self.solver = self._solver("settle")

    KINDS = {
        "settle": {},
        # without settling time: start close to the start point (a start on a bound stays in its basin)
        "near": {"ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6},
        # from the last solve's primal and dual point (the homotopy's next step)
        "warm": {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                 "ipopt.warm_start_bound_frac": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
                 "ipopt.warm_start_slack_bound_push": 1e-9, "ipopt.warm_start_slack_bound_frac": 1e-9,
                 "ipopt.mu_init": 1e-6},
    }
    """IPOPT's options of each kind of solve, over the common ones."""

    def _solver(self, kind: str, cap: int | None = None):
        """The IPOPT solver of ``kind`` (:data:`KINDS`), made on first use;
        ``cap``: at most this many iterations (``[tune.solver] max_iter`` if smaller)."""
        key = (kind, cap)
        if key not in self._made:
            opts = {**self._options, **self.KINDS[kind]}
            if cap is not None:
                opts["ipopt.max_iter"] = min(cap, opts["ipopt.max_iter"])
            self._made[key] = ca.nlpsol(f"tune_{kind}{cap or ''}", "ipopt", self._problem, opts)
        return self._made[key]

    def covers(self, active) -> bool:
        """Whether every sample of the ``active`` masks (one dict per scenario,
        or one dict) has an epigraph row in this NLP."""
        active = list(active) if isinstance(active, (list, tuple)) else [active]
        return all(block.covers(active[block.scenario]) for block in self._all_blocks()
                   if isinstance(block, PeakBlock) and active[block.scenario] is not None)

    @property
    def _rollout(self) -> _CachedRollout:
        """The (first) scenario's cached sensitivity rollout."""
        return self._rollouts[0]

    def _parameter_names(self) -> tuple[str, ...]:
        """Names of the parameter vector the sensitivity rollout takes; its
        first entries are the model's parameters (hook for
        :mod:`susopt.jobs.tune.closed_loop`, which appends a controller's)."""
        return self.model.param_names

    def _parameter_vector(self, base) -> np.ndarray:
        """The parameter vector at the parameter dict ``base``."""
        return self.model.param_vector(base)

    def _sensitivity(self, outputs, base, compile, sim=None, D=None):
        """(function, inputs, slot): the (compiled) :func:`sensitivity_rollout`
        of the output rows ``outputs`` and its fixed inputs; ``inputs[slot]``
        is replaced by the parameter vector at each evaluation. ``sim``: the
        scenario's simulation (default: the problem's); ``D``: its parameter
        directions (default: :attr:`D`)."""
        from ...sim.compile import compiled
        sim, model = sim or self.sim, self.model
        sens = sensitivity_rollout(model, sim.n_steps, self.n_z, outputs, sim.method, bool(self._road))
        sens = compiled(sens) if compile else sens
        inputs = [model.initial_state, np.zeros((model.u.numel(), sim.n_steps)), None, None,
                  self.D if D is None else D, sim.dt]
        if not self._road:
            inputs[2] = np.array(sim.disturbance(base))  # fixed: the model parameters do not move the road
            return sens, inputs, 3
        (a,) = self._road  # road.height: the input is linear in it, W = height · W(height = 1)
        unit = road_input(sim, {"height": 1.0}, base)
        nw, nz, n = model.w.numel(), self.n_z, sim.n_steps
        RW, RG = np.zeros((3 * nw, nz * n)), np.zeros((nw, nz * (n + 1)))
        RW[:, a::nz] = (self.upper[a] - self.lower[a]) * unit
        RG[:, a::nz] = (self.upper[a] - self.lower[a]) * np.hstack([unit[:nw], unit[2 * nw:, -1:]])
        inputs[2] = self.lower[a] * unit
        return sens, [*inputs, RW, RG], 3

    # -- one solve ----------------------------------------------------------------
    def solve(self, z0, base_params, weights, limits, start_metrics, settle=None, active=None,
              omega=None, warm=None, cap=None) -> dict:
        """One IPOPT run from the scaled point ``z0``.

        ``base_params``: the full parameter dict (non-design values used);
        ``weights`` and ``limits``: metric -> objective weight of the scaled
        term metric/scale, and upper limit (metric units);
        ``start_metrics``: plain metrics at z0, to initialise γ; ``settle``:
        dict(sign, start, stop) — the lobe (sample indices) whose last band
        crossing is the settling-time objective; the band is imposed on every
        sample after ``stop`` — or None; ``active``: output name -> mask of
        the samples whose peak rows are on (the others get an infinite upper
        bound; absent names: every sample), see
        :meth:`susopt.jobs.tune.problem.TuningProblem.solve`. With scenarios, ``base_params``,
        ``limits``, ``start_metrics`` and ``active`` are lists (one entry per
        scenario) and ``omega`` the scenario weights of a mean; ``warm``: the
        ``warm`` entry of an earlier solve's result to start from (its primal
        and dual point); ``cap``: at most this many IPOPT iterations (an
        intermediate homotopy step, a polish), else ``max_iter``. Returns z, status, iterations, success,
        objective and warm.
        """
        many = isinstance(base_params, (list, tuple))
        bases, limits, starts, active = ((list(a) if many else [a]) for a in
                                         (base_params, limits, start_metrics, active))
        setting = SolveSetting(weights, limits, starts, active, settle, self.scales)
        lbx, ubx, x0 = self._variable_bounds(z0, setting)
        lbg, ubg = self._row_bounds(setting)
        P = self._parameter_values(bases, setting, omega)
        solver = self._solver("settle" if self.settling else "near", cap)
        extra = {}
        if warm is not None and len(warm["x"]) == len(x0) and len(warm["lam_g"]) == len(lbg):
            solver, x0 = self._solver("warm", cap), np.clip(warm["x"], lbx, ubx)
            extra = {"lam_x0": warm["lam_x"], "lam_g0": warm["lam_g"]}
        res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=P, **extra)
        stats = solver.stats()
        x = np.array(res["x"]).ravel()
        z = np.clip(x[:self.n_z], 0.0, 1.0)
        return {"z": z, "status": stats["return_status"], "iterations": int(stats["iter_count"]),
                "success": bool(stats["success"]), "objective": float(res["f"]),
                "warm": {"x": x, "lam_x": np.array(res["lam_x"]).ravel(), "lam_g": np.array(res["lam_g"]).ravel()}}

    def _variable_bounds(self, z0, setting):
        """(lbx, ubx, x0): z in [0, 1] from ``z0`` (clipped), each block's variable its own."""
        lbx, ubx, x0 = (np.full(self.variables.size, np.nan) for _ in range(3))
        z = self.variables["z"]
        lbx[z], ubx[z], x0[z] = 0.0, 1.0, np.clip(z0, 0, 1)
        for block in self._all_blocks():
            if block.variable is not None:
                lbx[block.variable], ubx[block.variable], x0[block.variable] = block.x_bounds(setting)
        return lbx, ubx, x0

    def _row_bounds(self, setting):
        """(lbg, ubg): every block's rows."""
        lbg, ubg = np.full(self.rows.size, np.nan), np.full(self.rows.size, np.nan)
        for block in self._all_blocks():
            for rows, lower, upper in block.row_bounds(setting):
                lbg[rows], ubg[rows] = lower, upper
        return lbg, ubg

    def _parameter_values(self, bases, setting, omega):
        """The parameter vector P of one solve: each scenario's parameters at
        the box's lower corner, the weights and scales, the blocks' own
        parameters and the scenario weights ``omega`` (default 1)."""
        values = {}
        for c, base in enumerate(bases):
            p_base = self._parameter_vector(base)
            p_base[self._idx] = self.lower[self._cols]
            values[f"params:{c}"] = p_base
        for m in self.metrics:
            values[f"weight:{m}"], values[f"scale:{m}"] = setting.weights.get(m, 0.0), self.scales[m]
        omega = np.ones(self.n_scenarios) if omega is None else np.asarray(omega, float)
        values.update({f"omega:{c}": omega[c] for c in range(self.n_scenarios)})
        for block in self._all_blocks():
            values.update(block.parameters(setting))
        return self.parameters.pack(values)

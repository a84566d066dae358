"""``susopt sweep``: vectorised sensitivity sweeps; :func:`sweep` computes, ``SweepResult.save`` writes.

The [sweep] table (:mod:`susopt.jobs.sweep.spec`) names a sampling plan
(``susopt.analysis.sampling``), the swept model parameters and road keys, the metrics
to record, limits on them and the scenarios. :func:`sweep`

1. gets the plan already checked by :func:`susopt.jobs.sweep.spec.parse` (memory
   and work budgets, the integrator's stability at every design, the road
   resolution of every road);
2. evaluates the designs in batches with one compiled kernel
   (:class:`susopt.kernels.batch.Kernel`: the model's RK4 or Euler step as vector C,
   SIMD across designs, on several threads), which folds every sample into
   the running metric accumulators of :mod:`susopt.kernels.streaming` (no trajectory
   is stored; the values are those of the ``susopt.metrics.registry`` definitions);
3. with a ``checkpoint`` folder (the CLI uses ``OUT/.sweep-parts/``) saves
   every chunk of ``chunk`` designs there as soon as it is done, beside a
   manifest holding a hash of the config, each part with its SHA-256
   (:mod:`susopt.jobs.sweep.checkpoint`): a rerun after Ctrl-C or kill skips
   the finished chunks, a changed config discards them and a damaged part is
   recomputed (with a notice); on a full disk the parts are removed;
4. runs the chunks locally (``workers`` threads) or on a Dask distributed
   cluster (``scheduler`` address), with the same values either way;
5. with road variables (operating conditions), compares the designs
   condition by condition (:mod:`susopt.jobs.sweep.conditions`): the best
   design per condition and over the worst condition, the latter the
   result's ``best``;
6. returns a :class:`SweepResult` holding the whole table in memory: nothing
   is written until :meth:`SweepResult.save`.

Values equal single :meth:`Simulation.run(...).metrics() <susopt.sim.simulation.Trajectory.metrics>`
runs of the same designs (the same IEEE operations of each step in the same
order; only the sums of the RMS metrics are taken in another order: the tests
check 1e-12). pandas and matplotlib are imported only by
:meth:`SweepResult.to_frame` and :meth:`SweepResult.plot`.
"""

from __future__ import annotations

import time

import numpy as np

from ...analysis.sampling import sobol_indices
from ...config import budget, load
from ...errors import ConfigError
from ...metrics import registry as _metrics
from ...models import elements
from . import conditions, yield_study
from .checkpoint import Checkpoint, config_hash, freed_when_full
from .conditions import aggregate
from .distributed import check_reachable, dask_available, run_dask
from .evaluate import Sweep
from .result import SweepResult
from .spec import LIFT_OFF, ROAD, TABLE_EXCESS, SweepSpec, YieldSpec, is_stationary, road_unit, section


def sensitivity(spec: SweepSpec, evaluate) -> dict[str, np.ndarray]:
    """Normalised sensitivities d ln(metric) / d ln(parameter) at the
    baseline, by central differences in ln(parameter): the parameter scaled
    by e^±δ (δ = ``sensitivity_step``), (ln m+ − ln m−) / 2δ. NaN where the
    baseline parameter or a metric value is not positive (no logarithm), e.g.
    a settling time of 0. ``evaluate(rows)`` gives the metric values of designs
    (aggregated over the scenarios). Returns the columns of sensitivity.csv:
    one row per (parameter, metric) pair."""
    base = np.array([spec.baseline[v.name] for v in spec.variables])
    d = spec.sensitivity_step
    rows = [base]
    for i in range(len(base)):
        for sign in (1.0, -1.0):
            r = base.copy()
            r[i] = base[i] * np.exp(sign * d)
            rows.append(r)
    values = evaluate(np.array(rows))
    m0, up, down = values[0], values[1::2], values[2::2]
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (np.log(up) - np.log(down)) / (2 * d)
    ok = (base[:, None] > 0) & (up > 0) & (down > 0) & (m0[None] > 0)
    n_v, n_m = len(spec.variables), len(spec.metrics)
    return {"parameter": np.repeat([v.name for v in spec.variables], n_m),
            "metric": np.tile(spec.metrics, n_v), "baseline_parameter": np.repeat(base, n_m),
            "baseline_metric": np.tile(m0, n_v), "sensitivity": np.where(ok, s, np.nan).ravel()}


def sobol_table(values: np.ndarray, spec: SweepSpec) -> dict[str, np.ndarray]:
    """First-order and total Sobol indices with 95 % confidence half-widths
    (:func:`susopt.analysis.sampling.sobol_indices`) for every metric (the columns of
    ``values``, in plan order) and variable: the columns of sobol.csv."""
    idx = sobol_indices(values, len(spec.variables), seed=spec.seed)  # (metrics, variables) arrays
    n_v, n_m = len(spec.variables), len(spec.metrics)
    return {"metric": np.repeat(spec.metrics, n_v), "parameter": np.tile([v.name for v in spec.variables], n_m),
            **{k: a.ravel() for k, a in idx.items()}}


def _finish(spec: SweepSpec, values: np.ndarray, rows: np.ndarray):
    """The table (rows, aggregated metrics, scenario metrics, flags) from the
    values (scenarios, designs, metrics), the best feasible design and the
    NaN counts of every metric column. Lift-off and the constraints are
    judged in every scenario."""
    agg = aggregate(spec, values)
    columns = [rows, agg] + ([np.hstack(list(values))] if spec.scenarios else [])
    with np.errstate(invalid="ignore"):
        if spec.lift_off:
            columns.append(_metrics.lifts_off(values[..., spec.metrics.index(LIFT_OFF)]).any(axis=0)[:, None])
        feasible = np.ones(agg.shape[0], bool)
        for metric, limit in spec.constraints.items():
            feasible &= limit.holds(values[..., spec.metrics.index(metric)]).all(axis=0)
    if spec.constraints:
        columns.append(feasible[:, None])
    table = np.hstack([c.astype(float) for c in columns])
    finite = np.isfinite(agg).all(axis=1)
    score = np.where(feasible & finite, agg[:, spec.metrics.index(spec.best)], np.inf)
    best = {}
    if len(score) and np.isfinite(score).any():
        i = int(np.argmin(score))
        best = {c: (bool(x) if c in ("wheel_lift_off", "feasible") else float(x)) for c, x in zip(spec.columns, table[i])}
    n_v = len(spec.variables)
    metric_columns = spec.metrics + spec.scenario_columns
    nan = {c: int(np.isnan(table[:, n_v + j]).sum()) for j, c in enumerate(metric_columns)}
    return table, best, nan


def sweep(config, workers: int | None = None, scheduler: str | None = None, checkpoint=None,
          progress=None) -> SweepResult:
    """Evaluate the config's [sweep] (a TOML path, a dict of tables or a
    Config) in every scenario and return the :class:`SweepResult`; writes
    nothing unless ``checkpoint`` names a folder to keep finished chunks in
    (a rerun with the same folder resumes).

    ``workers`` kernel threads on this machine (default: all cores);
    ``scheduler`` the address of a Dask distributed scheduler to run the
    chunks on instead; ``progress(done, total)``, if given, is called with the
    number of designs done (resumed ones included) after every chunk. A
    KeyboardInterrupt is re-raised saying how many chunks the checkpoint keeps.
    With ``method = "monte_carlo"`` the config's design is evaluated over the
    ``[sweep.uncertainty]`` population instead (:mod:`susopt.jobs.sweep.yield_study`).
    """
    config = load(config)
    spec = section(config)
    if isinstance(spec, YieldSpec):  # method = "monte_carlo": one design over a population
        return yield_study.run(config, spec)
    if scheduler and not dask_available():
        raise ModuleNotFoundError("--scheduler needs dask.distributed", name="distributed")
    if scheduler:
        check_reachable(scheduler)
    workers = budget.workers(workers)
    if scheduler and not config.path.is_file():
        raise ConfigError(config.path, "", "a Dask scheduler needs the config as a TOML file (the workers load its text)")
    plan, digest, cases = spec.plan, config_hash(config, spec), spec.cases(config)
    points, n_metrics, n_cases = plan.size, len(spec.metrics), len(cases)
    n_chunks = -(-points // spec.chunk)
    bounds = [(i * spec.chunk, min(points, (i + 1) * spec.chunk)) for i in range(n_chunks)]
    values = np.empty((n_cases, points, n_metrics))  # part k = s · n_chunks + i: chunk i of scenario s
    evaluators, kernel = [], None
    for _, case in cases:
        evaluators.append(Sweep(case, threads=workers, spec=spec, kernel=kernel))
        kernel = evaluators[-1].kernel
    with freed_when_full(checkpoint):
        store = Checkpoint(checkpoint, digest, n_cases * n_chunks, points) if checkpoint is not None else None
        todo = _resume(store, values, bounds)
        computed, elapsed = _compute(config, evaluators, store, values, bounds, todo, scheduler, digest, progress)
    resumed = n_cases * n_chunks - sum(map(len, todo))
    return _result(config, spec, values, evaluators, digest, (computed, resumed, elapsed),
                   kernel.threads if kernel and not scheduler else None, scheduler, kernel.lanes if kernel else None)


def _resume(store, values: np.ndarray, bounds) -> list[list[int]]:
    """Copy the usable finished chunks of ``store`` into ``values`` (scenarios ×
    designs × metrics); the chunks left to compute, per scenario. Parts that
    fail their checksum or shape are recomputed, with one notice."""
    n_cases, n_chunks, n_metrics = values.shape[0], len(bounds), values.shape[2]
    todo = [[] for _ in range(n_cases)]
    for s in range(n_cases):
        for i, (lo, hi) in enumerate(bounds):
            part = store.done(s * n_chunks + i, hi - lo, n_metrics) if store else None
            if part is None:
                todo[s].append(i)
            else:
                values[s, lo:hi] = part
    if store:
        store.warn_bad()
    return todo


def _compute(config, evaluators, store, values, bounds, todo, scheduler, digest, progress) -> tuple[int, float]:
    """Evaluate the chunks ``todo`` of every scenario into ``values``, each saved
    to ``store`` as it is done (locally, or on the Dask ``scheduler``); the
    designs computed and the seconds it took. A KeyboardInterrupt is re-raised
    saying what the checkpoint keeps."""
    n_chunks, plan = len(bounds), evaluators[0].spec.plan
    computed = sum(bounds[i][1] - bounds[i][0] for chunks in todo for i in chunks)
    try:
        total, done = values.shape[0] * plan.size, [values.shape[0] * plan.size - computed]
        if progress:
            progress(done[0], total)
        t0 = time.perf_counter()
        for s, evaluator in enumerate(evaluators):
            def write(i, chunk_values, s=s):
                lo, hi = bounds[i]
                values[s, lo:hi] = chunk_values
                if store:
                    store.save(s * n_chunks + i, chunk_values)
                if progress:
                    done[0] += hi - lo
                    progress(done[0], total)

            if scheduler:
                run_dask(config, scheduler, digest, s, todo[s], bounds, write)
            else:
                for i, chunk_values in evaluator.stream((i, plan.rows(*bounds[i])) for i in todo[s]):
                    write(i, chunk_values)
        return computed, time.perf_counter() - t0
    except KeyboardInterrupt:
        if store:
            kept = len(list(store.folder.glob("part_*.npy")))
            raise KeyboardInterrupt(f"{kept} of {values.shape[0] * n_chunks} chunks are kept in {store.folder}; "
                                    "rerun the same command to resume") from None
        raise


def _result(config, spec: SweepSpec, values, evaluators, digest, counts, workers, scheduler, lanes) -> SweepResult:
    """The :class:`SweepResult` of the computed ``values`` (scenarios × designs ×
    metrics): the table, the best designs (per condition with road
    variables or scenarios), the units, the sensitivities and Sobol indices;
    ``counts`` = (designs computed, chunks resumed, elapsed s)."""
    rows = spec.plan.rows(0, spec.plan.size)
    table, best, nan = _finish(spec, values, rows)
    if TABLE_EXCESS in spec.metrics:
        elements.warn_designs_left(values[..., spec.metrics.index(TABLE_EXCESS)])

    def evaluate_cases(other):
        return np.stack([e.evaluate(other) for e in evaluators])

    study = conditions.study(spec, values, rows, evaluate_cases, lambda v: aggregate(spec, v))
    if study is not None and study.variables:  # without road variables the aggregate row is that design
        best = study.flat_best(spec.metrics)
    units = {v.name: road_unit(config, v.name) if v.name.startswith(ROAD) else config.model.param(v.name).unit
             for v in spec.variables}
    units.update({c: metric_unit(c.rsplit(".", 1)[-1]) for c in spec.metrics + spec.scenario_columns})
    units.update({"wheel_lift_off": "", "feasible": ""})
    sens = sensitivity(spec, lambda other: aggregate(spec, evaluate_cases(other)))
    sobol = sobol_table(aggregate(spec, values), spec) if spec.method == "sobol" else None
    return SweepResult(config.name, spec, units, table, best, sens, sobol, nan, digest, *counts, workers, scheduler,
                       lanes, study)


def metric_unit(metric: str) -> str:
    """Unit of a time-domain or stationary metric key."""
    if is_stationary(metric):
        from ...analysis import stationary
        return stationary.UNITS.get(metric, "")
    return _metrics.unit(metric)

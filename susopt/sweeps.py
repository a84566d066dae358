"""``susopt sweep``: vectorised sensitivity sweeps; :func:`sweep` computes, ``SweepResult.save`` writes.

The [sweep] table (:mod:`susopt.sweep_spec`) names a sampling plan
(``susopt.sampling``), the swept model parameters and road keys, the metrics
to record, upper limits on them and the scenarios. :func:`sweep`

1. gets the plan already checked by :func:`susopt.sweep_spec.parse` (memory
   and work budgets, the integrator's stability at every design, the road
   resolution of every road);
2. evaluates the designs in batches with one compiled kernel
   (:class:`susopt.batch.Kernel`: the model's RK4 or Euler step as vector C,
   SIMD across designs, on several threads), which folds every sample into
   the running metric accumulators of :mod:`susopt.streaming` (no trajectory
   is stored; the values are those of the ``susopt.metrics`` definitions);
3. with a ``checkpoint`` folder (the CLI uses ``OUT/.sweep-parts/``) saves
   every chunk of ``chunk`` designs there as soon as it is done, beside a
   manifest holding a hash of the config: a rerun after Ctrl-C or kill skips
   the finished chunks, a changed config discards them (with a notice);
4. runs the chunks locally (``workers`` threads) or on a Dask distributed
   cluster (``scheduler`` address), with the same values either way;
5. returns a :class:`SweepResult` holding the whole table in memory: nothing
   is written until :meth:`SweepResult.save`.

Values equal single :meth:`Simulation.run(...).metrics() <susopt.simulation.Trajectory.metrics>`
runs of the same designs (the same IEEE operations of each step in the same
order; only the sums of the RMS metrics are taken in another order: the tests
check 1e-12). pandas and matplotlib are imported only by
:meth:`SweepResult.to_frame` and :meth:`SweepResult.plot`.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import io
from . import metrics as _metrics
from .batch import Contexts, Kernel
from .errors import ConfigError
from .results import Result
from .sampling import sobol_indices
from .streaming import Streams
from .sweep_spec import (LIFT_OFF, ROAD, WORK_BUDGET, SweepSpec,  # noqa: F401 (public)
                         available_metrics, is_stationary, parse, road_unit, section,
                         with_road)

# -- evaluation -------------------------------------------------------------------------------
class Sweep:
    """The compiled evaluation of a config's [sweep]: ``evaluate(rows)``
    returns the metric values (n × n_metrics) of designs given as values of
    the sweep variables (n × n_variables), the other parameters at the
    config's values. Time-domain metrics come from the compiled rollout
    (``kernel``; none is built for a sweep of stationary metrics only), the
    stationary ones from ``susopt.stationary.batch`` (exact, per design)."""

    def __init__(self, config, threads: int | None = None, spec: SweepSpec | None = None, kernel=None):
        self.config = config
        self.spec = spec or section(config)
        model = config.model
        self.simulation = sim = config.simulation(compile=False)
        self.t, self.dt = sim.t, sim.dt
        self.time_metrics = [m for m in self.spec.metrics if not is_stationary(m)]
        self.stationary_metrics = [m for m in self.spec.metrics if is_stationary(m)]
        self._time_cols = [self.spec.metrics.index(m) for m in self.time_metrics]
        self._stat_cols = [self.spec.metrics.index(m) for m in self.stationary_metrics]
        self.base = model.param_vector(config.params)
        self.model_vars = [i for i, v in enumerate(self.spec.variables) if not v.name.startswith(ROAD)]
        self.road_vars = [i for i, v in enumerate(self.spec.variables) if v.name.startswith(ROAD)]
        self.columns = [model.param_names.index(self.spec.variables[i].name) for i in self.model_vars]
        names = [v.name for v in self.spec.variables]
        self._speed = names.index(ROAD + "speed") if ROAD + "speed" in names else None
        self._roughness = names.index(ROAD + "roughness") if ROAD + "roughness" in names else None
        self.kernel = self.contexts = None
        if not self.time_metrics:
            return
        threads = max(1, int(threads or os.cpu_count() or 1))
        if kernel is None or (kernel.threads, kernel.streams.keys) != (threads, self.time_metrics):
            kernel = Kernel(model, sim.n_steps, sim.method, Streams(model, self.time_metrics, sim.dt), threads)
        self.kernel = kernel  # shared by the scenarios: each sets its road in stream()
        self.disturbance = sim.disturbance(config.params)
        self.contexts = Contexts(model, config.excitation, model.initial_state, self.kernel.capacity,
                                 config.params)

    @property
    def capacity(self) -> int:
        return self.kernel.capacity if self.kernel else 4096

    def params(self, rows: np.ndarray) -> np.ndarray:
        """Full parameter vectors (n × n_p) of designs ``rows``."""
        P = np.tile(self.base, (len(rows), 1))
        P[:, self.columns] = rows[:, self.model_vars]
        return self.config.model.complete(P)  # derived parameters (static equilibrium) per design

    def on_road(self, values) -> "Sweep":
        """This evaluator (same kernel) on the road with the road variables at ``values``."""
        other = copy.copy(self)
        names = [self.spec.variables[i].name for i in self.road_vars]
        other.config = with_road(self.config, names, values)
        if self.kernel:
            other.disturbance = other.config.simulation(compile=False).disturbance(self.config.params)
            other.contexts = self.contexts.on_road(other.config.excitation)
        other.road_vars = []
        return other

    def evaluate(self, rows: np.ndarray) -> np.ndarray:
        """Metric values (n × n_metrics) of the designs ``rows`` (n × n_variables)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.spec.variables))
        return next(self.stream([(0, rows)]))[1] if len(rows) else np.zeros((0, len(self.spec.metrics)))

    def stream(self, chunks):
        """Evaluate ``chunks`` (iterable of (key, rows)), yielding (key, values)
        in order. With road variables, each chunk's designs are evaluated in
        groups of one road (the kernel shares the road between the designs of
        a call)."""
        if not self.time_metrics:
            for key, rows in chunks:
                yield key, self._stationary(rows)
            return
        if self.road_vars:
            yield from self._stream_roads(chunks)
            return
        if not self.stationary_metrics:
            yield from self._stream_time(chunks)
            return
        held = {}

        def remember():
            for key, rows in chunks:
                held[key] = rows
                yield key, rows

        for key, values in self._stream_time(remember()):
            rows = held.pop(key)
            full = np.empty((len(rows), len(self.spec.metrics)))
            full[:, self._time_cols] = values
            full[:, self._stat_cols] = self._stationary(rows)
            yield key, full

    def _stationary(self, rows) -> np.ndarray:
        """The stationary metrics (n × n_stationary) of the designs ``rows``
        (``road.speed`` and ``road.roughness`` per design when they are variables)."""
        from . import stationary
        speed = None if self._speed is None else rows[:, self._speed]
        roughness = None if self._roughness is None else rows[:, self._roughness]
        values = stationary.batch(self.config.model, self.config.excitation, self.stationary_metrics,
                                  self.params(rows), speed=speed, roughness=roughness)
        return np.column_stack([values[k] for k in self.stationary_metrics]) if len(rows) else \
            np.zeros((0, len(self.stationary_metrics)))

    def _stream_time(self, chunks):
        """:meth:`stream` of the time-domain metrics (the compiled kernel),
        ``capacity`` designs per kernel call (the last call padded)."""
        cap = self.capacity
        self.kernel.set_disturbance(self.disturbance, self.config.model.initial_state, self.dt)
        for key, rows in chunks:
            values = np.empty((len(rows), len(self.time_metrics)))
            for start in range(0, len(rows), cap):
                values[start:start + cap] = self._measure(rows[start:start + cap])
            yield key, values

    def _stream_roads(self, chunks):
        for key, rows in chunks:
            values = np.empty((len(rows), len(self.spec.metrics)))
            roads, group = np.unique(rows[:, self.road_vars], axis=0, return_inverse=True)
            for g, road in enumerate(roads):
                sel = np.flatnonzero(group.ravel() == g)
                values[sel] = self.on_road(road).evaluate(rows[sel])
            yield key, values

    def _measure(self, rows: np.ndarray) -> np.ndarray:
        """The time-domain metrics of at most ``capacity`` designs ``rows``
        (padding lanes repeat the last design and are not reported)."""
        n = len(rows)
        P = self.params(rows)
        P = np.vstack([P, np.repeat(P[-1:], self.capacity - n, axis=0)])
        final, amplitude = self.contexts(P, n)
        streams, exc = self.kernel.streams, self.config.excitation
        R = self.kernel(P, streams.context(final, amplitude, self.config.band), n)
        return streams.finish(R[:n], self.t, final[:n], amplitude[:n], exc.onset, self.config.band)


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
    (:func:`susopt.sampling.sobol_indices`) for every metric (the columns of
    ``values``, in plan order) and variable: the columns of sobol.csv."""
    idx = sobol_indices(values, len(spec.variables), seed=spec.seed)  # (metrics, variables) arrays
    n_v, n_m = len(spec.variables), len(spec.metrics)
    return {"metric": np.repeat(spec.metrics, n_v), "parameter": np.tile([v.name for v in spec.variables], n_m),
            **{k: a.ravel() for k, a in idx.items()}}


# -- result -------------------------------------------------------------------------------------
@dataclass
class SweepResult(Result):
    """What :func:`sweep` computed, in memory; ``save(out)`` writes the CLI's files.

    ``table`` (designs × ``columns``): the variables, the metrics and the
    flags ``wheel_lift_off`` (``max_tire_load_ratio`` > 1) and ``feasible``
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
                "constraints": spec.constraints, "best": self.best or None, **counts,
                "scenarios": [{"name": s.name, "weight": s.weight, "params": s.params, "road": s.road}
                              for s in spec.scenarios], "aggregate": spec.aggregate if spec.scenarios else None,
                "nan": self.nan, "units": units}

    def plot(self) -> dict:
        """The figures of :meth:`save` (name -> matplotlib Figure), not saved."""
        from . import sweep_plots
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
        from . import sweep_plots
        for name, fig in self.plot().items():
            sweep_plots.save(fig, folder.path(f"{name}.png"))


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


def aggregate(spec: SweepSpec, values: np.ndarray) -> np.ndarray:
    """Values (scenarios, designs, metrics) combined over the scenarios:
    ``worst`` the largest (NaN if any is NaN), ``mean`` the weighted mean."""
    if len(values) == 1:
        return values[0]
    if spec.aggregate == "worst":
        return values.max(axis=0)
    w = np.array([s.weight for s in spec.scenarios])
    return np.tensordot(w / w.sum(), values, axes=1)


def _finish(spec: SweepSpec, values: np.ndarray, rows: np.ndarray):
    """The table (rows, aggregated metrics, scenario metrics, flags) from the
    values (scenarios, designs, metrics), the best feasible design and the
    NaN counts of every metric column. Lift-off and the constraints are
    judged in every scenario."""
    agg = aggregate(spec, values)
    columns = [rows, agg] + ([np.hstack(list(values))] if spec.scenarios else [])
    with np.errstate(invalid="ignore"):
        if spec.lift_off:
            columns.append((values[..., spec.metrics.index(LIFT_OFF)] > 1.0).any(axis=0)[:, None])
        feasible = np.ones(agg.shape[0], bool)
        for metric, limit in spec.constraints.items():
            feasible &= (values[..., spec.metrics.index(metric)] <= limit).all(axis=0)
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


# -- checkpoint, dask ---------------------------------------------------------------------------
def config_hash(config, spec: SweepSpec) -> str:
    """Hash of everything that determines the computed values."""
    from . import __version__
    exc = config.excitation
    payload = {"version": __version__, "model": config.model.kind, "params": config.params,
               "states": list(config.model.states), "x0": config.model.initial_state.tolist(),
               "excitation": {"type": type(exc).__name__, **asdict(exc)}, "t_end": config.t_end,
               "dt": config.dt, "method": config.method, "band": config.band, "sweep": spec.fingerprint()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:16]


class Checkpoint:
    """A folder of finished chunks (``part_NNNNNN.npy``: the metric values of
    chunk N, exact float64) and ``manifest.json`` (config hash, counts). Parts
    of another config are discarded with a notice. The CLI's folder is
    ``OUT/.sweep-parts`` under the lock of ``--out`` (``susopt.io.claim``)."""

    def __init__(self, folder, digest: str, n_chunks: int, points: int):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        manifest = self.folder / "manifest.json"
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError):
            old = {}
        stale = sorted(self.folder.glob("part_*.npy"))
        if old.get("config_hash") != digest:
            if stale:
                print(f"susopt: sweep: the config changed since the unfinished sweep in {self.folder} "
                      f"(hash {old.get('config_hash')} -> {digest}); discarding its {len(stale)} chunk(s) "
                      "and starting over", file=sys.stderr)
            for part in stale:
                part.unlink()
            io.write_json({"config_hash": digest, "points": points, "chunks": n_chunks}, manifest)

    def part(self, i: int) -> Path:
        return self.folder / f"part_{i:06d}.npy"

    def done(self, i: int, rows: int, metrics: int):
        """Values of finished chunk i, or None (absent or unreadable)."""
        try:
            values = np.load(self.part(i))
        except (OSError, ValueError):
            return None
        return values if values.shape == (rows, metrics) else None

    def save(self, i: int, values: np.ndarray):
        with io.atomic(self.part(i), "wb") as fh:
            np.save(fh, values)


_WORKER = threading.local()  # per worker thread: config hash -> Sweep
_BUILD_LOCK = threading.Lock()  # CasADi graph construction is not thread-safe


def _dask_chunk(text: str, name: str, digest: str, case: int, start: int, stop: int) -> np.ndarray:
    """Dask task: metric values of plan rows [start, stop) of the config ``text``
    in its scenario number ``case``.
    Each worker thread builds (once, under a lock) and keeps its own compiled
    Sweep with one kernel thread."""
    cache = _WORKER.__dict__.setdefault("sweeps", {})
    sweep = cache.get((digest, case))
    if sweep is None:
        from .config import load
        with _BUILD_LOCK:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp, name)
                path.write_text(text)
                config = load(path)
            got = config_hash(config, section(config))
            if got != digest:
                raise RuntimeError(f"worker's susopt computes config hash {got}, client {digest}: "
                                   "install the same susopt version on the workers")
            spec = section(config)
            sweep = cache[digest, case] = Sweep(spec.cases(config)[case][1], threads=1, spec=spec)
    return sweep.evaluate(sweep.spec.plan.rows(start, stop))


def _run_dask(config, scheduler, digest, case, todo, bounds, write):
    """Chunks ``todo`` of scenario ``case`` on the Dask cluster at ``scheduler``; ``write`` each
    result as it arrives (at most two tasks in flight per worker thread)."""
    from distributed import Client, as_completed

    text, name = config.path.read_text(), config.path.name
    with Client(scheduler, timeout="20s") as client:
        slots = max(2, 2 * sum(client.nthreads().values()))
        queue = list(todo)
        running = as_completed()

        def submit(i):
            running.add(client.submit(_dask_chunk, text, name, digest, case, *bounds[i],
                                      key=f"sweep-{digest}-{case}-{i}", pure=False))

        for _ in range(min(slots, len(queue))):
            submit(queue.pop(0))
        for future in running:
            write(int(future.key.rsplit("-", 1)[1]), future.result())
            if queue:
                submit(queue.pop(0))


def dask_available() -> bool:
    """Whether the optional dependency dask.distributed is installed."""
    import importlib.util
    return importlib.util.find_spec("distributed") is not None


# -- the call -----------------------------------------------------------------------------------
def sweep(config, workers: int | None = None, scheduler: str | None = None, checkpoint=None,
          progress: bool = False, stream=None) -> SweepResult:
    """Evaluate the config's [sweep] (a TOML path, a dict of tables or a
    Config) in every scenario and return the :class:`SweepResult`; writes
    nothing unless ``checkpoint`` names a folder to keep finished chunks in
    (a rerun with the same folder resumes).

    ``workers`` kernel threads on this machine (default: all cores);
    ``scheduler`` the address of a Dask distributed scheduler to run the
    chunks on instead; ``progress`` a progress line on ``stream`` (stderr).
    """
    from .config import load
    config = load(config)
    spec = section(config)
    if scheduler and not dask_available():
        raise ModuleNotFoundError("--scheduler needs dask.distributed", name="distributed")
    if scheduler and not config.path.is_file():
        raise ValueError("a Dask scheduler needs the config as a TOML file (the workers load its text)")
    plan, digest, cases = spec.plan, config_hash(config, spec), spec.cases(config)
    points, n_metrics, n_cases = plan.size, len(spec.metrics), len(cases)
    n_chunks = -(-points // spec.chunk)
    bounds = [(i * spec.chunk, min(points, (i + 1) * spec.chunk)) for i in range(n_chunks)]
    values = np.empty((n_cases, points, n_metrics))  # part k = s · n_chunks + i: chunk i of scenario s
    store = Checkpoint(checkpoint, digest, n_cases * n_chunks, points) if checkpoint is not None else None
    todo = [[] for _ in cases]
    for s in range(n_cases):
        for i, (lo, hi) in enumerate(bounds):
            part = store.done(s * n_chunks + i, hi - lo, n_metrics) if store else None
            if part is None:
                todo[s].append(i)
            else:
                values[s, lo:hi] = part
    evaluators, kernel = [], None
    for _, case in cases:
        evaluators.append(Sweep(case, threads=workers, spec=spec, kernel=kernel))
        kernel = evaluators[-1].kernel
    size = [hi - lo for lo, hi in bounds]
    computed = sum(size[i] for chunks in todo for i in chunks)
    try:
        bar = Progress(n_cases * points, n_cases * points - computed, stream) if progress else None
        t0 = time.perf_counter()
        for s, evaluator in enumerate(evaluators):
            def write(i, chunk_values, s=s):
                lo, hi = bounds[i]
                values[s, lo:hi] = chunk_values
                if store:
                    store.save(s * n_chunks + i, chunk_values)
                if bar:
                    bar.update(hi - lo)

            if scheduler:
                _run_dask(config, scheduler, digest, s, todo[s], bounds, write)
            else:
                for i, chunk_values in evaluator.stream((i, plan.rows(*bounds[i])) for i in todo[s]):
                    write(i, chunk_values)
        elapsed = time.perf_counter() - t0
        if bar:
            bar.close()
    except KeyboardInterrupt:
        if store:
            kept = len(list(store.folder.glob("part_*.npy")))
            print(f"\nsusopt: sweep interrupted: {kept} of {n_cases * n_chunks} chunks are kept in "
                  f"{store.folder}; rerun the same command to resume", file=sys.stderr)
        raise
    table, best, nan = _finish(spec, values, plan.rows(0, points))
    units = {v.name: road_unit(config, v.name) if v.name.startswith(ROAD) else config.model.param(v.name).unit
             for v in spec.variables}
    units.update({c: metric_unit(c.rsplit(".", 1)[-1]) for c in spec.metrics + spec.scenario_columns})
    units.update({"wheel_lift_off": "", "feasible": ""})
    sens = sensitivity(spec, lambda rows: aggregate(spec, np.stack([e.evaluate(rows) for e in evaluators])))
    sobol = sobol_table(aggregate(spec, values), spec) if spec.method == "sobol" else None
    resumed = n_cases * n_chunks - sum(map(len, todo))
    return SweepResult(config.name, spec, units, table, best, sens, sobol, nan, digest, computed, resumed,
                       elapsed, kernel.threads if kernel and not scheduler else None, scheduler,
                       kernel.lanes if kernel else None)


def metric_unit(metric: str) -> str:
    """Unit of a time-domain or stationary metric key."""
    if is_stationary(metric):
        from . import stationary
        return stationary.UNITS.get(metric, "")
    return _metrics.unit(metric)


class Progress:
    """A one-line progress bar on stderr: done/total, rate and ETA (redrawn at
    most 5 times a second; on a non-terminal only the final line)."""

    def __init__(self, total: int, done: int = 0, stream=None, label: str = "sweep"):
        self.total, self.done, self.start_done, self.label = total, done, done, label
        self.stream = stream or sys.stderr
        self.live = getattr(self.stream, "isatty", lambda: False)() or os.environ.get("SUSOPT_PROGRESS") == "1"
        self.t0 = self.last = time.perf_counter()

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        rate = (self.done - self.start_done) / elapsed if elapsed > 0 else 0.0
        frac = self.done / self.total if self.total else 1.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        bar = "#" * int(24 * frac)
        eta_text = time.strftime("%H:%M:%S", time.gmtime(eta)) if np.isfinite(eta) else "--:--:--"
        return (f"{self.label} [{bar:<24}] {100 * frac:5.1f}% {self.done:,}/{self.total:,} designs "
                f"{rate:,.0f}/s ETA {eta_text}")

    def update(self, n: int):
        self.done += n
        now = time.perf_counter()
        if self.live and (now - self.last > 0.2 or self.done >= self.total):
            self.last = now
            print("\r" + self.line(), end="", file=self.stream, flush=True)

    def close(self):
        print(("\r" if self.live else "") + self.line(), file=self.stream, flush=True)


PLOT_ROWS = 40_000
"""At most this many designs are drawn (a strided sub-grid or a random sample)."""


def plot_rows(spec: SweepSpec, points: int):
    """Indices of the designs to plot (None: all) and, for a grid, the
    values of its strided axes."""
    if points <= PLOT_ROWS or spec.method == "oat":
        return None, None
    if spec.method == "grid":
        shape = spec.plan.shape
        stride = [max(1, int(np.ceil(n / PLOT_ROWS ** (1 / len(shape))))) for n in shape]
        axes = [np.arange(0, n, s) for n, s in zip(shape, stride)]
        keep = np.ravel_multi_index(np.meshgrid(*axes, indexing="ij"), shape).ravel()
        return keep, [np.asarray(v.values)[a] for v, a in zip(spec.variables, axes)]
    return np.sort(np.random.default_rng(0).choice(points, PLOT_ROWS, replace=False)), None


CHECKPOINT = ".sweep-parts"
"""The CLI's checkpoint folder inside --out (removed once the outputs are written)."""


def cli(config, out, args) -> int:
    """``susopt sweep``: compute with a checkpoint in ``OUT/.sweep-parts``, then
    ``result.save(out)`` (the new set replaces the folder, parts included)."""
    if args.workers is not None and args.workers < 1:
        raise ConfigError(config.path, "", f"--workers must be >= 1, got {args.workers}")
    section(config)
    result = sweep(config, workers=args.workers, scheduler=args.scheduler,
                   checkpoint=io.work_folder(out, CHECKPOINT), progress=True)
    result.save(out)
    spec = result.spec
    if result.best:
        text = ", ".join(f"{v.name} = {result.best[v.name]:.6g}" for v in spec.variables)
        print(f"best {spec.best} = {result.best[spec.best]:.6g} at {text}"
              + (" (a wheel lifts off)" if result.best.get("wheel_lift_off") else ""))
    else:
        print(f"no design has a finite {spec.best}" + (" and meets the constraints" if spec.constraints else ""))
    if result.nan.get("settling_time"):
        print(f"susopt: warning: settling_time is NaN for {result.nan['settling_time']} of {result.points} "
              "design(s): still outside the band at the end of the horizon", file=sys.stderr)
    print(f"{result.points} designs ({result.computed} computed, {result.resumed_chunks} chunk(s) resumed) "
          f"in {result.elapsed:.2f} s: {result.rate:,.0f} designs/s", file=sys.stderr)
    print(f"wrote {', '.join(result.files)} in {out}", file=sys.stderr)
    return 0

"""``susopt sweep``: vectorised sensitivity sweeps, streamed to CSV, resumable.

The [sweep] table of a config names a sampling plan (``susopt.sampling``), the
swept model parameters and the metrics (docs/metrics.md) to record. The sweep

1. evaluates the designs in batches with one compiled kernel
   (:class:`susopt.batch.Kernel`):
   the model's RK4 (or Euler) step is rewritten as element-wise operations on
   columns of ``lanes`` designs (SIMD across designs), ``K`` steps per compiled
   block, rolled over the horizon with ``mapaccum`` and mapped over
   ``threads`` CPU threads with CasADi ``map(..., "thread")``; the Functions
   are built once per sweep, never per chunk;
2. computes the metrics of each batch in numpy with the ``susopt.metrics``
   functions along the time axis (no per-design loop over time steps), with
   the per-design metric context (final value, band amplitude, onset) of
   :meth:`susopt.simulation.Simulation.context` computed for the whole batch
   (:class:`susopt.batch.Contexts`);
3. writes every chunk of ``chunk`` designs to its own part file (atomically)
   under ``OUT/sweep.parts/`` beside a manifest holding a hash of the config,
   and merges the parts into ``sweep.csv`` at the end. A rerun after Ctrl-C or
   kill skips the finished chunks; a changed config discards the old parts
   (with a notice) instead of mixing them;
4. runs the chunks locally (``workers`` threads) or on a Dask distributed
   cluster (``scheduler`` address; each task evaluates one chunk and the
   client writes the part files), with the same values either way.

Values equal single :meth:`Simulation.run(...).metrics() <susopt.simulation.Trajectory.metrics>`
runs of the same designs (the same IEEE operations in the same order; the
tests check 1e-12).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from . import io
from . import metrics as _metrics
from .schema import Table, hint, join_dotted
from .batch import LANE_BUDGET, MAX_LANES, Contexts, Kernel
from .sampling import (METHODS, Grid, LatinHypercube, OneAtATime, Plan, SobolPlan, Variable,
                       sobol_indices)


def read_csv(path, **options) -> pd.DataFrame:
    """``pd.read_csv`` that returns the floats exactly as written: pandas 2
    parses them with its 'high' precision (last digit may differ), pandas 3
    round-trips by default and deprecates the option."""
    if int(pd.__version__.split(".")[0]) < 3:
        options["float_precision"] = "round_trip"
    return pd.read_csv(path, **options)


# -- config ---------------------------------------------------------------------------------
@dataclass
class SweepSpec:
    """The validated [sweep] table.

    ``chunk`` designs per part file; ``samples`` points (lhs) or base rows
    (sobol: samples · (d + 2) designs); ``best`` the metric minimised by the
    marked design; ``sensitivity_step`` the relative step δ of the central
    differences in ln(parameter) (the parameter is scaled by e^±δ).
    """

    method: str
    metrics: list[str]
    variables: list[Variable]
    baseline: dict[str, float]
    chunk: int = 1024
    samples: int = 0
    seed: int = 0
    best: str = ""
    sensitivity_step: float = 0.01

    @cached_property
    def plan(self) -> Plan:
        if self.method == "grid":
            return Grid(self.variables)
        if self.method == "oat":
            return OneAtATime(self.variables, self.baseline)
        if self.method == "lhs":
            return LatinHypercube(self.variables, self.samples, self.seed)
        return SobolPlan(self.variables, self.samples, self.seed)

    def fingerprint(self) -> dict:
        """What determines sweep.csv (``best`` and the sensitivity step do not)."""
        return {"method": self.method, "metrics": self.metrics, "chunk": self.chunk,
                "variables": [asdict(v) for v in self.variables],
                "samples": self.samples, "seed": self.seed}


def available_metrics(model, excitation) -> list[str]:
    """The metric keys a sweep of ``model`` under ``excitation`` can record."""
    return _metrics.available(model, excitation.kind)


def section(config) -> SweepSpec:
    """The parsed ``[sweep]`` table of ``config`` (required)."""
    return config.section("sweep", parse, "susopt sweep")


def parse(table: Table, config) -> SweepSpec:
    """Validate the [sweep] table (docs/configuration.md: method, metrics, variables,
    chunk, samples, seed, best, sensitivity_step)."""
    model = config.model
    method = table.get("method", "grid", "str", choices=METHODS)
    available = available_metrics(model, config.excitation)
    metrics = table.get("metrics", available, "list[str]")
    if not metrics:
        raise table.error("metrics", "must list at least one metric")
    for name in metrics:
        if name not in available:
            near = difflib.get_close_matches(name, available, n=1)
            why = (f"not available for the {model.kind} model with a {config.excitation.kind} excitation"
                   if name in _metrics.REGISTRY else "unknown metric")
            suggestion = f" (did you mean `{near[0]}`?)" if near and near[0] != name else ""
            raise table.error("metrics", f"{why}: {name!r}{suggestion}; available: {', '.join(available)}")
    ranged = method in ("lhs", "sobol")
    vtable = table.table("variables", required=True)
    vtable.data = join_dotted(vtable.data, model.param_names)  # damper.rebound_scale = [..]
    if not vtable.data:
        raise vtable.error("", "needs at least one variable (a model parameter)")
    variables = []
    for name in list(vtable.data):
        if name not in model.param_names:
            raise vtable.error(name, f"unknown parameter{hint(name, model.param_names, f'{model.kind} parameters')}")
        variables.append(_variable(vtable.table(name), name, model.param(name), ranged))
    vtable.finish()
    chunk = table.get("chunk", 1024, "int", check=lambda v: None if v > 0 else f"must be > 0, got {v}")
    samples = 0
    if ranged:
        default = 1024 if method == "sobol" else 1000
        samples = table.get("samples", default, "int", check=lambda v: None if v >= 2 else
                            f"must be >= 2, got {v}")
        if method == "sobol" and samples & (samples - 1):
            raise table.error("samples", f"must be a power of two for the Sobol sequence, got {samples} "
                              f"(e.g. {1 << (samples.bit_length() - 1)} or {1 << samples.bit_length()})")
    seed = table.get("seed", 0, "int")
    best = table.get("best", metrics[0], "str", choices=metrics)
    step = table.get("sensitivity_step", 0.01, check=lambda v: None if 0 < v <= 0.2 else
                     f"must be in (0, 0.2], got {v!r}")
    table.finish()
    _check_disturbance(config, variables, vtable)
    return SweepSpec(method, metrics, variables, {v.name: config.params[v.name] for v in variables},
                     chunk, samples, seed, best, step)


def _variable(t: Table, name: str, param, ranged: bool) -> Variable:
    """One [sweep.variables] entry: {min, max} (lhs, sobol), {values = [...]}
    or {min, max, points, spacing = "linear" | "log"} (grid, oat)."""
    values = None
    if not ranged and "values" in t:
        values = t.get("values", kind="list[float]")
        low, high = min(values), max(values)
    else:
        low, high = t.get("min"), t.get("max")
        if high <= low:
            raise t.error("max", f"must be greater than min = {low!r}, got {high!r}")
        if not ranged:
            points = t.get("points", kind="int", check=lambda v: None if v >= 2 else f"must be >= 2, got {v}")
            spacing = t.get("spacing", "linear", "str", choices=("linear", "log"))
            if spacing == "log" and low <= 0:
                raise t.error("min", f"must be > 0 for log spacing, got {low!r}")
            values = (np.geomspace if spacing == "log" else np.linspace)(low, high, points).tolist()
    t.finish()
    for value in (low, high) if values is None else values:
        problem = param.check(value)
        if problem:
            raise t.error("values" if "values" in t else ("min" if value == low else "max"), problem)
    return Variable(name, float(low), float(high), None if values is None else tuple(map(float, values)))


def _check_disturbance(config, variables, vtable):
    """Refuse variables that change the disturbance input (a wheelbase delay):
    the kernel shares one road between all designs."""
    model, exc = config.model, config.excitation
    t = np.linspace(0.0, config.t_end, 2001)
    base = model.excitation_samples(exc, t, config.params)
    for v in variables:
        for value in (v.low, v.high):
            other = model.excitation_samples(exc, t, {**config.params, v.name: value})
            if not np.array_equal(base, other):
                raise vtable.error(v.name, "changes the road input of the model (e.g. a wheelbase "
                                   "delay); sweeping it is not supported yet")

class Sweep:
    """The compiled evaluation of a config's [sweep]: ``evaluate(rows)``
    returns the metric values (n × n_metrics) of designs given as values of
    the sweep variables (n × n_variables), the other parameters at the
    config's values."""

    def __init__(self, config, threads: int | None = None, spec: SweepSpec | None = None):
        self.config = config
        self.spec = spec or section(config)
        model = config.model
        self.simulation = sim = config.simulation(compile=False)
        self.t, self.dt = sim.t, sim.dt
        roles = [_metrics.REGISTRY[m].role for m in self.spec.metrics]
        self.role_outputs = {r: model.roles[r] for r in dict.fromkeys(["displacement", *roles])}
        outputs = list(dict.fromkeys(n for names in self.role_outputs.values() for n in names))
        self.outputs = outputs
        threads = max(1, int(threads or os.cpu_count() or 1))
        lanes = int(LANE_BUDGET // (8 * len(outputs) * (sim.n_steps + 1)))
        lanes = max(8, min(MAX_LANES, lanes - lanes % 8))
        self.kernel = Kernel(model, sim.n_steps, sim.method, outputs, lanes, threads)
        self.kernel.set_disturbance(sim.disturbance(config.params), model.initial_state, sim.dt)
        self.contexts = Contexts(model, config.excitation, model.initial_state, self.kernel.capacity,
                                 config.params)
        self.base = model.param_vector(config.params)
        self.columns = [model.param_names.index(v.name) for v in self.spec.variables]
        self.nan_settling = 0

    @property
    def capacity(self) -> int:
        return self.kernel.capacity

    def params(self, rows: np.ndarray) -> np.ndarray:
        """Full parameter vectors (n × n_p) of designs ``rows``."""
        P = np.tile(self.base, (len(rows), 1))
        P[:, self.columns] = rows
        return self.config.model.complete(P)  # derived parameters (static equilibrium) per design

    def evaluate(self, rows: np.ndarray) -> np.ndarray:
        """Metric values (n × n_metrics) of the designs ``rows`` (n × n_variables)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.columns))
        return next(self.stream([(0, rows)]))[1] if len(rows) else np.zeros((0, len(self.spec.metrics)))

    def stream(self, chunks):
        """Evaluate ``chunks`` (iterable of (key, rows)), yielding (key, values)
        in order. The kernel works on batch i + 1 in a background thread
        (CasADi releases the GIL) while numpy measures batch i."""
        cap = self.capacity
        pending: list = []  # [key, values array, filled count, total]

        def batches():
            buf, owners = [], []
            for key, rows in chunks:
                entry = [key, np.empty((len(rows), len(self.spec.metrics))), 0, len(rows)]
                pending.append(entry)
                start = 0
                while start < len(rows):
                    take = min(cap - sum(len(b) for b in buf), len(rows) - start)
                    buf.append(rows[start:start + take])
                    owners.append((entry, start, take))
                    start += take
                    if sum(len(b) for b in buf) == cap:
                        yield np.vstack(buf), owners
                        buf, owners = [], []
            if buf:
                yield np.vstack(buf), owners

        with ThreadPoolExecutor(1, thread_name_prefix="susopt-kernel") as pool:
            jobs = iter(batches())
            slot, current = 0, self._submit(pool, next(jobs, None), 0)
            while current is not None:
                future, P, n, owners = current
                slot ^= 1
                current = self._submit(pool, next(jobs, None), slot)
                values = self._measure(future.result(), P, n)
                offset = 0
                for entry, start, take in owners:
                    if take:
                        entry[1][start:start + take] = values[offset:offset + take]
                    entry[2] += take
                    offset += take
                while pending and pending[0][2] == pending[0][3]:
                    key, vals, _, _ = pending.pop(0)
                    yield key, vals

    def _submit(self, pool, job, slot):
        if job is None:
            return None
        rows, owners = job
        n = len(rows)
        padded = np.vstack([rows, np.repeat(rows[-1:], self.capacity - n, axis=0)]) if n < self.capacity else rows
        P = self.params(padded)
        return (pool.submit(self.kernel, P, slot), P, n, owners)

    def _measure(self, Y: np.ndarray, P: np.ndarray, n: int) -> np.ndarray:
        """The metrics of a kernel result Y (threads, lanes, outputs, N + 1)."""
        final, amplitude = self.contexts(P)
        B = self.kernel.lanes
        index = {name: i for i, name in enumerate(self.outputs)}
        results = []
        for tau in range(self.kernel.threads):
            lo = tau * B
            if lo >= n:
                break
            Yt = Y[tau]
            series = {r: [Yt[:, index[o], :] for o in names] for r, names in self.role_outputs.items()}
            results.append(self._metrics(series, final[lo:lo + B], amplitude[lo:lo + B]))
        return np.vstack(results)[:n]

    def _metrics(self, series, final, amplitude) -> np.ndarray:
        """Metrics of one lane group (``susopt.metrics.evaluate``)."""
        values = _metrics.evaluate(self.spec.metrics, {r: np.stack(ys) for r, ys in series.items()},
                                   self.t, final.T, amplitude.T, self.config.excitation.onset,
                                   self.config.band)
        if "settling_time" in values:
            self.nan_settling += int(np.isnan(values["settling_time"]).sum())
        return np.column_stack([values[name] for name in self.spec.metrics])


# -- files, resume, dask ----------------------------------------------------------------------
def config_hash(config, spec: SweepSpec) -> str:
    """Hash of everything that determines sweep.csv."""
    from . import __version__
    exc = config.excitation
    payload = {"version": __version__, "model": config.model.kind, "params": config.params,
               "states": list(config.model.states), "x0": config.model.initial_state.tolist(),
               "excitation": {"type": type(exc).__name__, **asdict(exc)}, "t_end": config.t_end,
               "dt": config.dt, "method": config.method, "band": config.band, "sweep": spec.fingerprint()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:16]


@dataclass
class SweepResult:
    """What :func:`run` did: output folder, file paths, counts and timing.
    ``frame`` reads sweep.csv (variables, then metrics)."""

    out: Path
    points: int
    computed: int
    resumed_chunks: int
    elapsed: float
    rate: float
    best: dict
    sensitivity: pd.DataFrame
    sobol: pd.DataFrame | None = None
    files: list[Path] = field(default_factory=list)

    @property
    def frame(self) -> pd.DataFrame:
        return read_csv(self.out / "sweep.csv")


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


def _part(parts: Path, i: int) -> Path:
    return parts / f"part_{i:06d}.csv"


def _prepare(out: Path, digest: str, n_chunks: int, points: int) -> set[int]:
    """Chunks already finished for this config; stale parts are removed."""
    parts = out / "sweep.parts"
    manifest = parts / "manifest.json"
    if parts.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError):
            old = {}
        if old.get("config_hash") == digest:
            return {i for i in range(n_chunks) if _part(parts, i).exists()}
        finished = len(list(parts.glob("part_*.csv")))
        print(f"susopt: sweep: the config changed since the unfinished sweep in {parts} "
              f"(hash {old.get('config_hash')} -> {digest}); discarding its {finished} chunk(s) "
              "and starting over", file=sys.stderr)
        shutil.rmtree(parts)
    (out / "sweep.csv").unlink(missing_ok=True)
    io.work_folder(out, "sweep.parts")
    io.write_json({"config_hash": digest, "points": points, "chunks": n_chunks}, manifest)
    return set()


def _complete(out: Path, digest: str) -> bool:
    """A finished sweep of this config is already in ``out``."""
    try:
        summary = json.loads((out / "sweep.json").read_text())
    except (OSError, ValueError):
        return False
    return (summary.get("config_hash") == digest and (out / "sweep.csv").exists()
            and not (out / "sweep.parts").exists())


def _merge(out: Path, n_chunks: int, points: int):
    """Concatenate the part files into sweep.csv (streamed), check the row
    count, then remove the parts."""
    parts = out / "sweep.parts"
    rows = 0
    with io.atomic(out / "sweep.csv") as fh:
        for i in range(n_chunks):
            with open(_part(parts, i), encoding="utf-8") as part:
                header = part.readline()
                if i == 0:
                    fh.write(header)
                for line in part:
                    fh.write(line)
                    rows += 1
        if rows != points:
            raise RuntimeError(f"sweep parts hold {rows} rows, expected {points}")
    shutil.rmtree(parts)


_WORKER = threading.local()  # per worker thread: config hash -> Sweep
_BUILD_LOCK = threading.Lock()  # CasADi graph construction is not thread-safe


def _dask_chunk(text: str, name: str, digest: str, start: int, stop: int) -> np.ndarray:
    """Dask task: metric values of plan rows [start, stop) of the config ``text``.
    Each worker thread builds (once, under a lock) and keeps its own compiled
    Sweep with one kernel thread."""
    cache = _WORKER.__dict__.setdefault("sweeps", {})
    sweep = cache.get(digest)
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
            sweep = cache[digest] = Sweep(config, threads=1)
    return sweep.evaluate(sweep.spec.plan.rows(start, stop))


def run(config, out=None, workers: int | None = None, scheduler: str | None = None,
        progress: bool = True, stream=None) -> SweepResult:
    """Run the config's [sweep] into ``out`` (default ``results/<stem>/``):
    sweep.csv, sensitivity.csv, sobol.csv (method sobol), sweep.json and plots.

    ``workers`` threads on this machine (default: all cores); ``scheduler``
    the address of a Dask distributed scheduler to run the chunks on instead.
    Finished chunks of an interrupted run of the same config are kept.
    """
    from . import sweep_plots

    spec: SweepSpec = section(config)
    out = Path(out) if out is not None else Path("results") / config.stem
    out.mkdir(parents=True, exist_ok=True)
    plan, digest = spec.plan, config_hash(config, spec)
    points = plan.size
    n_chunks = -(-points // spec.chunk)
    bounds = [(i * spec.chunk, min(points, (i + 1) * spec.chunk)) for i in range(n_chunks)]
    complete = _complete(out, digest)
    done = set(range(n_chunks)) if complete else _prepare(out, digest, n_chunks, points)
    todo = [i for i in range(n_chunks) if i not in done]
    columns = [v.name for v in spec.variables] + spec.metrics
    sweep = Sweep(config, threads=workers)
    bar = Progress(points, sum(bounds[i][1] - bounds[i][0] for i in done), stream) if progress else None
    t0 = time.perf_counter()

    def write(i, values):
        rows = plan.rows(*bounds[i])
        io.write_csv(pd.DataFrame(np.column_stack([rows, values]), columns=columns), _part(out / "sweep.parts", i))
        if bar:
            bar.update(len(rows))

    try:
        if scheduler:
            _run_dask(config, scheduler, digest, todo, bounds, write)
        else:
            for i, values in sweep.stream((i, plan.rows(*bounds[i])) for i in todo):
                write(i, values)
    except KeyboardInterrupt:
        finished = len(list((out / "sweep.parts").glob("part_*.csv")))
        print(f"\nsusopt: sweep interrupted: {finished} of {n_chunks} chunks are kept in "
              f"{out / 'sweep.parts'}; rerun the same command to resume", file=sys.stderr)
        raise
    elapsed = time.perf_counter() - t0
    if bar:
        bar.close()
    if not complete:
        _merge(out, n_chunks, points)
    computed = sum(bounds[i][1] - bounds[i][0] for i in todo)
    if sweep.nan_settling:
        print(f"susopt: warning: settling_time is NaN for {sweep.nan_settling} design(s): still outside "
              "the band at the end of the horizon", file=sys.stderr)

    best, frame, sobol_values = _analyse(out / "sweep.csv", spec, points)
    sens = sensitivity(sweep)
    files = [out / "sweep.csv", io.write_csv(sens, out / "sensitivity.csv")]
    sobol = None
    if spec.method == "sobol":
        sobol = sobol_table(sobol_values, spec)
        files.append(io.write_csv(sobol, out / "sobol.csv"))
    rate = computed / elapsed if elapsed > 0 and computed else float("nan")
    files.append(io.write_json({
        "name": config.name, "config_hash": digest, "method": spec.method, "points": points,
        "chunks": n_chunks, "resumed_chunks": len(done), "computed": computed, "elapsed_s": elapsed,
        "designs_per_s": rate, "workers": sweep.kernel.threads if not scheduler else None,
        "scheduler": scheduler, "lanes": sweep.kernel.lanes, "best_metric": spec.best, "best": best,
        "nan_settling_time": sweep.nan_settling}, out / "sweep.json"))
    files += sweep_plots.all_plots(frame, spec, config.model, sens, sobol, best, out)
    return SweepResult(out, points, computed, len(done), elapsed, rate, best, sens, sobol, files)


def _run_dask(config, scheduler, digest, todo, bounds, write):
    """Chunks ``todo`` on the Dask cluster at ``scheduler``; ``write`` each
    result as it arrives (at most two tasks in flight per worker thread)."""
    from distributed import Client, as_completed

    text, name = config.path.read_text(), config.path.name
    with Client(scheduler, timeout="20s") as client:
        slots = max(2, 2 * sum(client.nthreads().values()))
        queue = list(todo)
        running = as_completed()
        for _ in range(min(slots, len(queue))):
            i = queue.pop(0)
            running.add(client.submit(_dask_chunk, text, name, digest, *bounds[i], key=f"sweep-{digest}-{i}",
                                      pure=False))
        for future in running:
            i = int(future.key.rsplit("-", 1)[1])
            write(i, future.result())
            if queue:
                j = queue.pop(0)
                running.add(client.submit(_dask_chunk, text, name, digest, *bounds[j],
                                          key=f"sweep-{digest}-{j}", pure=False))


PLOT_ROWS = 40_000
"""At most this many designs are drawn (a strided sub-grid or a random sample)."""


def _plot_rows(spec: SweepSpec, points: int):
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


def _analyse(path: Path, spec: SweepSpec, points: int, block: int = 100_000):
    """One streamed pass over sweep.csv: the best design (smallest ``best``
    metric), the rows to plot and, for sobol, the metric columns. Memory: a
    block of rows, the plotted rows and (sobol only) 8 bytes per design and
    metric."""
    keep, grid_axes = _plot_rows(spec, points)
    best, best_value, parts, sobol, start = {}, np.inf, [], [], 0
    for frame in read_csv(path, chunksize=block):
        column = frame[spec.best].to_numpy()
        if np.isfinite(column).any() and np.nanmin(column) < best_value:
            i = int(np.nanargmin(column))
            best_value, best = column[i], {k: float(v) for k, v in frame.iloc[i].items()}
        if keep is None:
            parts.append(frame)
        else:
            sel = keep[(keep >= start) & (keep < start + len(frame))] - start
            parts.append(frame.iloc[sel])
        if spec.method == "sobol":
            sobol.append(frame[spec.metrics].to_numpy())
        start += len(frame)
    plotted = pd.concat(parts, ignore_index=True)
    if grid_axes is not None:
        plotted.attrs["grid_axes"] = grid_axes
    return best, plotted, (np.vstack(sobol) if sobol else None)


def sensitivity(sweep: Sweep) -> pd.DataFrame:
    """Normalised sensitivities d ln(metric) / d ln(parameter) at the
    baseline, by central differences in ln(parameter): the parameter scaled
    by e^±δ (δ = ``sensitivity_step``), (ln m+ − ln m−) / 2δ. NaN where the
    baseline parameter or a metric value is not positive (no logarithm), e.g.
    a settling time of 0."""
    spec = sweep.spec
    base = np.array([spec.baseline[v.name] for v in spec.variables])
    d = spec.sensitivity_step
    rows = [base]
    for i in range(len(base)):
        for sign in (1.0, -1.0):
            r = base.copy()
            r[i] = base[i] * np.exp(sign * d)
            rows.append(r)
    values = sweep.evaluate(np.array(rows))
    m0 = values[0]
    records = []
    for i, v in enumerate(spec.variables):
        up, down = values[1 + 2 * i], values[2 + 2 * i]
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (np.log(up) - np.log(down)) / (2 * d)
        for j, metric in enumerate(spec.metrics):
            ok = base[i] > 0 and up[j] > 0 and down[j] > 0 and m0[j] > 0
            records.append({"parameter": v.name, "metric": metric, "baseline_parameter": base[i],
                            "baseline_metric": m0[j], "sensitivity": s[j] if ok else np.nan})
    return pd.DataFrame(records)


def sobol_table(values: np.ndarray, spec: SweepSpec) -> pd.DataFrame:
    """First-order and total Sobol indices with 95 % confidence half-widths
    (:func:`susopt.sampling.sobol_indices`) for every metric (the columns of
    ``values``, in plan order) and variable."""
    d = len(spec.variables)
    records = []
    for j, metric in enumerate(spec.metrics):
        idx = sobol_indices(values[:, j], d, seed=spec.seed)
        for i, v in enumerate(spec.variables):
            records.append({"metric": metric, "parameter": v.name, **{k: float(a[i]) for k, a in idx.items()}})
    return pd.DataFrame(records)


def cli(config, out, args) -> int:
    """``susopt sweep``: sweep.csv, sensitivity.csv (sobol.csv), sweep.json and plots in ``out``."""
    from .errors import ConfigError
    section(config)
    if args.workers is not None and args.workers < 1:
        raise ConfigError(config.path, "", f"--workers must be >= 1, got {args.workers}")
    result = run(config, out, workers=args.workers, scheduler=args.scheduler)
    if result.best:
        spec = section(config)
        text = ", ".join(f"{k} = {result.best[k]:.6g}" for k in [v.name for v in spec.variables])
        print(f"best {spec.best} = {result.best[spec.best]:.6g} at {text}")
    print(f"{result.points} designs ({result.computed} computed, {result.resumed_chunks} chunk(s) resumed) "
          f"in {result.elapsed:.2f} s: {result.rate:,.0f} designs/s", file=sys.stderr)
    print(f"wrote {', '.join(str(p.name) for p in result.files)} in {out}", file=sys.stderr)
    return 0

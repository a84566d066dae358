"""Measured records: CSV columns to SI arrays, with one-line errors.

Every problem names the config key and the column, e.g.
``rig.toml: identify.outputs.force.column: rig.csv has no column 'Fx' (did you mean `F`?)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...config import budget
from ...errors import DataError, hint, printable


@dataclass
class Channel:
    """A model input or output read from ``column``, times ``scale`` (to SI)."""

    name: str
    column: str
    scale: float = 1.0
    weight: float = 1.0
    key: str = ""


@dataclass
class Record:
    """One measured record: times (s) and the channels (SI), already windowed.

    ``t`` spans the simulated part (the window plus the warm-up before it);
    ``mask`` marks the samples inside the window (the fitted ones).
    """

    path: Path
    t: np.ndarray
    inputs: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    mask: np.ndarray
    window: tuple[float, float]


CHUNK_ROWS = 100_000
"""Rows parsed at a time: the record is streamed, only the used columns kept as floats."""


def sample_bytes(n_states: int, n_outputs: int, n_params: int, segments: int = 1) -> int:
    """Memory (bytes) an identification needs per fitted sample: the rollouts with
    sensitivities, the Jacobian and the estimator's copies. An estimate fitted to
    the measured peak memory (13.5 kB per sample for the 11-parameter Spencer fit,
    6.6 kB with 3 parameters, 3.5 kB for the quarter car with 3, 3.0 kB for the
    Bingham model with 6); multiple shooting holds the pieces besides the whole record."""
    return 8 * (400 + 30 * (n_states + n_outputs) * (n_params + 1)) * (2 if segments > 1 else 1)


def _check_file(path: Path, config_file, key: str) -> None:
    if path.is_dir():
        raise DataError(config_file, key, f"{printable(str(path))!r} is a directory, not a data file")
    if not path.is_file():
        what = "no such data file" if not path.exists() else "not a regular file"
        raise DataError(config_file, key, f"{what} {printable(str(path))!r}")


def _unreadable(path: Path, config_file, key: str, exc: Exception):
    text = str(exc).strip()
    return DataError(config_file, key, f"cannot read {printable(path.name)} as CSV: "
                     f"{printable(text.splitlines()[0]) if text else type(exc).__name__}")


def _header(path: Path, config_file, key: str) -> list[str]:
    """The column names of the CSV (stripped), read from its first line alone."""
    import pandas as pd
    try:
        head = pd.read_csv(path, dtype=str, keep_default_na=False, nrows=0)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise _unreadable(path, config_file, key, exc) from None
    return [str(c).strip() for c in head.columns]


def _numbers(text, name: str, path: Path, config_file, key: str, first_line: int) -> np.ndarray:
    """A column of cells (a pandas Series of strings) as floats; one line naming the first bad cell."""
    import pandas as pd
    text = text.str.strip()
    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = bad[0]
        cell = text.iloc[i]
        what = "is empty" if cell == "" else f"is not a finite number ({printable(cell, 60)!r})"
        raise DataError(config_file, key, f"column {name!r} of {printable(path.name)}, line {first_line + i}: {what}")
    return values


class _Budget:
    """Refuses, in one line naming the data key, a record whose kept samples
    need more than :data:`susopt.config.budget.MEMORY` (checked before reading
    from the file size, and while reading)."""

    def __init__(self, path: Path, config_file, key: str, per_sample: int):
        self.path, self.config_file, self.key, self.per_sample = path, config_file, key, per_sample

    def check(self, samples: float, about: bool) -> None:
        need = samples * self.per_sample
        if need > budget.MEMORY:
            raise DataError(self.config_file, self.key,
                            f"{'about ' if about else ''}{samples:,.0f} samples of {printable(self.path.name)} "
                            f"are fitted or simulated, needing about {budget.gib(need)}, beyond the memory budget "
                            f"of {budget.gib(budget.MEMORY)} (SUSOPT_MEMORY_BUDGET): use a shorter window")

    def before_reading(self, first_t: np.ndarray, span: tuple[float, float] | None) -> None:
        """Estimate the kept samples from the file size and the first chunk's sample rate."""
        size = self.path.stat().st_size
        with open(self.path, "rb") as fh:
            head = fh.read(1 << 16)
        rows = size / max(len(head) / max(head.count(b"\n"), 1), 1.0)
        if span is not None and first_t.size > 1 and np.all(np.isfinite(first_t[:2])):
            dt = float(np.median(np.diff(first_t)))
            if dt > 0:
                rows = min(rows, (span[1] - span[0]) / dt + 1)
        self.check(rows, about=True)


def _float_chunks(path: Path, config_file, time: tuple[str, str], columns: dict[str, str]):
    """Yield (first row, {column: floats}) chunk by chunk, the time column and
    ``columns`` only, parsed as floats by pandas' C parser. A chunk with a cell
    that is not a finite number is parsed again as text to name the first bad
    cell (column, line, content) in one line."""
    import pandas as pd
    wanted = {time[0], *columns}
    options = {"keep_default_na": False, "usecols": lambda c: str(c).strip() in wanted}
    reader = iter(pd.read_csv(path, dtype=float, chunksize=CHUNK_ROWS, **options))
    rows = 0
    while True:
        try:
            chunk = next(reader)
        except StopIteration:
            return
        except ValueError:  # a cell that is not a number: find it
            chunk = None
        if chunk is not None:
            chunk.columns = [str(c).strip() for c in chunk.columns]
            values = {c: chunk[c].to_numpy(dtype=float) for c in wanted}
            if all(np.all(np.isfinite(v)) for v in values.values()):
                yield rows, values
                rows += len(chunk)
                continue
        text = pd.read_csv(path, dtype=str, skiprows=range(1, rows + 1), nrows=CHUNK_ROWS, **options)
        text.columns = [str(c).strip() for c in text.columns]
        for column, key in [time, *columns.items()]:
            _numbers(text[column], column, path, config_file, key, rows + 2)
        raise DataError(config_file, time[1], f"cannot read rows {rows + 2} to {rows + CHUNK_ROWS + 1} of "
                        f"{printable(path.name)} as numbers")


def _stream(path: Path, config_file, data_key: str, time: tuple[str, str], columns: dict[str, str],
            span: tuple[float, float] | None, limit: _Budget):
    """(t, {column: values}, first t, last t, rows) of the rows with t in ``span``
    (all rows without one), reading only the time column and ``columns``
    (column -> config key) chunk by chunk; every cell of those columns is
    checked (one line naming its line number) and the time for strict increase."""
    import pandas as pd
    chunks = {c: [] for c in [time[0], *columns]}
    previous, first, rows = None, None, 0
    try:
        for rows, values in _float_chunks(path, config_file, time, columns):
            t = values[time[0]]
            if first is None:
                limit.before_reading(t, span)
                first = t[0]
            _increasing(t, previous, time, path, config_file, rows)
            keep = slice(None) if span is None else (t >= span[0]) & (t <= span[1])
            for column in chunks:
                chunks[column].append(values[column][keep])
            rows += t.size
            previous = t[-1]
            limit.check(sum(c.size for c in chunks[time[0]]), about=False)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise _unreadable(path, config_file, data_key, exc) from None
    data = {c: np.concatenate(v) if v else np.zeros(0) for c, v in chunks.items()}
    return data.pop(time[0]), data, first, previous, rows


def _increasing(t: np.ndarray, previous, time: tuple[str, str], path: Path, config_file, offset: int) -> None:
    """Refuse a time column that is not strictly increasing (within the chunk and across its start)."""
    joined = t if previous is None else np.concatenate([[previous], t])
    step = np.diff(joined)
    if np.any(step <= 0):
        i = int(np.flatnonzero(step <= 0)[0]) + 1
        line = offset + i + 2 - (previous is not None)
        raise DataError(config_file, time[1], f"column {time[0]!r} of {printable(path.name)} is not strictly "
                        f"increasing at line {line} (t = {joined[i]!r} s after {joined[i - 1]!r} s)")


def read_record(path: Path, config_file, time: str, inputs: list[Channel], outputs: list[Channel],
                window: tuple[float, float] | None, warmup: float, n_params: int,
                data_key: str, window_key: str, per_sample: int) -> Record:
    """Read, check and window one record (see :class:`Record`), streaming the
    used columns of the rows in the window and warm-up; ``per_sample``: the
    bytes the identification needs per kept sample (:func:`sample_bytes`), checked
    against the memory budget before and while reading."""
    _check_file(path, config_file, data_key)
    time_key = f"{data_key.rsplit('.', 1)[0]}.time"
    header = _header(path, config_file, data_key)
    named = [c for c in header if not c.startswith("Unnamed:")]
    used = {}
    for name, key in [(time, time_key)] + [(c.column, c.key) for c in inputs + outputs]:
        if name not in header:
            raise DataError(config_file, key, f"{printable(path.name)} has no column {printable(name)!r}"
                              f"{hint(name, named, 'columns')}")
        used.setdefault(name, key)
    used.pop(time)
    span = None if window is None else (window[0] - warmup, window[1])
    t, columns, t_first, t_last, rows = _stream(path, config_file, data_key, (time, time_key), used, span,
                                                _Budget(path, config_file, data_key, per_sample))
    columns[time] = t
    if rows < 2:
        raise DataError(config_file, data_key, f"{printable(path.name)} holds {rows} rows; at least 2 are needed")
    lo, hi = window if window is not None else (t_first, t_last)
    if hi < t_first or lo > t_last:
        raise DataError(config_file, window_key, f"[{lo:g}, {hi:g}] s is outside the record "
                          f"({t_first:g} to {t_last:g} s in {printable(path.name)})")
    inside = (t >= lo) & (t <= hi)
    if not inside.any():
        raise DataError(config_file, window_key, f"[{lo:g}, {hi:g}] s holds no samples of {printable(path.name)}")
    n_fit = int(inside.sum()) * max(len(outputs), 1)
    if n_fit <= n_params:
        raise DataError(config_file, window_key, f"[{lo:g}, {hi:g}] s holds {int(inside.sum())} samples "
                          f"for {n_params} estimated parameters; more samples than parameters are needed")
    if t.size < 2:
        raise DataError(config_file, window_key, f"[{lo:g}, {hi:g}] s holds a single sample of "
                          f"{printable(path.name)}; the simulation needs at least two")
    return Record(path, t, {c.name: c.scale * columns[c.column] for c in inputs},
                  {c.name: c.scale * columns[c.column] for c in outputs}, inside, (float(lo), float(hi)))

"""The study report: ``report.html`` in every output folder, and ``run.json`` beside it.

:func:`build` turns an output folder into one self-contained HTML page (the
figures embedded as ``data:`` URIs, the style inline, no script, nothing
fetched): what was run (the config as given, versions, config hash, date,
wall time), the key numbers of the command, every figure with a caption and
the warnings of the run. It reads only the files of the folder — the JSON,
CSV and PNG files each command writes, and ``run.json`` — so ``susopt report
OUT`` (:func:`write`) rebuilds it from the folder alone, without computing
anything. A command it does not know still gets the run record, the figures
and the file list.

``run.json`` (:func:`run_record`, written by every ``Result.save``) holds
what the other files do not: the config text, its SHA-256, the versions of
Python, susopt, CasADi, IPOPT, NumPy and SciPy, the date (UTC), the wall
time and the warnings raised. The caller's part of it (config file, command
line, start time, warnings) comes from the :func:`recording` block the save
runs in; the CLI runs every command in one.

Numbers are shown to 4 significant digits (lengths below 1 m in mm, times
below 0.1 s in ms); every number read from a file carries its full-precision
value in SI units in ``data-value`` and ``title`` (shown on hover) and where
it came from in ``data-key`` (a JSON list: file name, then the keys or the
CSV row and column).
"""

from __future__ import annotations

import base64
import html
import json
import math
import time
import warnings
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import OutputError
from .folder import MARK

REPORT = "report.html"
"""File name of the report in an output folder."""

RUN = "run.json"
"""File name of the run record in an output folder."""

ACTIVE = 1e-6
"""A limit is active when the design sits within this relative distance of it
(IPOPT solves to 1e-9; the tuned designs of the shipped configs sit within 1e-10)."""

SIGNIFICANT = 4
"""Significant digits of the numbers shown (the full value is in ``title``)."""

TOP_DESIGNS = 10
"""Designs of a sweep listed by their best metric."""


class NotAnOutputFolder(OutputError):
    """The folder holds no finished susopt run (``susopt report`` exits 2)."""


# -- the run record (run.json) -----------------------------------------------------------

@dataclass
class Recording:
    """What :func:`recording` collects for ``run.json``."""

    config: Path | None
    command_line: list[str] | None
    started: float = field(default_factory=time.monotonic)
    warnings: list[dict] = field(default_factory=list)


_RECORDING: ContextVar[Recording | None] = ContextVar("susopt_recording", default=None)


@contextmanager
def recording(config=None, command_line=None):
    """Record a run for the ``run.json`` of every ``Result.save`` inside the
    block: ``config`` (the config file, read at save time as given),
    ``command_line`` (list of str), the wall time from the block's start (s)
    and every warning raised in the block (category and message; each is
    still shown as before)."""
    record = Recording(Path(config) if config is not None else None,
                       list(command_line) if command_line is not None else None)
    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            record.warnings.append({"category": category.__name__, "message": str(message)})
            shown(message, category, filename, lineno, file, line)
        warnings.showwarning = show
        token = _RECORDING.set(record)
        try:
            yield record
        finally:
            _RECORDING.reset(token)


def _ipopt_version() -> str | None:
    """Version of the IPOPT library of CasADi's ``ipopt`` plugin: the one already loaded,
    else the one shipped beside CasADi (None if neither is found)."""
    import ctypes
    import os

    import casadi
    folder = os.path.dirname(casadi.__file__)
    for name in ("libipopt.so.3", "libipopt.3.dylib", "libipopt-3.dll"):
        for path in (name, os.path.join(folder, name)):  # by name: found when the plugin loaded it
            try:
                get = ctypes.CDLL(path).GetIpoptVersion
            except (OSError, AttributeError):
                continue
            parts = [ctypes.c_int() for _ in range(3)]
            get(*(ctypes.byref(p) for p in parts))
            return ".".join(str(p.value) for p in parts)
    return None


def versions() -> dict[str, str | None]:
    """Versions of Python, susopt, CasADi, IPOPT (CasADi's plugin), NumPy and SciPy."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    import casadi

    from ..version import __version__

    def installed(name):
        try:
            return version(name)
        except PackageNotFoundError:
            return None
    return {"python": platform.python_version(), "susopt": __version__, "casadi": casadi.CasadiMeta.version(),
            "ipopt": _ipopt_version(), "numpy": installed("numpy"), "scipy": installed("scipy")}


def run_record(result, out=None) -> dict:
    """The content of ``run.json`` for ``result`` saved now into ``out``: ``command``, ``output``,
    ``command_line``, ``config_file``, ``config_text`` (the file as given),
    ``config_sha256`` (of its bytes), ``config_files`` (the config and the files it
    extends, nearest first) and ``config_merged`` (the TOML text of the config merged
    over them; None when it extends none), ``versions``, ``date_utc`` (ISO 8601,
    the save), ``wall_time_s`` (from the start of the :func:`recording`
    block to the save; outside one, the result's own ``wall_time`` or
    ``elapsed``, else None) and ``warnings``. Outside a recording the config
    file is the result's ``config.path`` when that is a file."""
    import datetime
    import hashlib
    record = _RECORDING.get()
    path = record.config if record is not None else getattr(getattr(result, "config", None), "path", None)
    data = Path(path).read_bytes() if path is not None and Path(path).is_file() else None
    if record is not None:
        wall = time.monotonic() - record.started
    else:
        wall = next((getattr(result, a) for a in ("wall_time", "elapsed") if hasattr(result, a)), None)
    return {"command": result.command, "output": str(out) if out is not None else None,
            "command_line": record.command_line if record else None,
            "config_file": str(path) if data is not None else None,
            "config_text": data.decode("utf-8", "replace") if data is not None else None,
            "config_sha256": hashlib.sha256(data).hexdigest() if data is not None else None,
            **_inheritance(getattr(result, "config", None)),
            "versions": versions(),
            "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "wall_time_s": wall, "warnings": list(record.warnings) if record else []}


def _inheritance(config) -> dict:
    """``config_files`` and ``config_merged`` of ``run.json`` for a result's config
    (one that ``extends`` others has a ``source`` with ``files`` and ``text()``)."""
    source = getattr(config, "source", None)
    files = [str(f) for f in getattr(source, "files", ())]
    merged = source.text() if len(files) > 1 else None
    return {"config_files": files, "config_merged": merged}


# -- reading the folder ------------------------------------------------------------------

class _Folder:
    """The files of one output folder, each read once."""

    def __init__(self, path):
        self.path = Path(path)
        self._cache: dict[str, object] = {}

    def has(self, name: str) -> bool:
        return (self.path / name).is_file()

    def json(self, name: str) -> dict | None:
        """The JSON file ``name``, or None when the folder has none."""
        if name not in self._cache:
            try:
                text = (self.path / name).read_text(encoding="utf-8") if self.has(name) else None
                self._cache[name] = None if text is None else json.loads(text)
            except ValueError as exc:  # not JSON, or not UTF-8
                raise NotAnOutputFolder(f"{self.path / name}: not a JSON file susopt wrote ({exc})") from None
        return self._cache[name]

    def csv(self, name: str) -> tuple[list[str], list[list[str]]] | None:
        """Header and rows (as text) of the CSV file ``name``, or None."""
        import csv
        if name not in self._cache:
            if not self.has(name):
                self._cache[name] = None
            else:
                with open(self.path / name, newline="", encoding="utf-8") as fh:
                    rows = list(csv.reader(fh))
                self._cache[name] = (rows[0], rows[1:]) if rows else ([], [])
        return self._cache[name]

    def command(self) -> str:
        """The command that wrote the folder (``run.json``, else the ``.susopt`` mark)."""
        run = self.json(RUN)
        if run and run.get("command"):
            return run["command"]
        mark = self.json(MARK)
        if mark is None:
            raise NotAnOutputFolder(f"{self.path}: not a susopt output folder (no {MARK} file)")
        if mark.get("command") in (None, "work"):
            raise NotAnOutputFolder(f"{self.path}: holds no finished run (only the work files of one "
                                    "that was interrupted)")
        return mark["command"]

    def files(self) -> list[tuple[str, int]]:
        """(name, bytes) of the folder's entries but the hidden ones and the report itself; a
        folder's size is the sum of its files."""
        out = []
        for item in sorted(self.path.iterdir()):
            if item.name.startswith(".") or item.name == REPORT:
                continue
            size = (sum(p.stat().st_size for p in item.rglob("*") if p.is_file()) if item.is_dir()
                    else item.stat().st_size)
            out.append((item.name + ("/" if item.is_dir() else ""), size))
        return out


_FIELDS = {"": math.nan, "nan": math.nan, "NaN": math.nan, "True": 1.0, "False": 0.0}


def _float(text: str) -> float:
    """A CSV field as a float (empty: NaN; a flag True/False: 1/0)."""
    return _FIELDS[text] if text in _FIELDS else float(text)


# -- formatting --------------------------------------------------------------------------

def _esc(text) -> str:
    return html.escape(str(text), quote=True)


def number(value, sig: int = SIGNIFICANT) -> str:
    """``value`` as HTML text to ``sig`` significant digits: thousands
    separated, a true minus sign, powers of ten below 1e-3 and from 1e6;
    integers in full; None and NaN as a dash; booleans as yes/no."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}".replace("-", "\u2212")
    x = float(value)
    if math.isnan(x):
        return "–"
    if math.isinf(x):
        return "\u221e" if x > 0 else "\u2212\u221e"
    if x == 0:
        return "0"
    exponent = math.floor(math.log10(abs(float(f"{x:.{sig - 1}e}"))))  # of the value rounded: 0.99996 -> 1.000
    if -3 <= exponent < 6:
        text = f"{x:,.{max(sig - 1 - exponent, 0)}f}"
    else:
        mantissa, power = f"{x:.{sig - 1}e}".split("e")
        text = f"{mantissa}\u00d710<sup>{int(power)}</sup>"
    return text.replace("-", "\u2212")


def scale(unit: str | None, values) -> tuple[str, float]:
    """The unit to show numbers of ``unit`` in and the factor from SI: lengths
    in mm when every nonzero value lies in [0.1 mm, 1 m), times in ms when in
    [0.01 ms, 0.1 s); otherwise the unit as it is ("–" when it has none)."""
    finite = [abs(float(v)) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
              and math.isfinite(v) and v != 0]
    if unit == "m" and finite and 1e-4 <= min(finite) and max(finite) < 1:
        return "mm", 1e3
    if unit == "s" and finite and 1e-5 <= min(finite) and max(finite) < 0.1:
        return "ms", 1e3
    return (unit if unit not in (None, "", "-") else "\u2013"), 1.0


def _num(value, key=None, factor: float = 1.0, cls: str = "", sig: int = SIGNIFICANT) -> str:
    """A table cell of a number: shown × ``factor``; the SI value in full in
    ``data-value`` and ``title``, its source ``key`` (tuple) in ``data-key``."""
    attrs = f' class="num{" " + cls if cls else ""}"'
    shown = value
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        shown = value * factor if factor != 1.0 else value
        attrs += f' data-value="{value!r}" title="{value!r}"'
    if key is not None:
        attrs += f' data-key="{_esc(json.dumps(list(key)))}"'
    return f"<td{attrs}>{number(shown, sig)}</td>"


def _cell(text, cls: str = "") -> str:
    return f'<td class="{cls}">{_esc(text)}</td>' if cls else f"<td>{_esc(text)}</td>"


def _raw(html_text: str, cls: str = "") -> str:
    return f'<td class="{cls}">{html_text}</td>' if cls else f"<td>{html_text}</td>"


def _label(key: str) -> str:
    """A key as a label: ``peak_displacement`` -> ``peak displacement`` (dotted names kept; a
    ``_pct`` suffix dropped: the unit says %)."""
    return key if "." in key else key.removesuffix("_pct").replace("_", " ")


def _change(before, after) -> str:
    """Relative change in % as a cell (a dash when undefined)."""
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (before, after)) or before == 0:
        return '<td class="num">–</td>'
    pct = 100.0 * (after - before) / abs(before)
    sign = "+" if pct > 0 else ""
    return f'<td class="num">{sign}{number(pct, 3)} %</td>'


def _table(head: list[str], rows: list, cls: str = "", caption: str = "") -> str:
    """An HTML table: ``head`` (text, or HTML from :func:`_heading`), ``rows`` of cells (from
    :func:`_num`, :func:`_cell`, :func:`_raw`), each row a list or (cells, row class)."""
    out = [f'<table class="{cls}">' if cls else "<table>"]
    if caption:
        out.append(f"<caption>{caption}</caption>")
    last = rows[-1] if rows else []
    last = last if isinstance(last, list) else last[0]
    numeric = [c.startswith('<td class="num') for c in last] if len(last) == len(head) else [False] * len(head)
    cells = (f'<th class="num">{h}</th>' if n else f"<th>{h}</th>"
             for h, n in zip((h if isinstance(h, _Html) else _esc(h) for h in head), numeric))
    out.append("<thead><tr>" + "".join(cells) + "</tr></thead><tbody>")
    for row in rows:
        cells, row_cls = (row, "") if isinstance(row, list) else row
        out.append((f'<tr class="{row_cls}">' if row_cls else "<tr>") + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _facts(pairs: list[tuple[str, str]]) -> str:
    """A definition list of (label, HTML) pairs."""
    return '<dl class="facts">' + "".join(f"<dt>{_esc(k)}</dt><dd>{v}</dd>" for k, v in pairs) + "</dl>"


def _badge(text: str, kind: str = "") -> str:
    return f'<span class="badge {kind}">{_esc(text)}</span>'


def _status_kind(status) -> str:
    """Badge colour of a solver or run status."""
    text = str(status).lower()
    if "infeasible" in text or "fail" in text:
        return "bad"
    if text == "not_converged":  # the status words of every command: the limits hold, the solve stopped short
        return "warn"
    if any(w in text for w in ("optimal", "converged", "solved", "succeeded")) and "not" not in text:
        return "good"
    return "warn" if any(w in text for w in ("feasible", "acceptable", "maximum")) else "bad"


def _num_inline(value, key=None, factor: float = 1.0) -> str:
    """:func:`_num` as an inline span (for text)."""
    td = _num(value, key, factor)
    return f"<span{td[3:td.index('>')]}>{td[td.index('>') + 1:-5]}</span>"


def _quantity(value, unit: str | None, key=None) -> str:
    """A number with its unit (in its shown unit, see :func:`scale`) as inline HTML."""
    shown_unit, factor = scale(unit, [value])
    return _num_inline(value, key, factor) + ("" if shown_unit == "\u2013" else f" {_esc(shown_unit)}")


class _Html(str):
    """Text that is HTML already (not escaped again by :func:`_table`)."""


def _heading(name: str, unit: str) -> _Html:
    """A column heading with its unit below."""
    return _Html(_esc(name) + ("" if unit == "\u2013" else f'<br><span class="unit">{_esc(unit)}</span>'))


@dataclass
class _Section:
    """One section of the report."""

    anchor: str
    title: str
    body: str


@dataclass
class _Page:
    """What the command sections add: sections, notes (warnings read from the
    results) and a one-line summary for the header."""

    sections: list[_Section] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    summary: list[str] = field(default_factory=list)
    status: str | None = None

    def add(self, anchor: str, title: str, *parts: str):
        self.sections.append(_Section(anchor, title, "".join(parts)))


# -- simulate ------------------------------------------------------------------------------

_SETTINGS = {"t_end": "simulated time", "dt": "time step", "stability_limit_dt": "RK4 stability limit of dt"}
"""Numbers of metrics.json that describe the run, not the response (key -> label)."""


def _value_rows(data: dict, units: dict, keys, source: tuple) -> list:
    """Rows (name, value, unit) of the numbers ``data[k]``, each in its own shown unit."""
    rows = []
    for k in keys:
        shown, factor = scale(units.get(k), [data[k]])
        rows.append([_cell(_label(k)), _num(data[k], (*source, k), factor), _cell(shown, "unit")])
    return rows


def _simulate(folder: _Folder, page: _Page):
    """Sections of ``susopt simulate``: metrics and comfort labels, modes, static report, parameters."""
    m = folder.json("metrics.json")
    if m is None:
        return
    units = m.get("units", {})
    src = ("metrics.json",)
    numbers = [k for k, v in m.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
               and k not in _SETTINGS]
    comfort = {k: v for k, v in m.items() if k.endswith("comfort") and isinstance(v, str)}
    page.summary.append(f"{m.get('model')} over {m.get('excitation')}, {_method(str(m.get('method', '')))} "
                        f"at dt = {m.get('dt')} s for {m.get('t_end')} s")
    settings = _facts([("model", _esc(m.get("model"))), ("excitation", _esc(m.get("excitation"))),
                      ("integrator", _esc(_method(str(m.get("method", ""))))),
                      *((_SETTINGS[k], _quantity(m[k], units.get(k), (*src, k))) for k in _SETTINGS if k in m)])
    page.add("metrics", "Response metrics", settings,
             _table(["metric", "value", "unit"], _value_rows(m, units, numbers, src), "values"))
    if comfort:
        page.add("comfort", "Comfort (ISO 2631-1: the weighted rms label where the basic method applies)",
                 _table(["where", "label"], [[_cell(_label(k.removesuffix("comfort").rstrip("_")) or "body"), _cell(v)]
                                            for k, v in comfort.items()]))
    if m.get("wheel_lift_off") and folder.json(RUN) is None:  # else run.json holds the warning simulate raised
        page.notes.append("a wheel leaves the road (min_tire_load_ratio <= 0): see tire_lift_off_time where lift-off "
                          "is modelled; a linear tyre pulls the wheel to the road instead")
    _modes(page, m.get("modes"), src)
    if m.get("static"):
        page.add("static", "Static equilibrium",
                 _table(["quantity", "value", "unit"],
                       _value_rows(m["static"], units.get("static", {}), list(m["static"]), (*src, "static")),
                       "values"))
    params = m.get("params", {})
    if params:
        page.add("params", "Parameters",
                 _table(["parameter", "value", "unit"],
                       _value_rows(params, units.get("params", {}), list(params), (*src, "params")), "values"))


def _modes(page: _Page, modes, source: tuple):
    if not modes:
        return
    rows = [[_cell(str(i + 1)), _num(md["frequency_hz"], (*source, "modes", i, "frequency_hz")),
             _num(md["damping_ratio"], (*source, "modes", i, "damping_ratio")),
             _cell("yes" if md.get("oscillatory") else "no")] for i, md in enumerate(modes)]
    page.add("modes", "Modes", _table(["mode", "frequency (Hz)", "damping ratio (–)", "oscillatory"], rows))


# -- tune ----------------------------------------------------------------------------------

def _limit_status(value, limit, satisfied=None, lower=None) -> tuple[str, str]:
    """(text, row class) of an upper ``limit`` and/or a ``lower`` one:
    violated, active (within :data:`ACTIVE`) or met."""
    bounds = [b for b in (limit, lower) if b is not None]
    if value is None or not bounds:
        return "–", ""
    outside = ((limit is not None and value > limit * (1 + ACTIVE))
               or (lower is not None and value < lower - ACTIVE * abs(lower)))
    if satisfied is False or (satisfied is None and outside):
        return "violated", "violated"
    if any(abs(b - value) <= ACTIVE * abs(b) for b in bounds):
        return "active", "active"
    return "met", ""


def _limit_cells(lower, upper, source: tuple, factor: float, upper_key="limit", lower_key="lower_limit") -> list:
    """The lower- and upper-limit cells (a dash for an open side); a key None:
    the limit is the number at ``source`` itself."""
    def cell(value, key):
        if value is None:
            return _cell("\u2013", "num")
        return _num(value, source if key is None else (*source, key), factor)
    return [cell(lower, lower_key), cell(upper, upper_key)]


def _margin(lower, upper, value) -> str:
    """The relative distance (%) to the nearest limit, negative beyond it."""
    if value is None:
        return "–"
    parts = ([(upper - value) / abs(upper)] if upper else []) + ([(value - lower) / abs(lower)] if lower else [])
    return f"{100 * min(parts):.2f} %".replace("-", "\u2212") if parts else "–"


def _violation(name: str, c: dict, unit: str) -> str:
    """The note of a violated limit: the value against the side it breaks (a dash for no value)."""
    value, upper, lower = c.get("value"), c.get("limit"), c.get("lower_limit")
    if value is None:
        return f"the design violates the limit on {name}: no value (NaN)"
    side = f"> {upper:.4g}" if upper is not None and (lower is None or value > upper) else f"< {lower:.4g}"
    return f"the design violates the limit on {name}: {value:.4g} {side} {unit}".rstrip()


def _limit_row(name, c: dict, units: dict, source: tuple, extra: list | None = None):
    lower, upper = c.get("lower_limit"), c.get("limit")
    shown, factor = scale(units.get(name), [upper if upper is not None else lower, c.get("value")])
    text, cls = _limit_status(c.get("value"), upper, c.get("satisfied"), lower)
    cells = [_cell(_label(name)), *(extra or []), *_limit_cells(lower, upper, source, factor),
             _num(c.get("value"), (*source, "value"), factor), _cell(shown, "unit"),
             _raw(_margin(lower, upper, c.get("value")), "num"), _raw(_badge(text, cls or "good"))]
    return cells, cls


_LIMIT_HEAD = ["lower limit", "upper limit", "value at the design", "unit", "margin", "status"]


def _tune(folder: _Folder, page: _Page):
    """Sections of ``susopt tune``: design, baseline vs tuned, limits, scenarios, Pareto front, starts."""
    r = folder.json("result.json")
    if r is None:
        return
    units, solver, obj = r.get("units", {}), r.get("solver", {}), r.get("objective", {})
    page.status = r.get("status")
    page.summary.append(f"objective {number(obj.get('baseline'))} \u2192 {number(obj.get('tuned'))}"
                        f" ({solver.get('name', 'solver')}: {solver.get('status')})")
    rows = []
    for k, v in r.get("variables", {}).items():
        shown, factor = scale(units.get(k), [v])
        rows.append([_cell(_label(k)), _num(v, ("result.json", "variables", k), factor), _cell(shown, "unit")])
    page.add("design", "Tuned design", _tune_facts(r), _table(["variable", "tuned value", "unit"], rows, "values"))
    page.add("metrics", "Baseline and tuned metrics", _tune_metrics(r))
    constraints = r.get("constraints", {})
    if constraints:
        scen = any("scenario" in c for c in constraints.values())
        limit_rows = [_limit_row(k, c, units, ("result.json", "constraints", k),
                                 [_cell(c.get("scenario", "–"))] if scen else None)
                      for k, c in constraints.items()]
        page.add("limits", "Limits on the tuned design",
                 _table(["metric", *(["scenario (nearest its limit)"] if scen else []), *_LIMIT_HEAD], limit_rows),
                 f'<p class="note">active: within {ACTIVE:g} (relative) of the limit.</p>')
        page.notes += [_violation(k, c, units.get(k, "")) for k, c in constraints.items() if c.get("satisfied") is False]
    if r.get("scenarios"):
        _tune_scenarios(page, r)
    if r.get("pareto"):
        _pareto(page, r)
    if r.get("uncertainty"):
        _population(page, r["uncertainty"], units, {d: ("result.json", "uncertainty", d) for d in ("baseline", "tuned")})
    if r.get("starts"):
        _starts(page, r)


def _tune_facts(r: dict) -> str:
    solver, obj, src = r.get("solver", {}), r.get("objective", {}), ("result.json",)
    unit = r.get("units", {}).get("objective", "")
    objective = (_num_inline(obj.get("baseline"), (*src, "objective", "baseline")) + " \u2192 "
                 + _num_inline(obj.get("tuned"), (*src, "objective", "tuned"))
                 + (f" {_esc(unit)}" if unit not in ("", "\u2013") else ""))
    return _facts([("status", _badge(str(r.get("status")), _status_kind(r.get("status")))),
                   ("solver", _esc(f"{solver.get('name')}, {solver.get('formulation', '')}")),
                   ("solver status", _esc(solver.get("status"))),
                   ("iterations", _num_inline(solver.get("iterations"), (*src, "solver", "iterations"))),
                   ("starts", _esc(f"{solver.get('starts_converged')} of {solver.get('starts_run')} converged; "
                                   f"best: start {solver.get('best_start')}")),
                   ("objective", objective),
                   ("solver wall time", _quantity(solver.get("wall_time"), "s", (*src, "solver", "wall_time")))])


def _tune_metrics(r: dict) -> str:
    units, base, tuned = r.get("units", {}), r.get("baseline", {}), r.get("tuned", {})
    terms = r.get("objective", {}).get("terms", {})
    limits = r.get("constraints", {})
    rows = []
    for k in base:
        shown, factor = scale(units.get(k), [base[k], tuned.get(k)])
        role = " ".join(_badge(name, "info") for name, on in (("objective", k in terms), ("limit", k in limits)) if on)
        cls = ""
        if k in limits:
            cls = _limit_status(limits[k]["value"], limits[k].get("limit"), limits[k].get("satisfied"),
                                limits[k].get("lower_limit"))[1]
        rows.append(([_cell(_label(k)), _raw(role), _num(base[k], ("result.json", "baseline", k), factor),
                      _num(tuned.get(k), ("result.json", "tuned", k), factor), _cell(shown, "unit"),
                      _change(base[k], tuned.get(k))], cls))
    return _table(["metric", "role", "baseline", "tuned", "unit", "change"], rows, "values")


def _overrides(data: dict | None) -> str:
    return ", ".join(f"{k} = {json.dumps(v)}" for k, v in (data or {}).items()) or "–"


def _tune_scenarios(page: _Page, r: dict):
    units, scenarios = r.get("units", {}), r["scenarios"]
    src = ("result.json", "scenarios")
    rows = [[_cell(n), _num(s.get("weight"), (*src, n, "weight")), _cell(_overrides(s.get("params"))),
             _cell(_overrides(s.get("road")))]
            + [_num(s.get("objective", {}).get(w), (*src, n, "objective", w)) for w in ("baseline", "tuned")]
            for n, s in scenarios.items()]
    parts = [f'<p>aggregate over the scenarios: <b>{_esc(r.get("aggregate"))}</b></p>',
             _table(["scenario", "weight", "parameters", "road", "objective baseline", "objective tuned"], rows)]
    metrics = list(next(iter(scenarios.values())).get("baseline", {}))
    head = ["metric", "unit"] + [f"{n}: {w}" for n in scenarios for w in ("baseline", "tuned")]
    mrows = []
    for k in metrics:
        values = [s.get(w, {}).get(k) for s in scenarios.values() for w in ("baseline", "tuned")]
        shown, factor = scale(units.get(k), values)
        mrows.append([_cell(_label(k)), _cell(shown, "unit")]
                     + [_num(s.get(w, {}).get(k), (*src, n, w, k), factor) for n, s in scenarios.items()
                        for w in ("baseline", "tuned")])
    parts.append(_table(head, mrows, "values"))
    lrows = [_limit_row(k, c, units, (*src, n, "constraints", k), [_cell(n)])
             for n, s in scenarios.items() for k, c in s.get("constraints", {}).items()]
    if lrows:
        parts.append(_table(["metric", "scenario", *_LIMIT_HEAD], lrows, caption="limits per scenario"))
    page.add("scenarios", "Scenarios", *parts)


def _pareto(page: _Page, r: dict):
    points, units = r["pareto"], r.get("units", {})
    keys = [k for k in points[0] if k not in ("status", "feasible")]
    factors = {k: scale(units.get(k), [p.get(k) for p in points]) for k in keys}
    rows = [[_num(p.get(k), ("result.json", "pareto", i, k), factors[k][1]) for k in keys]
            + [_cell("yes" if p.get("feasible") else "no"), _cell(p.get("status", ""))]
            for i, p in enumerate(points)]
    head = [_heading(_label(k), factors[k][0]) for k in keys]
    page.add("pareto", "Pareto front (\u03b5-constraint)", _table([*head, "feasible", "status"], rows, "values"))


def _starts(page: _Page, r: dict):
    starts, units = r["starts"], r.get("units", {})
    names = list(starts[0].get("start", {}))
    shown = {n: scale(units.get(n), [st["start"].get(n) for st in starts]) for n in names}
    rows = []
    for i, st in enumerate(starts):
        src = ("result.json", "starts", i)
        rows.append(([_cell(str(i + 1))] + [_num(st["start"].get(n), (*src, "start", n), shown[n][1]) for n in names]
                     + [_num(st.get("objective"), (*src, "objective")), _cell(st.get("status", "")),
                        _num(st.get("iterations"), (*src, "iterations")),
                        _num(st.get("wall_time"), (*src, "wall_time"))],
                     "best" if i + 1 == r.get("solver", {}).get("best_start") else ""))
    head = ["start", *(_heading(_label(n), shown[n][0]) for n in names), "objective", "status", "iterations",
            _heading("wall time", "s")]
    page.add("starts", "Starts of the local solver", _table(head, rows, "values"),
             '<p class="note">highlighted: the start the tuned design comes from.</p>')


# -- sweep ---------------------------------------------------------------------------------

def _columns(folder: _Folder, name: str, wanted) -> dict[str, list[float]]:
    """The columns ``wanted`` of a CSV as floats (flags as 0/1), by name (those it has)."""
    data = folder.csv(name)
    if data is None:
        return {}
    names, rows = data
    return {h: [_float(r[j]) for r in rows] for j, h in enumerate(names) if h in wanted}


POPULATION_STATISTICS = ("mean", "std", "p01", "p05", "p50", "p95", "p99")
"""Per-metric statistics of a Monte-Carlo check, in the order shown."""


def _population(page: _Page, block: dict, units: dict, designs: dict) -> None:
    """The Monte-Carlo section: the yield of each design with its interval,
    per metric and design the statistics over the samples, the chance
    constraints. ``designs``: design name -> the key path of its summary in
    the JSON file (``block[name]`` holds it)."""
    facts = []
    for d, src in designs.items():
        s = block.get(d) or {}
        low, high = (s.get("yield_ci95") or [None, None])[:2]
        facts.append((f"yield ({d})" if len(designs) > 1 else "yield",
                      _num_inline(s.get("yield"), (*src, "yield"), 100.0) + " % (95 % Wilson interval "
                      + _num_inline(low, (*src, "yield_ci95", 0), 100.0) + " to "
                      + _num_inline(high, (*src, "yield_ci95", 1), 100.0) + " %)"))
    names = list(designs)
    first = block.get(names[0]) or {}
    facts.append(("samples", _num_inline(first.get("samples"), (*designs[names[0]], "samples"))))
    rows = []
    for m in first.get("metrics", {}):
        for d, src in designs.items():
            stats = block[d]["metrics"][m]
            shown, factor = scale(units.get(m), [stats.get("p50")])
            rows.append([_cell(_label(m)), _cell(d), _cell(shown, "unit"),
                         *(_num(stats.get(k), (*src, "metrics", m, k), factor) for k in POPULATION_STATISTICS)])
    parts = [_facts(facts), _table(["metric", "design", "unit", *POPULATION_STATISTICS], rows, "values")]
    last = names[-1]
    chance = (block.get(last) or {}).get("chance_constraints") or {}
    if chance:
        src = (*designs[last], "chance_constraints")
        crow = [[_cell(_label(m)), _num(c.get("limit"), (*src, m, "limit")),
                 _num(c.get("probability"), (*src, m, "probability")),
                 _num(c.get("monte_carlo"), (*src, m, "monte_carlo")),
                 _raw(_badge("met" if c.get("met") else "not met", "good" if c.get("met") else "bad"))]
                for m, c in chance.items()]
        parts.append(_table(["chance constraint", "limit", "probability", "Monte-Carlo fraction", "status"], crow))
        page.notes += [f"the chance constraint on {m} is not met: P = {c.get('monte_carlo'):.4g} < "
                       f"{c.get('probability'):g}" for m, c in chance.items() if not c.get("met")]
    page.add("population", "Monte-Carlo check over the parameter spreads", *parts)


def _sweep(folder: _Folder, page: _Page):
    """Sections of ``susopt sweep``: size, variables, limits, best designs, sensitivities;
    a yield study (``method = "monte_carlo"``): the population's statistics."""
    s = folder.json("sweep.json")
    if s is None:
        return
    if s.get("method") == "monte_carlo":
        page.summary.append(f"yield of the config's design over {s.get('samples'):,} samples")
        _population(page, {"design": s}, s.get("units", {}), {"design": ("sweep.json",)})
        return
    sens = folder.csv("sensitivity.csv")
    variables = list(dict.fromkeys(r[0] for r in sens[1])) if sens and sens[1] else []
    columns = _columns(folder, "sweep.csv", {*variables, *(s.get("constraints") or {})})
    page.summary.append(f"{s.get('method')} sweep of {s.get('points'):,} designs over "
                        + ", ".join(_label(v) for v in variables))
    rows = []
    for v in variables:
        values = [x for x in columns.get(v, []) if math.isfinite(x)]
        shown, factor = scale(s.get("units", {}).get(v), values)
        ends = [number(f(values) * factor) if values else "–" for f in (min, max)]
        rows.append([_cell(_label(v)), _cell(shown, "unit"), *(_raw(e, "num") for e in ends),
                     _raw(number(len(set(values))), "num")])
    page.add("size", "Sweep", _sweep_facts(s),
             _table(["variable", "unit", "min", "max", "distinct values"], rows, "values"))
    if s.get("constraints"):
        page.add("limits", "Limits", _sweep_limits(s, columns))
    if s.get("scenarios"):
        rows = [[_cell(sc.get("name")), _num(sc.get("weight"), ("sweep.json", "scenarios", i, "weight")),
                 _cell(_overrides(sc.get("params"))), _cell(_overrides(sc.get("road")))]
                for i, sc in enumerate(s["scenarios"])]
        page.add("scenarios", "Scenarios", f'<p>aggregate: <b>{_esc(s.get("aggregate"))}</b></p>',
                 _table(["scenario", "weight", "parameters", "road"], rows))
    _best_designs(page, s, folder)
    _sensitivities(page, folder)
    for metric, count in (s.get("nan") or {}).items():
        if count:
            page.notes.append(f"{metric} is NaN for {count:,} of {s.get('points'):,} designs "
                              "(e.g. still outside the settling band at the end of the horizon)")


def _sweep_facts(s: dict) -> str:
    src = ("sweep.json",)
    counted = (("feasible_designs", "designs within the limits"), ("lift_off_designs", "designs with a wheel lift-off"))
    counts = [(text, _num_inline(s[k], (*src, k))) for k, text in counted if k in s]
    return _facts([("method", _esc(s.get("method"))), ("designs", _num_inline(s.get("points"), (*src, "points"))),
                   ("computed", _num_inline(s.get("computed"), (*src, "computed"))),
                   ("chunks", _esc(f"{s.get('chunks')} of {s.get('chunk')} designs, "
                                   f"{s.get('resumed_chunks')} resumed")),
                   ("compute time", _quantity(s.get("elapsed_s"), "s", (*src, "elapsed_s"))),
                   ("rate", _num_inline(s.get("designs_per_s"), (*src, "designs_per_s")) + " designs/s"),
                   ("workers", _esc(f"{s.get('workers')}" + (f" on {s['scheduler']}" if s.get("scheduler") else ""))),
                   *counts])


def _sweep_limits(s: dict, columns: dict) -> str:
    rows = []
    for k, limit in s["constraints"].items():
        lower, upper = (limit.get("min"), limit.get("max")) if isinstance(limit, dict) else (None, limit)
        shown, factor = scale(s["units"].get(k), [upper if upper is not None else lower])
        meeting = sum(1 for x in columns.get(k, []) if (upper is None or x <= upper) and (lower is None or x >= lower))
        best = (s.get("best") or {}).get(k)
        text, cls = _limit_status(best, upper, lower=lower)
        source = ("sweep.json", "constraints", k)
        cells = (_limit_cells(lower, upper, source, factor, "max", "min") if isinstance(limit, dict)
                 else _limit_cells(None, upper, source, factor, None))
        rows.append(([_cell(_label(k)), *cells, _cell(shown, "unit"),
                      _raw(number(meeting), "num"), _num(best, ("sweep.json", "best", k), factor),
                      _raw(_badge(text, cls or "good"))],
                     cls))
    return _table(["metric", "lower limit", "upper limit", "unit", "designs within it", "best design", "status at the best design"], rows)


def _best_designs(page: _Page, s: dict, folder: _Folder):
    """The designs with the smallest best metric (within the limits), from sweep.csv."""
    best, units, metric = s.get("best") or {}, s.get("units", {}), s.get("best_metric")
    data = folder.csv("sweep.csv")
    if not best or data is None:
        page.notes.append(f"no design has a finite {metric}"
                          + (" and meets the limits" if s.get("constraints") else ""))
        return
    names, rows = data
    at = {h: j for j, h in enumerate(names)}
    keys = [h for h in names if "." not in h and h != "feasible"]  # variables, metrics, flags; no scenario columns
    feasible = at.get("feasible")
    ranked = sorted((i for i, r in enumerate(rows) if math.isfinite(_float(r[at[metric]]))
                     and (feasible is None or r[feasible] == "True")), key=lambda i: _float(rows[i][at[metric]]))
    top = ranked[:TOP_DESIGNS]
    shown = {k: scale(units.get(k), [_float(rows[i][at[k]]) for i in top]) for k in keys}
    body = []
    for n, i in enumerate(top):
        cells = [_cell(str(i + 2))]
        for k in keys:
            text = rows[i][at[k]]
            cells.append(_cell("yes" if text == "True" else "no") if text in ("True", "False")
                         else _num(_float(text), ("sweep.csv", i, k), shown[k][1]))
        body.append((cells, "best" if n == 0 else ""))
    within = " among those within the limits" if s.get("constraints") else ""
    first = ("each at its own operating condition; sweep.json's best is the best over the worst condition"
             if s.get("best_over") == "worst condition" else "the first is the best of sweep.json")
    page.add("best", f"Best designs by {_label(metric)}",
             f"<p>The {len(top)} designs with the smallest {_esc(_label(metric))}{within}, of {len(ranked):,} "
             f"with a finite value; {first}. “line”: the line of sweep.csv.</p>",
             _table(["line", *(_heading(_label(k), shown[k][0]) for k in keys)], body, "values"))


def _sensitivities(page: _Page, folder: _Folder):
    sens = folder.csv("sensitivity.csv")
    if sens and sens[1]:
        head, rows = sens
        jp, jm, js = head.index("parameter"), head.index("metric"), head.index("sensitivity")
        params = list(dict.fromkeys(r[jp] for r in rows))
        metrics = list(dict.fromkeys(r[jm] for r in rows))
        at = {(r[jp], r[jm]): i for i, r in enumerate(rows)}
        body = [[_cell(_label(p))] + [_heat(_float(rows[at[p, m]][js]), ("sensitivity.csv", at[p, m], "sensitivity"))
                                    if (p, m) in at else _raw("–", "num") for m in metrics] for p in params]
        page.add("sensitivity", "Normalised sensitivity at the baseline",
                 "<p>d ln(metric) / d ln(parameter) at the config's design: +0.5 means the metric grows "
                 "by 0.5 % per 1 % of the parameter.</p>",
                 _table(["parameter", *(_label(m) for m in metrics)], body, "values"))
    sobol = folder.csv("sobol.csv")
    if sobol and sobol[1]:
        head, rows = sobol
        cols = [c for c in ("S1", "S1_conf", "ST", "ST_conf") if c in head]
        body = [[_cell(_label(r[head.index("metric")])), _cell(_label(r[head.index("parameter")]))]
                + [_num(_float(r[head.index(c)]), ("sobol.csv", i, c), sig=3) for c in cols]
                for i, r in enumerate(rows)]
        page.add("sobol", "Sobol indices",
                 "<p>First-order (S1) and total (ST) indices with their 95 % bootstrap half-widths; "
                 "a dash where the metric is NaN for some designs.</p>",
                 _table(["metric", "parameter", *cols], body, "values"))


def _heat(value: float, key: tuple) -> str:
    """A cell coloured by sign and size of a value in [-1, 1] (red: grows with the parameter)."""
    if not math.isfinite(value):
        return _num(value, key)
    alpha = min(abs(value), 1.0) * 0.55
    colour = f"rgba(214,39,40,{alpha:.2f})" if value > 0 else f"rgba(31,119,180,{alpha:.2f})"
    return _styled(_num(value, key, sig=3), f"background:{colour}")


def _styled(td: str, style: str) -> str:
    """A cell with an inline style (after its other attributes)."""
    end = td.index(">")
    return f'{td[:end]} style="{style}"{td[end:]}'


# -- control -------------------------------------------------------------------------------

def _control(folder: _Folder, page: _Page):
    """Sections of ``susopt control``: every controller's metrics, their limits."""
    c = folder.json("control.json")
    if c is None:
        return
    ctrls, units = c.get("controllers", {}), c.get("units", {})
    page.status = c.get("status")
    page.summary.append(f"{len(ctrls)} controllers in closed loop: " + ", ".join(ctrls))
    metrics = list(dict.fromkeys(k for v in ctrls.values() for k in v if k != "kind"))
    rows = [[_cell("kind"), _cell("")] + [_cell(v.get("kind", "")) for v in ctrls.values()]]
    for k in metrics:
        shown, factor = scale(units.get(k), [v.get(k) for v in ctrls.values()])
        rows.append([_cell(_label(k)), _cell(shown, "unit")]
                    + [_num(v.get(k), ("control.json", "controllers", n, k), factor) for n, v in ctrls.items()])
    status = _facts([("status", _badge(str(c.get("status")), _status_kind(c.get("status")))),
                    ("failed QP solves", _num_inline(c.get("failed_solves"), ("control.json", "failed_solves"))),
                    *((f"iteration-limited solves ({n})",
                       _num_inline(v, ("control.json", "iteration_limited_solves", n)))
                      for n, v in (c.get("iteration_limited_solves") or {}).items())])
    page.add("controllers", "Controllers in closed loop", status,
             _table(["metric", "unit", *ctrls], rows, "values wide"))
    page.notes += [note for note in c.get("notes", []) if note not in page.notes]
    limit_rows = []
    for n, limits in (c.get("limits") or {}).items():
        for k, limit in limits.items():
            achieved = ctrls.get(n, {}).get(f"max_{k}")
            shown, factor = scale(units.get(f"limits.{k}"), [limit, achieved])
            text, cls = _limit_status(achieved, limit)
            limit_rows.append(([_cell(n), _cell(_label(k)), _num(limit, ("control.json", "limits", n, k), factor),
                                _num(achieved, ("control.json", "controllers", n, f"max_{k}"), factor),
                                _cell(shown, "unit"), _raw(_badge(text, cls or "good"))], cls))
    if limit_rows:
        page.add("limits", "Controller limits",
                 _table(["controller", "limit on", "limit", "largest |value| in the run", "unit", "status"],
                        limit_rows),
                 f'<p class="note">active: the run reaches the limit (within {ACTIVE:g} relative).</p>')
    if c.get("failed_solves"):
        page.notes.append(f"{c['failed_solves']} QP solves did not converge")


# -- identify ------------------------------------------------------------------------------

def _identify(folder: _Folder, page: _Page):
    """Sections of ``susopt identify``: estimates with standard errors and intervals, fit statistics."""
    d = folder.json("identified.json")
    if d is None:
        return
    units, est, data = d.get("units", {}), d.get("estimator", {}), d.get("data", {})
    src = ("identified.json",)
    page.status = d.get("status")
    page.summary.append(f"{d.get('model')}: {len(d.get('parameters', {}))} parameters from "
                        f"{Path(str(data.get('file', ''))).name}")
    flagged = {p.get("parameter") for p in d.get("poorly_identified", [])} | \
        {n for p in d.get("poorly_identified", []) for n in p.get("parameters", [])}
    rows = []
    for n, p in d.get("parameters", {}).items():
        ci = p.get("ci95") or [None, None]
        rel = (f"{number(100 * p['std_error'] / abs(p['value']), 3)} %"
               if p.get("std_error") is not None and p.get("value") else "–")
        k = (*src, "parameters", n)
        rows.append(([_cell(n), _num(p.get("value"), (*k, "value")), _num(p.get("std_error"), (*k, "std_error")),
                      _raw(rel, "num"), _num(ci[0], (*k, "ci95", 0)), _num(ci[1], (*k, "ci95", 1)),
                      _cell(units.get(f"parameters.{n}", ""), "unit")], "active" if n in flagged else ""))
    info = _facts([("status", _badge(str(d.get("status")), _status_kind(d.get("status")))),
                  ("estimator", _esc(est.get("method"))), ("message", _esc(est.get("message"))),
                  ("iterations", _num_inline(est.get("iterations"), (*src, "estimator", "iterations"))),
                  ("record", _esc(f"{data.get('file')}, window {data.get('window')} s, {data.get('samples')} samples")),
                  *((("validation record",
                      _esc(f"{data.get('validation_file')}, window {data.get('validation_window')} s")),)
                    if data.get("validation_file") else ()),
                  ("wall time", _quantity(d.get("wall_time"), "s", (*src, "wall_time")))])
    page.add("parameters", "Identified parameters", info,
             _table(["parameter", "estimate", "std error", "rel. std error", "95 % CI low", "95 % CI high", "unit"],
                   rows, "values"),
             '<p class="note">highlighted: poorly identified (see the warnings).</p>' if flagged else "")
    if d.get("fixed"):
        page.add("fixed", "Fixed parameters",
                 _table(["parameter", "value"],
                        [[_cell(n), _num(v, (*src, "fixed", n))] for n, v in d["fixed"].items()]))
    _fit_statistics(page, d)
    _correlation(page, d)
    if d.get("damper"):
        dmp = d["damper"]
        page.add("damper", "Damper table for susopt control",
                 f"<p>{_esc(dmp.get('source', ''))}</p>",
                 _table(["key", "value"], [[_cell(k), _num(v, (*src, "damper", k))] for k, v in dmp.items()
                                          if isinstance(v, (int, float))]))
    page.notes += [f"poorly identified: {p['hint']}" for p in d.get("poorly_identified", [])]


def _fit_statistics(page: _Page, d: dict):
    units, rows, white = d.get("units", {}), [], []
    stats = ("rmse", "nrmse", "r2", "bias", "max_abs_error", "samples")
    for part in ("fit", "validation"):
        for channel, s in (d.get(part) or {}).items():
            k = ("identified.json", part, channel)
            rows.append([_cell(part), _cell(channel)] + [_num(s.get(q), (*k, q)) for q in stats]
                        + [_cell(units.get(f"{part}.{channel}.rmse", ""), "unit")])
            w = s.get("whiteness")
            if w:
                white.append([_cell(f"{part}: {channel}")] + [_num(w.get(q), (*k, "whiteness", q)) for q in
                                                            ("lags", "autocorrelation_lag1", "band95",
                                                             "fraction_outside_band", "ljung_box_q", "ljung_box_p")]
                             + [_cell("yes" if w.get("white") else "no")])
    if rows:
        page.add("fit", "Fit statistics",
                 _table(["record", "channel", "RMSE", "NRMSE", "R²", "bias", "max |error|", "samples",
                        "unit of RMSE, bias, error"], rows, "values"),
                 _table(["residuals", "lags", "autocorrelation lag 1", "95 % band", "fraction outside",
                        "Ljung–Box Q", "p", "white"], white, "values") if white else "")


def _correlation(page: _Page, d: dict):
    corr = d.get("correlation")
    if not corr:
        return
    names = list(corr)
    rows = []
    for a in names:
        cells = [_cell(a)]
        for b in names:
            r = corr[a].get(b)
            shade = 0.0 if r is None or a == b else min(abs(r), 1.0) * 0.6
            td = _num(r, ("identified.json", "correlation", a, b), sig=2,
                     cls="strong" if r is not None and a != b and abs(r) > 0.95 else "")
            cells.append(_styled(td, f"background:rgba(214,39,40,{shade:.2f})"))
        rows.append(cells)
    page.add("correlation", "Correlation of the estimates",
             '<p class="note">bold: |r| &gt; 0.95 (the record determines mainly a combination).</p>',
             _table(["", *names], rows, "values matrix"))


# -- validate, frequency, export -----------------------------------------------------------------------

def _validate(folder: _Folder, page: _Page):
    """Sections of ``susopt validate``: observed orders, errors over the dt ladder."""
    v = folder.json("validation.json")
    if v is None:
        return
    methods, src = v.get("methods", {}), ("validation.json",)
    page.summary.append(f"{v.get('model')} against the {v.get('reference')} reference: "
                        + ", ".join(f"{_method(m)} order {number(i.get('observed_order'), 4)}"
                                    for m, i in methods.items()))
    info = _facts([("model", _esc(v.get("model"))), ("excitation", _esc(v.get("excitation"))),
                  ("reference", _esc(v.get("reference"))),
                  ("reference error", _quantity(v.get("reference_error"), "m", (*src, "reference_error"))),
                  ("simulated time", _quantity(v.get("t_end"), "s", (*src, "t_end"))),
                  ("breakpoints on the grid", _esc("yes" if v.get("breakpoints_on_grid") else "no"))])
    dt_unit, dt_factor = scale("s", v.get("dt", []))
    rows = [[_cell(_method(m)), _num(i.get("observed_order"), (*src, "methods", m, "observed_order")),
             _num(i.get("expected_order"), (*src, "methods", m, "expected_order")),
             _num(i.get("error_at_dt"), (*src, "methods", m, "error_at_dt")),
             _raw(f"{number(min(i['fit_dt']) * dt_factor)} – {number(max(i['fit_dt']) * dt_factor)} {dt_unit}"
                  if i.get("fit_dt") else "–")]
            + ([_num(i["slope_all"], (*src, "methods", m, "slope_all"))] if "slope_all" in i else [])
            for m, i in methods.items()]
    slope = any("slope_all" in i for i in methods.values())
    page.add("orders", "Convergence", info,
             _table(["method", "observed order", "expected order", "error at the config's dt (m)", "fitted over dt",
                    *(["slope over all dt"] if slope else [])], rows, "values"))
    dts = [str(x) for x in v.get("dt", [])]
    body = [[_num(float(dt), (*src, "dt", j), dt_factor)]
            + [_num(i.get("errors", {}).get(dt), (*src, "methods", m, "errors", dt)) for m, i in methods.items()]
            for j, dt in enumerate(dts)]
    page.add("errors", "Maximum displacement error per step",
             _table([f"dt ({dt_unit})", *(f"{_method(m)} error (m)" for m in methods)], body, "values"))


def _method(name: str) -> str:
    """An integrator's name as written: ``rk4`` -> RK4, ``euler`` -> Euler."""
    return name.upper() if any(ch.isdigit() for ch in name) else name.capitalize()


def peaks(frequency: list[float], magnitude: list[float]) -> list[int]:
    """Indices of the local maxima of ``magnitude`` on the grid (interior points
    above their left and not below their right neighbour), the largest first."""
    found = [i for i in range(1, len(magnitude) - 1)
             if magnitude[i] > magnitude[i - 1] and magnitude[i] >= magnitude[i + 1]]
    return sorted(found, key=lambda i: -magnitude[i])


def _frequency(folder: _Folder, page: _Page):
    """Sections of ``susopt frequency``: modes and the peaks of every transmissibility."""
    f = folder.json("frequency_response.json") or {}
    page.summary.append(f"{f.get('model')}: transmissibilities of {len(f.get('outputs', []))} outputs "
                        f"to {', '.join(f.get('inputs', []))}")
    _modes(page, f.get("modes"), ("frequency_response.json",))
    data = folder.csv("frequency_response.csv")
    if data is None:
        return
    head, rows = data
    freq = [_float(r[0]) for r in rows]
    body = []
    for j, name in enumerate(head):
        if j == 0 or name.endswith(".phase_deg"):
            continue
        mag = [_float(r[j]) for r in rows]
        found = peaks(freq, mag)
        if not found:
            body.append([_cell(name), '<td class="muted" colspan="4">no peak inside the grid</td>'])
            continue
        top = found[0]
        others = ", ".join(f"{number(freq[i])} Hz" for i in sorted(found[1:4], key=lambda i: freq[i]))
        body.append([_cell(name), _num(freq[top], ("frequency_response.csv", top, head[0])),
                     _num(mag[top], ("frequency_response.csv", top, name)),
                     _num(mag[0], ("frequency_response.csv", 0, name)), _cell(others or "–")])
    page.add("peaks", "Peaks of the transmissibilities",
             f"<p>|output / input| on the grid of frequency_response.csv ({number(freq[0])} to {number(freq[-1])} Hz, "
             f"{len(freq)} points); magnitudes in "
             f"{_esc(f.get('units', {}).get('magnitude', 'output unit per input unit'))}."
             "</p>",
             _table(["output / input", "peak at (Hz)", "peak |H|", f"|H| at {number(freq[0])} Hz",
                    "other local maxima"], body, "values"))


def _export(folder: _Folder, page: _Page):
    """Sections of ``susopt export``: the generated README and the test vectors."""
    vectors = folder.csv("test_vectors.csv")
    if vectors is not None:
        page.summary.append(f"MPC exported as C with {len(vectors[1]):,} test vectors")
        groups: dict[str, list[str]] = {}
        for name in vectors[0]:
            groups.setdefault(name.split(".")[0], []).append(name)
        columns = "<br>".join(f"{_esc(g)}: {len(names)} ({_esc(', '.join(names[:4]))}"
                              f"{', …' if len(names) > 4 else ''})" for g, names in groups.items())
        page.add("vectors", "Test vectors (test_vectors.csv)",
                 _facts([("steps", _esc(f"{len(vectors[1]):,}")), ("columns", columns)]))
    if folder.has("README.md"):
        page.add("readme", "README.md of the export",
                 f'<pre class="text">{_esc((folder.path / "README.md").read_text(encoding="utf-8"))}</pre>')


_COMMANDS = {"simulate": _simulate, "tune": _tune, "sweep": _sweep, "control": _control, "identify": _identify,
             "validate": _validate, "frequency": _frequency, "export": _export}
"""Command -> the function adding its sections (from its files)."""


# -- figures, run record, files ------------------------------------------------------------

CAPTIONS = {
    "response": "Time response of the run: displacements, accelerations, suspension travel and tyre load "
                "against time, with the road input; shaded bands mark bump-stop contact and wheel lift-off "
                "where they occur.",
    "damper": "Force–velocity of the damper: the characteristic of the config (line) and the samples the "
              "run went through (dots).",
    "comparison": "Baseline (solid) and tuned (dashed) responses over time, or one line per controller in "
                  "closed loop; dotted lines are the limits.",
    "elements": "Force elements of the baseline and the tuned design.",
    "pareto": "Pareto front: the objective against the second metric, one \u03b5-constrained solve per point; "
              "the tuned design is marked.",
    "validation": "Maximum displacement error of each integrator against the reference over the ladder of "
                  "time steps (log–log), with guide lines of the expected slopes.",
    "frequency_response": "Transmissibility magnitudes from the state space against frequency (log–log); "
                          "dashed vertical lines at the modes.",
    "uncertainty": "Monte-Carlo check: per metric the histogram of the samples of the parameter spreads "
                   "(baseline and tuned design on the same population members), limits as dotted lines.",
    "heatmap": "Each metric over the two swept variables; contours in white, limits as lines, the best "
               "design starred.",
    "scatter": "Each metric against each variable over the sampled designs; limits as lines, the best design "
               "starred.",
    "tornado": "Normalised sensitivity d ln(metric) / d ln(parameter) at the config's design (red: the metric "
               "grows with the parameter).",
    "sobol": "Sobol indices of each metric: first-order S1 and total ST with their 95 % intervals.",
    "fit": "Measured and simulated force on the fit record (left) and the validation record (right): time "
           "series, residuals, force–velocity and force–displacement loops.",
}
"""Figure file stem -> caption (a figure not listed is captioned by its name)."""

_ORDER = list(CAPTIONS)

TOML_OUTPUTS = ("params.toml", "tuned.toml")
"""TOML files a command writes for the next run; shown in full when the folder has them."""


def _figures(folder: _Folder) -> str:
    """Every PNG of the folder, embedded, numbered and captioned."""
    pngs = sorted(folder.path.glob("*.png"),
                  key=lambda p: (_ORDER.index(p.stem) if p.stem in _ORDER else len(_ORDER), p.name))
    out = []
    for i, png in enumerate(pngs, 1):
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        caption = CAPTIONS.get(png.stem, _label(png.stem).capitalize() + ".")
        out.append(f'<figure id="fig-{_esc(png.stem)}"><img src="data:image/png;base64,{data}" '
                   f'alt="{_esc(png.name)}"><figcaption><b>Figure {i}</b> ({_esc(png.name)}). '
                   f"{_esc(caption)}</figcaption></figure>")
    return "".join(out)


def _run_facts(run: dict | None) -> str:
    """What was run, from ``run.json``."""
    if run is None:
        return (f'<p class="muted">This folder has no {RUN}: the config, versions and date of the run '
                "were not recorded (written by an older susopt).</p>")
    v = run.get("versions") or {}
    pairs = [("command line", f"<code>{_esc(' '.join(run['command_line']))}</code>" if run.get("command_line")
              else _esc(f"susopt.{run.get('command')}(…).save(…) (Python)")),
             ("config file", _esc(run.get("config_file") or "– (not a file)")),
             *([("extends", _esc(" → ".join(run["config_files"][1:])))] if len(run.get("config_files") or []) > 1
               else []),
             ("config SHA-256", f"<code>{_esc(run.get('config_sha256') or '–')}</code>"),
             ("date", _esc(run.get("date_utc", "–").replace("T", " ").replace("+00:00", " UTC"))),
             ("wall time", _quantity(run.get("wall_time_s"), "s", (RUN, "wall_time_s"))
              if run.get("wall_time_s") is not None else "–"),
             ("versions", _esc(", ".join(f"{k} {val}" for k, val in v.items() if val)))]
    return _facts(pairs)


def _files_table(folder: _Folder) -> str:
    rows = [[_cell(name, "mono"), _raw(_size(size), "num")] for name, size in folder.files()]
    return _table(["file", "size"], rows)


def _size(size: int) -> str:
    for unit, step in (("MB", 1e6), ("kB", 1e3)):
        if size >= step:
            return f"{number(size / step, 3)} {unit}"
    return f"{size} B"


def _warnings_html(run: dict | None, notes: list[str]) -> str:
    raised = [f"{w.get('category')}: {w.get('message')}" for w in (run or {}).get("warnings", [])]
    items = [f"<li>{_esc(w)}</li>" for w in raised]
    items += [f'<li>{_esc(n)} <span class="muted">(from the results)</span></li>' for n in notes]
    none = ("None." if run is not None else
            f"None read from the results (the warnings of the run are in {RUN}, which this folder lacks).")
    return f'<ul class="warnings">{"".join(items)}</ul>' if items else f'<p class="muted">{none}</p>'


# -- the page ------------------------------------------------------------------------------

_STYLE = """
:root{--ink:#1c2330;--muted:#5d6676;--line:#d8dde5;--soft:#eef1f5;--accent:#1f4e79;--good:#1e6b34;
--warn:#8a5300;--bad:#a4231b;--active:#fff1cc}
*{box-sizing:border-box}
body{margin:0;background:#f3f4f7;color:var(--ink);
font:15px/1.5 "Inter","Segoe UI",system-ui,-apple-system,Roboto,"Helvetica Neue",Arial,sans-serif}
header{background:var(--accent);color:#fff;padding:26px 0 22px}
.wrap{max-width:1160px;margin:0 auto;padding:0 32px}
header .kicker{text-transform:uppercase;letter-spacing:.08em;font-size:12px;opacity:.8}
header h1{margin:2px 0 6px;font-size:28px;font-weight:650}
header .summary{margin:0;opacity:.92}
main{background:#fff;max-width:1160px;margin:0 auto 40px;padding:8px 32px 32px;box-shadow:0 1px 3px rgba(0,0,0,.08)}
nav.toc{font-size:13.5px;padding:12px 0;border-bottom:1px solid var(--line);color:var(--muted)}
nav.toc a{color:var(--accent);text-decoration:none;margin-right:14px;white-space:nowrap}
section{margin:26px 0 8px}
h2{font-size:19px;font-weight:650;margin:0 0 10px;padding-bottom:5px;border-bottom:2px solid var(--soft)}
p{margin:6px 0 10px}
.scroll{overflow-x:auto;max-width:100%}
table{border-collapse:collapse;margin:8px 0 14px;font-size:13.5px}
caption{caption-side:top;text-align:left;color:var(--muted);font-size:13px;padding:2px 0 4px}
th{background:var(--soft);text-align:left;font-weight:600;padding:5px 10px;border-bottom:1px solid var(--line);
vertical-align:bottom}
table.values th{max-width:11em}
td{padding:4px 10px;border-bottom:1px solid #edf0f4;vertical-align:top}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
th.num{text-align:right}
td.unit,.muted{color:var(--muted)}
td.mono,code{font-family:"DejaVu Sans Mono",Menlo,Consolas,monospace;font-size:12.5px}
td.strong{font-weight:700}
sup{line-height:0;font-size:72%}
th .unit{font-weight:400;font-size:12px}
tbody tr:hover td{background:#f7f9fc}
tr.active td{background:var(--active)}
tr.violated td{background:#fbe3e1}
tr.best td{background:#e4f2e7}
table.matrix td.num{padding:3px 6px;font-size:12.5px}
.badge{display:inline-block;padding:0 8px;border-radius:9px;font-size:12px;font-weight:600;line-height:19px;
background:var(--soft);color:var(--ink)}
.badge.good{background:#dcefe1;color:var(--good)}
.badge.warn{background:#fbecd0;color:var(--warn)}
.badge.bad,.badge.violated{background:#f8d8d5;color:var(--bad)}
.badge.active{background:#ffe19a;color:#6b4700}
.badge.info{background:#e0e9f4;color:var(--accent)}
header .badge{margin-left:6px;vertical-align:3px}
dl.facts{display:grid;grid-template-columns:max-content 1fr;gap:3px 18px;margin:6px 0 12px;font-size:14px}
dl.facts dt{color:var(--muted)}
dl.facts dd{margin:0}
ul.warnings{margin:6px 0;padding:10px 14px 10px 32px;background:#fff8e6;border-left:4px solid #e0a100}
ul.warnings li{margin:2px 0}
.note{color:var(--muted);font-size:13px}
figure{margin:18px 0 26px}
figure img{display:block;max-width:100%;height:auto;border:1px solid var(--line)}
figcaption{color:var(--muted);font-size:13.5px;margin-top:6px;max-width:900px}
pre.text{white-space:pre-wrap;background:#f6f8fa;border:1px solid var(--line);padding:12px 14px;overflow:auto;
font-size:12.5px;
line-height:1.45;font-family:"DejaVu Sans Mono",Menlo,Consolas,monospace}
footer{color:var(--muted);font-size:12.5px;text-align:center;padding:0 0 30px}
@media print{body{background:#fff}main{box-shadow:none;padding:0}header{background:#fff;color:var(--ink);
border-bottom:2px solid var(--accent)}figure,table{break-inside:avoid}nav.toc{display:none}}
"""


_CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"
"""Content security policy of the page: nothing is fetched or run; the embedded figures and the inline style only."""


def _title(folder: _Folder, run: dict | None) -> str:
    """The study's name: the ``name`` of the command's JSON, of the config, else a file or folder name."""
    for name in ("metrics.json", "sweep.json", "control.json", "frequency_response.json"):
        data = folder.json(name)
        if data and data.get("name"):
            return str(data["name"])
    text = (run or {}).get("config_text")
    if text:
        import tomllib
        try:
            name = tomllib.loads(text).get("name")
        except tomllib.TOMLDecodeError:
            name = None
        if isinstance(name, str) and name:
            return name
    for key in ("config_file", "output"):
        if (run or {}).get(key):
            return Path(run[key]).stem if key == "config_file" else Path(run[key]).name
    return folder.path.name


def build(folder) -> str:
    """The HTML of the report of the output folder ``folder`` (from its files alone)."""
    folder = _Folder(folder)
    command = folder.command()
    run = folder.json(RUN)
    page = _Page()
    if command in _COMMANDS:
        _COMMANDS[command](folder, page)
    for name in TOML_OUTPUTS:
        if folder.has(name):
            page.add(name.replace(".", "-"), f"{name} (ready to use)",
                     f'<pre class="text">{_esc((folder.path / name).read_text(encoding="utf-8"))}</pre>')
    pictures = _figures(folder)
    sections = [_Section("run", "What was run", _run_facts(run)),
                _Section("warnings", "Warnings", _warnings_html(run, page.notes)), *page.sections]
    if pictures:
        sections.append(_Section("figures", "Figures", pictures))
    if run and run.get("config_text") is not None:
        sections.append(_Section("config", f"Config as given ({run.get('config_file')})",
                                f'<pre class="text">{_esc(run["config_text"])}</pre>'))
    if run and run.get("config_merged") is not None:
        chain = " → ".join(run.get("config_files") or [])
        sections.append(_Section("merged", f"Config merged over the files it extends ({chain})",
                                f'<pre class="text">{_esc(run["config_merged"])}</pre>'))
    sections.append(_Section("files", "Files of this folder", _files_table(folder)))
    name = _title(folder, run)
    date = (run or {}).get("date_utc", "")
    status = _badge(page.status, _status_kind(page.status)) if page.status else ""
    toc = " ".join(f'<a href="#{s.anchor}">{_esc(s.title.split(" (")[0])}</a>' for s in sections)
    body = "".join(f'<section id="{s.anchor}"><h2>{_esc(s.title)}</h2><div class="scroll">{s.body}</div></section>'
                   for s in sections)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="generator" content="susopt {_esc(((run or {}).get('versions') or {}).get('susopt', ''))}">
<title>{_esc(name)} — susopt {_esc(command)}</title>
<style>{_STYLE}</style></head>
<body><header><div class="wrap"><div class="kicker">susopt {_esc(command)} · {_esc(_date(date))}</div>
<h1>{_esc(name)}{status}</h1><p class="summary">{_esc('; '.join(page.summary))}</p></div></header>
<main><nav class="toc">{toc}</nav>{body}</main>
<footer>Written by susopt from the files of this folder; <code>susopt report FOLDER</code> rebuilds it.
Hover a number for its full-precision value in SI units.</footer>
</body></html>
"""


def _date(iso: str) -> str:
    """``2025-01-31T12:34:56+00:00`` -> ``2025-01-31 12:34 UTC``."""
    return f"{iso[:10]} {iso[11:16]} UTC" if len(iso) >= 16 else iso or "date not recorded"


def write(folder) -> Path:
    """Build the report of ``folder`` and write it there as ``report.html`` (atomically)."""
    from .folder import atomic
    text = build(folder)
    path = Path(folder) / REPORT
    with atomic(path) as fh:
        fh.write(text)
    return path

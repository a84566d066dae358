"""Figures of a sweep: heatmaps, curves, scatter, conditions, tornado and Sobol charts.

Every function takes a :class:`susopt.jobs.sweep.result.SweepResult` and returns a
``matplotlib.figure.Figure`` (no pyplot, no backend chosen: usable in scripts,
notebooks and the headless CLI alike). The figures cost about the same
whatever the number of designs: a grid is one image per panel
(``imshow``), scattered designs one rasterized collection per panel, and
panels are laid out with fixed margins (no layout engine measuring every
label). Sweeps of more than :data:`PLOT_ROWS` designs are drawn from a
strided sub-grid (grid) or a seeded sample (lhs, sobol); the best designs
are always the true ones.

The variables under ``road.*`` are operating conditions
(:mod:`susopt.jobs.sweep.conditions`), the others the design:

- ``heatmap`` (grid over two design variables): one row per metric, one
  column per condition (or per group of conditions, their worst, when there
  are more than :data:`CONDITION_COLUMNS`), one colour scale per metric;
  the [sweep.constraints] limit as a red dashed contour, wheel lift-off
  (tyre-load ratio 1) dotted, the best design starred (per condition, and
  over the worst condition as a diamond); log-spaced variables on log-spaced
  ticks.
- ``curves`` (one design variable, or method oat): each metric against the
  variable, one line per condition and their worst (dashed) when there are
  conditions; oat: against value / baseline, one line per variable.
- ``scatter`` (lhs, sobol, grids over three or more design variables): each
  metric against each variable, coloured by the first condition variable.
- ``conditions`` (road variables): each metric against the condition for
  the best design of each condition and the best over the worst condition.
- ``tornado``: normalised sensitivities d ln(metric)/d ln(parameter) at the
  baseline, all metrics in one chart, the largest on top.
- ``sobol`` (method sobol): first-order and total indices with their 95 %
  confidence intervals.
"""

from __future__ import annotations

import numpy as np

from ...metrics.registry import LIFT_OFF
from ...output import folder as io
from .spec import ROAD

_SCALE = {"m": ("mm", 1e3)}
LIMIT_STYLE = {"color": "tab:red", "ls": "--", "lw": 1.2}
LIFT_STYLE = {"color": "tab:orange", "ls": ":", "lw": 1.4}
BEST_STYLE = {"marker": "*", "ms": 13, "color": "red", "mec": "white", "ls": "none"}
ROBUST_STYLE = {"marker": "D", "ms": 8, "color": "white", "mec": "black", "mew": 1.5, "ls": "none"}

CONDITION_COLUMNS = 4
"""Most condition columns of a heatmap (more conditions are grouped, each group showing its worst)."""

CONDITION_LINES = 6
"""Most condition lines of a curves panel (picked evenly, the first and last kept)."""


# -- labels --------------------------------------------------------------------------------------
def _metric_axis(result, metric: str):
    """(label, scale) of a metric: its unit, metres shown in mm."""
    unit = result.units.get(metric, "")
    shown, scale = _SCALE.get(unit, (unit, 1.0))
    return f"{metric.replace('_', ' ')} ({shown or '–'})", scale


def _name(name: str) -> str:
    return name.replace("_", " ").replace(ROAD, "road ")


def _var_label(result, name: str) -> str:
    return f"{_name(name)} ({result.units.get(name) or '–'})"


def _value(result, name: str, value: float) -> str:
    unit = result.units.get(name) or ""
    return f"{_name(name)} {value:.4g}" + (f" {unit}" if unit else "")


def _limits(result, metric: str):
    """(value, style, label) lines to draw on a metric's axis."""
    lines = []
    limit = result.spec.constraints.get(metric)
    if limit is not None:
        lines += [(value, LIMIT_STYLE, "limit") for value in (limit.lower, limit.upper) if value is not None]
    if metric == LIFT_OFF:
        lines.append((0.0, LIFT_STYLE, "wheel lift-off"))
    return lines


def _design_names(spec) -> list[str]:
    return [v.name for v in spec.variables if not v.name.startswith(ROAD)]


def _road_names(spec) -> list[str]:
    return [v.name for v in spec.variables if v.name.startswith(ROAD)]


def _title(result) -> str:
    spec, best = result.spec, result.best
    if not best:
        return f"{result.name}: no design has a finite {spec.best}" + (
            " within the limits" if spec.constraints else "")
    label, scale = _metric_axis(result, spec.best)
    unit = label[label.rfind("(") + 1:-1]
    names = _design_names(spec)
    roads = _road_names(spec)
    if not names:
        return (f"{result.name}: the config's design, worst {spec.best.replace('_', ' ')} "
                f"{scale * best[spec.best]:.4g} {unit} at " + ", ".join(_value(result, n, best[n]) for n in roads))
    at = ", ".join(f"{_name(n)} {best[n]:.5g}" for n in names)
    over = " over the worst condition" if roads else ""
    where = (" (worst at " + ", ".join(_value(result, n, best[n]) for n in roads) + ")") if roads else ""
    return (f"{result.name}: best {spec.best.replace('_', ' ')}{over} {scale * best[spec.best]:.4g} {unit} at {at}"
            + where + (" within the limits" if spec.constraints else "")
            + (" – a wheel lifts off" if best.get("wheel_lift_off") else ""))


# -- layout --------------------------------------------------------------------------------------
def _panels(rows: int, cols: int, width=3.3, height=2.5, left=0.95, right=0.3, gap_x=0.85,
            gap_y=0.95, bar=False, title: str = "", count: int | None = None, head: float = 0.3,
            bottom: float = 0.75, legend_rows: int = 1):
    """A figure of ``count`` (default rows × cols) axes in rows × cols with
    fixed margins in inches: room for the y labels (``left``, ``gap_x``),
    a panel title (``head``) and the x labels below (``gap_y``; the last
    row's and a figure legend of ``legend_rows`` rows: ``bottom``), the figure
    title (its wrapped lines) and, with ``bar``, a colour bar right of each panel. No
    layout engine, no overlapping labels. Returns (figure, axes, bar axes)."""
    import textwrap

    from matplotlib.figure import Figure
    count = rows * cols if count is None else count
    slot = 0.95 if bar else 0.0  # the colour bar, its ticks and its label
    W = left + cols * (width + slot) + (cols - 1) * gap_x + right
    lines = textwrap.wrap(title, max(30, int(W * 11))) if title else []
    top = 0.35 + 0.2 * len(lines) + head
    H = top + rows * height + (rows - 1) * gap_y + bottom + 0.2 * max(0, legend_rows - 1)
    fig = Figure(figsize=(W, H))
    axes, bars = [], []
    for k in range(count):
        r, c = divmod(k, cols)
        x0 = left + c * (width + slot + gap_x)
        y0 = H - top - (r + 1) * height - r * gap_y
        axes.append(fig.add_axes((x0 / W, y0 / H, width / W, height / H)))
        if bar:
            bars.append(fig.add_axes(((x0 + width + 0.1) / W, y0 / H, 0.14 / W, height / H)))
    if lines:
        fig.suptitle("\n".join(lines), fontsize=10, y=1 - 0.2 / H, va="top")
    return fig, axes, bars


# -- grid images ---------------------------------------------------------------------------------
def _geometric(values) -> bool:
    v = np.asarray(values, dtype=float)
    return len(v) >= 3 and (v > 0).all() and np.allclose(np.diff(np.log(v)), np.log(v[1] / v[0]))


def _index_ticks(values):
    """(positions in cell units, labels) of round values along a grid axis:
    every value for a short or unordered axis, else the nice values of its
    range (logarithmic for a geometric axis) placed by interpolation."""
    from matplotlib.ticker import LogLocator, MaxNLocator
    v = np.asarray(values, dtype=float)
    n = len(v)
    if n <= 5 or not (np.all(np.diff(v) > 0) or np.all(np.diff(v) < 0)):
        step = max(1, -(-n // 5))
        return list(range(0, n, step)), [f"{x:.4g}" for x in v[::step]]
    log = _geometric(v)
    lo, hi = min(v[0], v[-1]), max(v[0], v[-1])
    ticks = (LogLocator(subs=(1.0, 2.0, 5.0)) if log else MaxNLocator(4)).tick_values(lo, hi)
    ticks = ticks[(ticks >= lo - 1e-9 * abs(hi)) & (ticks <= hi + 1e-9 * abs(hi))]
    f = np.log if log else (lambda x: x)
    order = np.argsort(v)
    pos = np.interp(f(ticks), f(v[order]), np.arange(n)[order] if v[0] < v[-1] else np.arange(n)[::-1])
    return list(pos), [f"{x:.6g}" for x in ticks]


def _index_of(values, x) -> float:
    """Where ``x`` falls along a grid axis, in cell units."""
    v = np.asarray(values, dtype=float)
    f = np.log if _geometric(v) else (lambda a: a)
    order = np.argsort(v)
    return float(np.interp(f(x), f(v[order]), np.arange(len(v))[order]))


def _grid_panel(ax, Z, xvals, yvals, norm, cmap):
    """One image of Z (len(yvals) × len(xvals)) on axes whose ticks read the variables' values."""
    im = ax.imshow(Z, origin="lower", aspect="auto", interpolation="nearest", cmap=cmap, norm=norm,
                   extent=(-0.5, Z.shape[1] - 0.5, -0.5, Z.shape[0] - 0.5))
    for axis, values in ((ax.xaxis, xvals), (ax.yaxis, yvals)):
        pos, labels = _index_ticks(values)
        axis.set_ticks(pos, labels)
    return im


def _contours(ax, result, metric, Z, scale):
    """The limit and lift-off lines of a metric over a grid image (one contour each)."""
    finite = np.isfinite(Z)
    if finite.sum() <= 3 or min(Z.shape) < 2:
        return
    lo, hi = np.nanmin(Z), np.nanmax(Z)
    for value, style, _ in _limits(result, metric):
        if lo < scale * value < hi:
            ax.contour(Z, levels=[scale * value], colors=style["color"], linestyles=style["ls"], linewidths=2)


def _grid_layers(result):
    """The heatmap's data: (x values, y values, columns) with columns a list of
    (title, {metric: Z}, best-per-column position or None); the first design
    variable on y, the second on x."""
    spec, study = result.spec, result.conditions
    names = _design_names(spec)
    yv, xv = (next(v for v in spec.variables if v.name == n) for n in names)
    keep, strided = plot_rows(spec, result.points) if study is None or not study.variables else (None, None)
    if study is None or not study.variables:
        col = _column_getter(result, keep)
        yvals, xvals = strided[:2] if strided else (yv.values, xv.values)
        Z = {m: col(m).reshape(len(yvals), len(xvals)) for m in spec.metrics}
        return np.asarray(xvals), np.asarray(yvals), [("", Z, None)]
    A = result.aggregate(study.values)  # designs × levels × metrics
    ny, nx = len(yv.values), len(xv.values)
    groups = np.array_split(np.arange(len(study.levels)), min(CONDITION_COLUMNS, len(study.levels)))
    columns = []
    for group in groups:
        block = A[:, group]
        worst = np.where(np.isnan(block).any(axis=1), np.nan, block.max(axis=1))
        Z = {m: worst[:, j].reshape(ny, nx) for j, m in enumerate(spec.metrics)}
        best = study.per_condition[group[0]]["best"] if len(group) == 1 and len(study.scenarios) == 1 else None
        columns.append((_condition_title(result, study, group), Z, best))
    return np.asarray(xv.values), np.asarray(yv.values), columns


def _condition_title(result, study, group) -> str:
    parts = []
    for i, name in enumerate(study.variables):
        vals = study.levels[group, i]
        lo, hi = vals.min(), vals.max()
        unit = result.units.get(name) or ""
        parts.append(f"{_name(name)} {lo:.4g}" + (f"–{hi:.4g}" if hi > lo else "") + (f" {unit}" if unit else ""))
    return ", ".join(parts) + (" (worst)" if len(group) > 1 else "")


def heatmap(result):
    """Colour maps of every metric over the two design variables (one column per condition)."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    from matplotlib.ticker import MaxNLocator
    spec = result.spec
    xvals, yvals, columns = _grid_layers(result)
    conditioned = len(columns) > 1 or bool(columns[0][0])
    metrics = spec.metrics
    rows, cols = (len(metrics), len(columns)) if conditioned else (-(-len(metrics) // 3), min(3, len(metrics)))
    fig, axes, bars = _panels(rows, cols, width=3.0, height=2.5, bar=not conditioned,
                              gap_x=0.3 if conditioned else 0.45, right=1.2 if conditioned else 0.3,
                              title=_title(result), count=rows * cols if conditioned else len(metrics),
                              head=0.45 if conditioned else 0.3)
    cmap = colormaps["viridis"].with_extremes(bad="white")
    W = fig.get_figwidth()
    for i, metric in enumerate(metrics):
        label, scale = _metric_axis(result, metric)
        Zs = [scale * Z[metric] for _, Z, _ in columns]
        finite = np.concatenate([z[np.isfinite(z)] for z in Zs])
        norm = Normalize(*(finite.min(), finite.max()) if finite.size else (0, 1))
        for c, ((head, _, column_best), Z) in enumerate(zip(columns, Zs)):
            r, col = (i, c) if conditioned else divmod(i, cols)
            ax = axes[i * cols + c if conditioned else i]
            im = _heat_panel(ax, result, metric, Z, scale, xvals, yvals, norm, cmap, column_best, conditioned)
            ax.set_title((head + "\n" if head else "") + metric.replace("_", " ")
                         + (" (white: NaN)" if not np.isfinite(Z).all() else ""), fontsize=9)
            ax.tick_params(labelleft=col == 0, labelbottom=not conditioned or r == rows - 1)
            if col == 0:
                ax.set_ylabel(_var_label(result, _design_names(spec)[0]))
            if not conditioned or r == rows - 1:
                ax.set_xlabel(_var_label(result, _design_names(spec)[1]))
        if conditioned:  # one colour scale per metric: the bar right of the row
            end = axes[i * cols + cols - 1].get_position()
            cax = fig.add_axes((end.x1 + 0.1 / W, end.y0, 0.14 / W, end.height))
        else:
            cax = bars[i]
        fig.colorbar(im, cax=cax, label=label, ticks=MaxNLocator(5))
    _legend(fig, result, conditioned, per_condition=conditioned and any(best for _, _, best in columns))
    return fig


def _heat_panel(ax, result, metric, Z, scale, xvals, yvals, norm, cmap, column_best, conditioned):
    """One heatmap panel: the image, the limit contours, the best designs."""
    names = _design_names(result.spec)
    best = result.best
    im = _grid_panel(ax, Z, xvals, yvals, norm, cmap)
    _contours(ax, result, metric, Z, scale)
    if column_best:
        ax.plot(_index_of(xvals, column_best["design"][names[1]]), _index_of(yvals, column_best["design"][names[0]]),
                **BEST_STYLE, clip_on=False)
    if best:
        ax.plot(_index_of(xvals, best[names[1]]), _index_of(yvals, best[names[0]]),
                **(ROBUST_STYLE if conditioned else BEST_STYLE), clip_on=False)
    return im


def _legend(fig, result, conditioned: bool, per_condition: bool = False):
    """One legend for the figure: the best design markers and the limit lines."""
    from matplotlib.lines import Line2D
    handles = []
    if result.best:
        handles.append(Line2D([], [], **(ROBUST_STYLE if conditioned else BEST_STYLE),
                              label="best over the worst condition" if conditioned else "best design"))
    if per_condition:
        handles.append(Line2D([], [], **BEST_STYLE, label="best in this condition"))
    if result.spec.constraints:
        handles.append(Line2D([], [], **LIMIT_STYLE, label="limit"))
    if LIFT_OFF in result.spec.metrics:
        handles.append(Line2D([], [], **LIFT_STYLE, label="wheel lift-off (min tyre-load ratio 0)"))
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False,
                   bbox_to_anchor=(0.5, 0.0))


def _hlines(ax, result, metric, scale):
    for value, style, _ in _limits(result, metric):
        ax.axhline(scale * value, **style)


def _column_getter(result, keep):
    table = result.table if keep is None else result.table[keep]
    return lambda name: table[:, result.columns.index(name)]


def curves(result):
    """Metrics against one design variable (one line per condition and their
    worst), or each variable relative to its baseline (oat)."""
    spec, best = result.spec, result.best
    metrics = spec.metrics
    rows, cols = -(-len(metrics) // 3), min(3, len(metrics))
    study = result.conditions
    if spec.method == "oat":
        entries = len(spec.variables)
    elif study is not None and study.variables and _design_names(spec):
        entries = min(CONDITION_LINES, len(study.levels)) + 2
    else:
        entries = 2
    fig, axes, _ = _panels(rows, cols, width=3.6, height=2.6, title=_title(result), count=len(metrics),
                           legend_rows=-(-entries // 4))
    for ax, metric in zip(axes, metrics):
        label, scale = _metric_axis(result, metric)
        if spec.method == "oat":
            _oat_lines(ax, result, metric, scale)
        else:
            _condition_lines(ax, result, metric, scale)
        _hlines(ax, result, metric, scale)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=8, frameon=False)
    elif best and _design_names(spec):
        _legend(fig, result, False)
    return fig


def _oat_lines(ax, result, metric, scale):
    spec = result.spec
    col = _column_getter(result, None)
    y, start = scale * col(metric), 0
    for v in spec.variables:
        n = len(v.values)
        ax.plot(col(v.name)[start:start + n] / spec.baseline[v.name], y[start:start + n], "o-", ms=3,
                label=_name(v.name))
        start += n
    ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("parameter / baseline value (–)")


def _condition_lines(ax, result, metric, scale):
    """The metric against the grid's one design variable: one line per
    condition (at most :data:`CONDITION_LINES`), their worst dashed, the best starred."""
    spec, study, best = result.spec, result.conditions, result.best
    names = _design_names(spec)
    x_name = names[0] if names else spec.variables[0].name
    j = spec.metrics.index(metric)
    if study is None or not study.variables or not names:
        col = _column_getter(result, None)
        ax.plot(col(x_name), scale * col(metric), "o-", ms=3)
        if best and names:
            ax.plot(best[x_name], scale * best[metric], **BEST_STYLE)
        ax.set_xlabel(_var_label(result, x_name))
        if _geometric(np.unique(col(x_name))):
            _log_x(ax)
        return
    import matplotlib as mpl
    x = study.designs[:, 0]
    A = scale * result.aggregate(study.values)[:, :, j]
    picked = np.unique(np.round(np.linspace(0, len(study.levels) - 1,
                                            min(CONDITION_LINES, len(study.levels)))).astype(int))
    colors = mpl.colormaps["viridis"](np.linspace(0.0, 0.9, len(picked)))
    for color, c in zip(colors, picked):
        ax.plot(x, A[:, c], "-", color=color, lw=1.3, label=_condition_title(result, study, [c]))
    worst = np.where(np.isnan(A).any(axis=1), np.nan, A.max(axis=1))
    ax.plot(x, worst, "k--", lw=1.6, label="worst condition")
    if best:
        ax.plot(best[x_name], scale * best[metric], **ROBUST_STYLE, label="best over the worst condition")
    ax.set_xlabel(_var_label(result, x_name))
    if _geometric(np.unique(x)):
        _log_x(ax)


def _log_x(ax):
    """A logarithmic x axis labelled at 1, 2, 5 × 10^k in plain numbers (no minor labels)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def scatter(result, max_points: int = 5000):
    """Each metric (rows) against each variable (columns), at most
    ``max_points`` designs (a seeded sample), coloured by the first condition
    variable; the best starred."""
    from matplotlib.ticker import MaxNLocator
    spec, best = result.spec, result.best
    keep, _ = plot_rows(spec, result.points)
    col = _column_getter(result, keep)
    n = len(col(spec.variables[0].name))
    pick = slice(None) if n <= max_points else np.random.default_rng(0).choice(n, max_points, replace=False)
    roads = _road_names(spec)
    nm, nv = len(spec.metrics), len(spec.variables)
    fig, axes, _ = _panels(nm, nv, width=2.7, height=2.0, gap_x=0.65, gap_y=0.55, right=1.1 if roads else 0.3,
                           title=_title(result))
    color = col(roads[0])[pick] if roads else None
    marker = ROBUST_STYLE if roads else BEST_STYLE
    for i, metric in enumerate(spec.metrics):
        label, scale = _metric_axis(result, metric)
        y = scale * col(metric)[pick]
        for j, v in enumerate(spec.variables):
            ax = axes[i * nv + j]
            points = ax.scatter(col(v.name)[pick], y, s=2, alpha=0.5, linewidths=0, rasterized=True,
                                **({"c": color, "cmap": "viridis"} if roads else {"color": "tab:blue"}))
            if best:
                ax.plot(best[v.name], scale * best[metric], **marker)
            _hlines(ax, result, metric, scale)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            if i == nm - 1:
                ax.set_xlabel(_var_label(result, v.name))
            else:
                ax.tick_params(labelbottom=False)
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
    if roads:
        last = axes[nv - 1].get_position()
        W = fig.get_figwidth()
        cax = fig.add_axes((last.x1 + 0.15 / W, axes[-1].get_position().y0, 0.14 / W, last.y1 - axes[-1].get_position().y0))
        fig.colorbar(points, cax=cax, label=_var_label(result, roads[0]))
    _legend(fig, result, bool(roads))
    return fig


def conditions_figure(result):
    """Each metric against the condition: the best design of each condition
    (at most :data:`CONDITION_LINES` of them; with scenarios, the best of
    the scenario aggregate) and the best over the worst condition, each over
    every condition."""
    spec, study = result.spec, result.conditions
    A = result.aggregate(study.values)  # designs × levels × metrics
    one = len(study.variables) == 1
    x = study.levels[:, 0] if one else np.arange(len(study.levels))
    chosen, labels = _level_bests(result, A)
    robust = _design_index(study, study.robust["design"]) if study.robust else None
    metrics = spec.metrics
    rows, cols = -(-len(metrics) // 3), min(3, len(metrics))
    fig, axes, _ = _panels(rows, cols, width=3.6, height=2.6, count=len(metrics), gap_y=0.95 if one else 1.5,
                           bottom=0.75 if one else 1.45, legend_rows=-(-(len(chosen) + 1) // 3),
                           title=f"{result.name}: designs over the conditions ({study.source} values"
                                 + (f", {spec.aggregate} over the scenarios" if len(study.scenarios) > 1 else "") + ")")
    import matplotlib as mpl
    colors = mpl.colormaps["viridis"](np.linspace(0.0, 0.9, max(1, len(chosen))))
    for ax, metric in zip(axes, metrics):
        label, scale = _metric_axis(result, metric)
        j = metrics.index(metric)
        for color, d, text in zip(colors, chosen, labels):
            ax.plot(x, scale * A[d, :, j], "o-", ms=3, color=color, lw=1.2, label=text)
        if robust is not None:
            ax.plot(x, scale * A[robust, :, j], "k--", lw=2, label="best over the worst condition")
        _hlines(ax, result, metric, scale)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if one:
            ax.set_xlabel(_var_label(result, study.variables[0]))
        else:
            ax.set_xticks(x, ["/".join(f"{v:.3g}" for v in level) for level in study.levels], rotation=60,
                          ha="right", fontsize=7)
            ax.set_xlabel(" / ".join(_var_label(result, n) for n in study.variables), fontsize=8)
    handles, texts = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, texts, loc="lower center", ncol=min(3, len(texts)), fontsize=8, frameon=False)
    return fig


def _level_bests(result, A):
    """(design indices, labels) of the best design at each level (of the scenario
    aggregate, feasible in every scenario), each design once, at most :data:`CONDITION_LINES`."""
    spec, study = result.spec, result.conditions
    j = spec.metrics.index(spec.best)
    feasible = study.feasible.all(axis=0)
    chosen, labels = [], []
    for c in range(len(study.levels)):
        score = np.where(feasible[:, c] & np.isfinite(A[:, c, j]), A[:, c, j], np.inf)
        d = int(np.argmin(score))
        if np.isfinite(score[d]) and d not in chosen:
            chosen.append(d)
            labels.append(f"best at {_condition_title(result, study, [c])}")
    step = max(1, -(-len(chosen) // CONDITION_LINES))
    return chosen[::step], labels[::step]


def _design_index(study, design: dict) -> int:
    target = np.array([design[n] for n in study.design_variables])
    return int(np.argmin(np.abs(study.designs - target).sum(axis=1))) if len(target) else 0


def tornado(result):
    """Horizontal bars of d ln(metric)/d ln(parameter), every metric in one chart
    (a group of bars per parameter, the most influential on top)."""
    spec, sens = result.spec, result.sensitivity_columns
    params = list(dict.fromkeys(sens["parameter"]))
    metrics = spec.metrics
    S = np.array([[sens["sensitivity"][(sens["parameter"] == p) & (sens["metric"] == m)][0] for m in metrics]
                  for p in params])
    order = np.argsort(np.nan_to_num(np.abs(S), nan=-1.0).max(axis=1), kind="stable")  # largest last: on top
    params, S = [params[i] for i in order], S[order]
    longest = max(len(_name(p)) for p in params)
    fig, (ax,), _ = _panels(1, 1, width=6.0, height=0.3 + 0.2 * len(params) * len(metrics),
                            left=0.3 + 0.075 * longest, title=f"{result.name}: normalised sensitivity at the baseline",
                            head=0.05, legend_rows=-(-len(metrics) // 4))
    height = 0.8 / len(metrics)
    import matplotlib as mpl
    colors = mpl.colormaps["tab10"](np.arange(len(metrics)) % 10)
    for k, metric in enumerate(metrics):  # the first metric on top of each group
        y = np.arange(len(params)) + 0.4 - (k + 0.5) * height
        values = S[:, k]
        ax.barh(y, np.nan_to_num(values), height * 0.9, color=colors[k], label=metric.replace("_", " "))
        for yy, v in zip(y, values):
            ax.text(np.nan_to_num(v), yy, " n/a " if np.isnan(v) else f" {v:+.3g} ", va="center", fontsize=7,
                    ha="right" if v < 0 else "left")
    finite = np.nan_to_num(S)
    lo, hi = min(0.0, finite.min(initial=0.0)), max(0.0, finite.max(initial=0.0))
    pad = 0.25 * max(hi - lo, 1e-12)
    ax.set_xlim(lo - (pad if lo < 0 else 0.0), hi + (pad if hi > 0 or lo == 0 else 0.0))
    ax.set_yticks(np.arange(len(params)), [_name(p) for p in params])
    ax.set_ylim(-0.5, len(params) - 0.5)
    for y in np.arange(len(params) - 1) + 0.5:
        ax.axhline(y, color="0.85", lw=0.8)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("d ln(metric) / d ln(parameter) (–): +0.5 = +0.5 % per +1 % of the parameter")
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=min(4, len(metrics)), fontsize=8,
               frameon=False)
    return fig


def sobol(result):
    """S1 and ST with 95 % confidence intervals, one panel per metric (parameters on the y axis)."""
    spec, table = result.spec, result.sobol_columns
    params = list(dict.fromkeys(table["parameter"]))
    longest = max(len(_name(p)) for p in params)
    metrics = spec.metrics
    rows, cols = -(-len(metrics) // 3), min(3, len(metrics))
    fig, axes, _ = _panels(rows, cols, width=2.8, height=0.5 + 0.35 * len(params), left=0.3 + 0.075 * longest,
                           gap_x=0.4 + 0.075 * longest, gap_y=0.9, count=len(metrics),
                           title=f"{result.name}: Sobol indices, {spec.samples} base samples (95 % intervals)")
    y = np.arange(len(params))
    for ax, metric in zip(axes, metrics):
        mask = table["metric"] == metric
        ax.barh(y - 0.2, table["S1"][mask], 0.4, xerr=table["S1_conf"][mask], capsize=2, label="first order S1")
        ax.barh(y + 0.2, table["ST"][mask], 0.4, xerr=table["ST_conf"][mask], capsize=2, label="total ST")
        ax.set_yticks(y, [_name(p) for p in params])
        ax.invert_yaxis()
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlabel("Sobol index (–)")
        ax.set_title(metric.replace("_", " "), fontsize=10)
        if np.isnan(table["S1"][mask]).all():
            ax.text(0.5, 0.5, "n/a: NaN for some designs\n(e.g. not settled)", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    return fig


def figures(result) -> dict:
    """The figures that fit the plan: name (the PNG's stem) -> Figure."""
    spec = result.spec
    d = len(_design_names(spec))
    roads = _road_names(spec)
    if spec.method == "grid" and d == 2:
        figs = {"heatmap": heatmap(result)}
    elif spec.method == "oat" or (spec.method == "grid" and (d == 1 or (d == 0 and len(roads) == 1))):
        figs = {"curves": curves(result)}
    else:
        figs = {"scatter": scatter(result)}
    if d and roads and result.conditions is not None and result.conditions.robust is not None:
        figs["conditions"] = conditions_figure(result)
    figs["tornado"] = tornado(result)
    if result.sobol_columns is not None:
        figs["sobol"] = sobol(result)
    return figs


def save(fig, path, dpi: int = 100):
    """A figure to PNG, atomically (``susopt.output.folder.atomic``); zlib level 1: a
    slightly larger file, encoded several times faster."""
    with io.atomic(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})
    return path


PLOT_ROWS = 40_000
"""At most this many designs are drawn (a strided sub-grid or a random sample)."""


def plot_rows(spec, points: int):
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

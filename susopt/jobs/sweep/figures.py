"""Figures of a sweep: heatmaps, curves, scatter, tornado and Sobol charts.

Every function takes a :class:`susopt.jobs.sweep.run.SweepResult` and returns a
``matplotlib.figure.Figure`` (no pyplot, no backend chosen: usable in scripts,
notebooks and the headless CLI alike). Sweeps of more than
``susopt.jobs.sweep.run.PLOT_ROWS`` designs are drawn from a strided sub-grid (grid) or
a random sample (lhs, sobol) of the rows; the best design is always the true one.

- ``heatmap`` (grid over two variables): one panel per metric, colour map
  with contour lines, the [sweep.constraints] limit as a red dashed contour,
  wheel lift-off (tyre-load ratio 1) as a dotted one, the best design starred;
  log-spaced variables on log axes.
- ``curves`` (one variable, or method oat): each metric against the variable
  (oat: against value / baseline, one line per variable), limits as lines.
- ``scatter`` (lhs, sobol, grids over three or more variables): each metric
  against each variable, limits as lines.
- ``tornado``: normalised sensitivities d ln(metric)/d ln(parameter) at the
  baseline, one panel per metric, largest bar on top.
- ``sobol`` (method sobol): first-order and total indices with their 95 %
  confidence intervals.
"""

from __future__ import annotations

import numpy as np

from ...metrics.registry import LIFT_OFF
from ...output import folder as io

_SCALE = {"m": ("mm", 1e3)}
LIMIT_STYLE = {"color": "tab:red", "ls": "--", "lw": 1.2}
LIFT_STYLE = {"color": "tab:orange", "ls": ":", "lw": 1.4}


def _metric_axis(result, metric: str):
    """(label, scale) of a metric: its unit, metres shown in mm."""
    unit = result.units.get(metric, "")
    shown, scale = _SCALE.get(unit, (unit, 1.0))
    return f"{metric.replace('_', ' ')} ({shown or '–'})", scale


def _var_label(result, name: str) -> str:
    return f"{name.replace('_', ' ')} ({result.units.get(name) or '–'})"


def _limits(result, metric: str):
    """(value, style, label) lines to draw on a metric's axis."""
    lines = []
    limit = result.spec.constraints.get(metric)
    if limit is not None:
        lines += [(value, LIMIT_STYLE, "limit") for value in (limit.lower, limit.upper) if value is not None]
    if metric == LIFT_OFF:
        lines.append((0.0, LIFT_STYLE, "wheel lift-off"))
    return lines


def _figure(n: int, cols: int = 3, width: float = 4.6, height: float = 3.8, left: float = 0.95):
    """A figure of n panels in rows of ``cols``, with fixed margins (in inches:
    ``left`` for the y labels, room for the title; ``tight_layout`` measured
    every tick label and took a third of a sweep's plotting time)."""
    from matplotlib.figure import Figure
    cols = min(n, cols)
    rows = -(-n // cols)
    W, H = (width + left - 0.95) * cols, height * rows
    fig = Figure(figsize=(W, H))
    fig.subplots_adjust(left=left / W, right=1 - 0.25 / W, bottom=0.65 / H, top=1 - 0.8 / H,
                        wspace=(left + 0.25) * cols / (W - (left + 0.25) * cols), hspace=1.0 * rows / H)
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _suptitle(fig, text: str, fontsize: int = 10):
    """A figure title wrapped to the figure's width (about 12 characters per inch at 10 pt)."""
    import textwrap
    width = max(20, int(fig.get_figwidth() * 12 * 10 / fontsize))
    fig.suptitle("\n".join(textwrap.wrap(text, width)), fontsize=fontsize)


def _title(result) -> str:
    spec, best = result.spec, result.best
    if not best:
        return f"{result.name}: no design has a finite {spec.best}" + (
            " within the limits" if spec.constraints else "")
    label, scale = _metric_axis(result, spec.best)
    unit = label[label.rfind("(") + 1:-1]
    at = ", ".join(f"{v.name.replace('_', ' ')} {best[v.name]:.5g}" for v in spec.variables)
    return (f"{result.name}: best {spec.best.replace('_', ' ')} {scale * best[spec.best]:.4g} {unit} at {at}"
            + (" (within the limits)" if spec.constraints else "")
            + (" – a wheel lifts off" if best.get("wheel_lift_off") else ""))


def _geometric(values) -> bool:
    v = np.asarray(values, dtype=float)
    return len(v) >= 3 and (v > 0).all() and np.allclose(np.diff(np.log(v)), np.log(v[1] / v[0]))


def _edges(values, log: bool) -> np.ndarray:
    """Cell edges around grid values: midpoints (geometric on a log axis)."""
    v = np.log(np.asarray(values, dtype=float)) if log else np.asarray(values, dtype=float)
    if len(v) == 1:
        e = np.array([v[0] - 0.5, v[0] + 0.5]) if not log else np.array([v[0] - 0.1, v[0] + 0.1])
    else:
        mid = 0.5 * (v[1:] + v[:-1])
        e = np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])
    return np.exp(e) if log else e


def _rows(result):
    """(column getter over the plotted rows, grid axes or None)."""
    keep, axes = plot_rows(result.spec, result.points)
    table = result.table if keep is None else result.table[keep]
    return (lambda name: table[:, result.columns.index(name)]), axes


def heatmap(result):
    """Colour maps of every metric over the two grid variables."""
    spec, best = result.spec, result.best
    col, axes_values = _rows(result)
    xv, yv = spec.variables[1], spec.variables[0]  # rows vary slowest: first variable on y
    yvals, xvals = axes_values or [yv.values, xv.values]
    fig, axes = _figure(len(spec.metrics))
    for ax, metric in zip(axes, spec.metrics):
        label, scale = _metric_axis(result, metric)
        Z = scale * col(metric).reshape(len(yvals), len(xvals))
        xlog, ylog = _geometric(xvals), _geometric(yvals)
        mesh = ax.pcolormesh(_edges(xvals, xlog), _edges(yvals, ylog), Z, shading="flat", cmap="viridis")
        if xlog:
            ax.set_xscale("log")
        if ylog:
            ax.set_yscale("log")
        finite = np.isfinite(Z)
        contourable = finite.sum() > 3 and min(Z.shape) > 1
        if contourable and np.nanmax(Z) > np.nanmin(Z):
            cs = ax.contour(xvals, yvals, Z, levels=8, colors="white", linewidths=0.7)
            ax.clabel(cs, fontsize=7, fmt="%.3g")
        for value, style, text in _limits(result, metric):
            if contourable and np.nanmin(Z) < scale * value < np.nanmax(Z):
                ax.contour(xvals, yvals, Z, levels=[scale * value], colors=style["color"],
                           linestyles=style["ls"], linewidths=2)
                ax.plot([], [], **style, label=f"{text} {scale * value:.3g}")
        fig.colorbar(mesh, ax=ax, label=label)
        if best:
            ax.plot(best[xv.name], best[yv.name], marker="*", ms=15, color="red", mec="white", ls="none",
                    label=f"best {spec.best.replace('_', ' ')}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7)
        ax.set_xlabel(_var_label(result, xv.name))
        ax.set_ylabel(_var_label(result, yv.name))
        blank = " (white: NaN, not settled)" if not finite.all() else ""
        ax.set_title(metric.replace("_", " ") + blank, fontsize=10)
    _suptitle(fig, _title(result))
    return fig


def _hlines(ax, result, metric, scale):
    for value, style, text in _limits(result, metric):
        ax.axhline(scale * value, **style, label=f"{text} {scale * value:.3g}")


def curves(result):
    """Metrics against one variable (grid) or each variable relative to its
    baseline (oat)."""
    spec, best = result.spec, result.best
    col, _ = _rows(result)
    fig, axes = _figure(len(spec.metrics))
    oat = spec.method == "oat"
    for ax, metric in zip(axes, spec.metrics):
        label, scale = _metric_axis(result, metric)
        y = scale * col(metric)
        if oat:
            start = 0
            for v in spec.variables:
                n = len(v.values)
                ax.plot(col(v.name)[start:start + n] / spec.baseline[v.name], y[start:start + n], "o-", ms=3,
                        label=v.name.replace("_", " "))
                start += n
            ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
            ax.set_xlabel("parameter / baseline value (–)")
        else:
            v = spec.variables[0]
            ax.plot(col(v.name), y, "o-", ms=3)
            if best:
                ax.plot(best[v.name], scale * best[metric], "r*", ms=12, label=f"best {spec.best.replace('_', ' ')}")
            ax.set_xlabel(_var_label(result, v.name))
        _hlines(ax, result, metric, scale)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    _suptitle(fig, _title(result))
    return fig


def scatter(result, max_points: int = 5000):
    """Each metric (rows) against each variable (columns), at most
    ``max_points`` designs (a seeded sample), the best starred."""
    from matplotlib.ticker import MaxNLocator
    spec, best = result.spec, result.best
    col, _ = _rows(result)
    n = len(col(spec.variables[0].name))
    pick = slice(None) if n <= max_points else np.random.default_rng(0).choice(n, max_points, replace=False)
    nm, nv = len(spec.metrics), len(spec.variables)
    fig, axes = _figure(nm * nv, cols=nv, width=3.4, height=2.6)
    for i, metric in enumerate(spec.metrics):
        label, scale = _metric_axis(result, metric)
        y = scale * col(metric)[pick]
        for j, v in enumerate(spec.variables):
            ax = axes[i * nv + j]
            ax.plot(col(v.name)[pick], y, ".", ms=2, alpha=0.4, rasterized=True)
            if best:
                ax.plot(best[v.name], scale * best[metric], "r*", ms=10)
            _hlines(ax, result, metric, scale)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            if i == nm - 1:
                ax.set_xlabel(_var_label(result, v.name))
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
    _suptitle(fig, _title(result))
    return fig


def tornado(result):
    """Horizontal bars of d ln(metric)/d ln(parameter), one panel per metric."""
    spec, sens = result.spec, result.sensitivity_columns
    longest = max((len(p) for p in sens["parameter"]), default=8)
    fig, axes = _figure(len(spec.metrics), left=max(0.95, 0.3 + 0.075 * longest))  # 10 pt: ~0.075 in per letter
    for ax, metric in zip(axes, spec.metrics):
        mask = sens["metric"] == metric
        names, values = sens["parameter"][mask], sens["sensitivity"][mask]
        order = np.argsort(np.where(np.isnan(values), -1.0, np.abs(values)), kind="stable")
        names, values = names[order], values[order]
        colors = ["tab:red" if v > 0 else "tab:blue" for v in np.nan_to_num(values)]
        ax.barh([p.replace("_", " ") for p in names], np.nan_to_num(values), color=colors)
        for y, v in enumerate(values):  # the value beyond the end of its bar
            ax.text(np.nan_to_num(v), y, " n/a " if np.isnan(v) else f" {v:+.3g} ", va="center", fontsize=8,
                    ha="right" if v < 0 else "left")
        finite = np.nan_to_num(values)
        lo, hi = min(0.0, finite.min(initial=0.0)), max(0.0, finite.max(initial=0.0))
        pad = 0.3 * max(hi - lo, 1e-12)
        ax.set_xlim(lo - (pad if lo < 0 else 0.0), hi + (pad if hi > 0 or lo == 0 else 0.0))
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("d ln(metric) / d ln(parameter) (–)")
        ax.set_title(metric.replace("_", " "), fontsize=10)
    _suptitle(fig, f"{result.name}: normalised sensitivity at the baseline (red: the metric grows with the "
              "parameter)")
    return fig


def sobol(result):
    """S1 and ST with 95 % confidence intervals, one panel per metric."""
    spec, table = result.spec, result.sobol_columns
    fig, axes = _figure(len(spec.metrics))
    for ax, metric in zip(axes, spec.metrics):
        mask = table["metric"] == metric
        x = np.arange(int(mask.sum()))
        ax.bar(x - 0.2, table["S1"][mask], 0.4, yerr=table["S1_conf"][mask], capsize=3, label="first order S1")
        ax.bar(x + 0.2, table["ST"][mask], 0.4, yerr=table["ST_conf"][mask], capsize=3, label="total ST")
        ax.set_xticks(x, [p.replace("_", " ") for p in table["parameter"][mask]], rotation=20, fontsize=8)
        ax.set_ylabel("Sobol index (–)")
        ax.set_title(metric.replace("_", " "), fontsize=10)
        ax.axhline(0, color="k", lw=0.6)
        if np.isnan(table["S1"][mask]).all():
            ax.text(0.5, 0.5, "n/a: the metric is NaN for some designs\n(e.g. not settled in the horizon)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=9)
        ax.legend(fontsize=7)
    _suptitle(fig, f"{result.name}: Sobol indices, {spec.samples} base samples (95 % intervals)")
    return fig


def figures(result) -> dict:
    """The figures that fit the plan: name (the PNG's stem) -> Figure."""
    spec = result.spec
    d = len(spec.variables)
    if spec.method == "grid" and d == 2:
        figs = {"heatmap": heatmap(result)}
    elif spec.method == "oat" or (spec.method == "grid" and d == 1):
        figs = {"curves": curves(result)}
    else:
        figs = {"scatter": scatter(result)}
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

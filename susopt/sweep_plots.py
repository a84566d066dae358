"""Figures of a sweep: heatmaps, curves, scatter, tornado and Sobol charts.

Sweeps of more than ``susopt.sweeps.PLOT_ROWS`` designs are drawn from a strided
sub-grid (grid) or a random sample (lhs, sobol) of the rows.

- ``heatmap.png`` (grid over two variables): one panel per metric, colour map
  with contour lines, the best design (smallest ``best`` metric) starred;
  log-spaced variables on log axes.
- ``curves.png`` (one variable, or method oat): each metric against the
  variable (oat: against value / baseline, one line per variable), best marked.
- ``scatter.png`` (lhs, sobol, grids over three or more variables): each metric
  against each variable.
- ``tornado.png``: normalised sensitivities d ln(metric)/d ln(parameter) at the
  baseline, one panel per metric, largest bar on top.
- ``sobol.png`` (method sobol): first-order and total indices with their 95 %
  confidence intervals.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from . import io

_SCALE = {"m": ("mm", 1e3)}


def _metric_axis(metric: str):
    """(label, scale) of a metric: unit from the metric registry, metres shown in mm."""
    from .metrics import unit as metric_unit
    unit = metric_unit(metric)
    shown, scale = _SCALE.get(unit, (unit, 1.0))
    return f"{metric.replace('_', ' ')} ({shown})", scale


def _var_label(model, name: str) -> str:
    return f"{name.replace('_', ' ')} ({model.param(name).unit})"


def _grid(n: int):
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.8 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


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


def heatmap(frame, spec, model, best: dict):
    """Colour maps of every metric over the two grid variables."""
    xv, yv = spec.variables[1], spec.variables[0]  # rows vary slowest: first variable on y
    yvals, xvals = frame.attrs.get("grid_axes", [yv.values, xv.values])  # strided for huge grids
    fig, axes = _grid(len(spec.metrics))
    for ax, metric in zip(axes, spec.metrics):
        label, scale = _metric_axis(metric)
        Z = scale * frame[metric].to_numpy().reshape(len(yvals), len(xvals))
        xlog, ylog = _geometric(xvals), _geometric(yvals)
        mesh = ax.pcolormesh(_edges(xvals, xlog), _edges(yvals, ylog), Z, shading="flat", cmap="viridis")
        if xlog:
            ax.set_xscale("log")
        if ylog:
            ax.set_yscale("log")
        finite = np.isfinite(Z)
        if finite.sum() > 3 and np.nanmax(Z) > np.nanmin(Z) and min(Z.shape) > 1:
            cs = ax.contour(xvals, yvals, Z, levels=8, colors="white", linewidths=0.7)
            ax.clabel(cs, fontsize=7, fmt="%.3g")
        fig.colorbar(mesh, ax=ax, label=label)
        if best:
            ax.plot(best[xv.name], best[yv.name], marker="*", ms=15, color="red", mec="white",
                    label=f"min {spec.best.replace('_', ' ')}")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_xlabel(_var_label(model, xv.name))
        ax.set_ylabel(_var_label(model, yv.name))
        blank = " (white: not settled in the horizon)" if not finite.all() else ""
        ax.set_title(metric.replace("_", " ") + blank, fontsize=10)
    fig.tight_layout()
    return fig


def curves(frame, spec, model, best: dict):
    """Metrics against one variable (grid) or each variable relative to its
    baseline (oat)."""
    fig, axes = _grid(len(spec.metrics))
    oat = spec.method == "oat"
    for ax, metric in zip(axes, spec.metrics):
        label, scale = _metric_axis(metric)
        if oat:
            start = 0
            for v in spec.variables:
                n = len(v.values)
                block = frame.iloc[start:start + n]
                ax.plot(block[v.name] / spec.baseline[v.name], scale * block[metric], "o-", ms=3,
                        label=v.name.replace("_", " "))
                start += n
            ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
            ax.set_xlabel("parameter / baseline value (–)")
            ax.legend(fontsize=7)
        else:
            v = spec.variables[0]
            ax.plot(frame[v.name], scale * frame[metric], "o-", ms=3)
            if best:
                ax.plot(best[v.name], scale * best[metric], "r*", ms=12,
                        label=f"min {spec.best.replace('_', ' ')}")
                ax.legend(fontsize=7)
            ax.set_xlabel(_var_label(model, v.name))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def scatter(frame, spec, model, best: dict, max_points: int = 20000):
    """Each metric (rows) against each variable (columns), a sample of at
    most ``max_points`` designs."""
    sample = frame if len(frame) <= max_points else frame.sample(max_points, random_state=0)
    nm, nv = len(spec.metrics), len(spec.variables)
    fig, axes = plt.subplots(nm, nv, figsize=(3.4 * nv, 2.6 * nm), squeeze=False)
    for i, metric in enumerate(spec.metrics):
        label, scale = _metric_axis(metric)
        for j, v in enumerate(spec.variables):
            ax = axes[i, j]
            ax.plot(sample[v.name], scale * sample[metric], ".", ms=2, alpha=0.4)
            if best:
                ax.plot(best[v.name], scale * best[metric], "r*", ms=10)
            if i == nm - 1:
                ax.set_xlabel(_var_label(model, v.name))
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
    fig.tight_layout()
    return fig


def tornado(sens, spec):
    """Horizontal bars of d ln(metric)/d ln(parameter), one panel per metric."""
    fig, axes = _grid(len(spec.metrics))
    for ax, metric in zip(axes, spec.metrics):
        part = sens[sens["metric"] == metric].copy()
        part["size"] = part["sensitivity"].abs().fillna(-1)
        part = part.sort_values("size")
        values = part["sensitivity"].to_numpy()
        colors = ["tab:red" if v > 0 else "tab:blue" for v in np.nan_to_num(values)]
        ax.barh([p.replace("_", " ") for p in part["parameter"]], np.nan_to_num(values), color=colors)
        for y, v in enumerate(values):
            ax.text(0, y, " n/a" if np.isnan(v) else f" {v:+.3g}", va="center", fontsize=8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("d ln(metric) / d ln(parameter) (–)")
        ax.set_title(metric.replace("_", " "), fontsize=10)
    fig.suptitle("normalised sensitivity at the baseline (red: metric grows with the parameter)", fontsize=10)
    fig.tight_layout()
    return fig


def sobol_chart(sobol, spec):
    """S1 and ST with 95 % confidence intervals, one panel per metric."""
    fig, axes = _grid(len(spec.metrics))
    for ax, metric in zip(axes, spec.metrics):
        part = sobol[sobol["metric"] == metric]
        x = np.arange(len(part))
        ax.bar(x - 0.2, part["S1"], 0.4, yerr=part["S1_conf"], capsize=3, label="first order S1")
        ax.bar(x + 0.2, part["ST"], 0.4, yerr=part["ST_conf"], capsize=3, label="total ST")
        ax.set_xticks(x, [p.replace("_", " ") for p in part["parameter"]], rotation=20, fontsize=8)
        ax.set_ylabel("Sobol index (–)")
        ax.set_title(metric.replace("_", " "), fontsize=10)
        ax.axhline(0, color="k", lw=0.6)
        if part["S1"].isna().all():
            ax.text(0.5, 0.5, "n/a: the metric is NaN for some designs\n(e.g. not settled in the horizon)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def all_plots(frame, spec, model, sens, sobol, best, out) -> list:
    """Write the figures that fit the plan into ``out``; returns their paths."""
    paths = []
    d = len(spec.variables)
    if spec.method == "grid" and d == 2:
        paths.append(io.save_figure(heatmap(frame, spec, model, best), out / "heatmap.png"))
    elif spec.method == "oat" or (spec.method == "grid" and d == 1):
        paths.append(io.save_figure(curves(frame, spec, model, best), out / "curves.png"))
    else:
        paths.append(io.save_figure(scatter(frame, spec, model, best), out / "scatter.png"))
    paths.append(io.save_figure(tornado(sens, spec), out / "tornado.png"))
    if sobol is not None:
        paths.append(io.save_figure(sobol_chart(sobol, spec), out / "sobol.png"))
    return paths

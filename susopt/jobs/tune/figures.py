"""The figures of ``susopt tune``: baseline against tuned (per scenario), the Pareto front."""

from __future__ import annotations

import numpy as np

from ...metrics import registry as _metrics
from ...output import plots
from . import nlp as _nlp

TITLE_WIDTH = 100
"""Characters per line of a figure title's list of metrics (it wraps between items)."""


def _title(result) -> str:
    """Tuned variables, the objective baseline -> tuned and each limited metric."""
    def number(key, value):
        unit = result.units.get(key, "")
        return f"{value:.4g} {unit}".rstrip() if unit not in ("–", "") else f"{value:.4g}"

    design = ", ".join(f"{k} = {number(k, v)}" for k, v in result.variables.items())
    what = (f"objective ({result.figure_options['aggregate']} of {len(result.scenarios)} scenarios)"
            if result.scenarios else "objective")
    parts = [f"{what} {result.objective['baseline']:.4g} → {result.objective['tuned']:.4g}"]
    for m in result.figure_options["objective"]:
        parts.append(f"{m.replace('_', ' ')} {number(m, result.baseline[m])} → {number(m, result.tuned[m])}")
    for m, c in result.constraints.items():
        bounds = [f"{word} {number(m, c[key])}" for word, key in (("lower limit", "lower_limit"), ("limit", "limit"))
                  if key in c]
        parts.append(f"{m.replace('_', ' ')} {number(m, c['value'])} ({', '.join(bounds)})")
    lines = [parts[0]]
    for part in parts[1:]:  # wrapped between parts, so a long list does not widen the figure
        if len(lines[-1]) + len(part) > TITLE_WIDTH:
            lines[-1] += ";"
            lines.append(part)
        else:
            lines[-1] += f"; {part}"
    return f"{result.status}: {design}\n" + "\n".join(lines)


def _limit_lines(ax, role, limits):
    """The limits of the peak (epigraph) metrics of ``role``, dotted where
    the output reaches them (± limit for a peak of abs(y), −limit for the
    compression side, the lower limit of a minimum…)."""
    unit, scale = plots.UNITS[role]
    for m, limit in limits.items():
        if _nlp.PEAK.get(m) == role:
            form = _metrics.REGISTRY[m].formula
            bound = limit.upper if form.sign > 0 else form.sign * limit.lower
            for i, level in enumerate(form.of.levels(bound)):
                ax.axhline(scale * level, color="tab:red", ls=":", lw=1.2,
                           label=f"limit: {m.replace('_', ' ')}" if i == 0 else None)


def scenario_figure(result):
    """One column per scenario, one row per output role: baseline (solid)
    against tuned (dashed), the scenario's road and its limits."""
    import matplotlib.pyplot as plt

    options, names = result.figure_options, list(result.scenarios)
    first = next(iter(result.trajectories.values()))
    model = first.model
    roles = [r for r in ("displacement", "acceleration", "seat_acceleration", "travel", "tire_load_ratio")
             if r in model.roles]
    fig, axes = plt.subplots(len(roles), len(names), figsize=(5.2 * len(names), 2.3 * len(roles) + 1.0),
                             sharex=True, squeeze=False)
    for j, name in enumerate(names):
        for i, role in enumerate(roles):
            ax, (unit, scale) = axes[i, j], plots.UNITS[role]
            for k, label in enumerate(("baseline", "tuned")):
                traj = result.trajectories[f"{name}: {label}"]
                for out in model.roles[role]:
                    ax.plot(traj.t, scale * traj.output(out), "-" if k == 0 else "--", lw=1.3,
                            label=f"{label}: {plots.pretty(out)}")
            if role == "displacement":
                traj = result.trajectories[f"{name}: baseline"]
                for c in plots.road_channels(model)[:1]:
                    ax.plot(traj.t, 1e3 * traj.W[model.disturbances.index(c)], color="0.55", lw=1, label="road")
            _limit_lines(ax, role, options["scenario_limits"][name])
            ax.set_ylabel(f"{plots.TITLES[role]} [{unit}]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6, loc="upper right")
        j_s = result.scenarios[name]["objective"]
        axes[0, j].set_title(f"scenario {name}: objective {j_s['baseline']:.4g} → {j_s['tuned']:.4g}", fontsize=9)
        axes[-1, j].set_xlabel("time [s]")
    fig.suptitle(_title(result), fontsize=9)
    fig.tight_layout()
    return fig


def comparison_figure(result):
    """Baseline against tuned response (closed loop: with the actuator force),
    the upper limits of peak metrics drawn as dashed lines in their panel;
    over scenarios, :func:`scenario_figure`."""
    options = result.figure_options
    if result.scenarios:
        return scenario_figure(result)
    if options["force_limit"] is not None:
        fig = closed_loop_figure(result.trajectories, "", options["force_limit"])
    else:
        fig = plots.response(result.trajectories)
    for ax in fig.axes:
        role = next((r for r, t in plots.TITLES.items() if ax.get_ylabel().startswith(t + " [")), None)
        if role and any(_nlp.PEAK.get(m) == role for m in options["limits"]):
            _limit_lines(ax, role, options["limits"])
            ax.legend(fontsize=7, loc="upper right", ncol=2 if len(ax.lines) > 4 else 1)
    fig.axes[0].set_title(_title(result), fontsize=9)
    fig.tight_layout()
    return fig


def pareto_figure(result):
    """The front: the objective (a single metric in its units, else the
    weighted sum) against the ε-constrained metric, with the baseline and
    tuned designs marked and the metric's limit, if any, dashed."""
    import matplotlib.pyplot as plt

    front, options = result.pareto, result.figure_options
    metric, objective = options["pareto"], options["objective"]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    x = [p[metric] for p in front]
    if len(objective) == 1:
        (name,) = objective
        y, label = [p[name] for p in front], f"{plots.pretty(name)} [{_metrics.unit(name)}]"
        base, tuned = result.baseline[name], result.tuned[name]
    else:
        y, label = [p["objective"] for p in front], "objective: weighted sum of metric / baseline [–]"
        base, tuned = result.objective["baseline"], result.objective["tuned"]
    ax.plot(x, y, "o-", lw=1.4, label="front (ε-constraint)")
    ax.plot(result.baseline[metric], base, "s", color="0.3", ms=8, label="baseline")
    ax.plot(result.tuned[metric], tuned, "*", color="tab:red", ms=13, label="tuned")
    for value in (options["limits"][metric].lower, options["limits"][metric].upper) if metric in options["limits"] else ():
        if value is not None:
            ax.axvline(value, color="tab:red", ls=":", lw=1.2, label=f"limit: {plots.pretty(metric)}")
    ax.set_xlabel(f"{plots.pretty(metric)} [{_metrics.unit(metric)}]")
    ax.set_ylabel(label)
    ax.set_title(f"Pareto front: {label.split(' [')[0]} against {plots.pretty(metric)}", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _pair(result):
    """The (baseline, tuned) trajectories (of the first scenario, with scenarios)."""
    labels = list(result.trajectories)
    return tuple(result.trajectories[next(k for k in labels if k.split(": ")[-1] == w)] for w in ("baseline", "tuned"))


def _element_curves(model, table: str, role: str, trajectories):
    """(abscissa label, x, [(label, force) of each trajectory]) of the element
    ``table``: the damper's force against its velocity (extension rate, over
    its table and what the runs reached), a stop's force against compression
    (bump stop) or extension (rebound stop)."""
    prefix, group = next((p, g) for p, g in model.groups.items() if g.name(role) == table)
    element = group.elements[role]
    corners = [c for c, g in zip(model.corners, model.corner_groups) if g == prefix]
    if role == "damper":
        reached = max(float(np.max(np.abs(t.output(f"damper_velocity{'_' + c if c else ''}"))))
                      for t in trajectories for c in corners)
        span = max(reached, float(np.max(np.abs(element.curve.x))) if element.curve is not None else 0.0)
        x = np.linspace(-span, span, 401)
        curve = model.damper_curve[prefix].map(x.size)
        forces = [np.array(curve(x, model.param_vector(t.params))).ravel() for t in trajectories]
        return "damper velocity (extension rate) [m/s]", x, forces
    shift = [t.params[f"{table}.clearance_shift"] for t in trajectories]
    x = np.linspace(min(element.curve.x[0] + min(shift), 0.0), element.curve.x[-1] + max(shift), 401)
    axis = "compression" if role == "bump_stop" else "extension"
    return f"{axis} [m]", x, [element.curve(x - s) for s in shift]


def elements_figure(result):
    """Baseline (solid) against tuned (dashed) curves of every force element
    with a tuned parameter: one panel per element table."""
    import matplotlib.pyplot as plt

    base, tuned = _pair(result)
    model = base.model
    tables = list(dict.fromkeys(v.split(".", 1)[0] for v in result.element_variables))
    fig, axes = plt.subplots(1, len(tables), figsize=(5.6 * len(tables), 4.2), squeeze=False)
    for ax, table in zip(axes[0], tables):
        role = table.removeprefix("front_").removeprefix("rear_")
        label, x, forces = _element_curves(model, table, role, (base, tuned))
        for force, style, name in zip(forces, ("-", "--"), ("baseline", "tuned")):
            ax.plot(x, force, style, lw=1.6, label=name)
        curve = model.groups[next(p for p, g in model.groups.items() if g.name(role) == table)].elements[role].curve
        if role == "damper" and curve is not None:  # a table: beyond its points the end slopes extend it
            for i, end in enumerate((curve.x[0], curve.x[-1])):
                ax.axvline(end, color="0.45", ls=":", lw=1.0, label="table ends" if i == 0 else None)
        tuned_here = ", ".join(f"{v.split('.', 1)[1]} {base.params[v]:.4g} → {result.variables[v]:.4g}"
                               for v in result.element_variables if v.split(".", 1)[0] == table)
        ax.set_title(f"[model.{table}]: {tuned_here}", fontsize=9)
        ax.set_xlabel(label)
        ax.set_ylabel("force [N]")
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{result.status}: tuned force elements (tuned.toml holds the tuned tables)", fontsize=10)
    fig.tight_layout()
    return fig


# -- command line ------------------------------------------------------------------


def closed_loop_figure(trajectories: dict, title: str, force_limit: float = np.inf):
    """:func:`susopt.output.plots.response` (baseline vs tuned) with a panel of the
    actuator force (N, every corner) below it; the saturation dashed."""
    fig = plots.response(trajectories, title=title)
    axes = fig.axes
    grid = fig.add_gridspec(len(axes) + 1, 1)
    for i, ax in enumerate(axes):
        ax.set_subplotspec(grid[i])
    axes[-1].set_xlabel("")
    axes[-1].tick_params(labelbottom=False)
    ax = fig.add_subplot(grid[len(axes)], sharex=axes[0])
    for i, (label, traj) in enumerate(trajectories.items()):
        for name in traj.model.roles["force"]:
            ax.plot(traj.t, traj.output(name), "-" if i == 0 else "--", lw=1.4, label=f"{label}: {name}")
    if np.isfinite(force_limit):
        for s in (1, -1):
            ax.axhline(s * force_limit, color="0.5", ls=":", lw=1, label="force limit" if s > 0 else None)
    ax.set_ylabel("actuator force [N]")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    width, height = fig.get_size_inches()
    fig.set_size_inches(width, height + 2.3)
    fig.tight_layout()
    return fig


def uncertainty_figure(samples, block: dict):
    """The Monte-Carlo check: per metric the histograms of the baseline and
    the tuned design over the population, the limits drawn; the yields (95 %
    Wilson interval) in the legend and title."""
    def text(design):
        s = block[design]
        return f"{design}: yield {100 * s['yield']:.2f} % [{100 * s['yield_ci95'][0]:.2f}, " \
               f"{100 * s['yield_ci95'][1]:.2f}]"

    columns = {d: {m: samples.column(d, m) for m in samples.metrics} for d in ("baseline", "tuned")}
    robust = block["robust"] or "nominal"
    title = f"Monte-Carlo check: {samples.samples} samples of {', '.join(samples.names)} ({robust} design)"
    notes = {m: f"P >= {p:g} asked, tuned {block['tuned']['chance_constraints'][m]['monte_carlo']:.4g}"
             for m, p in samples.chance.items()}
    return plots.histograms(columns, samples.limits, {m: _metrics.unit(m) for m in samples.metrics},
                            {d: text(d) for d in columns}, title, notes)

"""Figures shared by the commands: time responses with labelled axes and units.

matplotlib is imported inside the functions; no backend is chosen here (the
CLI picks a headless one, scripts and notebooks keep theirs)."""

from __future__ import annotations

UNITS = {"displacement": ("mm", 1e3), "travel": ("mm", 1e3), "acceleration": ("m/s²", 1.0),
         "tire_load_ratio": ("–", 1.0), "seat_acceleration": ("m/s²", 1.0)}
TITLES = {"displacement": "displacement", "travel": "suspension travel",
          "acceleration": "acceleration", "tire_load_ratio": "tyre load / static load",
          "seat_acceleration": "seat acceleration"}


def pretty(name: str) -> str:
    return name.replace("_", " ")


def road_channels(model) -> list[str]:
    """Disturbance names that are road displacements (one per wheel)."""
    return [n for n in model.disturbances if n.startswith("road") and "velocity" not in n]


def response(trajectories: dict, title: str = ""):
    """Panels of the model's role outputs against time, one line per
    trajectory in ``trajectories`` (label -> Trajectory); the road under each
    wheel (grey) is drawn in the displacement panel of vehicle models."""
    import matplotlib.pyplot as plt
    first = next(iter(trajectories.values()))
    model = first.model
    roles = [r for r in ("displacement", "acceleration", "seat_acceleration", "travel", "tire_load_ratio")
             if r in model.roles]
    fig, axes = plt.subplots(len(roles), 1, figsize=(8, 2.3 * len(roles) + 0.6), sharex=True, squeeze=False)
    axes = axes[:, 0]
    many = len(trajectories) > 1
    for ax, role in zip(axes, roles):
        unit, scale = UNITS[role]
        for i, (label, traj) in enumerate(trajectories.items()):
            style = "-" if i == 0 else "--"
            for name in model.roles[role]:
                lab = f"{label}: {pretty(name)}" if many else pretty(name)
                ax.plot(traj.t, scale * traj.output(name), style, lw=1.4, label=lab)
        if role == "displacement":
            for j, name in enumerate(road_channels(model)):
                ax.plot(first.t, 1e3 * first.W[model.disturbances.index(name)], color="0.55",
                        lw=1, ls=("-", ":", "-.", "--")[j % 4], label=pretty(name))
        ax.set_ylabel(f"{TITLES[role]} [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2 if len(ax.lines) > 4 else 1)
    _shade(axes, first)
    if any(r in model.roles for r in SHADES):
        axes[0].legend(fontsize=7, loc="upper right", ncol=2)
    axes[-1].set_xlabel("time [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


SHADES = {"bump_stop_force": ("bump-stop contact", "tab:orange", lambda y: y > 0),
          "tire_force": ("wheel lift-off", "tab:red", lambda y: y <= 0)}
"""Role -> (label, colour, condition on its outputs) of the shaded intervals of
:func:`response` (nonlinear models). Contact forces are exactly 0.0 out of
contact (``susopt.models.elements.Curve.contact``, the tyre's max(0, ·))."""


def _shade(axes, traj):
    """Shade, on every panel, the intervals where any output of a role in
    :data:`SHADES` meets its condition (bump-stop contact, lift-off)."""
    import numpy as np
    for role, (label, color, condition) in SHADES.items():
        if role not in traj.model.roles:
            continue
        on = condition(traj.output(traj.model.roles[role])).any(axis=0)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
        dt = traj.t[1] - traj.t[0]
        for j, ax in enumerate(axes):
            for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
                ax.axvspan(traj.t[a] - dt / 2, traj.t[b - 1] + dt / 2, color=color, alpha=0.18, lw=0,
                           label=label if (j == 0 and k == 0) else None)


def damper(traj, title: str = ""):
    """Force–velocity plot of every damper of a nonlinear model: the
    characteristic curve (line) over the simulated velocity range and the
    simulated operating points (dots), one panel per corner group."""
    import matplotlib.pyplot as plt
    import numpy as np
    model, p = traj.model, traj.model.param_vector(traj.params)
    groups = list(model.damper_curve)
    fig, axes = plt.subplots(1, len(groups), figsize=(5.2 * len(groups), 4.2), squeeze=False)
    for ax, group in zip(axes[0], groups):
        corners = [c for c, g in zip(model.corners, model.corner_groups) if g == group]
        sfx = [f"_{c}" if c else "" for c in corners]
        v = np.concatenate([traj.output(f"damper_velocity{s}") for s in sfx])
        span = max(np.abs(v).max() * 1.15, 0.05)
        grid = np.linspace(-span, span, 401)
        curve = np.array(model.damper_curve[group].map(len(grid))(grid, np.tile(p[:, None], len(grid)))).ravel()
        ax.plot(grid, curve, color="k", lw=1.5, label="characteristic")
        for c, s in zip(corners, sfx):
            ax.plot(traj.output(f"damper_velocity{s}"), traj.output(f"damper_force{s}"), ".", ms=2.5,
                    alpha=0.5, label=f"simulated {pretty(c)}" if c else "simulated")
        ax.axhline(0, color="0.6", lw=0.8)
        ax.axvline(0, color="0.6", lw=0.8)
        ax.set_xlim(-span, span)
        ax.set_xlabel("extension rate (rebound +) [m/s]")
        ax.set_ylabel("damper force (tension +) [N]")
        ax.set_title(f"{pretty(group) + ' ' if group else ''}damper")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def histograms(columns: dict, limits: dict, units: dict, titles: dict | None = None, title: str = "",
               notes: dict | None = None):
    """One panel per metric: the histogram of its samples for each design
    (``columns``: design -> metric -> values; one colour per design, the
    same bins), its limits (``limits``: metric -> upper limit, or an object
    with ``lower`` and ``upper``, :class:`susopt.metrics.limits.Limit`) as red
    dotted line; ``units``: metric -> unit for the axis label; ``titles``:
    design -> legend text (default the design's name); ``notes``: metric ->
    text after its limit in the legend (a chance constraint's probability).
    Non-finite samples are left out (their count is in the legend)."""
    import matplotlib.pyplot as plt
    import numpy as np
    designs = list(columns)
    metrics = list(columns[designs[0]])
    n = len(metrics)
    ncols = min(n, 3)
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.3 * nrows + 0.6), squeeze=False)
    for k, metric in enumerate(metrics):
        ax = axes[k // ncols, k % ncols]
        data = {d: np.asarray(columns[d][metric], float) for d in designs}
        finite = np.concatenate([v[np.isfinite(v)] for v in data.values()])
        edges = np.histogram_bin_edges(finite, bins=50) if finite.size else 10
        for i, d in enumerate(designs):
            v = data[d]
            lost = int(np.sum(~np.isfinite(v)))
            label = (titles or {}).get(d, d) + (f" ({lost} not finite)" if lost else "")
            ax.hist(v[np.isfinite(v)], bins=edges, alpha=0.55, color=f"C{i}", label=label)
        bounds = [limits[metric]] if isinstance(limits.get(metric), (int, float)) else \
            [b for b in (getattr(limits.get(metric), "lower", None), getattr(limits.get(metric), "upper", None))
             if b is not None]
        note = (notes or {}).get(metric, "")
        for j, bound in enumerate(bounds):
            ax.axvline(bound, color="tab:red", ls=":", lw=1.6,
                       label=f"limit {bound:.4g}" + (f" ({note})" if note else "") if j == 0 else None)
        unit = units.get(metric, "")
        ax.set_xlabel(f"{pretty(metric)}" + (f" [{unit}]" if unit else ""))
        ax.set_ylabel("samples")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    for k in range(n, nrows * ncols):
        axes[k // ncols, k % ncols].set_visible(False)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig

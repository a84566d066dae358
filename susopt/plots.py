"""Figures shared by the commands: time responses with labelled axes and units.

matplotlib is imported inside the functions; no backend is chosen here (the
CLI picks a headless one, scripts and notebooks keep theirs)."""

from __future__ import annotations

UNITS = {"displacement": ("mm", 1e3), "travel": ("mm", 1e3), "acceleration": ("m/s²", 1.0),
         "tire_load_ratio": ("–", 1.0), "seat_acceleration": ("m/s²", 1.0)}
TITLES = {"displacement": "displacement", "travel": "suspension travel",
          "acceleration": "acceleration", "tire_load_ratio": "dynamic tyre load / static load",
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
    axes[-1].set_xlabel("time [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig

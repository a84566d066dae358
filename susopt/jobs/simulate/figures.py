"""The figures of ``susopt simulate``: the response and, for nonlinear dampers, the force–velocity loop."""

from __future__ import annotations

from ...output import plots


def figures(config, trajectory) -> dict:
    """``response`` and, for nonlinear models, ``damper`` (not saved)."""
    sim = trajectory.simulation
    title = f"{config.name}: {config.model.kind}, {config.excitation.kind} ({sim.method.upper()}, dt = {sim.dt:g} s)"
    out = {"response": plots.response({config.name: trajectory}, title)}
    if config.model.damper_curve:
        out["damper"] = plots.damper(trajectory, title)
    return out

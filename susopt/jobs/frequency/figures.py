"""The figure of ``susopt frequency``: log–log transmissibilities with the modes marked."""

from __future__ import annotations

import numpy as np

from ...analysis.frequency import FrequencyResponse

PANELS = (("displacement", "displacement", "m"), ("acceleration", "acceleration", "m/s²"),
          ("seat_acceleration", "seat acceleration", "m/s²"), ("travel", "suspension travel", "m"),
          ("dynamic_tire_load_ratio", "dynamic tyre load ratio", "–"))
"""Plotted roles: (role, quantity, unit of the output)."""


def figure(fr: FrequencyResponse, title: str = ""):
    """Log–log magnitudes of the role outputs to the road (or forcing) input,
    the roll to the left track alone (full car) and the body acceleration to
    each actuator; the oscillatory modes are marked by dashed lines."""
    import matplotlib.pyplot as plt

    model, inp = fr.model, fr.inputs[0]
    per = "m" if inp == "road" else "N"
    panels = [(role, f"{q} / {inp} [{u}/{per}]".replace("[–/m]", "[1/m]").replace("[m/s²/", "[(m/s²)/"))
              for role, q, u in PANELS if role in model.roles]
    if "road_left" in fr.inputs and "roll" in model.outputs:
        panels.append(("roll", "roll / left track alone [rad/m]"))
    if inp == "road" and model.inputs and "acceleration" in model.roles:
        panels.append(("actuator", "acceleration / actuator force [(m/s²)/N]"))
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.4 * len(panels) + 0.6), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, (role, label) in zip(axes, panels):
        if role == "roll":
            curves = [("roll / road_left", fr("roll", "road_left"))]
        elif role == "actuator":
            body = model.roles["acceleration"][0]
            curves = [(f"{body} / {a}", fr(body, a)) for a in model.inputs]
        else:
            curves = [(name, fr(name, inp)) for name in model.roles[role]]
        for name, h in curves:
            mag = np.abs(h)
            ax.loglog(fr.frequency, np.where(mag > 0, mag, np.nan), lw=1.4, label=name.replace("_", " "))
        for mode in fr.modes:
            if mode.oscillatory and fr.frequency[0] <= mode.frequency_hz <= fr.frequency[-1]:
                ax.axvline(mode.frequency_hz, color="0.5", ls="--", lw=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    marked = [f"{m.frequency_hz:.3g}" for m in fr.modes
              if m.oscillatory and fr.frequency[0] <= m.frequency_hz <= fr.frequency[-1]]
    note = f"modes (dashed): {', '.join(marked)} Hz" if marked else "no oscillatory mode in range"
    axes[-1].set_xlabel("frequency [Hz]")
    axes[0].set_title(f"{title}\n{note}" if title else note, fontsize=9)
    fig.tight_layout()
    return fig

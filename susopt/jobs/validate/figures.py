"""The figure of ``susopt validate``: error against dt per method, with guide slopes."""

from __future__ import annotations

import numpy as np

from ...sim.integrate import LABELS


def figure(result: dict):
    """Log–log error against the time step, one line per method (not saved)."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    table = result["table"]
    styles = {"rk4": ("tab:blue", "o"), "euler": ("tab:red", "s")}
    for method, info in result["methods"].items():
        sel = table[table.method == method]
        color, marker = styles[method]
        order = (f"observed order {info['observed_order']:.2f}" if info["asymptotic"]
                 else "not in the asymptotic range")
        ax.loglog(sel.dt, sel.max_abs_error, marker=marker, color=color, label=f"{LABELS[method]} ({order})")
        if info["fit_dt"]:
            dt0 = info["fit_dt"][0]
            e0 = float(sel[np.isclose(sel.dt, dt0)].max_abs_error.iloc[0])
            d = np.array([info["fit_dt"][0], info["fit_dt"][-1]])
            ax.loglog(d, 3 * e0 * (d / dt0) ** info["expected_order"], "--", color=color, alpha=0.6,
                      lw=1, label=f"slope {info['expected_order']} (guide)")
    ax.set_xlabel("time step dt [s]")
    ax.set_ylabel("max |error| of displacement [m]")
    ax.set_title(f"{result['model']}: error against the {result['reference']} reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig

"""Active and semi-active controllers in closed loop; ``susopt control``.

Python API::

    import susopt
    from susopt.controllers import ClosedLoop, MPC
    config = susopt.load("configs/control_quarter_car.toml")
    loop = ClosedLoop(MPC(force_limit=2500.0, travel_limit=0.08), config.simulation(compile=False),
                      config.params)
    result = loop.run()          # Result: trajectory, forces, power, solve_times
    result.metrics()             # metrics + max_force, energy, solve times

``parse(table, config)`` reads the ``[controllers]`` table (one sub-table per
controller; see :data:`KINDS` and docs/configuration.md for the keys);
``cli(config, out, args)`` runs them all on the config's road and writes
metrics.csv, trajectories.csv and comparison.png.
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd

from .. import io
from ..errors import ConfigError, SolverError
from .base import Active, Actuator, ClosedLoop, Controller, Plant, Result, VariableDamper
from .linear import output_names, performance
from .lqr import DEFAULT_WEIGHTS, LQR
from .mpc import MPC
from .mr_damper import MRDamper, MRSkyhook
from .passive import Passive
from .skyhook import Hook, groundhook, hybrid, skyhook
from .smc import SuperTwisting

__all__ = ["Active", "Actuator", "ClosedLoop", "Controller", "Hook", "LQR", "MPC", "MRDamper", "MRSkyhook",
           "Passive", "Plant", "Result", "SuperTwisting", "VariableDamper", "cli", "groundhook", "hybrid",
           "parse", "run", "skyhook"]

KINDS = ("passive", "skyhook", "groundhook", "hybrid", "mr_damper", "lqr", "mpc", "smc")
DEFAULT_DT = {"passive": 0.001, "skyhook": 0.001, "groundhook": 0.001, "hybrid": 0.001, "mr_damper": 0.001,
              "lqr": 0.01, "mpc": 0.01, "smc": 0.001}
"""Default controller sample times (s)."""

SHARED = ("force_limit", "travel_limit")
"""Keys of ``[controllers]`` itself: defaults for every controller that takes them."""


def passive_dampers(model) -> list[str]:
    """Parameters a semi-active device replaces by default: the suspension
    dampers (names ending in ``damping``, except tyre and seat)."""
    return [n for n in model.param_names if n.endswith("damping") and "tire" not in n and "seat" not in n]


def _positive(v):
    return None if v > 0 else f"must be > 0, got {v!r}"


def _nonnegative(v):
    return None if v >= 0 else f"must be >= 0, got {v!r}"


def _fraction(v):
    return None if 0 <= v <= 1 else f"must be between 0 and 1, got {v!r}"


def section(config) -> list[Controller]:
    """The parsed ``[controllers]`` table of ``config`` (required)."""
    return config.section("controllers", parse, "susopt control")


def parse(table, config) -> list[Controller]:
    """Controllers of the ``[controllers]`` table, in file order (unbound)."""
    model = config.model
    if len(model.roles.get("travel", ())) != len(model.inputs):
        raise table.error("", f"controllers need a vehicle model with one suspension travel per actuator; "
                          f"{model.kind} has none")
    shared = {k: table.get(k, None, check=_positive) for k in SHARED}
    names = [k for k in table.data if k not in SHARED]
    if not names:
        raise table.error("", "needs at least one controller table, e.g. [controllers.passive]")
    out = [_controller(table, name, config, shared) for name in names]
    table.finish()
    return out


def _controller(parent, name, config, shared) -> Controller:
    t = parent.table(name)
    kind = t.get("kind", name if name in KINDS else None, "str", choices=KINDS)
    if kind is None:
        raise t.error("kind", f"missing: {name!r} is not a controller kind; set kind to one of {', '.join(KINDS)}")
    dt = t.get("dt", DEFAULT_DT[kind], check=_positive)
    ratio = dt / config.dt
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise t.error("dt", f"must be a multiple of simulation.dt = {config.dt:g} s, got {dt!r}")
    model = config.model
    limit = lambda key: t.get(key, shared.get(key) if shared.get(key) is not None else np.inf,  # noqa: E731
                              check=_positive)

    def replaces():
        value = t.get("replaces", passive_dampers(model), "list[str]")
        bad = [v for v in value if v not in model.param_names]
        if bad:
            raise t.error("replaces", f"{bad[0]!r} is no parameter of {model.kind}")
        return value

    def weights():
        w = t.table("weights")
        keys = list(w.data) or list(DEFAULT_WEIGHTS)
        values = {}
        for key in keys:
            values[key] = w.get(key, DEFAULT_WEIGHTS.get(key), check=_nonnegative)
            if key != "force":
                try:
                    output_names(model, key)
                except KeyError as exc:
                    raise w.error(key, exc.args[0]) from None
        w.finish()
        _, R, _ = performance(model, model.state_space(config.params), values).lq()
        if np.linalg.eigvalsh(R).min() <= 0:
            raise w.error("force", "the weights put no cost on the actuator force: give `force` a weight > 0")
        return values

    try:
        if kind == "passive":
            ctrl = Passive(name, dt)
        elif kind in ("skyhook", "groundhook", "hybrid"):
            semi = t.get("semi_active", True, "bool")
            if semi and "force_limit" in t:
                raise t.error("force_limit", "a semi-active damper is limited by its range c_min..c_max; "
                              "force_limit applies with semi_active = false")
            opts = dict(dt=dt, mode=t.get("mode", "continuous", "str", choices=("continuous", "on_off")),
                        semi_active=semi, c_min=t.get("c_min", 300.0, check=_nonnegative),
                        c_max=t.get("c_max", 4000.0, check=_positive),
                        force_limit=limit("force_limit") if not semi else np.inf,
                        replaces=replaces() if semi else ())
            if kind == "hybrid":
                ctrl = hybrid(name, sky_gain=t.get("sky_gain", 3000.0, check=_nonnegative),
                              ground_gain=t.get("ground_gain", 3000.0, check=_nonnegative),
                              alpha=t.get("alpha", 0.5, check=_fraction), **opts)
            else:
                ctrl = (skyhook if kind == "skyhook" else groundhook)(
                    name, gain=t.get("gain", 3000.0, check=_nonnegative), **opts)
        elif kind == "mr_damper":
            defaults = MRDamper()
            damper = MRDamper(**{k: t.get(k, getattr(defaults, k), check=_nonnegative if k.endswith("_a")
                                          else _positive)
                                 for k in ("c0_a", "c0_b", "fc_a", "fc_b", "i_max", "v_ref")})
            ctrl = MRSkyhook(name, dt, sky_gain=t.get("sky_gain", 3000.0, check=_nonnegative),
                             ground_gain=t.get("ground_gain", 0.0, check=_nonnegative),
                             alpha=t.get("alpha", 1.0, check=_fraction), eta=t.get("eta", 190.0, check=_positive),
                             damper=damper, replaces=replaces())
        elif kind == "lqr":
            ctrl = LQR(name, dt, weights(), t.get("design", "discrete", "str", choices=("discrete", "continuous")),
                       limit("force_limit"))
        elif kind == "mpc":
            travel = t.get("travel_limit", shared.get("travel_limit"), check=_positive)
            ctrl = MPC(name, dt, horizon=t.get("horizon", 30, "int", check=_positive), weights=weights(),
                       force_limit=limit("force_limit"), travel_limit=travel,
                       tire_load_limit=t.get("tire_load_limit", None, check=_positive),
                       preview=t.get("preview", True, "bool"),
                       soft_penalty=t.get("soft_penalty", 1.0e5, check=_positive),
                       terminal=t.get("terminal", "dare", "str", choices=("dare", "none")),
                       eps_abs=t.get("eps_abs", 1e-5, check=_positive),
                       eps_rel=t.get("eps_rel", 1e-5, check=_positive),
                       max_iter=t.get("max_iter", 4000, "int", check=_positive))
        else:
            bound = t.get("bound", 20.0, check=_positive)
            ctrl = SuperTwisting(name, dt, sky_gain=t.get("sky_gain", 3000.0, check=_nonnegative),
                                 ground_gain=t.get("ground_gain", 0.0, check=_nonnegative),
                                 k1=t.get("k1", 1.5 * np.sqrt(bound), check=_positive),
                                 k2=t.get("k2", 1.1 * bound, check=_positive), force_limit=limit("force_limit"))
    except ValueError as exc:
        raise t.error("", str(exc)) from None
    t.finish()
    return ctrl


# -- running -------------------------------------------------------------------------
def run(config, controllers=None) -> list[Result]:
    """Run every controller (default: the config's) on the config's road."""
    controllers = controllers if controllers is not None else section(config)
    sim = config.simulation(compile=False)
    return [ClosedLoop(c, sim, config.params).run() for c in controllers]


def metrics_frame(results, band: float = 0.02) -> pd.DataFrame:
    """One row per controller: name, kind, the metrics; plus the change of
    peak displacement against the first passive controller (%)."""
    rows = [{"controller": r.controller.name, "kind": r.controller.kind, **r.metrics(band)} for r in results]
    frame = pd.DataFrame(rows)
    passive = frame.index[frame["kind"] == "passive"]
    if len(passive):
        base = frame.loc[passive[0], "peak_displacement"]
        frame.insert(3, "peak_displacement_change_pct", 100.0 * (frame["peak_displacement"] / base - 1.0))
    return frame


def trajectories_frame(results) -> pd.DataFrame:
    """``t``, the road, then per controller ``<name>.<output>`` (outputs with
    the actual actuator forces), ``<name>.<input>`` (force, N) and
    ``<name>.command.<input>`` (the held command in the actuator's unit)."""
    first = results[0].trajectory
    model = first.model
    cols = {"t": first.t}
    cols.update(zip(model.disturbances, first.W))
    for r in results:
        name, tr = r.controller.name, r.trajectory
        cols.update((f"{name}.{n}", y) for n, y in zip(model.output_names, tr.Y))
        cols.update((f"{name}.{n}", f) for n, f in zip(model.inputs, r.forces) if n not in model.output_names)
        cols.update((f"{name}.command.{n}", c) for n, c in zip(model.inputs, held_commands(r)))
    return pd.DataFrame(cols)


def held_commands(result) -> np.ndarray:
    """Commands held on the simulation grid (n_u × (N+1))."""
    n = result.trajectory.t.size
    m = int(round(result.controller.dt / result.trajectory.simulation.dt))
    return result.commands[:, np.minimum(np.arange(n) // m, result.commands.shape[1] - 1)]


def comparison_figure(results, config):
    """Road, then four panels against time: primary displacement, body
    acceleration, suspension travel and actuator force (worst corner), one
    line per controller; travel and force limits dashed."""
    import matplotlib.pyplot as plt
    first = results[0].trajectory
    roles = first.model.roles
    panels = [(roles["displacement"], "body displacement (mm)", 1e3),
              (roles.get("acceleration", ()), "body acceleration (m/s²)", 1.0),
              (roles.get("travel", ()), "suspension travel (mm)", 1e3)]
    fig, axes = plt.subplots(5, 1, figsize=(9, 11), sharex=True, gridspec_kw={"height_ratios": [1, 2, 2, 2, 2]})
    axes[0].plot(first.t, 1e3 * first.W[0], "k", lw=1)
    axes[0].set_ylabel("road (mm)")
    for r in results:
        tr = r.trajectory
        for ax, (names, label, scale) in zip(axes[1:], panels):
            if names:
                y = tr.output(names).reshape(len(names), -1)
                ax.plot(tr.t, scale * y[np.argmax(np.abs(y).max(axis=1))], label=r.controller.name, lw=1.2)
                ax.set_ylabel(label)
        axes[4].plot(tr.t, r.forces[np.argmax(np.abs(r.forces).max(axis=1))], label=r.controller.name, lw=1.2)
    axes[4].set_ylabel("actuator force (N)")
    axes[4].set_xlabel("time (s)")
    for c in config.section("controllers", parse) or []:
        if getattr(c, "limits", None) and "suspension_travel" in c.limits:
            for s in (1, -1):
                axes[3].axhline(s * 1e3 * c.limits["suspension_travel"], color="grey", ls="--", lw=0.8)
        lim = getattr(c.actuator, "limit", np.inf)
        if np.isfinite(lim):
            for s in (1, -1):
                axes[4].axhline(s * lim, color="grey", ls="--", lw=0.8)
    for ax in axes:
        ax.grid(alpha=0.3)
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 7), fontsize=8,
               bbox_to_anchor=(0.5, 0.965))
    fig.suptitle(f"{config.name}: controllers in closed loop ({config.excitation.kind} road)", y=0.985)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig


def cli(config, out, args) -> int:
    """``susopt control CONFIG [--out DIR]``."""
    results = run(config)
    frame = metrics_frame(results, config.band)
    io.write_csv(frame, out / "metrics.csv")
    io.write_csv(trajectories_frame(results), out / "trajectories.csv")
    io.save_figure(comparison_figure(results, config), out / "comparison.png")
    cols = [c for c in ("controller", "peak_displacement", "peak_displacement_change_pct", "settling_time",
                        "max_suspension_travel", "max_force", "solve_time_median") if c in frame]
    print(frame[cols].to_string(index=False), file=sys.stdout)
    print(f"wrote {out / 'metrics.csv'}, {out / 'trajectories.csv'}, {out / 'comparison.png'}")
    failed = [(r.controller.name, s) for r in results for s in getattr(r.controller, "statuses", [])
              if s not in ("solved", "solved inaccurate")]
    if failed:
        raise SolverError(f"{len(failed)} QP solves did not converge (first: {failed[0][0]}: {failed[0][1]}); "
                          f"outputs written to {out}", failed[0][1])
    return 0

"""``susopt simulate``: one run of a config, measured by every metric that applies."""

from __future__ import annotations

import warnings

from ... import metrics
from ...analysis import stationary
from ...config import budget, load
from ...errors import PhysicsWarning
from ...excitation import comfort
from ...models import elements
from .result import SimulateResult


def simulate(config) -> SimulateResult:
    """Run ``config`` (a TOML path, a dict of tables or a :class:`~susopt.config.Config`)."""
    config = load(config)
    budget.check(budget.simulate(config), config.path, "simulation.t_end", "use a shorter t_end or a larger dt")
    sim = config.simulation()
    traj = sim.run(config.params)
    elements.warn_left_tables(traj)
    values = traj.metrics(config.band)
    shock = {k: metrics.measure(traj, k, config.band)  # on request only: MTVV, crest factor
             for k in metrics.available(config.model, config.excitation.kind, every=True) if k not in values}
    steady = stationary.report(config.model, config.params, config.excitation)
    values.update(steady)
    report = {
        "name": config.name, "model": config.model.kind, "params": config.params,
        "excitation": config.excitation.kind, "t_end": float(sim.t[-1]), "dt": sim.dt,
        "method": sim.method, "stability_limit_dt": sim.stability_limit(config.params),
        **values, **shock, **comfort.labels({**values, **shock}, sim.dt * len(sim.t)),
        "modes": [m.as_dict() for m in config.model.modes(config.params)],
        "wheel_lift_off": metrics.wheel_lift_off(values),
        "units": {**{k: metrics.unit(k) for k in (*values, *shock)}, **{k: stationary.UNITS[k] for k in steady},
                  "t_end": "s", "dt": "s", "stability_limit_dt": "s",
                  "params": {q.name: q.unit for q in config.model.params},
                  "modes": {"frequency_hz": "Hz", "damping_ratio": "–"}},
    }
    if config.model.static_report:
        report["static"] = config.model.static_report
        report["units"]["static"] = {k: "N" if k == "tire_load" else "m" for k in config.model.static_report}
    if report["wheel_lift_off"]:
        warnings.warn(_lift_off_notice(values, config.model), PhysicsWarning, stacklevel=2)
    return SimulateResult(config, traj, values, report)


def _lift_off_notice(values: dict, model) -> str:
    """The notice of a wheel that leaves the road: with lift-off modelled for
    how long, else that the linear tyre holds the wheel down by tension."""
    ratio = f"min_tire_load_ratio = {values['min_tire_load_ratio']:.3g}"
    if "tire_force" in model.roles:
        return (f"a wheel leaves the road for {values['tire_lift_off_time']:.4g} s (tire_lift_off_time; "
                f"{ratio}: the tyre force is 0 while airborne)")
    return (f"{ratio} <= 0: the linear tyre pulls the wheel to the road (tension); the real wheel would lift "
            "off (set [model.tire] lift_off = true)")

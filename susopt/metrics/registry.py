"""Metrics of a trajectory: one definition each, in one registry.

:data:`REGISTRY` holds every metric (:class:`Metric`: key, role, unit, form,
definition text); every job — single runs, sweeps, the tuner's
re-simulation and its NLP — computes a metric through its entry, and every
computation is the metric's form object (:mod:`susopt.metrics.forms`: numpy
definition, streamed accumulator, NLP reformulation). Every function works
on numpy arrays whose last axis is time, so the same definition serves one
simulation and a chunk of a sweep. Displacements are measured from static
equilibrium; the time grid is the simulation grid.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import AccuracyWarning
from . import forms as _forms
from .forms import lift_off_time, overshoot, settling_from, settling_time

__all__ = ["BAND", "FORMS", "REGISTRY", "STATIONARY", "Metric", "available", "evaluate", "keys_of", "lift_off_time",
           "measure", "overshoot", "peak", "register", "rms", "settling_from", "settling_time", "summary", "unit",
           "wheel_lift_off", "worst"]

BAND = 0.02
"""Default settling band, as a fraction of the reference amplitude A."""

STATIONARY = _forms.STATIONARY_ROADS
"""Excitations without a settling time (stationary random roads)."""


def keys_of(form: str) -> tuple[str, ...]:
    """The registered metric keys of one ``form``."""
    return tuple(k for k, m in REGISTRY.items() if m.form == form)


def peak(y, axis=-1):
    """max over the samples of abs(y): the ``peak`` form (:class:`susopt.metrics.forms.Peak`)."""
    return _forms.get("peak").values(np.moveaxis(np.asarray(y), axis, -1))


def rms(y, axis=-1):
    """Root mean square over the samples, sqrt(mean(y²)): the ``rms`` form (:class:`susopt.metrics.forms.Rms`)."""
    return _forms.get("rms").values(np.moveaxis(np.asarray(y), axis, -1))


@dataclass(frozen=True)
class Metric:
    """One metric: its key, the model role whose outputs it measures (the
    worst output of the role is reported), unit, definition text and
    ``form``, the name of its form in :data:`susopt.metrics.forms.FORMS`
    (:attr:`formula`: the object holding its numpy definition, streamed
    accumulator and NLP reformulation):

    - ``peak``: max over the samples of abs(y) (NLP: epigraph rows);
    - ``rms``: sqrt(mean(y²)) (NLP: the mean square, smooth);
    - ``weighted_rms``: RMS after the ISO 2631-1 Wk filter (NLP: the filter
      applied to the rollout, then the mean square);
    - ``settling``: time from the onset to the last band crossing (NLP: the
      crossing instant on its lobe);
    - ``overshoot``: step overshoot in % (reported, not tunable);
    - ``stationary``: RMS of the stationary response to an ISO 8608 road,
      from the Lyapunov equation of the linear model (:mod:`susopt.analysis.stationary`;
      no trajectory: not in :func:`summary`);
    - ``lift_off``: dt × the number of samples with zero total tyre force
      (reported, not tunable).
    """

    name: str
    role: str
    unit: str
    form: str
    doc: str

    @property
    def formula(self) -> _forms.Form:
        """The metric's form object (:mod:`susopt.metrics.forms`)."""
        return _forms.FORMS[self.form]


FORMS = _forms.FORMS
"""Form name -> form object (:data:`susopt.metrics.forms.FORMS`)."""

REGISTRY: dict[str, Metric] = {}
"""Metric key -> :class:`Metric`, in report order."""


def register(name: str, role: str, unit: str, form: str, doc: str) -> Metric:
    """Declare a metric (its key is a ``metrics.json`` key and a sweep column);
    an unknown ``form`` is a ``ValueError``."""
    _forms.get(form)
    metric = Metric(name, role, unit, form, doc)
    REGISTRY[name] = metric
    return metric


for _args in (
    ("peak_displacement", "displacement", "m", "peak",
     "max over the samples of abs(primary displacement): sdof displacement, body heave at the centre of gravity"),
    ("settling_time", "displacement", "s", "settling",
     ("time from the excitation onset to the last instant abs(y − y_final) > band · A, linearly interpolated "
      "between samples (A: step/bump height or abs(initial displacement)); NaN when still outside at the end")),
    ("overshoot", "displacement", "%", "overshoot", "step inputs: 100 · (max y − y_final) / abs(y_final)"),
    ("peak_acceleration", "acceleration", "m/s²", "peak", "max abs(body vertical acceleration)"),
    ("rms_acceleration", "acceleration", "m/s²", "rms", "RMS of the body vertical acceleration over the horizon"),
    ("rms_weighted_acceleration", "acceleration", "m/s²", "weighted_rms",
     "RMS of the body acceleration after the ISO 2631-1 Wk frequency weighting"),
    ("seat_peak_acceleration", "seat_acceleration", "m/s²", "peak", "max abs(seat vertical acceleration)"),
    ("seat_rms_acceleration", "seat_acceleration", "m/s²", "rms", "RMS of the seat vertical acceleration"),
    ("seat_rms_weighted_acceleration", "seat_acceleration", "m/s²", "weighted_rms",
     "RMS of the seat acceleration after the ISO 2631-1 Wk weighting"),
    ("max_suspension_travel", "travel", "m", "peak", "max abs(suspension deflection), over all corners"),
    ("max_tire_load_ratio", "tire_load_ratio", "–", "peak",
     "max abs(dynamic tyre force) / static wheel load, over all wheels (> 1: the wheel would lift off)"),
    ("max_force", "force", "N", "peak", "closed loops: max abs(actuator force), over all actuators"),
    ("max_bump_stop_force", "bump_stop_force", "N", "peak",
     "nonlinear models with bump stops: max bump-stop force, over all corners"),
    ("tire_lift_off_time", "tire_force", "s", "lift_off",
     "tyres with lift-off: dt × number of grid samples with zero total tyre force, worst wheel"),
    ("max_table_excess", "table_excess", "–", "peak",
     "nonlinear models with element tables: how far the run went beyond a table's points, as a fraction of "
     "the table's span, worst table and corner (0: every table covered the run)"),
    ("stationary_rms_acceleration", "acceleration", "m/s²", "stationary",
     "stationary RMS body acceleration on the ISO 8608 road (Lyapunov equation, white road velocity)"),
    ("stationary_rms_weighted_acceleration", "acceleration", "m/s²", "stationary",
     "stationary RMS of the ISO 2631-1 Wk-weighted body acceleration (filter states appended)"),
    ("stationary_rms_suspension_travel", "travel", "m", "stationary",
     "stationary RMS suspension travel, worst corner"),
    ("stationary_rms_tire_load_ratio", "tire_load_ratio", "–", "stationary",
     "stationary RMS dynamic tyre force / static wheel load, worst wheel"),
    ("seat_stationary_rms_acceleration", "seat_acceleration", "m/s²", "stationary",
     "stationary RMS seat acceleration"),
    ("seat_stationary_rms_weighted_acceleration", "seat_acceleration", "m/s²", "stationary",
     "stationary RMS of the Wk-weighted seat acceleration"),
):
    register(*_args)


def unit(name: str) -> str:
    """Unit of the metric ``name`` ("" for a name that is not a registered metric)."""
    metric = REGISTRY.get(name)
    return metric.unit if metric else ""


def available(model, excitation_kind: str) -> list[str]:
    """The metric keys :func:`summary` reports for ``model`` under an
    excitation of ``excitation_kind``: ``overshoot`` for steps only,
    ``settling_time`` for all but stationary random roads, and only the
    metrics whose role the model has (the ``stationary`` ones come from
    :func:`susopt.analysis.stationary.report`, not from a trajectory)."""
    return [key for key, metric in REGISTRY.items()
            if metric.role in model.roles and metric.formula.reported_for(excitation_kind)]


def _value(metric: Metric, y, grid: _forms.GridContext):
    """The metric of the outputs ``y`` (n_outputs, ..., n_t): the worst output."""
    form = metric.formula
    if not form.trajectory:
        raise ValueError(f"{metric.name} is not a metric of a trajectory (see susopt.analysis.stationary)")
    return form.worst(form.values(y, grid))


def worst(metric: Metric, per_output):
    """The reported value of ``metric`` from its values per output (first
    axis): the largest; a settling time is NaN when any output's is."""
    return metric.formula.worst(per_output)


def wheel_lift_off(values: dict, model) -> bool:
    """True when a tyre that cannot lift off (linear, pulling the wheel to
    the road) goes into tension: ``max_tire_load_ratio`` > 1 without
    ``[model.tire] lift_off``. The flag for simulate, tune and sweep outputs."""
    return "tire_force" not in model.roles and values.get("max_tire_load_ratio", 0.0) > 1.0


def evaluate(keys, series: dict, t, final, amplitude, onset: float = 0.0, band: float = BAND) -> dict:
    """The metrics ``keys`` of one trajectory or a batch of them.

    ``series`` maps each needed role to an array ``(n_outputs, ..., n_t)``
    of its outputs on the grid ``t``; ``final`` and ``amplitude`` are
    ``(n_displacements, ...)``. Several outputs of a role give the worst of
    them (a NaN settling time of any displacement makes the result NaN).
    Returns key -> array of the batch shape ``...``.
    """
    grid = _forms.GridContext(t, float(t[1] - t[0]), final, amplitude, onset, band)
    return {key: _value(REGISTRY[key], np.asarray(series[REGISTRY[key].role]), grid) for key in keys}


def summary(trajectory, band: float = BAND) -> dict:
    """The metrics of a :class:`susopt.sim.simulation.Trajectory`.

    The keys are :func:`available` for the model and excitation; values are
    :func:`evaluate` of the trajectory's outputs. A NaN settling time (still
    outside the band at the end) raises a warning.
    """
    ctx, model = trajectory.context, trajectory.model
    keys = available(model, ctx.kind)
    series = {role: trajectory.output(model.roles[role]) for role in {REGISTRY[k].role for k in keys}}
    values = evaluate(keys, series, trajectory.t, ctx.final, ctx.amplitude, ctx.onset, band)
    out = {key: float(value) for key, value in values.items()}
    if np.isnan(out.get("settling_time", 0.0)):
        warnings.warn("settling_time: the response is still outside the band at the end of the "
                      "horizon", AccuracyWarning, stacklevel=2)
    return out


def measure(trajectory, key: str, band: float = BAND) -> float:
    """One metric of a trajectory, by the same definition as :func:`summary`."""
    ctx, metric = trajectory.context, REGISTRY[key]
    y = trajectory.output(trajectory.model.roles[metric.role]).reshape(len(trajectory.model.roles[metric.role]), -1)
    grid = _forms.GridContext(trajectory.t, trajectory.simulation.dt, ctx.final, ctx.amplitude, ctx.onset, band)
    return float(_value(metric, y, grid))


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

__all__ = ["BAND", "FORMS", "LIFT_OFF", "REGISTRY", "STATIONARY", "Metric", "available", "evaluate", "keys_of",
           "lift_off_time", "lifts_off", "measure", "overshoot", "peak", "register", "rms", "settling_from",
           "settling_time", "summary", "unit", "wheel_lift_off", "worst"]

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
      ``negative_peak``, ``positive_peak``: max(0, max(−y)) and max(0, max y)
      (the same epigraph over −y, y);
    - ``maximum``, ``minimum``: the signed max y and min y (epigraphs of y
      and −y; a lower limit on a minimum bounds its epigraph variable);
    - ``rms``: sqrt(mean(y²)) (NLP: the mean square, smooth);
    - ``weighted_rms``: RMS after the ISO 2631-1 Wk filter (NLP: the filter
      applied to the rollout, then the mean square);
    - ``vdv``: (dt Σ y_w⁴)^(1/4) of the Wk-weighted output (smooth);
      ``mtvv``: the largest 1 s running RMS of it (epigraph over the
      running windows); ``crest_factor``: max abs(y_w)/rms(y_w) (reported,
      not tunable);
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
    ("vdv_weighted_acceleration", "acceleration", "m/s^1.75", "vdv",
     "vibration dose value (ISO 2631-1 §6.3.2) of the Wk-weighted body acceleration: (dt Σ a_w⁴)^(1/4)"),
    ("mtvv_weighted_acceleration", "acceleration", "m/s²", "mtvv",
     "maximum transient vibration value (ISO 2631-1 §6.3.1): the largest 1 s running RMS of the Wk-weighted "
     "body acceleration"),
    ("crest_factor", "acceleration", "–", "crest_factor",
     "max abs(a_w) / rms(a_w) of the Wk-weighted body acceleration (> 9: the basic RMS method does not apply)"),
    ("seat_vdv_weighted_acceleration", "seat_acceleration", "m/s^1.75", "vdv",
     "vibration dose value of the Wk-weighted seat acceleration"),
    ("seat_mtvv_weighted_acceleration", "seat_acceleration", "m/s²", "mtvv",
     "maximum transient vibration value of the Wk-weighted seat acceleration"),
    ("seat_crest_factor", "seat_acceleration", "–", "crest_factor",
     "max abs(a_w) / rms(a_w) of the Wk-weighted seat acceleration"),
    ("max_suspension_travel", "travel", "m", "peak", "max abs(suspension deflection), over all corners"),
    ("max_compression_travel", "travel", "m", "negative_peak",
     "max(0, max over the samples of −travel): the deepest bump (compression) travel, over all corners"),
    ("max_extension_travel", "travel", "m", "positive_peak",
     "max(0, max over the samples of travel): the largest rebound (extension) travel, over all corners"),
    ("min_tire_load_ratio", "tire_load_ratio", "–", "minimum",
     "min over the samples of (static + dynamic tyre force) / static wheel load, the lowest wheel: "
     "<= 0 means the wheel leaves the road"),
    ("max_tire_load_ratio", "tire_load_ratio", "–", "maximum",
     "max over the samples of (static + dynamic tyre force) / static wheel load, the highest wheel"),
    ("max_dynamic_tire_load_ratio", "dynamic_tire_load_ratio", "–", "peak",
     "max abs(dynamic tyre force) / static wheel load, over all wheels"),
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
    ("stationary_rms_tire_load_ratio", "dynamic_tire_load_ratio", "–", "stationary",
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


def available(model, excitation_kind: str, every: bool = False) -> list[str]:
    """The metric keys :func:`summary` reports for ``model`` under an
    excitation of ``excitation_kind``: ``overshoot`` for steps only,
    ``settling_time`` for all but stationary random roads, and only the
    metrics whose role the model has (the ``stationary`` ones come from
    :func:`susopt.analysis.stationary.report`, not from a trajectory).
    ``every``: also those reported on request only (MTVV, crest factor:
    :attr:`susopt.metrics.forms.Form.summarised`)."""
    return [key for key, metric in REGISTRY.items()
            if metric.role in model.roles and metric.formula.reported_for(excitation_kind)
            and (every or metric.formula.summarised)]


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


LIFT_OFF = "min_tire_load_ratio"
"""The metric whose value <= 0 means a wheel leaves the road (:func:`wheel_lift_off`)."""


def lifts_off(min_tire_load_ratio):
    """Whether the wheel leaves the road: ``min_tire_load_ratio`` <= 0 (a
    number or an array; NaN: no). With lift-off modelled the tyre force is
    exactly 0 while airborne, so this is ``tire_lift_off_time`` > 0 too."""
    return np.asarray(min_tire_load_ratio) <= 0.0


def wheel_lift_off(values: dict) -> bool:
    """The lift-off flag of a metrics dict (simulate, tune and sweep outputs):
    :func:`lifts_off` of its ``min_tire_load_ratio``, or ``tire_lift_off_time``
    > 0 where lift-off is modelled (False without tyres)."""
    return bool(lifts_off(values.get(LIFT_OFF, np.nan)) or values.get("tire_lift_off_time", 0.0) > 0)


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


def summary(trajectory, band: float = BAND, every: bool = False) -> dict:
    """The metrics of a :class:`susopt.sim.simulation.Trajectory`.

    The keys are :func:`available` for the model and excitation (``every``:
    with those reported on request, the shock measures); values are
    :func:`evaluate` of the trajectory's outputs. A NaN settling time (still
    outside the band at the end) raises a warning.
    """
    ctx, model = trajectory.context, trajectory.model
    keys = available(model, ctx.kind, every)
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


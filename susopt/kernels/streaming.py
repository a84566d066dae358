"""The trajectory metrics as running reductions over the samples of a rollout.

The sweep kernel (:mod:`susopt.kernels.batch`) never stores a trajectory: at every
sample k = 0..N it folds each recorded output y_k into a few accumulators, and
:meth:`Streams.finish` turns the accumulators into the values of
:func:`susopt.metrics.registry.evaluate`, by the same definitions. This module
only lays out the slots: every output has its sum of y_k² (the RMS, and the
NaN flag of the other forms: a NaN sample makes it NaN, as it makes ``max``
NaN in numpy), then the slots of each form that measures it; what a form
keeps, folds and finishes is the form object's (:mod:`susopt.metrics.forms`:
``initial``, ``fold``, ``finish``).

Only the sums differ from numpy in rounding (sequential here, pairwise in
numpy: relative differences of order 1e-15); the tests compare the two at
1e-12.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..metrics import registry as _metrics
from ..metrics.forms import GridContext, StreamSample


def recorded_outputs(model, keys) -> list[str]:
    """The model outputs folded in for the time-domain metrics ``keys``: the
    displacements first (always: the metric context), then each metric's role."""
    roles = ["displacement", *(_metrics.REGISTRY[k].role for k in keys)]
    return list(dict.fromkeys(n for r in dict.fromkeys(roles) for n in model.roles[r]))


class Streams:
    """The accumulators of the time-domain metrics ``keys`` of ``model``.

    ``outputs`` are the recorded model outputs: the displacements first (the
    context: final value and band half-width per displacement), then the other
    roles' outputs. The accumulator vector holds, per output, its sum of
    squares, then the slots of the forms that measure it (each form once,
    in the order of ``keys``)."""

    def __init__(self, model, keys, dt: float):
        self.keys = list(keys)
        self.dt = float(dt)
        metrics = [_metrics.REGISTRY[k] for k in self.keys]
        self.displacements = list(model.roles["displacement"])
        self.outputs = recorded_outputs(model, self.keys)
        self._roles = {m.role: tuple(model.roles[m.role]) for m in metrics}
        self.forms: dict[str, list] = {}  # output -> the form objects measuring it, each once
        for m in metrics:
            for name in model.roles[m.role]:
                if m.formula.context and name not in self.displacements:
                    raise ValueError(f"{m.name}: the {m.form} form measures primary displacements only, "
                                     f"not {name!r}")
                forms = self.forms.setdefault(name, [])
                if m.formula not in forms:
                    forms.append(m.formula)
        self.slots: dict[tuple[str, str], slice] = {}  # (output, form name) -> its slots; "squares" too
        init: list[float] = []
        for name in self.outputs:
            layout = [("squares", [0.0])] + [(f.name, f.initial(self.dt)) for f in self.forms.get(name, [])]
            for form, initial in layout:
                self.slots[name, form] = slice(len(init), len(init) + len(initial))
                init += initial
        self.init = np.array(init)

    @property
    def size(self) -> int:
        """Accumulators per design."""
        return len(self.init)

    @property
    def n_context(self) -> int:
        """Context values per design: final value and band half-width of each displacement."""
        return 2 * len(self.displacements)

    def context(self, final: np.ndarray, amplitude: np.ndarray, band: float) -> np.ndarray:
        """Per-design context (n × :attr:`n_context`) from ``final`` and
        ``amplitude`` (n × n_displacements)."""
        return np.hstack([final, band * np.abs(amplitude)])

    def update(self, a: ca.SX, y: ca.SX, k: ca.SX, c: ca.SX) -> ca.SX:
        """The accumulators after folding in sample k: ``a`` (size), ``y``
        (the outputs, in :attr:`outputs` order), ``c`` (the context)."""
        old = [a[i] for i in range(self.size)]
        new = list(old)
        nd = len(self.displacements)
        for j, name in enumerate(self.outputs):
            yj = y[j]
            s = self.slots[name, "squares"].start
            new[s] = old[s] + yj * yj
            sample = StreamSample(k, self.dt, *((c[j], c[nd + j]) if j < nd else ()))
            for form in self.forms.get(name, []):
                where = self.slots[name, form.name]
                new[where] = form.fold(old[where], yj, sample)
        return ca.vertcat(*new)

    def finish(self, R: np.ndarray, t: np.ndarray, final: np.ndarray, amplitude: np.ndarray,
               onset: float, band: float) -> np.ndarray:
        """Metric values (n × len(keys)) from the accumulators R (n × size)
        after the last sample of the grid ``t``."""
        columns = []
        for key in self.keys:
            metric = _metrics.REGISTRY[key]
            per_output = []
            for name in self._roles[metric.role]:
                j = self.outputs.index(name)
                grid = GridContext(t, self.dt, *((final[:, j], amplitude[:, j]) if j < len(self.displacements)
                                          else (None, None)), onset, band)
                squares = R[:, self.slots[name, "squares"].start]
                per_output.append(metric.formula.finish(R[:, self.slots[name, metric.form]], squares, grid))
            columns.append(metric.formula.worst(np.array(per_output)))
        return np.column_stack(columns) if columns else np.zeros((len(R), 0))

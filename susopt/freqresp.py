"""Frequency response: transmissibility of every output from the linearised state space.

For a road (or forcing) input of unit amplitude at angular frequency ω the
disturbance vector is w(ω) = the model's own ``excitation_samples`` of the
complex harmonic e^{jωt} at t = 0, so per-wheel delays e^{−jωτ} and road rates
jω enter exactly as in a simulation. The response of the outputs is

    H(jω) = C (jω I − A)⁻¹ L w(ω) + E w(ω)

per unit road displacement (m) or forcing (N), and C (jω I − A)⁻¹ B + D per
unit actuator force (N). :func:`frequency` (``susopt frequency CONFIG``)
returns a :class:`FrequencyResult` that writes ``frequency_response.csv``
(column ``frequency_hz``, then per output/input pair the magnitude
``<output>/<input>`` and the phase ``<output>/<input>.phase_deg`` in degrees;
the full car's left and right tracks also alone, inputs ``road_left`` and
``road_right``), ``frequency_response.json`` (modes, units) and a log–log
``frequency_response.png`` with the modes marked; the vehicle speed
(road.speed) sets the wheelbase delay.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from .models.base import Mode, Model
from .results import Result
from .roads import Excitation

FREQUENCIES = np.logspace(-1, 2, 601)
"""Default frequency grid, Hz (0.1 to 100 Hz, 200 points per decade)."""


@dataclass(frozen=True)
class Harmonic(Excitation):
    """Complex harmonic e^{jωt} at every angular frequency of ``omega`` (rad/s);
    ``sides`` are the amplitudes of its left and right tracks (``tracks``)."""

    kind: str = "harmonic"
    omega: np.ndarray = field(default_factory=lambda: np.zeros(1))
    gain: float = 1.0
    sides: tuple[float, float] = (1.0, 1.0)

    def value(self, t):
        return self.gain * np.exp(1j * self.omega * np.asarray(t, dtype=float))

    def rate(self, t):
        return 1j * self.omega * self.value(t)

    def tracks(self) -> tuple["Harmonic", "Harmonic"]:
        return tuple(replace(self, gain=g, sides=(1.0, 1.0)) for g in self.sides)


@dataclass
class FrequencyResponse:
    """Complex responses ``H[output, input, frequency]`` on ``frequency`` (Hz)."""

    model: Model
    frequency: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    H: np.ndarray
    modes: list[Mode]

    def __call__(self, output: str, input: str) -> np.ndarray:
        """Complex response of ``output`` to ``input`` over the grid."""
        return self.H[self.outputs.index(output), self.inputs.index(input)]

    def frame(self):
        """``frequency_hz``, then the magnitude and the phase (degrees, unwrapped
        along the frequency axis) of every output/input pair (pandas DataFrame)."""
        import pandas as pd
        cols = {"frequency_hz": self.frequency}
        for i, out in enumerate(self.outputs):
            for j, inp in enumerate(self.inputs):
                h = self.H[i, j]
                cols[f"{out}/{inp}"] = np.abs(h)
                cols[f"{out}/{inp}.phase_deg"] = np.degrees(np.unwrap(np.angle(h)))
        return pd.DataFrame(cols)


def excitation_name(model: Model) -> str:
    """``road`` for vehicle models, ``forcing`` for the SDOF."""
    return "road" if any(d.startswith("road") for d in model.disturbances) else "forcing"


def response(model: Model, params: Mapping[str, float] | None = None, frequency=None,
             speed: float = 10.0) -> FrequencyResponse:
    """Transmissibility of every output to the road (at ``speed``, m/s; both
    tracks in phase, then ``road_left`` and ``road_right`` alone for models with
    two tracks) and to each actuator, over ``frequency`` (Hz; default
    ``FREQUENCIES``)."""
    f = FREQUENCIES if frequency is None else np.asarray(frequency, dtype=float)
    omega = 2 * np.pi * f
    ss = model.state_space(params)
    A, B, L, C, D, E = (ss[k] for k in "ABLCDE")
    values = model.param_dict(params)

    def sampled(sides):
        w = model.excitation_samples(Harmonic(speed=speed, omega=omega, sides=sides), np.zeros(1), values)
        return np.broadcast_to(np.asarray(w, dtype=complex), (L.shape[1], f.size))

    road_inputs = {excitation_name(model): sampled((1.0, 1.0))}
    left = sampled((1.0, 0.0))
    if not np.array_equal(left, road_inputs[excitation_name(model)]):  # a model with two tracks
        road_inputs.update(road_left=left, road_right=sampled((0.0, 1.0)))
    n, nr = A.shape[0], len(road_inputs)
    W = np.stack(list(road_inputs.values()), axis=1)  # n_w × n_roads × n_f
    H = np.empty((C.shape[0], nr + B.shape[1], f.size), dtype=complex)
    for k, w in enumerate(omega):
        rhs = np.column_stack([L @ W[:, :, k], B])
        X = np.linalg.solve(1j * w * np.eye(n) - A, rhs)
        H[:, :, k] = C @ X + np.column_stack([E @ W[:, :, k], D])
    return FrequencyResponse(model, f, tuple(road_inputs) + model.inputs, model.output_names, H,
                             model.modes(params))


PANELS = (("displacement", "displacement", "m"), ("acceleration", "acceleration", "m/s²"),
          ("seat_acceleration", "seat acceleration", "m/s²"), ("travel", "suspension travel", "m"),
          ("tire_load_ratio", "tyre load ratio", "–"))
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


class FrequencyResult(Result):
    """What ``susopt frequency`` reports: the :class:`FrequencyResponse`
    ``response`` at the road's speed, its ``modes`` and the config."""

    command = "frequency"

    def __init__(self, config, response: FrequencyResponse, speed: float):
        self.config, self.response, self.speed, self.modes = config, response, speed, response.modes

    def to_frame(self):
        return self.response.frame()

    def plot(self) -> dict:
        c = self.config
        what = f"road at {self.speed:g} m/s" if self.response.inputs[0] == "road" else "forcing"
        return {"frequency_response": figure(self.response, f"{c.name}: {c.model.kind}, transmissibility ({what})")}

    def _write(self, folder):
        folder.csv("frequency_response.csv", self.to_frame())
        folder.json("frequency_response.json", {
            "name": self.config.name, "model": self.config.model.kind, "speed": self.speed,
            "inputs": list(self.response.inputs), "outputs": list(self.response.outputs),
            "modes": [m.as_dict() for m in self.modes],
            "units": {"speed": "m/s", "frequency_hz": "Hz", "phase_deg": "degree",
                      "magnitude": "output unit per m of road (per N of forcing or actuator force)",
                      "modes": {"frequency_hz": "Hz", "damping_ratio": "–"}}})


def frequency(config, frequencies=None) -> FrequencyResult:
    """Transmissibility of ``config`` (a path, a dict of tables or a Config) at
    its road speed, over ``frequencies`` (Hz; default :data:`FREQUENCIES`)."""
    from .config import load
    config = load(config)
    speed = getattr(config.excitation, "speed", 10.0)
    return FrequencyResult(config, response(config.model, config.params, frequencies, speed=speed), speed)


def cli(config, out, args) -> int:
    """``susopt frequency``: frequency_response.csv/.json/.png in ``out``."""
    import sys

    result = frequency(config)
    result.save(out)
    for mode in result.modes:
        print(f"mode {mode.frequency_hz:10.4f} Hz   damping ratio {mode.damping_ratio:.4f}")
    print(f"wrote {out}/frequency_response.csv, frequency_response.json, frequency_response.png", file=sys.stderr)
    return 0

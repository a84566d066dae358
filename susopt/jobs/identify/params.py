"""``params.toml`` of an identification, and the MR damper bridge to ``susopt control``.

The file holds the identified ``[model.params]`` (ready to paste into a
config) and, for a damper, a ``[damper]`` table with the keys of
:class:`susopt.controllers.MRDamper` (Bingham form:
:data:`susopt.models.dampers.DAMPER_KEYS`), which a controller reads
(:func:`susopt.controllers.mr_damper.identified_damper`) with
``[controllers.<name>] kind = "mr_damper", params = "<path to params.toml>"``.
For a ``bingham`` fit those are the identified values; for the Spencer model
they are its Bingham equivalent: the least-squares Bingham fit (non-negative
coefficients, v_ref from a grid) to the identified model's own force on the
fit record. The command of the controller is then the coil input of the
record (the driver voltage, V); the force offset f0 is a static preload,
absorbed in the vehicle's static equilibrium.
"""

from __future__ import annotations

import json

import numpy as np

from ...errors import printable
from ...models.dampers import DAMPER_KEYS

V_REF_GRID = (0.002, 0.005, 0.01, 0.02, 0.05)
"""Velocity scales (m/s) tried for the Bingham equivalent of a Spencer fit."""


def bingham_equivalent(velocity, voltage, force) -> dict:
    """Bingham coefficients (>= 0) and f0 fitting ``force`` (N) from the stroke
    velocity (m/s) and the filtered coil input (V); ``rmse`` (N) of that fit."""
    from scipy.optimize import nnls
    best = None
    for v_ref in V_REF_GRID:
        c = np.tanh(velocity / v_ref)
        A = np.column_stack([velocity, voltage * velocity, c, voltage * c, np.ones_like(c), -np.ones_like(c)])
        coef, norm = nnls(A, force)
        if best is None or norm < best[1]:
            best = (coef, norm, v_ref)
    coef, norm, v_ref = best
    return {"c0_a": coef[0], "c0_b": coef[1], "fc_a": coef[2], "fc_b": coef[3], "v_ref": v_ref,
            "f0": coef[4] - coef[5], "rmse": norm / np.sqrt(force.size)}


def _number(value: float) -> str:
    return repr(float(value))


def toml_text(result) -> str:
    """The text of params.toml for an :class:`IdentifyResult`."""
    cfg = result.config
    system = cfg.system
    lines = [(f"# susopt identify: {system.kind} identified from {printable(cfg.record.path.name)}, window "
              f"[{cfg.record.window[0]:g}, {cfg.record.window[1]:g}] s ({result.status})"),
             ("# estimated parameters carry their standard error (white-noise formula, then the robust one "
              "allowing for autocorrelated residuals) in the comment; the others were fixed"), "",
             "[model]", f'kind = "{system.kind}"', "", "[model.params]"]
    for q in system.params:
        value = result.values[q.name]
        est = result.parameters.get(q.name)
        note = (f"{q.unit}, std error {est['std_error']:.4g}, robust {est['std_error_robust']:.4g}" if est
                else f"{q.unit}, fixed")
        lines.append(f"{q.name} = {_number(value)}  # {note}")
    if result.damper is not None:
        lines += ["", "# for `susopt control`: [controllers.<name>] kind = \"mr_damper\", params = \"<this file>\"",
                  f"# ({result.damper['source']}; command = coil input in V, force offset f0 not used)",
                  "[damper]"]
        lines += [f"{k} = {_number(result.damper[k])}" for k in DAMPER_KEYS]
        lines.append(f"source = {json.dumps(printable(result.damper['source']))}  # named by `susopt control`")
    return "\n".join(lines) + "\n"

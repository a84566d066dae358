"""Damper physics with one sign convention: magnetorheological (MR) dampers.

The convention of the whole project (docs/nonlinear.md): the stroke x (m) and
the stroke velocity v = dx/dt (m/s) are positive in extension (rebound), and
the damper force F (N) is positive when it resists extension (tension), as a
rig load cell between the damper's ends reads it. On a vehicle the force on
the body (positive pushing the body up, :class:`susopt.controllers.MRDamper`)
is −F. Every function takes numbers or CasADi expressions.

- :func:`bingham_force`: Stanway, Sproston & Stevens (1987), "Non-linear
  modelling of an electro-rheological vibration damper", J. Electrostatics 20,
  as reviewed by Spencer et al. (1997), with the Coulomb term smoothed at the
  velocity scale v_ref so that F is continuous in v::

      F = (c0_a + c0_b i) v + (fc_a + fc_b i) tanh(v / v_ref) + f0

  (i the coil input: a current in A or a driver voltage in V); both terms
  oppose v, so without f0 the damper only dissipates (F v >= 0).
- :func:`spencer`: Spencer, Dyke, Sain & Carlson (1997), "Phenomenological
  model for magnetorheological dampers", ASCE J. Eng. Mech. 123(3), 230-238,
  with an additive force offset f0 (the accumulator preload otherwise enters
  as −k1 x0)::

      F  = c1 y' + k1 (x − x0) + f0
      z' = −gamma |x' − y'| z |z|^(n−1) − beta (x' − y') |z|^n + A (x' − y')
      y' = (alpha z + c0 x' + k0 (x − y)) / (c0 + c1)
      alpha = alpha_a + alpha_b u,  c1 = c1a + c1b u,  c0 = c0a + c0b u
      u' = −eta (u − v_in)

- The coil input i follows its command through the first-order filter
  u' = −eta (u − command) of both models (:func:`coil_rate`; exactly
  discretised over a held command by :func:`coil_after`).
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import numpy as np

from .base import Param

SPENCER = (
    Param("c0a", 2100.0, "N s/m", "viscous damping at large velocity, 0 V", "nonnegative"),
    Param("c0b", 350.0, "N s/(m V)", "viscous damping at large velocity, per V", None),
    Param("k0", 4690.0, "N/m", "stiffness at large velocity", "nonnegative"),
    Param("c1a", 28300.0, "N s/m", "viscous damping at low velocity (roll-off), 0 V"),
    Param("c1b", 295.0, "N s/(m V)", "viscous damping at low velocity, per V", None),
    Param("k1", 500.0, "N/m", "accumulator stiffness", "nonnegative"),
    Param("x0", 0.143, "m", "initial displacement of the accumulator spring k1", None),
    Param("alpha_a", 14000.0, "N/m", "Bouc-Wen evolutionary coefficient, 0 V", None),
    Param("alpha_b", 69500.0, "N/(m V)", "Bouc-Wen evolutionary coefficient, per V", None),
    Param("gamma", 3.63e6, "1/m^2", "Bouc-Wen shape parameter gamma", None),
    Param("beta", 3.63e6, "1/m^2", "Bouc-Wen shape parameter beta", None),
    Param("A", 301.0, "-", "Bouc-Wen amplitude A", None),
    Param("n", 2.0, "-", "Bouc-Wen exponent n (>= 1)"),
    Param("eta", 190.0, "1/s", "voltage (current driver) filter rate"),
    Param("f0", 0.0, "N", "force offset (adds to -k1 x0)", None),
)
"""Spencer et al. (1997) identified values for their prototype damper, in SI."""

BINGHAM = (
    Param("c0_a", 2100.0, "N s/m", "viscous damping, 0 V", "nonnegative"),
    Param("c0_b", 350.0, "N s/(m V)", "viscous damping per V", None),
    Param("fc_a", 100.0, "N", "yield (Coulomb) force, 0 V", "nonnegative"),
    Param("fc_b", 400.0, "N/V", "yield force per V", None),
    Param("v_ref", 0.01, "m/s", "velocity scale of the smoothed Coulomb term"),
    Param("eta", 190.0, "1/s", "voltage (current driver) filter rate"),
    Param("f0", 0.0, "N", "force offset (accumulator preload)", None),
)
"""Bingham parameters (SI) of a damper identified on a rig, coil input in V."""

DAMPER_KEYS = ("c0_a", "c0_b", "fc_a", "fc_b", "v_ref", "eta", "i_max")
"""A Bingham damper as a table (the ``[damper]`` table of an identification's
params.toml, read by :func:`susopt.controllers.mr_damper.identified_damper`):
the coefficients of :func:`bingham_force`, the coil filter rate eta (1/s) and
the largest coil input i_max."""

TINY = 1e-150
"""|z| is floored here inside |z|^n so that d/dn stays finite at z = 0."""


def bingham_force(velocity, coil, c0_a, c0_b, fc_a, fc_b, v_ref, f0=0.0):
    """Bingham force F (N, positive resisting extension) at the stroke
    velocity ``velocity`` (m/s, extension positive) and coil input ``coil``
    (A or V; the coefficients per unit of it); see the module docstring."""
    return (c0_a + c0_b * coil) * velocity + (fc_a + fc_b * coil) * ca.tanh(velocity / v_ref) + f0


def bingham_coil(force, velocity, c0_a, c0_b, fc_a, fc_b, v_ref):
    """The coil input at which the Bingham force (f0 = 0) has the magnitude
    |``force``| (N) at the stroke velocity ``velocity`` (m/s):
    i = (|F| − c0_a |v| − fc_a tanh(|v|/v_ref)) / (c0_b |v| + fc_b tanh(|v|/v_ref)),
    the denominator floored at 1e-12; not clipped to the coil's range (a
    negative i: the off state already exceeds |F|)."""
    speed = ca.fabs(velocity)
    coulomb = ca.tanh(speed / v_ref)
    return (ca.fabs(force) - c0_a * speed - fc_a * coulomb) / ca.fmax(c0_b * speed + fc_b * coulomb, 1e-12)


def coil_rate(coil, command, eta):
    """d(coil)/dt = −eta (coil − command) (1/s · unit of the coil input)."""
    return -eta * (coil - command)


def coil_after(coil, command, eta: float, dt: float):
    """The coil input ``dt`` (s) later under the command held: the exact
    solution of :func:`coil_rate`, coil + (1 − e^(−eta dt)) (command − coil)."""
    lag = 1.0 - np.exp(-eta * dt)
    return coil + lag * (command - coil)


def spencer(state, displacement, velocity, voltage, P: Mapping):
    """The Spencer et al. (1997) model: ``(rates, force)``.

    ``state`` = (z (m), y (m), u (V)): the Bouc-Wen variable, the internal
    displacement and the filtered coil voltage; ``displacement`` x (m),
    ``velocity`` x' (m/s) and ``voltage`` (V) the inputs; ``P`` maps the names of
    :data:`SPENCER` to values. ``rates`` = (z', y', u'); ``force`` F (N,
    positive resisting extension). |z| is floored at :data:`TINY` in |z|^n.
    """
    z, y, u = state
    c0 = P["c0a"] + P["c0b"] * u
    c1 = P["c1a"] + P["c1b"] * u
    alpha = P["alpha_a"] + P["alpha_b"] * u
    ydot = (alpha * z + c0 * velocity + P["k0"] * (displacement - y)) / (c0 + c1)
    rel = velocity - ydot
    az = ca.fmax(ca.fabs(z), TINY)
    zn = az ** P["n"]
    zdot = -P["gamma"] * ca.fabs(rel) * z * az ** (P["n"] - 1) - P["beta"] * rel * zn + P["A"] * rel
    force = c1 * ydot + P["k1"] * (displacement - P["x0"]) + P["f0"]
    return (zdot, ydot, coil_rate(u, voltage, P["eta"])), force

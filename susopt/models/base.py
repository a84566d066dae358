"""The one model abstraction: a lumped-parameter ODE built once in CasADi SX.

A model is ``dx/dt = f(x, u, w, p)`` with named outputs ``y = h(x, u, w, p)``:

- ``x`` states (SI units, measured from static equilibrium),
- ``u`` actuator inputs (N; positive pushes the body up and the wheel down),
- ``w`` disturbance inputs (road displacement and rate per wheel, or a force),
- ``p`` named parameters with defaults, units and admissible ranges.

Linear models expose the state space ``dx/dt = A x + B u + L w``,
``y = C x + D u + E w`` by CasADi Jacobians of ``f`` and ``h``: no matrix is
typed by hand. ``roles`` tells the metrics which outputs are the primary
displacement, the body acceleration, the suspension travels and the tyre load
ratios.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import LinearisationWarning

GRAVITY = 9.81
"""Gravitational acceleration used for static wheel loads, m/s^2."""

PLAUSIBLE = {"kg": 1e6, "N/m": 1e10, "N s/m": 1e8, "m": 100.0, "kg m^2": 1e7}
"""Largest magnitude accepted for a parameter of each unit (SI): far beyond any
vehicle, small enough that a typo such as 1e300 is refused before any work."""


@dataclass(frozen=True)
class Param:
    """A named model parameter.

    ``minimum`` is ``"positive"`` (value > 0, masses and stiffnesses),
    ``"nonnegative"`` (value >= 0, damping), ``None`` (any finite value) or
    ``"derived"`` (computed by the model from the others, e.g. the static
    equilibrium: never set by the user).
    """

    name: str
    default: float
    unit: str
    description: str
    minimum: str | None = "positive"

    def check(self, value: float) -> str | None:
        """Return a problem description, or None when ``value`` is admissible."""
        if self.minimum == "derived":
            return "is computed by susopt (the static equilibrium) and cannot be set"
        if not np.isfinite(value):
            return f"must be a finite number, got {value!r}"
        largest = PLAUSIBLE.get(self.unit, np.inf)
        if abs(value) > largest:
            return f"must be at most {largest:g} {self.unit} in magnitude (physically plausible), got {value!r}"
        if self.minimum == "positive" and value <= 0:
            return f"must be > 0 ({self.unit}), got {value!r}"
        if self.minimum == "nonnegative" and value < 0:
            return f"must be >= 0 ({self.unit}), got {value!r}"
        return None


@dataclass(frozen=True)
class Mode:
    """One mode of the linearised model (MATLAB ``damp`` convention).

    A complex pair λ, λ* is one mode with ``frequency_hz = |λ|/2π`` and
    ``damping_ratio = -Re λ/|λ|``. A real eigenvalue λ is its own mode with
    ``frequency_hz = |λ|/2π`` and ``damping_ratio = -sign(λ)`` (1 for a stable
    real pole); ``oscillatory`` is False for those.
    """

    frequency_hz: float
    damping_ratio: float
    oscillatory: bool

    def as_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "oscillatory": self.oscillatory}


@dataclass
class Model:
    """A CasADi SX model; see the module docstring for the meaning of the fields.

    ``excitation_samples(excitation, t, params)`` returns the disturbance
    vector ``w`` at the times ``t`` (shape ``(n_w, len(t))``) for a road or
    forcing object; it is the only model-specific link to
    ``susopt.excitation.roads`` (None for a model driven by measured inputs
    only, the identification systems).

    ``static`` (nonlinear models) is a Function p -> values of the
    ``derived`` parameters (the static equilibrium), which
    :meth:`param_vector` and :meth:`complete` fill in; ``nonlinear`` makes the
    linear analyses (:meth:`state_space`) say that they linearise.

    Built by the builders where the model has them (else None or empty):

    - ``statics`` (nonlinear corners): Function p -> per corner at the static
      equilibrium (``susopt.models.suspension.STATICS``: wheel and spring
      compression (m), spring and stop forces (N), stop clearances (m),
      then tire_load (N)), and residual: largest static force residual / weight;
    - ``kinks`` (nonlinear corners): Function (x, u, w, p) -> g, the
      expressions whose zeros are the kinks of the right-hand side (table
      points, damper zero and knee velocities, tyre lift-off);
    - ``damper_curve`` (nonlinear corners): corner group prefix ("",
      "front", "rear") -> Function (v (m/s), p) -> damper force (N, positive
      resisting extension);
    - ``corners`` / ``corner_groups``: output suffix and group prefix of each
      corner (nonlinear corners); ``groups``: group prefix -> its
      :class:`susopt.models.elements.Group`;
    - ``lagrangian`` (half and full car): the :class:`susopt.models.lagrange.Lagrangian`;
      ``energy``: Function (x, u, w, p) -> (stored energy T + V (J),
      dissipated power 2D, road power, actuator power (W)).

    Set by :func:`susopt.config.load.load`: ``static_report`` (nonlinear
    corners: the static equilibrium of the configured design,
    {spring_compression, tire_load}; None otherwise) and ``initial_state``
    (the configured initial condition).

    Computed from the fields: ``output_names``, ``f`` (x, u, w, p) -> xdot and
    ``h`` (x, u, w, p) -> y (all outputs stacked).
    """

    kind: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    disturbances: tuple[str, ...]
    params: tuple[Param, ...]
    x: ca.SX
    u: ca.SX
    w: ca.SX
    p: ca.SX
    rhs: ca.SX
    outputs: dict[str, ca.SX]
    roles: dict[str, tuple[str, ...]]
    excitation_samples: Callable[[object, np.ndarray, Mapping[str, float]], np.ndarray] | None = None
    initial_state: np.ndarray = field(default=None)
    description: str = ""
    static: ca.Function | None = None
    nonlinear: bool = False
    statics: ca.Function | None = None
    kinks: ca.Function | None = None
    damper_curve: dict[str, ca.Function] = field(default_factory=dict)
    corners: tuple[str, ...] = ()
    corner_groups: tuple[str, ...] = ()
    # elements.Group and lagrange.Lagrangian import this module: named, not imported
    groups: dict[str, Group] = field(default_factory=dict)  # noqa: F821
    lagrangian: Lagrangian | None = None  # noqa: F821
    energy: ca.Function | None = None
    static_report: dict | None = None
    output_names: tuple[str, ...] = field(init=False, repr=False)
    f: ca.Function = field(init=False, repr=False)
    h: ca.Function = field(init=False, repr=False)
    _state_space: ca.Function = field(init=False, repr=False)
    _linearised: bool = field(init=False, default=False, repr=False)

    def __post_init__(self):
        if self.initial_state is None:
            self.initial_state = np.zeros(len(self.states))
        self.initial_state = np.asarray(self.initial_state, dtype=float)
        args = [self.x, self.u, self.w, self.p]
        names = ["x", "u", "w", "p"]
        self.output_names = tuple(self.outputs)
        y = ca.vertcat(*self.outputs.values())
        self.f = ca.Function("f", args, [self.rhs], names, ["xdot"])
        self.h = ca.Function("h", args, [y], names, ["y"])
        jac = [ca.jacobian(e, v) for e in (self.rhs, y) for v in (self.x, self.u, self.w)]
        self._state_space = ca.Function("state_space", args, jac, names,
                                        ["A", "B", "L", "C", "D", "E"])

    # -- parameters -----------------------------------------------------------
    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(q.name for q in self.params)

    @property
    def defaults(self) -> dict[str, float]:
        return {q.name: q.default for q in self.params}

    def param(self, name: str) -> Param:
        for q in self.params:
            if q.name == name:
                return q
        raise KeyError(name)

    def param_vector(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """Parameter vector in model order: defaults overridden by ``values``."""
        merged = self.defaults
        for name, value in (values or {}).items():
            if name not in merged:
                raise KeyError(f"{self.kind} has no parameter {name!r}")
            merged[name] = float(value)
        return self.complete(np.array([merged[q.name] for q in self.params]))

    @property
    def derived(self) -> list[int]:
        """Positions of the derived parameters in the parameter vector."""
        return [i for i, q in enumerate(self.params) if q.minimum == "derived"]

    def complete(self, p):
        """``p`` with its derived entries recomputed from the others: a
        vector (numpy, or CasADi SX/MX for NLPs), or numpy rows (n × n_p)."""
        if self.static is None:
            return p
        idx = self.derived
        if isinstance(p, np.ndarray):
            out = np.array(p, dtype=float)
            rows = np.atleast_2d(out)
            rows[:, idx] = np.array(self.static.map(len(rows))(rows.T)).T
            return rows.reshape(out.shape)
        values = self.static(p)
        keep = [i for i in range(self.p.numel()) if i not in idx]
        parts = {i: p[i] for i in keep}
        parts.update({k: values[j] for j, k in enumerate(idx)})
        return ca.vertcat(*[parts[i] for i in range(self.p.numel())])

    def param_dict(self, values: Mapping[str, float] | None = None) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.param_names, self.param_vector(values))}

    # -- linear analysis ------------------------------------------------------
    def state_space(self, values: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
        """Matrices A, B, L, C, D, E at the equilibrium (Jacobians of f and h).

        A nonlinear model is linearised at its static equilibrium (a warning
        says so); at a kink (an asymmetric damper at rest) the slope is the
        mean of the two one-sided slopes (``susopt.models.elements``)."""
        if self.nonlinear and not self._linearised:
            import warnings
            self._linearised = True  # one line per model
            warnings.warn(f"the {self.kind} model is nonlinear: modes, frequency responses, the dt "
                          "stability check and LQR/MPC plants use its linearisation at the static "
                          "equilibrium (kinks: mean of the one-sided slopes)", LinearisationWarning, stacklevel=1)
        mats = self._state_space(np.zeros(self.x.numel()), np.zeros(self.u.numel()),
                                 np.zeros(self.w.numel()), self.param_vector(values))
        return {k: np.array(m, dtype=float) for k, m in zip("ABLCDE", mats)}

    def eigenvalues(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        return np.linalg.eigvals(self.state_space(values)["A"])

    def modes(self, values: Mapping[str, float] | None = None) -> list[Mode]:
        """Modes ascending in undamped natural frequency (see :class:`Mode`)."""
        return modes_from_eigenvalues(self.eigenvalues(values))

    def output_index(self, name: str) -> int:
        return self.output_names.index(name)


def modes_from_eigenvalues(eigs: Sequence[complex], imag_tol: float = 1e-9) -> list[Mode]:
    """Group eigenvalues into modes: one per complex pair, one per real eigenvalue."""
    out = []
    for lam in eigs:
        mag = abs(lam)
        if abs(lam.imag) > imag_tol * max(mag, 1.0):
            if lam.imag > 0:
                out.append(Mode(float(mag / (2 * np.pi)), float(-lam.real / mag), True))
        else:
            zeta = float(-np.sign(lam.real)) if mag > 0 else float("nan")
            out.append(Mode(float(mag / (2 * np.pi)), zeta, False))
    return sorted(out, key=lambda m: (m.frequency_hz, m.damping_ratio))


def symbols(prefix: str, names: Sequence[str]) -> ca.SX:
    """Column of SX symbols named ``prefix.name``."""
    return ca.vertcat(*[ca.SX.sym(f"{prefix}.{n}") for n in names]) if names else ca.SX(0, 1)

"""Controller interface and closed-loop simulation.

A controller samples the plant every ``dt`` seconds (its own sample time, a
multiple of the simulation step): it sees the measured state ``x`` (and, when
``preview > 0``, the road ahead: the disturbance at the next ``preview``
controller samples) and returns one *command* per actuator, held constant
until the next sample (zero-order hold). Its :class:`Actuator` turns the
command into the actuator force at every integration stage:

- :class:`Active`: the command is the force (N), saturated at ``limit``;
- :class:`VariableDamper`: the command is a damping coefficient (N s/m),
  clipped to ``[c_min, c_max]``; the force ``-c · v`` (``v`` the stroke
  velocity) can only dissipate;
- ``susopt.controllers.mr_damper.MRDamper``: the command is the coil current.

Because a semi-active force is computed from the stroke velocity at the
plant's own rate, the controller rate cannot make it inject energy.

Actuator ``i`` acts across suspension travel ``i`` (``model.roles["travel"]``
in the order of ``model.inputs``; travel = body corner minus wheel, positive
in extension). Its force is positive when it pushes the body up and the wheel
down, so the power it delivers is ``force · stroke velocity``.

:class:`ClosedLoop` runs a controller on a :class:`susopt.sim.simulation.Simulation`
with RK4 (or Euler) at the simulation step. Controllers with a symbolic
``law`` (passive, sky/groundhook, MR damper, LQR, sliding mode) run as one
CasADi Function: ``mapaccum`` over controller periods of (law, then
``mapaccum`` of plant steps), compiled; it is also returned by
:meth:`ClosedLoop.function` as a differentiable rollout in the law's
parameters for tuning. Other controllers (MPC) run a Python loop over
controller samples only, each calling one compiled Function for a whole
controller period.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ..models.base import Model
from ..sim.compile import Evaluator, compiled
from ..sim.integrate import step_function
from ..sim.simulation import Simulation, Trajectory


# -- actuators -----------------------------------------------------------------
class Actuator:
    """Map of commands (one per actuator) to forces (N) given the stroke velocity (m/s)."""

    semi_active = False
    command_unit = "N"

    def force(self, command: ca.SX, velocity: ca.SX) -> ca.SX:
        raise NotImplementedError


@dataclass(frozen=True)
class Active(Actuator):
    """Force actuator: force = command saturated at ±``limit`` (N; inf: none)."""

    limit: float = np.inf

    def force(self, command, velocity):
        if not np.isfinite(self.limit):
            return command
        return ca.fmin(ca.fmax(command, -self.limit), self.limit)


@dataclass(frozen=True)
class VariableDamper(Actuator):
    """Continuously variable damper: force = -clip(c, c_min, c_max) · v, c in N s/m."""

    c_min: float = 300.0
    c_max: float = 4000.0
    semi_active = True
    command_unit = "N s/m"

    def force(self, command, velocity):
        return -ca.fmin(ca.fmax(command, self.c_min), self.c_max) * velocity


# -- plant geometry --------------------------------------------------------------
@dataclass
class Plant:
    """A model at fixed parameter values, with the actuator geometry.

    ``body``, ``wheel``, ``stroke`` are SX expressions (n_u entries) in the
    model's states: the displacement of the body attachment point, of the
    wheel and the travel of each actuator; ``*_velocity`` their rates.
    ``state_space`` holds A, B, L, C, D, E at ``params``.
    """

    model: Model
    params: dict[str, float]

    def __post_init__(self):
        model = self.model
        travel = model.roles.get("travel", ())
        if len(travel) != model.u.numel():
            raise ValueError(f"{model.kind}: need one suspension travel per actuator "
                             f"({model.u.numel()} inputs, {len(travel)} travel outputs)")
        stroke, wheel = [], []
        for name in travel:
            expr = model.outputs[name]
            jac = ca.jacobian(expr, model.x)
            idx = [j for j in range(model.x.numel())
                   if jac[j].is_constant() and float(ca.evalf(jac[j])) == -1.0]
            if len(idx) != 1 or ca.depends_on(expr, ca.vertcat(model.u, model.w)):
                raise ValueError(f"{model.kind}: travel {name!r} must be body corner minus one wheel "
                                 "state, depending on the states only")
            stroke.append(expr)
            wheel.append(model.x[idx[0]])
        self.stroke, self.wheel = ca.vertcat(*stroke), ca.vertcat(*wheel)
        self.body = self.stroke + self.wheel
        rate = lambda e: ca.jtimes(e, model.x, model.rhs)  # noqa: E731 (positions: no u, w)
        self.stroke_velocity, self.wheel_velocity = rate(self.stroke), rate(self.wheel)
        self.body_velocity = rate(self.body)
        self.p = model.param_vector(self.params)
        self.state_space = model.state_space(self.params)

    @property
    def n_u(self) -> int:
        return self.model.u.numel()


# -- controllers -----------------------------------------------------------------
class Controller:
    """Base controller. Subclasses set ``kind`` and implement :meth:`bind` and
    either :meth:`law` (symbolic, preferred) or :meth:`command`.

    ``dt`` is the sample time (s); ``preview`` the number of future controller
    samples of the road the controller receives (0: the current sample only);
    ``actuator`` turns commands into forces; ``replaces`` names model
    parameters set to 0 for this controller's plant (the passive dampers a
    semi-active device replaces). ``model_params`` overrides parameters of the
    controller's own (design) model only, for robustness studies: the plant
    keeps its values. ``solve_times`` collects per-sample solve times (s) of
    optimisation-based controllers.
    """

    kind = "controller"
    optimisation = False

    def __init__(self, name: str | None = None, dt: float = 0.001, actuator: Actuator | None = None,
                 preview: int = 0, replaces: Sequence[str] = (), model_params: Mapping[str, float] | None = None):
        self.name = name or self.kind
        self.model_params = dict(model_params or {})
        self.dt = float(dt)
        self.actuator = actuator if actuator is not None else Active()
        self.preview = int(preview)
        self.replaces = tuple(replaces)
        self.plant: Plant | None = None
        self.solve_times: list[float] = []

    # subclass API -------------------------------------------------------------
    def bind(self, plant: Plant) -> None:
        """Build everything that depends on the model (gains, QP, ``_law``)."""
        self.plant = plant
        self.__dict__.pop("_numeric_law", None)

    n_state = 0
    """Number of the controller's own states (integrators, filters)."""

    def parameters(self) -> dict[str, np.ndarray]:
        """Named tunable parameters of :meth:`law` and their values."""
        return {}

    def law(self) -> ca.Function | None:
        """Symbolic law ``(xc, x, w, theta) -> (command, xc_next)``, or None.

        ``xc`` the controller state (``n_state``), ``x`` the plant state,
        ``w`` the current disturbance sample, ``theta`` the parameters of
        :meth:`parameters` stacked (each flattened column-major). Subclasses
        build it in :meth:`bind` and store it as ``self._law``.
        """
        return getattr(self, "_law", None)

    def start(self) -> ca.Function:
        """``x0 -> xc0``: the controller state at the first sample (default:
        zeros). Subclasses may store their own as ``self._start`` in :meth:`bind`."""
        f = getattr(self, "_start", None)
        if f is None:
            x = ca.SX.sym("x", self.plant.model.x.numel())
            f = ca.Function("start", [x], [ca.DM.zeros(self.n_state)])
        return f

    def reset(self) -> None:
        self.solve_times = []
        self._xc = None

    def command(self, t: float, x: np.ndarray, road: np.ndarray) -> np.ndarray:
        """Commands at time ``t`` (s) for the state ``x``; ``road`` is the
        disturbance at this and the next ``preview`` samples, n_w × (preview+1)."""
        if self._xc is None:
            self._xc = np.array(self.start()(x)).ravel()
        u, self._xc = self._numeric_law(self._xc, x, road[:, 0], self.theta())
        return u.ravel()

    def set_parameters(self, values: Mapping[str, object]) -> None:
        """Set tunable parameters by name (as returned by :meth:`parameters`);
        the law takes them as ``theta``, so nothing is rebuilt."""
        current = self.parameters()
        for name, value in values.items():
            if name not in current:
                raise KeyError(f"{self.name}: no tunable parameter {name!r}; have {sorted(current)}")
            shape = np.shape(getattr(self, name))
            value = np.reshape(np.asarray(value, dtype=float), current[name].shape)
            setattr(self, name, value.reshape(shape) if shape else float(value.ravel()[0]))

    def theta_layout(self) -> dict[str, tuple[slice, tuple[int, ...]]]:
        """Where each parameter sits in ``theta`` (column-major) and its shape."""
        out, k = {}, 0
        for name, value in self.parameters().items():
            out[name] = (slice(k, k + value.size), value.shape)
            k += value.size
        return out

    # helpers --------------------------------------------------------------------
    def theta(self) -> np.ndarray:
        values = [np.ravel(v, order="F") for v in self.parameters().values()]
        return np.concatenate(values) if values else np.zeros(0)

    @cached_property
    def _numeric_law(self):
        return Evaluator(self.law())

    def symbols(self):
        """Fresh symbols (xc, x, w, theta) for building :meth:`law`."""
        m = self.plant.model
        return (ca.SX.sym("xc", self.n_state), ca.SX.sym("x", m.x.numel()),
                ca.SX.sym("w", m.w.numel()), ca.SX.sym("theta", self.theta().size))

    def at_state(self, expr, x):
        """A plant expression (in model.x, model.p) at the symbol ``x``, parameters fixed."""
        m = self.plant.model
        return ca.substitute(ca.substitute(expr, m.p, ca.DM(self.plant.p)), m.x, x)


# -- closed loop -------------------------------------------------------------------
@dataclass
class ClosedLoopRun:
    """One closed-loop run: ``trajectory`` (states, outputs, road on the
    simulation grid), ``forces`` (n_u × (N+1), N), ``commands`` per controller
    sample (n_u × n_samples, as applied), ``power`` delivered by each actuator
    (n_u × (N+1), W; negative: dissipated), ``solve_times`` (s), the commands
    as computed (``sent``: earlier than applied by the controller's delay), the
    ``measurements`` the controller saw per sample and the ``road`` at the
    controller samples (n_w × (n_samples + preview))."""

    controller: Controller
    trajectory: Trajectory
    forces: np.ndarray
    commands: np.ndarray
    power: np.ndarray
    solve_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sent: np.ndarray | None = None
    measurements: np.ndarray | None = None
    road: np.ndarray | None = None

    def metrics(self, band: float | None = None) -> dict:
        """The metrics (docs/metrics.md) plus max_force (N), energy_used (J: positive
        actuator work, trapezoidal), energy_dissipated (J) and, for
        optimisation-based controllers, solve_time_median/p95/max (s)."""
        from ..metrics import registry as _metrics
        out = self.trajectory.metrics(**({} if band is None else {"band": band}), every=True)
        t = self.trajectory.t
        out["max_force"] = float(_metrics.peak(self.forces).max())
        out["energy_used"] = float(np.trapezoid(np.maximum(self.power, 0).sum(0), t))
        out["energy_dissipated"] = float(np.trapezoid(np.maximum(-self.power, 0).sum(0), t))
        if self.controller.optimisation and self.solve_times.size:
            s = self.solve_times
            out.update(solve_time_median=float(np.median(s)), solve_time_p95=float(np.percentile(s, 95)),
                       solve_time_max=float(s.max()))
        return out


class ClosedLoop:
    """``controller`` on the plant of ``simulation`` (its model, road and grid).

    ``params`` overrides the simulation's parameters (``simulation.params``; the
    controller's ``replaces`` are set to 0 on top). The controller sample time must be a whole number of
    simulation steps. Functions are built once here and reused by every run.
    """

    def __init__(self, controller: Controller, simulation: Simulation,
                 params: Mapping[str, float] | None = None, compile: bool = True):
        self.controller, self.simulation = controller, simulation
        model = simulation.model
        values = dict(params or {})
        values.update({name: 0.0 for name in controller.replaces})
        self.plant = Plant(model, simulation.param_dict(values))
        ratio = controller.dt / simulation.dt
        self.m = int(round(ratio))
        if self.m < 1 or abs(ratio - self.m) > 1e-9 * ratio:
            raise ValueError(f"controller {controller.name!r}: dt = {controller.dt:g} s must be a "
                             f"multiple of the simulation dt = {simulation.dt:g} s")
        self.n_samples = -(-simulation.n_steps // self.m)
        self.n_ext = self.n_samples * self.m
        design = self.plant if not controller.model_params else \
            Plant(model, {**self.plant.params, **controller.model_params})
        controller.bind(design)
        self._compile = compile
        self._fn = compiled if compile else (lambda f: f)

    # -- building blocks ---------------------------------------------------------
    @cached_property
    def commanded_model(self) -> Model:
        """The model with the actuator inside: its inputs are the commands."""
        model, plant = self.simulation.model, self.plant
        cmd = ca.SX.sym("cmd", plant.n_u)
        force = self.controller.actuator.force(cmd, plant.stroke_velocity)
        rhs = ca.substitute(model.rhs, model.u, force)
        outputs = {k: ca.substitute(v, model.u, force) for k, v in model.outputs.items()}
        return dataclasses.replace(model, u=cmd, rhs=rhs, outputs=outputs)

    @cached_property
    def period(self) -> ca.Function:
        """``(x, cmd, W[3 n_w × m], p, h) -> X[n_x × m]``: one controller period."""
        model = self.commanded_model
        nx, nu, nw = model.x.numel(), model.u.numel(), model.w.numel()
        steps = step_function(model, self.simulation.method).mapaccum("steps", self.m)
        x, cmd, p, h = ca.MX.sym("x", nx), ca.MX.sym("cmd", nu), ca.MX.sym("p", model.p.numel()), ca.MX.sym("h")
        W = ca.MX.sym("W", 3 * nw, self.m)
        X = steps(x, ca.repmat(cmd, 1, self.m), W, ca.repmat(p, 1, self.m), ca.repmat(h, 1, self.m))
        return ca.Function("period", [x, cmd, W, p, h], [ca.densify(X)], ["x", "cmd", "W", "p", "h"], ["X"])

    @cached_property
    def logs(self) -> ca.Function:
        """``(X, CMD, W, p) -> (F, Y, P)`` on the extended grid: forces, outputs, power."""
        model, plant = self.simulation.model, self.plant
        cmd = ca.SX.sym("cmd", plant.n_u)
        force = self.controller.actuator.force(cmd, plant.stroke_velocity)
        sample = ca.Function("sample", [model.x, cmd, model.w, model.p],
                             [force, ca.substitute(ca.vertcat(*model.outputs.values()), model.u, force),
                              force * plant.stroke_velocity])
        n = self.n_ext + 1
        X, W = ca.MX.sym("X", model.x.numel(), n), ca.MX.sym("W", model.w.numel(), n)
        CMD, p = ca.MX.sym("CMD", plant.n_u, self.n_samples), ca.MX.sym("p", model.p.numel())
        F, Y, P = sample.map(n)(X, ca.mtimes(CMD, self._hold), W, ca.repmat(p, 1, n))
        return ca.Function("logs", [X, CMD, W, p], [ca.densify(v) for v in (F, Y, P)], ["X", "CMD", "W", "p"], ["F", "Y", "P"])

    @cached_property
    def _hold(self) -> ca.DM:
        """(n_samples × (n_ext+1)) 0/1 matrix: sample k uses command floor(k/m)."""
        k = np.arange(self.n_ext + 1)
        j = np.minimum(k // self.m, self.n_samples - 1)
        return ca.DM(ca.Sparsity.triplet(self.n_samples, self.n_ext + 1, j.tolist(), k.tolist()),
                     np.ones(k.size))

    def function(self) -> ca.Function:
        """Closed-loop rollout ``(x0, W, Wc, p, theta) -> (X, Y, F, CMD)``
        for a controller with a symbolic law: ``W`` the disturbance every dt/2
        (n_w × (2 n_ext + 1)), ``Wc`` at the controller samples
        (n_w × n_samples), ``theta`` the law's parameters. Differentiable in
        ``theta`` and ``p`` (smooth where the law is); not compiled."""
        law = self.controller.law()
        if law is None:
            raise ValueError(f"controller {self.controller.name!r} has no symbolic law")
        model = self.simulation.model
        nx, nw, nc = model.x.numel(), model.w.numel(), self.controller.n_state
        xs, wj = ca.MX.sym("xs", nx + nc), ca.MX.sym("w", nw)
        Wp, p, h = ca.MX.sym("W", 3 * nw, self.m), ca.MX.sym("p", model.p.numel()), ca.MX.sym("h")
        theta = ca.MX.sym("theta", law.size1_in(3))
        cmd, xc_next = law(xs[nx:], xs[:nx], wj, theta)
        Xp = self.period(xs[:nx], cmd, Wp, p, h)
        one = ca.Function("sample", [xs, Wp, wj, p, h, theta],
                          [ca.vertcat(Xp[:, -1], xc_next), Xp, cmd])
        loop = one.mapaccum("loop", self.n_samples, [0], [0])
        x0, W = ca.MX.sym("x0", nx), ca.MX.sym("W", nw, 2 * self.n_ext + 1)
        Wc = ca.MX.sym("Wc", nw, self.n_samples)
        n = self.n_samples
        _, Xs, CMD = loop(ca.vertcat(x0, self.controller.start()(x0)), self._stages(W), Wc,
                          ca.repmat(p, 1, n), ca.repmat(self.simulation.dt, 1, n), ca.repmat(theta, 1, n))
        X = ca.horzcat(x0, Xs)
        F, Y, _ = self.logs(X, CMD, W[:, ::2], p)
        return ca.Function("closed_loop", [x0, W, Wc, p, theta], [ca.densify(v) for v in (X, Y, F, CMD)],
                           ["x0", "W", "Wc", "p", "theta"], ["X", "Y", "F", "CMD"])

    def theta_function(self, x0: Sequence[float] | None = None) -> ca.Function:
        """``theta -> (X, Y, F)``: :meth:`function` on this loop's road, initial
        state and plant parameters, for gradient-based tuning of the law's
        parameters (``controller.theta_layout()`` names the entries)."""
        model = self.simulation.model
        x0 = model.initial_state if x0 is None else np.asarray(x0, dtype=float)
        W, Wc = self.disturbances()
        f = self.function()
        theta = ca.MX.sym("theta", f.size1_in(4))
        X, Y, F, _ = f(x0, W, Wc[:, :self.n_samples], self.plant.p, theta)
        n = self.simulation.n_steps + 1
        return ca.Function("closed_loop_theta", [theta], [X[:, :n], Y[:, :n], F[:, :n]],
                           ["theta"], ["X", "Y", "F"])

    @staticmethod
    def _stages(W):
        """Disturbance every dt/2 → per-step stage samples (3 n_w × N)."""
        return ca.vertcat(W[:, 0:-1:2], W[:, 1::2], W[:, 2::2])

    # -- inputs -----------------------------------------------------------------
    def disturbances(self):
        """(W every dt/2 on the extended grid, road at the controller samples
        and ``preview`` samples beyond: n_w × (n_samples + preview))."""
        sim, model, ctrl = self.simulation, self.simulation.model, self.controller
        t_half = 0.5 * sim.dt * np.arange(2 * self.n_ext + 1)
        W = model.excitation_samples(sim.excitation, t_half, self.plant.params)
        t_c = ctrl.dt * np.arange(self.n_samples + ctrl.preview)
        Wc = model.excitation_samples(sim.excitation, t_c, self.plant.params)
        return W, Wc

    # -- runs ---------------------------------------------------------------------
    @cached_property
    def _rollout(self):
        return Evaluator(self._fn(self.function()))

    @cached_property
    def _period(self):
        return Evaluator(self._fn(self.period))

    @cached_property
    def _logs(self):
        return Evaluator(self._fn(self.logs))

    def run(self, x0: Sequence[float] | None = None, loop: bool | None = None) -> ClosedLoopRun:
        """Simulate the closed loop from ``x0`` (default: the model's).

        ``loop=True`` forces the Python loop over controller samples even for
        a symbolic law (used to cross-check the two paths).
        """
        ctrl, sim, plant = self.controller, self.simulation, self.plant
        model = sim.model
        x0 = model.initial_state if x0 is None else np.asarray(x0, dtype=float)
        W, Wc = self.disturbances()
        ctrl.reset()
        use_loop = loop if loop is not None else ctrl.law() is None
        measured = None
        if not use_loop:
            X, _, _, CMD = self._rollout(x0, W, Wc[:, :self.n_samples], plant.p, ctrl.theta())
            sent = CMD
        else:
            X, CMD, sent, measured = self._loop(x0, W, Wc)
        F, Y, P = self._logs(X, CMD, W[:, ::2], plant.p)
        n = sim.n_steps + 1
        trajectory = Trajectory(sim, plant.params, X[:, :n], Y[:, :n], W[:, :2 * n - 1:2])
        return ClosedLoopRun(ctrl, trajectory, F[:, :n], CMD, P[:, :n], np.asarray(ctrl.solve_times), sent, measured,
                      Wc)

    @cached_property
    def _sensors(self):
        """``(x, cmd, w, p) -> y``: the controller's sensor outputs of the plant."""
        model = self.commanded_model
        idx = [model.output_names.index(n) for n in self.controller.sensors]
        y = ca.vertcat(*model.outputs.values())[idx]
        return Evaluator(self._fn(ca.Function("sensors", [model.x, model.u, model.w, model.p], [y])))

    def _loop(self, x0, W, Wc):
        """Python loop over controller samples: measure (the full state, or the
        controller's sensors plus seeded Gaussian noise, with the force applied
        just before the sample), command, apply ``delay`` samples later.
        Returns (X, applied commands, computed commands, measurements)."""
        ctrl, sim, plant = self.controller, self.simulation, self.plant
        stages = np.vstack([W[:, 0:-1:2], W[:, 1::2], W[:, 2::2]])
        X = np.empty((sim.model.x.numel(), self.n_ext + 1))
        X[:, 0] = x0
        sent = np.empty((plant.n_u, self.n_samples))
        applied = np.zeros((plant.n_u, self.n_samples))
        sensors, delay = getattr(ctrl, "sensors", ()), getattr(ctrl, "delay", 0)
        if sensors:
            rng = np.random.default_rng(ctrl.estimator.seed)
            sigma = ctrl.noise
        measured = np.empty((len(sensors) or X.shape[0], self.n_samples))
        for j in range(self.n_samples):
            k = j * self.m
            if sensors:
                before = applied[:, j - 1] if j else np.zeros(plant.n_u)
                y = np.ravel(self._sensors(X[:, k], before, W[:, 2 * k], plant.p)[0])
                measured[:, j] = y + sigma * rng.standard_normal(y.size)
            else:
                measured[:, j] = X[:, k]
            sent[:, j] = ctrl.command(j * ctrl.dt, measured[:, j], Wc[:, j:j + ctrl.preview + 1])
            if j >= delay:
                applied[:, j] = sent[:, j - delay]
            X[:, k + 1:k + self.m + 1] = self._period(X[:, k], applied[:, j], stages[:, k:k + self.m],
                                                      plant.p, sim.dt)[0]
        return X, applied, sent, measured

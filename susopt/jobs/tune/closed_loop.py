"""``susopt tune`` of controller parameters: gains and weights in closed loop.

A ``[tune.variables]`` key ``"controllers.<name>.<param>"`` (quoted in TOML)
makes a parameter of the controller ``[controllers.<name>]`` a design
variable; all of them must belong to one controller, and model parameters
cannot be mixed in (the plant is fixed). ``<param>`` is

- a parameter of the controller's symbolic law (:meth:`Controller.parameters`,
  scalars): ``gain`` (skyhook, groundhook: N s/m), ``sky_gain``,
  ``ground_gain`` (N s/m), ``alpha`` (–), ``k1``, ``k2`` (sliding mode);
- ``weights.<key>`` of an LQR or MPC controller (a stage-cost weight of
  ``[controllers.<name>.weights]``; bounds > 0).

Objectives and constraints are the metrics of :mod:`susopt.jobs.tune.run`, plus
``max_force`` (N, the largest actuator force over the corners; an upper
limit sizes the actuator). The search is the one of :func:`susopt.jobs.tune.run.tune`
(coarse candidates, then local runs from the best ``starts``, re-simulation
of every result with the plain closed loop :meth:`ClosedLoop.run` and the
plain metric functions); the local method depends on the variables:

- **gradient-based** (law parameters only): IPOPT on the single-shooting NLP
  of :class:`susopt.jobs.tune.nlp.TuningNLP` (epigraph peaks, exact on-grid settling
  time, RMS rows), fed by :class:`ClosedLoopNLP`: the closed-loop rollout
  :meth:`ClosedLoop.function` with the outputs' exact first and second
  derivatives in the gains by CasADi forward AD (compiled once). Exact where
  the law is smooth (active sky/groundhook and hybrid gains, sliding-mode
  gains away from s = 0); the semi-active laws and the force saturation are
  piecewise smooth, so IPOPT sees one-sided derivatives at their switches.
- **derivative-free** (any LQR or MPC weight, and the sliding-mode
  controller): the LQR gain comes from a Riccati solver and the MPC force
  from OSQP, neither differentiable here; the super-twisting term
  k1 |s|^½ sign(s) has an infinite derivative at s = 0, where every run starts.
  Nelder–Mead (:func:`scipy.optimize.minimize`, bounds [0, 1]) on the scaled
  variables, weights on a log scale (z = log(w/lower)/log(upper/lower)), from
  an initial simplex of side 0.15; the merit is the normalised objective plus
  :data:`PENALTY` times the largest relative excess over a limit. Each
  evaluation sets the weights, rebinds the controller (LQR: new gain; MPC: the
  QP is rebuilt, only when a weight changed) and runs the plain closed loop;
  at most ``max_evaluations`` per start (``[tune]``, default 60). The best
  evaluated point (feasible first) is kept; the evaluations are reported.
"""

from __future__ import annotations

import copy
import dataclasses
import warnings

import casadi as ca
import numpy as np

from ...errors import AccuracyWarning, hint
from . import nlp as _nlp
from .problem import TuningProblem

PREFIX = "controllers."
"""Prefix of a controller variable in ``[tune.variables]``."""
EXTRA_METRICS = ("max_force",)
"""Metrics of a closed loop beyond the model's (objective terms or limits)."""
PENALTY = 1.0e3
"""Derivative-free merit: weight of the largest relative constraint excess."""
SIMPLEX = 0.15
"""Derivative-free: side of the initial simplex in scaled variables."""
NONSMOOTH = ("smc",)
"""Controller kinds whose law has no finite derivative along the run: derivative-free."""


@dataclasses.dataclass(frozen=True)
class ControllerVariable:
    """One controller design variable: ``kind`` "law" (``key`` a name of
    :meth:`Controller.parameters`) or "weight" (``key`` a weight name)."""

    controller: str
    kind: str
    key: str
    unit: str



def controllers_of(config) -> list:
    """The parsed ``[controllers]`` of ``config`` (empty when it has none)."""
    from ...controllers import parse
    section = getattr(config, "section", None)
    if section is None:  # a dict-spec stand-in carrying its controllers
        return config.sections.get("controllers", [])
    return section("controllers", parse) or []


def tunable(ctrl) -> dict[str, ControllerVariable]:
    """The controller's tunable names (as written after ``controllers.<name>.``):
    the law parameters its kind registers (:data:`susopt.controllers.KINDS`) that the
    controller has, and ``weights.<key>`` for each of its cost weights."""
    from ...controllers import KINDS
    have = {k for k, v in ctrl.parameters().items() if v is not None and np.size(v) == 1}
    kind = KINDS.get(ctrl.kind)
    out = {name: ControllerVariable(ctrl.name, "law", key, unit)
           for name, (key, unit) in (kind.tunable.items() if kind else ()) if key in have}
    for key in getattr(ctrl, "weights", {}) or {}:
        out[f"weights.{key}"] = ControllerVariable(ctrl.name, "weight", key, "")
    return out


def parse_variables(sub, config):
    """Controller variables of the ``[tune.variables]`` table ``sub``:
    (controller name or None, {full name: (lower, upper)}, {full name: ControllerVariable})."""
    names = [n for n in sub.data if n.startswith(PREFIX)]
    if not names:
        return None, {}, {}
    others = [n for n in sub.data if not n.startswith(PREFIX)]
    if others:
        raise sub.error(others[0], "model and controller parameters cannot be tuned together "
                        f"(the closed loop keeps the plant fixed); tune {names[0]!r} alone or drop {others[0]!r}")
    controllers = {c.name: c for c in controllers_of(config)}
    chosen, variables, specs = None, {}, {}
    for name in names:
        parts = name[len(PREFIX):].split(".", 1)
        if len(parts) != 2 or not all(parts):
            raise sub.error(name, "a controller variable is `controllers.<name>.<parameter>`")
        cname, key = parts
        if cname not in controllers:
            raise sub.error(name, f"no controller {cname!r} in [controllers]{hint(cname, controllers)}")
        if chosen is not None and cname != chosen:
            raise sub.error(name, f"all controller variables must belong to one controller; "
                            f"{chosen!r} and {cname!r} given")
        chosen = cname
        ctrl = controllers[cname]
        valid = tunable(ctrl)
        if key not in valid:
            raise sub.error(name, f"{ctrl.kind} controller {cname!r} has no tunable parameter {key!r}"
                            + hint(key, valid))
        bounds = sub.get(name, kind="list[float]")
        if len(bounds) != 2 or not bounds[0] < bounds[1]:
            raise sub.error(name, f"must be [lower, upper] with lower < upper, got {bounds!r}")
        var = valid[key]
        if var.kind == "weight" and bounds[0] <= 0:
            raise sub.error(name, f"weight bounds must be > 0 (searched on a log scale), got {bounds!r}")
        if var.key == "alpha" and not (0 <= bounds[0] and bounds[1] <= 1):
            raise sub.error(name, f"alpha bounds must lie in [0, 1], got {bounds!r}")
        if var.kind == "law" and bounds[0] < 0:
            raise sub.error(name, f"bounds must be >= 0, got {bounds!r}")
        variables[name], specs[name] = tuple(bounds), var
    return chosen, variables, specs


def unit(config, name: str) -> str:
    """Unit of a controller variable (for labels)."""
    cname, key = name[len(PREFIX):].split(".", 1)
    ctrl = {c.name: c for c in controllers_of(config)}[cname]
    return tunable(ctrl)[key].unit


def augmented(model):
    """The model with the actuator forces as outputs (role ``force``), so that
    ``max_force`` is a peak metric like the others."""
    outputs = dict(model.outputs)
    for i, name in enumerate(model.inputs):
        outputs.setdefault(name, model.u[i])
    return dataclasses.replace(model, outputs=outputs, roles={**model.roles, "force": tuple(model.inputs)})


# -- the NLP: closed-loop sensitivities -------------------------------------------

class ClosedLoopNLP(_nlp.TuningNLP):
    """:class:`susopt.jobs.tune.nlp.TuningNLP` on a closed loop: the parameter vector is
    [plant parameters; law parameters θ] and the outputs with their exact
    Jacobian and Hessian in the design variables come from CasADi forward AD
    (forward over forward) through :meth:`ClosedLoop.function`, compiled once.
    ``names``: entries ``theta.<param>`` of θ (:meth:`Controller.theta_layout`).
    """

    def __init__(self, loop, names, lower, upper, metrics, scales, band, window=10, fine=None, ipopt=None):
        self.loop = loop
        ctrl = loop.controller
        layout = ctrl.theta_layout()
        self._theta_names = tuple(f"theta.{k}" if np.prod(s) == 1 else f"theta.{k}[{i}]"
                                  for k, (sl, s) in layout.items() for i in range(sl.stop - sl.start))
        self._theta0 = ctrl.theta().copy()
        super().__init__(loop.simulation, None, names, lower, upper, metrics, scales, band, window, fine, ipopt)

    def _parameter_names(self):
        return (*self.model.param_names, *self._theta_names)

    def _parameter_vector(self, base):
        return np.concatenate([self.loop.plant.p, self._theta0])

    def _sensitivity(self, outputs, base, compile):
        from ...sim.compile import compiled
        loop, model, nz = self.loop, self.model, self.n_z
        npar, nq = model.p.numel(), len(self._parameter_names())
        W, Wc = loop.disturbances()
        q, D, eps = ca.MX.sym("q", nq), ca.MX.sym("D", nq, nz), ca.MX.sym("eps", nz)
        qe = q + ca.mtimes(D, eps)
        _, Y, _, _ = loop.function()(model.initial_state, W, Wc[:, :loop.n_samples], qe[:npar], qe[npar:])
        no, M = len(outputs), self.sim.n_steps + 1
        y = Y[outputs, :M]
        J = ca.jacobian(ca.vec(y), eps)  # row i + n_o k, column a
        JY = ca.vertcat(*[ca.reshape(J[:, a], no, M) for a in range(nz)])  # row i + n_o a
        H = ca.jacobian(ca.vec(JY), eps)
        HY = ca.vertcat(*[ca.reshape(H[:, b], no * nz, M) for b in range(nz)])  # row i + n_o (a + n_z b)
        at = ca.Function("at", [q, D, eps], [y, JY, HY])(q, D, ca.DM.zeros(nz))
        name = f"closed_loop_{loop.controller.kind}_sens{nz}_{'_'.join(map(str, outputs))}_{M}"
        fn = ca.Function(name, [q, D], [ca.densify(e) for e in at], ["q", "D"], ["Y", "JY", "HY"])
        return (compiled(fn) if compile else fn), [None, self.D], 0


# -- the problem ------------------------------------------------------------------

class ClosedLoopProblem(TuningProblem):
    """A tuning problem over one controller's parameters (see module doc).

    Same interface as :class:`susopt.jobs.tune.problem.TuningProblem`, which runs the
    search; here designs are run in closed loop, and the local method is
    IPOPT through :class:`ClosedLoopNLP` or the Nelder–Mead outer loop.
    ``controller`` is copied (and bound to the plant afresh): the caller's
    keeps its values.
    """

    def __init__(self, simulation, params, spec, band, file, controller):
        from ...controllers import ClosedLoop
        from ...sim.simulation import Simulation
        model = augmented(simulation.model)
        sim = Simulation(model, simulation.excitation, simulation.n_steps * simulation.dt, simulation.dt,
                         simulation.method, compile=False)
        super().__init__(sim, params, spec, band, file)
        self.smoothing = ()  # the closed loop's NLP is on the exact plant (its switches are the law's too)
        controller = copy.copy(controller)  # rebound below; every attribute tuning changes is reassigned
        self.controller = controller
        self.loop = ClosedLoop(controller, sim, self.params)
        self.vars = {n: spec.controller_variables[n] for n in self.names}
        self.gradient = (controller.law() is not None and controller.kind not in NONSMOOTH
                         and all(v.kind == "law" for v in self.vars.values()))
        self.log = np.array([v.kind == "weight" for v in self.vars.values()])
        self.SOLVER = "ipopt" if self.gradient else "nelder-mead"
        self.FORMULATION = ("single shooting through the closed loop, exact AD sensitivities" if self.gradient
                            else "derivative-free outer loop over plain closed-loop runs")
        self.baseline = {n: self._get(v) for n, v in self.vars.items()}
        self._bound = dict(getattr(controller, "weights", {}) or {})
        self.evaluations = 0

    def _get(self, var):
        if var.kind == "weight":
            return float(self.controller.weights[var.key])
        return float(np.ravel(self.controller.parameters()[var.key])[0])

    def design(self, z) -> dict:
        z = np.asarray(z, float)
        linear = self.lower + (self.upper - self.lower) * z
        lo, hi = np.where(self.log, self.lower, 1.0), np.where(self.log, self.upper, 1.0)
        return {**self.params, **dict(zip(self.names, np.where(self.log, lo * (hi / lo) ** z, linear)))}

    def apply(self, values: dict) -> None:
        """Set the controller to ``values`` (full names; the others at baseline);
        a weight change rebinds it (new LQR gain, new MPC QP)."""
        ctrl = self.controller
        law, weights = {}, dict(ctrl.weights) if hasattr(ctrl, "weights") else {}
        for name, var in self.vars.items():
            value = float(values.get(name, self.baseline[name]))
            if var.kind == "weight":
                weights[var.key] = value
            else:
                law[var.key] = value
        if weights and weights != self._bound:
            ctrl.weights = weights
            ctrl.bind(ctrl.plant)
            self._bound = dict(weights)
        if law:
            ctrl.set_parameters(law)

    def evaluate(self, params, full: bool = False):
        """Plain closed-loop run at the controller values in ``params`` (full
        names; baseline values where absent) and its metrics
        (:meth:`susopt.controllers.ClosedLoopRun.metrics`: the metrics, max_force, …)."""
        self.apply(params)
        self.evaluations += 1
        result = self.loop.run()
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "settling_time:", AccuracyWarning)  # never settles (NaN): ranked last
            return result.metrics(self.band), result.trajectory

    def evaluate_many(self, Z) -> list[dict]:
        """The metrics of the scaled designs ``Z``, one plain closed-loop run each."""
        return [self.evaluate(self.design(z))[0] for z in Z]

    @property
    def nlp(self):
        if self._nlp is None:
            names = [f"theta.{v.key}" for v in self.vars.values()]
            self._nlp = ClosedLoopNLP(self.loop, names, self.lower, self.upper, self.metrics, self.scales,
                                      self.band, window=self._window(), fine=self.fine, ipopt=self.ipopt)
        return self._nlp

    def _window(self) -> int:
        """As :meth:`susopt.jobs.tune.problem.TuningProblem._window`, from the plant's modes (the controller
        moves them, so this only sets how samples are grouped into rows)."""
        fastest = np.abs(self.model.eigenvalues(self.loop.plant.params).imag).max()
        return int(np.clip(2 * np.pi / max(fastest, 1e-12) / self.sim.dt / 2.5, 1, 100))

    def solve(self, z0, metrics0, trajectory0, weights, limits, known=()):
        if self.gradient:
            return super().solve(z0, metrics0, trajectory0, weights, limits, known)
        return self._nelder_mead(z0, metrics0, trajectory0, weights, limits)

    def _nelder_mead(self, z0, metrics0, trajectory0, weights, limits):
        """The derivative-free outer loop (module doc); ``stats`` counts its evaluations."""
        from scipy.optimize import minimize
        best = [np.asarray(z0, float), metrics0, trajectory0]
        count = [0]

        def merit(z):
            z = np.clip(z, 0.0, 1.0)
            m, traj = self.evaluate(self.design(z))
            count[0] += 1
            if self.better(m, best[1], weights, limits):
                best[:] = [z.copy(), m, traj]
            value, excess = self.score(m, weights, limits)
            return value + PENALTY * excess if np.isfinite(value + excess) else 1e12

        n = len(self.names)
        z0 = np.clip(np.asarray(z0, float), 0.0, 1.0)
        simplex = np.tile(z0, (n + 1, 1))
        for i in range(n):
            simplex[i + 1, i] += SIMPLEX if z0[i] + SIMPLEX <= 1 else -SIMPLEX
        res = minimize(merit, z0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * n,
                       options={"initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-5,
                                "maxfev": self.spec.max_evaluations})
        status = "Nelder_Mead_Converged" if res.success else f"Nelder_Mead: {res.message}"
        return tuple(best), {"status": status, "iterations": int(res.nit), "runs": 1, "evaluations": count[0]}

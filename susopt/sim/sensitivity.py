"""Forward sensitivities of the fixed-step schemes of :mod:`susopt.sim.integrate`.

Two recursions, both on the same :func:`~susopt.sim.integrate.step_function`:

- :func:`sensitivity_rollout` (the tuner): outputs and their exact first and
  second derivatives with respect to a few design directions, on a uniform grid;
- :func:`first_order_rollout` (identification): states, outputs and their exact
  first derivatives with respect to chosen parameters (and the initial state)
  on a measured record, the disturbance interpolated linearly between samples
  and each sample interval in M substeps.

**Second order.** IPOPT needs, at every iterate, the outputs y_k(z) on the whole time grid, the
Jacobian dy_k/dz and the Hessian of the Lagrangian, which contains
d²y_k/dz². CasADi's reverse-over-forward AD through a 5000-step ``mapaccum``
does this in ~0.13 s per Hessian on the virtual machine; for a handful of
design variables the forward *second-order sensitivity* recursion is far
cheaper and compiles to C once (disk cached, :func:`susopt.sim.compile.compiled`).

With the parameters p = p0 + D z (D: n_p × n_z; derived parameters such as
the static equilibrium expanded to second order once, :func:`parameter_taylor`)
and the state carried with its first and second derivatives, x(z + ε) = x + S ε + ½ T (ε ⊗ ε) + O(ε³), one
RK4 step maps (x, S, T) to the first- and second-order Taylor coefficients of
x_next(ε) = step(x(z + ε), p(z + ε)) at ε = 0. The step's coefficients come
from CasADi AD on the SX step (``jacobian`` of ``jacobian``), so the
recursion is exact (same numbers as AD through the rollout, up to round-off);
outputs y = h(x, u, w, p) are expanded the same way on every grid point.

**First order.** With q = p[parameters] (and the initial state), S = dx/dq
follows each substep F of :func:`susopt.sim.integrate.interpolated_step` as
S' = (∂F/∂x) S + ∂F/∂q, the derivative of the discrete step itself, so the
Jacobian the estimator sees is exact for the scheme (the same numbers as AD
through the whole rollout, up to round-off).
"""

from __future__ import annotations

import casadi as ca

from ..models.base import Model
from .integrate import interpolated_step, step_function, substepped

CSE = {"cse": True}
"""Common subexpressions of the Taylor coefficients merged (CasADi's ``cse``):
about half the instructions of a second-order step, the same numbers."""


def _taylor(expr: ca.SX, eps: ca.SX):
    """Value, Jacobian (n × n_z) and Hessian rows (n × n_z², row-major in
    (a, b)) of ``expr`` with respect to ``eps`` at eps = 0."""
    n, nz = expr.numel(), eps.numel()
    jac = ca.jacobian(expr, eps)
    hess = ca.jacobian(ca.vec(jac), eps)  # row i + n a, column b: d²expr_i/(dε_a dε_b)
    hess = ca.reshape(hess, n, nz * nz)  # column a + nz b (symmetric in a, b)
    zero = ca.DM.zeros(nz)
    return [ca.substitute(e, eps, zero) for e in (expr, jac, hess)]


def parameter_taylor(model: Model, n_z: int) -> ca.Function:
    """``(p, D) -> (pc, Pj, Ph)``: the full parameter vector p(ε) =
    complete(p + D ε) (derived parameters, e.g. the static equilibrium, follow
    the design) to second order at ε = 0: value, Jacobian (n_p × n_z) and
    Hessian rows (n_p × n_z²). Computed once per rollout, not per step."""
    p, D, eps = ca.SX.sym("p", model.p.numel()), ca.SX.sym("D", model.p.numel(), n_z), ca.SX.sym("eps", n_z)
    return ca.Function("parameter_taylor", [p, D], _taylor(model.complete(p + ca.mtimes(D, eps)), eps),
                       ["p", "D"], ["pc", "Pj", "Ph"])


def sensitivity_step(model: Model, n_z: int, outputs: list[int], method: str = "rk4", road: bool = False):
    """Functions ``step(s, u, w, pc, Pj, Ph, h) -> s_next`` on the augmented
    state s = [x; vec(S); vec(T)] and ``out(s, u, w_grid, pc, Pj, Ph) -> [y;
    vec(Jy); vec(Hy)]`` for the output rows ``outputs``, the parameters
    expanded as p(ε) = pc + Pj ε + ½ Ph (ε ⊗ ε) (:func:`parameter_taylor`).
    ``road``: the disturbance moves with z too, linearly (w + R ε, a road
    height): both take R (the step's 3 n_w × n_z, the grid's n_w × n_z) after Ph."""
    nx, nz, nw, npar = model.x.numel(), n_z, model.w.numel(), model.p.numel()
    step = step_function(model, method)
    x = ca.SX.sym("x", nx)
    S = ca.SX.sym("S", nx, nz)
    T = ca.SX.sym("T", nx, nz * nz)
    u = ca.SX.sym("u", model.u.numel())
    w = ca.SX.sym("w", 3 * nw)
    wg = ca.SX.sym("wg", nw)
    pc, Pj, Ph = ca.SX.sym("pc", npar), ca.SX.sym("Pj", npar, nz), ca.SX.sym("Ph", npar, nz * nz)
    R, Rg = ca.SX.sym("R", 3 * nw, nz), ca.SX.sym("Rg", nw, nz)
    h = ca.SX.sym("h")
    eps = ca.SX.sym("eps", nz)
    quad = ca.kron(eps, eps)  # entry a·n_z + b = ε_a ε_b; T is symmetric in (a, b)
    x_eps = x + ca.mtimes(S, eps) + 0.5 * ca.mtimes(T, quad)
    p_eps = pc + ca.mtimes(Pj, eps) + 0.5 * ca.mtimes(Ph, quad)
    w_eps, wg_eps = (w + ca.mtimes(R, eps), wg + ca.mtimes(Rg, eps)) if road else (w, wg)
    nxt = _taylor(step(x_eps, u, w_eps, p_eps, h), eps)
    state = ca.vertcat(x, ca.vec(S), ca.vec(T))
    params, names = [pc, Pj, Ph], ["pc", "Pj", "Ph"]
    extra, extra_names = ([R], ["R"]) if road else ([], [])
    fstep = ca.Function("sens_step", [state, u, w, *params, *extra, h], [ca.vertcat(*[ca.vec(e) for e in nxt])],
                        ["s", "u", "w", *names, *extra_names, "h"], ["s_next"], CSE)
    y = model.h(x_eps, u, wg_eps, p_eps)[outputs]
    out = _taylor(y, eps)
    extra = [Rg] if road else []
    fout = ca.Function("sens_out", [state, u, wg, *params, *extra], [ca.vertcat(*[ca.vec(e) for e in out])],
                       ["s", "u", "w", *names, *extra_names], ["y"], CSE)
    return fstep, fout


def sensitivity_rollout(model: Model, n_steps: int, n_z: int, outputs: list[int],
                        method: str = "rk4", road: bool = False) -> ca.Function:
    """``(x0, U, W, p, D, h) -> (Y, JY, HY)`` on the grid of ``n_steps`` steps.

    Same inputs as :func:`susopt.sim.integrate.rollout` plus D (n_p × n_z, the
    parameter directions of the design variables). For the n_o output rows
    ``outputs``: Y is n_o × (N+1); JY is (n_o·n_z) × (N+1), row i + n_o a holds
    dy_i/dz_a; HY is (n_o·n_z²) × (N+1), row i + n_o (a + n_z b) holds
    d²y_i/(dz_a dz_b). The initial state does not depend on z. ``road``: two
    more inputs after h, the road directions RW (3 n_w × n_z N, step k's
    dW/dz in columns k n_z .. k n_z + n_z − 1) and RG (n_w × n_z (N+1), the
    same on the grid), for a disturbance linear in z. The derived parameters
    and their derivatives (:func:`parameter_taylor`) are computed once.
    """
    n, nz, no = int(n_steps), n_z, len(outputs)
    nx, nu, nw, npar = model.x.numel(), model.u.numel(), model.w.numel(), model.p.numel()
    fstep, fout = sensitivity_step(model, nz, outputs, method, road)
    x0, p, h = ca.MX.sym("x0", nx), ca.MX.sym("p", npar), ca.MX.sym("h")
    D = ca.MX.sym("D", npar, nz)
    U, W = ca.MX.sym("U", nu, n), ca.MX.sym("W", 3 * nw, n)
    RW, RG = ca.MX.sym("RW", 3 * nw, nz * n), ca.MX.sym("RG", nw, nz * (n + 1))
    s0 = ca.vertcat(x0, ca.MX.zeros(nx * nz + nx * nz * nz))
    taylor = parameter_taylor(model, nz)(p, D)
    S = fstep.mapaccum("sens_steps", n)(s0, U, W, *(ca.repmat(e, 1, n) for e in taylor),
                                         *([RW] if road else []), ca.repmat(h, 1, n))
    S = ca.horzcat(s0, S)
    U_grid = ca.horzcat(U, U[:, n - 1]) if nu else ca.MX(0, n + 1)
    W_grid = ca.horzcat(W[:nw, :], W[2 * nw:, n - 1])
    out = fout.map(n + 1)(S, U_grid, W_grid, *(ca.repmat(e, 1, n + 1) for e in taylor),
                          *([RG] if road else []))
    Y, JY, HY = out[:no, :], out[no:no + no * nz, :], out[no + no * nz:, :]
    extra, names = ([RW, RG], ["RW", "RG"]) if road else ([], [])
    return ca.Function(f"{model.kind}_{method}_sens{nz}{'_road' if road else ''}_{'_'.join(map(str, outputs))}_{n}",
                       [x0, U, W, p, D, h, *extra], [ca.densify(Y), ca.densify(JY), ca.densify(HY)],
                       ["x0", "U", "W", "p", "D", "h", *names], ["Y", "JY", "HY"])


def _with_parameters(jac_x: ca.SX, S: ca.SX, jac_p: ca.SX, parameters: tuple[int, ...], initial: bool) -> ca.SX:
    """d(·)/dq = (d·/dx) S + d·/dp[:, parameters], with zero columns for the initial state."""
    out = ca.mtimes(jac_x, S)
    if S.size2():
        dq = jac_p[:, list(parameters)]
        out += ca.horzcat(dq, ca.DM.zeros(jac_p.size1(), S.size2() - len(parameters))) if initial else dq
    return out


def first_order_step(model: Model, parameters=(), initial: bool = False, method: str = "rk4") -> ca.Function:
    """:func:`~susopt.sim.integrate.interpolated_step` with its sensitivity,
    ``(x, S, u, w0, w1, s, ds, H, p) -> (x_next, S_next)``.

    S = dx/dq (n_x × n_q), q the parameters p[``parameters``] followed, with
    ``initial``, by the initial state x0 (S0 = [0, I] then). The recursion
    S' = (∂F/∂x) S + ∂F/∂q is the derivative of the discrete step F itself
    (CasADi AD on its SX graph), so the Jacobian is exact for the scheme.
    """
    parameters = tuple(parameters)
    nx = model.x.numel()
    step = interpolated_step(model, method)
    x, u, p = model.x, model.u, model.p
    S = ca.SX.sym("S", nx, len(parameters) + (nx if initial else 0))
    w0, w1 = ca.SX.sym("w0", model.w.numel()), ca.SX.sym("w1", model.w.numel())
    s, ds, H = ca.SX.sym("s"), ca.SX.sym("ds"), ca.SX.sym("H")
    x_next = step(x, u, w0, w1, s, ds, H, p)
    S_next = _with_parameters(ca.jacobian(x_next, x), S, ca.jacobian(x_next, p), parameters, initial)
    return ca.Function(f"{method}_first_order_step", [x, S, u, w0, w1, s, ds, H, p], [x_next, S_next],
                       ["x", "S", "u", "w0", "w1", "s", "ds", "H", "p"], ["x_next", "S_next"])


def first_order_outputs(model: Model, outputs, parameters=(), initial: bool = False) -> ca.Function:
    """``(x, S, u, w, p) -> (y, dy)``: the output rows ``outputs`` (indices of
    ``model.outputs``) and dy/dq = (∂y/∂x) S + ∂y/∂q, q as in :func:`first_order_step`."""
    parameters = tuple(parameters)
    nx = model.x.numel()
    S = ca.SX.sym("S", nx, len(parameters) + (nx if initial else 0))
    values = list(model.outputs.values())
    y = ca.vertcat(*[values[i] for i in outputs])
    dy = _with_parameters(ca.jacobian(y, model.x), S, ca.jacobian(y, model.p), parameters, initial)
    return ca.Function("first_order_outputs", [model.x, S, model.u, model.w, model.p], [y, dy],
                       ["x", "S", "u", "w", "p"], ["y", "dy"])


def first_order_rollout(model: Model, n_samples: int, substeps: int, outputs, parameters=(),
                        initial: bool = False, method: str = "rk4") -> ca.Function:
    """States, outputs and their sensitivities on a record of ``n_samples``
    samples: ``(x0, S0, W0, W1, W, H, p) -> (X, Y, DY, S_end)``.

    Interval k (k = 0 … n−2, length ``H[k]``, 1 × (n−1), any spacing) goes
    from the disturbance ``W0[:, k]`` to the left limit ``W1[:, k]`` linearly
    (n_w × (n−1) each) in ``substeps`` steps of :func:`first_order_step`; ``W``
    (n_w × n) is the disturbance at the samples, where the output rows
    ``outputs`` are evaluated. The model has no held inputs (every input of a
    record is interpolated: a disturbance). ``X`` is n_x × n; ``Y`` n_y × n;
    ``DY`` n_y × (n n_q), sample k in columns k n_q … (k+1) n_q − 1; ``S_end``
    dx/dq at the last sample (n_x × n_q). S0 is dx0/dq (zero but for the
    initial-state columns). Without ``parameters`` and ``initial`` (n_q = 0)
    this is the plain interpolated rollout.
    """
    if model.u.numel():
        raise ValueError(f"{model.kind}: first_order_rollout takes models without held inputs u "
                         "(give measured inputs as disturbances)")
    n, nx, nw, npar = int(n_samples), model.x.numel(), model.w.numel(), model.p.numel()
    n_q = len(tuple(parameters)) + (nx if initial else 0)
    x0, S0, p = ca.MX.sym("x0", nx), ca.MX.sym("S0", nx, n_q), ca.MX.sym("p", npar)
    W0, W1, W = ca.MX.sym("W0", nw, n - 1), ca.MX.sym("W1", nw, n - 1), ca.MX.sym("W", nw, n)
    H = ca.MX.sym("H", 1, n - 1)
    if n_q:
        interval = substepped(first_order_step(model, parameters, initial, method), substeps, carried=2)
        X, S = _nonempty(interval).mapaccum("samples", n - 1, [0, 1], [0, 1])(x0, S0, W0, W1, H,
                                                                              ca.repmat(p, 1, n - 1))
        X, S = ca.horzcat(x0, X), ca.horzcat(S0, S)
        Y, DY = _nonempty(first_order_outputs(model, outputs, parameters, initial)).map(n)(X, S, W,
                                                                                            ca.repmat(p, 1, n))
        S_end = S[:, (n - 1) * n_q:]
    else:  # the plain rollout: no sensitivity carried
        interval = substepped(interpolated_step(model, method), substeps)
        X = ca.horzcat(x0, _nonempty(interval).mapaccum("samples", n - 1)(x0, W0, W1, H, ca.repmat(p, 1, n - 1)))
        Y = _nonempty(first_order_outputs(model, outputs)).map(n)(X, W, ca.repmat(p, 1, n))
        DY, S_end = ca.MX(len(outputs), 0), ca.MX(nx, 0)
    return ca.Function(f"{model.kind}_{method}_first_order_{n}_{int(substeps)}_{n_q}", [x0, S0, W0, W1, W, H, p],
                       [ca.densify(X), ca.densify(Y), ca.densify(DY), ca.densify(S_end)],
                       ["x0", "S0", "W0", "W1", "W", "H", "p"], ["X", "Y", "DY", "S_end"])


def _nonempty(f: ca.Function) -> ca.Function:
    """``f`` without its empty inputs (given as empty matrices) and outputs,
    in order: CasADi's ``map`` and ``mapaccum`` over a Function with an empty
    (0-element) argument cost seconds for a record of 10⁴ samples."""
    args = f.mx_in()
    results = f.call([a if a.numel() else ca.MX(*a.shape) for a in args])
    return ca.Function(f"{f.name()}_nonempty", [a for a in args if a.numel()], [r for r in results if r.numel()])

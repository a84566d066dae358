"""The interpolated (identification) scheme of susopt.sim.integrate and its
first-order sensitivities in susopt.sim.sensitivity.

References: RK4 written out below in numpy on a scalar linear ODE (and its
closed form), and CasADi's own AD through the plain rollout's whole graph
(an independent route to the same Jacobian as the step-by-step recursion).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from susopt.jobs.identify.systems import build as build_system
from susopt.models.base import Model, Param
from susopt.sim.integrate import interpolated_step, step_function, substepped
from susopt.sim.sensitivity import first_order_outputs, first_order_rollout, first_order_step

RATE = 3.0  # 1/s


def scalar_model() -> Model:
    """x' = -a x + w1 + w2 (a = RATE), output y = 2 x + w1."""
    x, w, p = ca.SX.sym("x"), ca.SX.sym("w", 2), ca.SX.sym("a")
    return Model("scalar", ("x",), (), ("w1", "w2"), (Param("a", RATE, "1/s", "decay rate"),), x, ca.SX(0, 1),
                 w, p, -p * x + w[0] + w[1], {"y": 2 * x + w[0]}, {})


def numpy_rk4(x, a, w_of, t0, h):
    """One classical RK4 step of x' = -a x + w(t), w(t) = w_of(t) summed."""
    f = lambda s, v: -a * v + w_of(s)
    k1 = f(t0, x)
    k2 = f(t0 + h / 2, x + h / 2 * k1)
    k3 = f(t0 + h / 2, x + h / 2 * k2)
    k4 = f(t0 + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_interpolated_step_is_the_step_at_the_interpolated_stage_samples():
    model = scalar_model()
    w0, w1, x, H, s, ds = np.array([0.4, -1.0]), np.array([1.2, -1.0]), 0.7, 0.01, 0.25, 0.5
    got = float(interpolated_step(model)(x, [], w0, w1, s, ds, H, RATE))
    stages = [w0 + f * (w1 - w0) for f in (s, s + ds / 2, s + ds)]
    assert got == float(step_function(model)(x, [], np.concatenate(stages), RATE, ds * H))
    w_of = lambda t: (w0 + t / H * (w1 - w0)).sum()
    assert got == pytest.approx(numpy_rk4(x, RATE, w_of, s * H, ds * H), rel=1e-14)


@pytest.mark.parametrize("substeps", [1, 3, 8])
def test_substepped_interval_matches_hand_written_rk4(substeps):
    model = scalar_model()
    w0, w1, x0, H = np.array([0.4, 0.1]), np.array([-0.8, 0.1]), 0.7, 0.05
    got = float(substepped(interpolated_step(model), substeps)(x0, [], w0, w1, H, RATE))
    w_of = lambda t: (w0 + t / H * (w1 - w0)).sum()
    x, h = x0, H / substeps
    for j in range(substeps):
        x = numpy_rk4(x, RATE, w_of, j * h, h)
    assert got == pytest.approx(x, rel=1e-14)
    # and the closed form of x' = -a x + b + c t (b + c t = w(t)): RK4's local error O(h^5)
    b, c = w0.sum(), (w1 - w0).sum() / H
    exact = (x0 - b / RATE + c / RATE ** 2) * np.exp(-RATE * H) + b / RATE + c * H / RATE - c / RATE ** 2
    assert abs(got - exact) < 0.1 * (RATE * h) ** 5 * substeps * max(abs(x0), abs(b))


def _record(system, n=120, seed=4):
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, 1 / 2000 + 2e-5 * rng.random(n - 1)])
    D = 0.004 * np.sin(2 * np.pi * np.outer(np.arange(1, system.d.numel() + 1), t * 7.0) + 0.3)
    if system.damper:
        D[1] = np.gradient(D[0], t)
        D[2] = 1.0 + np.sin(2 * np.pi * 3 * t)
    H = np.diff(t)
    slope = np.diff(D, axis=1) / H
    W = np.vstack([D, np.hstack([slope, slope[:, -1:]])])
    return (np.vstack([D[:, :-1], slope]), np.vstack([D[:, 1:], slope]), W, H[None, :],
            system.initial_state(D[:, 0], slope[:, 0]))


@pytest.mark.parametrize("kind, substeps", [("mr_damper", 4), ("quarter_car", 1)])
def test_first_order_rollout_equals_ad_through_the_plain_rollout(kind, substeps):
    """dY/dq by the sensitivity recursion = CasADi's AD of the plain rollout's Y
    with respect to p[parameters] and x0, on a nonlinear stiff damper and a vehicle."""
    system = build_system(kind)
    model = system.model
    n, nx = 120, model.x.numel()
    W0, W1, W, H, x0 = _record(system, n)
    p0 = np.array([q.default for q in system.params])
    parameters, out = (0, 2, 4), (0,)
    sens = first_order_rollout(model, n, substeps, out, parameters, initial=True)
    S0 = np.hstack([np.zeros((nx, len(parameters))), np.eye(nx)])
    X, Y, DY, S_end = (np.array(v) for v in sens(x0, S0, W0, W1, W, H, p0))
    plain = first_order_rollout(model, n, substeps, out)
    xs, ps = ca.MX.sym("x0", nx), ca.MX.sym("p", p0.size)
    Xp, Yp, _, _ = plain(xs, ca.DM.zeros(nx, 0), W0, W1, W, H, ps)
    ad = ca.Function("ad", [xs, ps], [Xp, Yp, ca.jacobian(ca.vec(Yp), ps)[:, list(parameters)],
                                      ca.jacobian(ca.vec(Yp), xs), ca.jacobian(Xp[:, -1], ca.vertcat(ps, xs))])
    Xa, Ya, Jp, Jx, Jend = (np.array(v) for v in ad(x0, p0))
    np.testing.assert_array_equal(X, Xa)
    np.testing.assert_array_equal(Y, Ya)
    dY = DY.reshape(n, -1)  # one output row: sample k, then q
    J = np.hstack([Jp, Jx])
    scale = np.abs(J).max(axis=0)
    np.testing.assert_allclose(dY / scale, J / scale, rtol=0, atol=1e-10)
    end = np.hstack([Jend[:, list(parameters)], Jend[:, p0.size:]])
    np.testing.assert_allclose(S_end, end, rtol=1e-9, atol=1e-12 * np.abs(end).max())


def test_first_order_step_and_outputs_without_parameters_carry_no_sensitivity():
    model = scalar_model()
    x_next, S_next = first_order_step(model)(0.5, ca.DM.zeros(1, 0), [], [1.0, 0.0], [2.0, 0.0], 0.0, 1.0, 0.01,
                                             RATE)
    assert S_next.shape == (1, 0)
    assert float(x_next) == float(interpolated_step(model)(0.5, [], [1.0, 0.0], [2.0, 0.0], 0.0, 1.0, 0.01, RATE))
    _, dy = first_order_outputs(model, (0,), (0,), initial=True)(0.5, ca.DM([[0.1, 0.2]]), ca.DM(0, 1),
                                                                [1.0, 0.0], RATE)
    np.testing.assert_array_equal(np.array(dy), [[0.2, 0.4]])  # dy/dx S; y does not depend on a directly


def test_first_order_rollout_refuses_held_inputs():
    from susopt.models import build
    with pytest.raises(ValueError, match="without held inputs"):
        first_order_rollout(build("quarter_car"), 10, 1, (0,))

"""Lagrange helper: equations of motion by symbolic differentiation of T, V, D."""

import casadi as ca
import numpy as np

from susopt.models import quarter_car
from susopt.models.base import GRAVITY, Model, symbols
from susopt.models.lagrange import Lagrangian


def lagrange_quarter_car() -> Model:
    """The quarter car rebuilt from its energies, with quarter_car.py's symbols and outputs."""
    ref = quarter_car.build()
    x, u, w, p = ref.x, ref.u, ref.w, ref.p
    zs, vs, zu, vu = (x[i] for i in range(4))
    ms, mu, ks, cs, kt, ct = (p[i] for i in range(6))
    zr, vr = w[0], w[1]
    T = 0.5 * ms * vs ** 2 + 0.5 * mu * vu ** 2
    V = 0.5 * ks * (zs - zu) ** 2 + 0.5 * kt * (zu - zr) ** 2
    D = 0.5 * cs * (vs - vu) ** 2 + 0.5 * ct * (vu - vr) ** 2
    q, qd = ca.vertcat(zs, zu), ca.vertcat(vs, vu)
    Q = ca.mtimes(ca.jacobian(zs - zu, q).T, u[0])  # virtual work of the actuator on the travel
    lag = Lagrangian(q, qd, T, V, D, Q)
    xs, rhs = lag.first_order(interleave=True)
    assert all(ca.is_equal(xs[i], x[i]) for i in range(4))
    acc_s, acc_u = lag.accelerations[0], lag.accelerations[1]
    tire_force = kt * (zr - zu) + ct * (vr - vu)
    outputs = {
        "body_displacement": zs, "wheel_displacement": zu, "body_velocity": vs, "wheel_velocity": vu,
        "body_acceleration": acc_s, "wheel_acceleration": acc_u,
        "suspension_travel": zs - zu, "tire_deflection": zu - zr,
        "tire_force": tire_force, "tire_load_ratio": ((ms + mu) * GRAVITY + tire_force) / ((ms + mu) * GRAVITY),
        "dynamic_tire_load_ratio": tire_force / ((ms + mu) * GRAVITY), "force": u[0],
    }
    return Model("quarter_car_lagrange", ref.states, ref.inputs, ref.disturbances, ref.params,
                 x, u, w, p, rhs, outputs, ref.roles, ref.excitation_samples)


def test_quarter_car_from_lagrangian_is_the_hand_written_one():
    ref, lag = quarter_car.build(), lagrange_quarter_car()
    rng = np.random.default_rng(0)
    for values in [{}, {"damping": 2345.6, "tire_damping": 321.0, "sprung_mass": 412.3}]:
        a, b = ref.state_space(values), lag.state_space(values)
        for key in "ABLCDE":
            np.testing.assert_allclose(b[key], a[key], rtol=1e-15, atol=0, err_msg=key)
    # the nonlinear right-hand sides agree too, at random points
    for _ in range(5):
        args = [rng.normal(size=4), rng.normal(size=1), rng.normal(size=2), ref.param_vector()]
        np.testing.assert_allclose(np.array(lag.f(*args)), np.array(ref.f(*args)), rtol=1e-14)


def test_matrices_and_static_deflection():
    ms, mu, ks, cs, kt = 300.0, 60.0, 16000.0, 1000.0, 190000.0
    q, qd = symbols("q", ["zs", "zu"]), symbols("v", ["zs", "zu"])
    lag = Lagrangian(q, qd, 0.5 * ms * qd[0] ** 2 + 0.5 * mu * qd[1] ** 2,
                     0.5 * ks * (q[0] - q[1]) ** 2 + 0.5 * kt * q[1] ** 2, 0.5 * cs * (qd[0] - qd[1]) ** 2)
    M, C, K = (np.array(ca.evalf(m)) for m in lag.matrices())
    np.testing.assert_array_equal(M, [[ms, 0], [0, mu]])
    np.testing.assert_array_equal(C, [[cs, -cs], [-cs, cs]])
    np.testing.assert_array_equal(K, [[ks, -ks], [-ks, ks + kt]])
    static = np.array(ca.evalf(lag.static_deflection(GRAVITY * (ms * q[0] + mu * q[1])))).ravel()
    # closed form: the tyre carries the whole weight, the spring the body's
    np.testing.assert_allclose(static[1], -(ms + mu) * GRAVITY / kt, rtol=1e-14)
    np.testing.assert_allclose(static[0] - static[1], -ms * GRAVITY / ks, rtol=1e-14)


def test_configuration_dependent_mass_matrix():
    """A free particle in polar coordinates (M depends on r): r'' = r θ'², θ'' = −2 r' θ'/r."""
    q, qd = symbols("q", ["r", "th"]), symbols("v", ["r", "th"])
    m = 2.0
    lag = Lagrangian(q, qd, 0.5 * m * (qd[0] ** 2 + q[0] ** 2 * qd[1] ** 2), ca.SX(0), ca.SX(0))
    f = ca.Function("f", [q, qd], [lag.accelerations])
    r, th, rd, thd = 1.7, 0.3, -0.4, 2.1
    np.testing.assert_allclose(np.array(f([r, th], [rd, thd])).ravel(),
                               [r * thd ** 2, -2 * rd * thd / r], rtol=1e-14)

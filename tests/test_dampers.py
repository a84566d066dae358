"""One damper physics module, one sign convention (extension positive, force
positive resisting extension): the Bingham law, its inverse, the coil filter
and the Spencer et al. (1997) model, against formulas written out here, and
every user of them (the controller, the identification systems) on it."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from susopt.controllers.mr_damper import MRDamper
from susopt.jobs.identify.systems import build as build_system
from susopt.models import dampers

B = {"c0_a": 2100.0, "c0_b": 350.0, "fc_a": 100.0, "fc_b": 400.0, "v_ref": 0.01}
VELOCITY = np.linspace(-0.5, 0.5, 41)


def test_bingham_force_resists_extension_and_dissipates():
    for coil in (0.0, 1.0, 2.25):
        F = np.array([float(dampers.bingham_force(v, coil, **B)) for v in VELOCITY])
        expected = (B["c0_a"] + B["c0_b"] * coil) * VELOCITY + (B["fc_a"] + B["fc_b"] * coil) * np.tanh(
            VELOCITY / B["v_ref"])
        np.testing.assert_allclose(F, expected, rtol=1e-15, atol=1e-12)
        assert np.all(F * VELOCITY >= 0) and np.all(F[VELOCITY > 0] > 0)  # tension in extension
    assert float(dampers.bingham_force(0.0, 1.0, **B, f0=-96.0)) == -96.0


def test_the_controller_and_the_identified_bingham_use_the_same_law():
    """The actuator force on the body is minus the damper force; the rig model
    (load cell: positive resisting extension) is the law itself."""
    d = MRDamper(**{k: B[k] for k in B}, i_max=3.0)
    i, v = ca.SX.sym("i"), ca.SX.sym("v")
    on_body = ca.Function("f", [i, v], [d.force(i, v)])
    system = build_system("bingham")
    load_cell = ca.Function("g", [system.x, system.d, system.r, system.p], [system.outputs["force"]])
    p = [B["c0_a"], B["c0_b"], B["fc_a"], B["fc_b"], B["v_ref"], 190.0, 0.0]
    assert system.param_names == ("c0_a", "c0_b", "fc_a", "fc_b", "v_ref", "eta", "f0")
    for coil, vel in [(0.0, 0.3), (1.0, -0.2), (2.5, 0.1)]:
        law = float(dampers.bingham_force(vel, coil, **B))
        assert float(on_body(coil, vel)) == -law
        assert float(load_cell([coil], [0.0, vel, 0.0], [0.0, 0.0, 0.0], p)) == law


@pytest.mark.parametrize("coil", [0.3, 1.0, 2.0])
def test_bingham_coil_inverts_the_law(coil):
    for v in (-0.4, -0.02, 0.005, 0.3):
        F = float(dampers.bingham_force(v, coil, **B))
        assert float(dampers.bingham_coil(F, v, **B)) == pytest.approx(coil, rel=1e-12)
        assert float(dampers.bingham_coil(-F, v, **B)) == pytest.approx(coil, rel=1e-12)  # magnitude only


def test_coil_after_is_the_exact_solution_of_the_coil_filter():
    from scipy.integrate import solve_ivp
    eta, dt, u0, cmd = 190.0, 0.004, 0.2, 1.7
    sol = solve_ivp(lambda t, u: [float(dampers.coil_rate(u[0], cmd, eta))], (0, dt), [u0], rtol=1e-12, atol=1e-14)
    assert dampers.coil_after(u0, cmd, eta, dt) == pytest.approx(sol.y[0, -1], rel=1e-10)


def test_spencer_rates_and_force_against_the_paper_equations():
    P = {q.name: q.default for q in dampers.SPENCER} | {"n": 1.6, "f0": -30.0}
    z, y, u, x, xd, volt = 2e-3, 0.01, 0.8, 0.013, -0.12, 2.0
    (zd, yd, ud), F = dampers.spencer((z, y, u), x, xd, volt, P)
    c0, c1 = P["c0a"] + P["c0b"] * u, P["c1a"] + P["c1b"] * u
    yd_ref = ((P["alpha_a"] + P["alpha_b"] * u) * z + c0 * xd + P["k0"] * (x - y)) / (c0 + c1)
    r = xd - yd_ref
    zd_ref = -P["gamma"] * abs(r) * z * abs(z) ** (P["n"] - 1) - P["beta"] * r * abs(z) ** P["n"] + P["A"] * r
    assert float(yd) == pytest.approx(yd_ref, rel=1e-14)
    assert float(zd) == pytest.approx(zd_ref, rel=1e-13)
    assert float(ud) == pytest.approx(-P["eta"] * (u - volt), rel=1e-15)
    assert float(F) == pytest.approx(c1 * yd_ref + P["k1"] * (x - P["x0"]) + P["f0"], rel=1e-14)


def test_spencer_force_resists_a_fast_extension():
    """At a large extension rate (the viscous branch) the force is tension, at a compression rate compression."""
    P = {q.name: q.default for q in dampers.SPENCER}
    for v, sign in ((0.5, 1.0), (-0.5, -1.0)):
        _, F = dampers.spencer((0.0, 0.0, 1.0), 0.0, v, 1.0, P)
        assert np.sign(float(F) + P["k1"] * P["x0"]) == sign  # the accumulator preload -k1 x0 aside

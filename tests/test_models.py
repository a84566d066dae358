"""Models: state space against published matrices, modes against closed forms,
output definitions against hand-written formulas."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from susopt.models import GRAVITY, REGISTRY, build
from susopt.models.base import modes_from_eigenvalues

MB, MW, BS, KS, KT = 300.0, 60.0, 1000.0, 16000.0, 190000.0


def matlab_active_suspension():
    """MATLAB Robust Control Toolbox "Robust Control of an Active Suspension"
    example: states (xb, vb, xw, vw), inputs (r, fs), fs in kN."""
    A = np.array([[0, 1, 0, 0],
                  [-KS / MB, -BS / MB, KS / MB, BS / MB],
                  [0, 0, 0, 1],
                  [KS / MW, BS / MW, (-KS - KT) / MW, -BS / MW]])
    B = np.array([[0, 0], [0, 1e3 / MB], [0, 0], [KT / MW, -1e3 / MW]])
    return A, B


def test_quarter_car_matches_matlab_example():
    model = build("quarter_car")
    assert model.states == ("body_displacement", "body_velocity", "wheel_displacement", "wheel_velocity")
    assert model.disturbances == ("road", "road_velocity") and model.inputs == ("force",)
    ss = model.state_space()
    A, B = matlab_active_suspension()
    np.testing.assert_allclose(ss["A"], A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ss["L"][:, 0], B[:, 0], rtol=1e-12, atol=1e-12)  # road displacement
    np.testing.assert_allclose(ss["L"][:, 1], 0.0, atol=1e-12)  # no tyre damping by default
    np.testing.assert_allclose(ss["B"][:, 0], B[:, 1] / 1e3, rtol=1e-12, atol=1e-12)  # kN -> N


def test_quarter_car_outputs_matlab_example():
    """MATLAB outputs: xb, sd = xb - xw, ab = body acceleration (row 2 of A, B)."""
    model = build("quarter_car")
    ss = model.state_space()
    A, B = matlab_active_suspension()
    C = {n: ss["C"][model.output_index(n)] for n in model.output_names}
    D = {n: ss["D"][model.output_index(n)] for n in model.output_names}
    E = {n: ss["E"][model.output_index(n)] for n in model.output_names}
    np.testing.assert_allclose(C["body_displacement"], [1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(C["suspension_travel"], [1, 0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(C["body_acceleration"], A[1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(D["body_acceleration"], B[1, 1:] / 1e3, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(E["body_acceleration"], [0, 0], atol=1e-15)


def test_quarter_car_with_tyre_damping():
    ct = 300.0
    ss = build("quarter_car").state_space({"tire_damping": ct})
    A, _ = matlab_active_suspension()
    A[3, 3] -= ct / MW
    np.testing.assert_allclose(ss["A"], A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ss["L"], [[0, 0], [0, 0], [0, 0], [KT / MW, ct / MW]], rtol=1e-12)


def test_quarter_car_output_definitions():
    """Outputs at random states, inputs, roads and parameters vs the formulas."""
    model = build("quarter_car")
    rng = np.random.default_rng(1)
    for _ in range(5):
        x, u, w = rng.normal(size=4), rng.normal(size=1) * 100, rng.normal(size=2) * 0.01
        ms, mu, ks, cs, kt, ct = p = rng.uniform(0.5, 2, size=6) * [300, 60, 16e3, 1e3, 190e3, 100]
        zs, vs, zu, vu = x
        zr, vr = w
        y = dict(zip(model.output_names, np.array(model.h(x, u, w, p)).ravel()))
        tyre = kt * (zr - zu) + ct * (vr - vu)
        susp = ks * (zs - zu) + cs * (vs - vu)
        expected = {
            "body_displacement": zs, "wheel_displacement": zu, "body_velocity": vs, "wheel_velocity": vu,
            "suspension_travel": zs - zu, "tire_deflection": zu - zr, "tire_force": tyre,
            "tire_load_ratio": ((ms + mu) * GRAVITY + tyre) / ((ms + mu) * GRAVITY),
            "dynamic_tire_load_ratio": tyre / ((ms + mu) * GRAVITY), "force": u[0],
            "body_acceleration": (u[0] - susp) / ms, "wheel_acceleration": (susp - u[0] + tyre) / mu,
        }
        assert set(y) == set(expected)
        for name, value in expected.items():
            assert y[name] == pytest.approx(value, rel=1e-13, abs=1e-15), name
        xdot = np.array(model.f(x, u, w, p)).ravel()
        np.testing.assert_allclose(xdot, [vs, expected["body_acceleration"], vu, expected["wheel_acceleration"]],
                                   rtol=1e-13)


def test_quarter_car_roles():
    model = build("quarter_car")
    assert model.roles["displacement"] == ("body_displacement",)
    assert model.roles["acceleration"] == ("body_acceleration",)
    assert model.roles["travel"] == ("suspension_travel",)
    assert model.roles["tire_load_ratio"] == ("tire_load_ratio",)
    assert model.roles["dynamic_tire_load_ratio"] == ("dynamic_tire_load_ratio",)
    for names in model.roles.values():
        assert all(n in model.output_names for n in names)


def test_quarter_car_modes():
    """Modes from the MATLAB matrix, and the textbook body and wheel-hop estimates."""
    model = build("quarter_car")
    modes = model.modes()
    assert len(modes) == 2 and all(m.oscillatory for m in modes)
    A, _ = matlab_active_suspension()
    lam = np.linalg.eigvals(A)
    lam = sorted(lam[lam.imag > 0], key=abs)
    for mode, l in zip(modes, lam):
        assert mode.frequency_hz == pytest.approx(abs(l) / (2 * math.pi), rel=1e-12)
        assert mode.damping_ratio == pytest.approx(-l.real / abs(l), rel=1e-12)
    body = math.sqrt(KS * KT / (KS + KT) / MB) / (2 * math.pi)
    hop = math.sqrt((KS + KT) / MW) / (2 * math.pi)
    assert modes[0].frequency_hz == pytest.approx(body, rel=0.05)  # ≈ 1.1 Hz
    assert modes[1].frequency_hz == pytest.approx(hop, rel=0.05)   # ≈ 9.3 Hz


@pytest.mark.parametrize("m,c,k", [(1.5, 4.0, 20.0), (2.0, 0.0, 50.0), (0.5, 0.9, 3.0)])
def test_sdof_underdamped_modes(m, c, k):
    model = build("sdof")
    (mode,) = model.modes({"mass": m, "damping": c, "stiffness": k})
    wn = math.sqrt(k / m)
    assert mode.oscillatory
    assert mode.frequency_hz == pytest.approx(wn / (2 * math.pi), rel=1e-12)
    assert mode.damping_ratio == pytest.approx(c / (2 * math.sqrt(k * m)), rel=1e-12, abs=1e-15)


def test_sdof_overdamped_and_critical_modes():
    """Real poles are their own modes: |λ|/2π with damping ratio 1."""
    model = build("sdof")
    m, k, c = 1.5, 20.0, 20.0
    disc = math.sqrt(c ** 2 - 4 * m * k)
    poles = sorted([(c - disc) / (2 * m), (c + disc) / (2 * m)])
    modes = model.modes({"damping": c})
    assert [md.oscillatory for md in modes] == [False, False]
    np.testing.assert_allclose([md.frequency_hz for md in modes], np.array(poles) / (2 * math.pi), rtol=1e-12)
    assert [md.damping_ratio for md in modes] == [1.0, 1.0]
    critical = model.modes({"damping": 2 * math.sqrt(k * m)})
    wn = math.sqrt(k / m)
    for md in critical:  # a double pole: the split is O(sqrt(eps)) relative
        assert md.frequency_hz == pytest.approx(wn / (2 * math.pi), rel=1e-6)
        assert md.damping_ratio == pytest.approx(1.0, abs=1e-12)


def test_modes_from_eigenvalues_conventions():
    modes = modes_from_eigenvalues([-1 + 2j, -1 - 2j, -3.0, 0.5])
    assert [m.oscillatory for m in modes] == [False, True, False]
    assert modes[1].frequency_hz == pytest.approx(math.sqrt(5) / (2 * math.pi))
    assert modes[1].damping_ratio == pytest.approx(1 / math.sqrt(5))
    assert (modes[0].frequency_hz, modes[0].damping_ratio) == (pytest.approx(0.5 / (2 * math.pi)), -1.0)
    assert modes[2].damping_ratio == 1.0
    assert modes[1].as_dict() == {"frequency_hz": modes[1].frequency_hz,
                                  "damping_ratio": modes[1].damping_ratio, "oscillatory": True}


def test_sdof_state_space_and_outputs():
    model = build("sdof", displacement=0.1, velocity=-0.2)
    m, c, k = 1.5, 4.0, 20.0
    ss = model.state_space()
    np.testing.assert_allclose(ss["A"], [[0, 1], [-k / m, -c / m]], rtol=1e-15)
    np.testing.assert_allclose(ss["B"], [[0], [1 / m]], rtol=1e-15)
    np.testing.assert_allclose(ss["L"], [[0], [1 / m]], rtol=1e-15)  # forcing f(t) in N
    np.testing.assert_array_equal(model.initial_state, [0.1, -0.2])
    y = dict(zip(model.output_names, np.array(model.h([0.3, -0.4], [1.0], [2.0], [m, c, k])).ravel()))
    assert y["displacement"] == 0.3 and y["velocity"] == -0.4
    assert y["acceleration"] == pytest.approx((2.0 + 1.0 - c * -0.4 - k * 0.3) / m, rel=1e-15)
    assert model.roles["displacement"] == ("displacement",)


def test_sdof_axes_are_independent():
    """Three axes: A is block diagonal, each block the single-axis A; the
    Jacobian of each axis' rhs wrt the other axes' states, inputs and forcing is 0."""
    model = build("sdof", axes=("x", "y", "z"), displacement=[0.1, 0.2, 0.3], velocity=0.5)
    assert model.states == ("displacement_x", "velocity_x", "displacement_y", "velocity_y",
                            "displacement_z", "velocity_z")
    assert model.param_names == ("mass_x", "damping_x", "stiffness_x", "mass_y", "damping_y", "stiffness_y",
                                 "mass_z", "damping_z", "stiffness_z")
    values = {"mass_x": 1.0, "damping_x": 0.3, "stiffness_x": 10.0, "mass_y": 2.0, "damping_y": 5.0,
              "stiffness_y": 30.0, "mass_z": 0.5, "damping_z": 0.0, "stiffness_z": 7.0}
    ss = model.state_space(values)
    single = build("sdof")
    for i, a in enumerate("xyz"):
        block = single.state_space({q: values[f"{q}_{a}"] for q in ("mass", "damping", "stiffness")})
        for key in "ABL":
            rows = slice(2 * i, 2 * i + 2)
            cols = slice(2 * i, 2 * i + 2) if key == "A" else slice(i, i + 1)
            expected = np.zeros_like(ss[key][rows])
            expected[:, cols] = block[key]
            np.testing.assert_array_equal(ss[key][rows], expected)
    jac = ca.Function("j", [model.x, model.u, model.w, model.p],
                      [ca.jacobian(model.rhs, ca.vertcat(model.x, model.u, model.w))])
    J = np.array(jac(np.ones(6), np.ones(3), np.ones(3), model.param_vector(values)))
    for i in range(3):
        others = [j for j in range(3) if j != i]
        cols = [2 * j + s for j in others for s in (0, 1)] + [6 + j for j in others] + [9 + j for j in others]
        assert not J[2 * i:2 * i + 2, cols].any()
    np.testing.assert_array_equal(model.initial_state, [0.1, 0.5, 0.2, 0.5, 0.3, 0.5])
    assert model.roles["displacement"] == ("displacement_x", "displacement_y", "displacement_z")
    freqs = sorted(math.sqrt(values[f"stiffness_{a}"] / values[f"mass_{a}"]) / (2 * math.pi) for a in "xyz")
    np.testing.assert_allclose([m.frequency_hz for m in model.modes(values)], freqs, rtol=1e-12)


def test_param_vector_and_errors():
    model = build("quarter_car")
    np.testing.assert_array_equal(model.param_vector(), [300, 60, 16000, 1000, 190000, 0])
    assert model.param_dict({"damping": 2000})["damping"] == 2000.0
    with pytest.raises(KeyError, match="no parameter 'dampng'"):
        model.param_vector({"dampng": 1.0})
    assert model.param("damping").check(-1.0).startswith("must be >= 0")
    assert model.param("sprung_mass").check(0.0).startswith("must be > 0")
    assert model.param("sprung_mass").check(float("nan")).startswith("must be a finite")
    assert model.param("damping").check(0.0) is None


def test_registry_builds_every_model():
    for kind, module in REGISTRY.items():
        model = module.build()
        assert model.kind == kind
        assert model.param_names == tuple(q.name for q in module.PARAMS)
        assert model.f.n_in() == 4 and model.h.size1_out(0) == len(model.output_names)

"""Half car: modes against textbook matrices, symmetry and limit cases, statics, energy."""

import casadi as ca
import numpy as np
import pytest

from susopt.excitation import roads
from susopt.models import half_car, quarter_car
from susopt.models.base import GRAVITY, Model
from susopt.sim.simulation import Simulation

VALUES = {"front_tire_damping": 150.0, "rear_tire_damping": 220.0, "pitch_inertia": 1850.0,
          "front_unsprung_mass": 95.0}


def textbook_matrices(v):
    """M, C, K of the pitch-plane car typed from the textbook formulas (q = z, θ, z_f, z_r;
    front body point z − aθ, rear z + bθ)."""
    a, b = v["front_axle_distance"], v["rear_axle_distance"]
    M = np.diag([v["sprung_mass"], v["pitch_inertia"], v["front_unsprung_mass"], v["rear_unsprung_mass"]])

    def stiff(kf, kr, ktf, ktr):
        return np.array([[kf + kr, -a * kf + b * kr, -kf, -kr],
                         [-a * kf + b * kr, a * a * kf + b * b * kr, a * kf, -b * kr],
                         [-kf, a * kf, kf + ktf, 0.0],
                         [-kr, -b * kr, 0.0, kr + ktr]])

    K = stiff(v["front_spring_stiffness"], v["rear_spring_stiffness"], v["front_tire_stiffness"],
              v["rear_tire_stiffness"])
    C = stiff(v["front_damping"], v["rear_damping"], v["front_tire_damping"], v["rear_tire_damping"])
    return M, C, K


def textbook_modes(M, C, K):
    """(frequency Hz, damping ratio) of the complex pairs, ascending in frequency."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    return sorted((abs(x) / (2 * np.pi), -x.real / abs(x)) for x in lam)


@pytest.mark.parametrize("values", [{}, VALUES], ids=["defaults", "varied"])
def test_modes_match_textbook_eigenvalues(values):
    model = half_car.build()
    modes = model.modes(values)
    ref = textbook_modes(*textbook_matrices(model.param_dict(values)))
    assert len(modes) == len(ref) == 4 and all(m.oscillatory for m in modes)
    np.testing.assert_allclose([m.frequency_hz for m in modes], [r[0] for r in ref], rtol=1e-9)
    np.testing.assert_allclose([m.damping_ratio for m in modes], [r[1] for r in ref], rtol=1e-9)
    M, C, K = (np.array(ca.evalf(ca.substitute(m, model.p, model.param_vector(values))))
               for m in model.lagrangian.matrices())
    for mine, theirs in zip((M, C, K), textbook_matrices(model.param_dict(values))):
        np.testing.assert_allclose(mine, theirs, rtol=1e-14, atol=1e-9)


BUMP = roads.make("bump", height=0.05, length=2.0, speed=10.0, start=0.2)


def test_symmetric_half_car_without_delay_does_not_pitch():
    values = {"front_axle_distance": 1.1, "rear_axle_distance": 1.1}
    for key in ("unsprung_mass", "spring_stiffness", "damping", "tire_stiffness", "tire_damping"):
        values[f"rear_{key}"] = half_car.build().param_dict()[f"front_{key}"]
    values["front_tire_damping"] = values["rear_tire_damping"] = 100.0
    traj = Simulation(half_car.build(delay=False), BUMP, 3.0, 1e-3, compile=False).run(values)
    assert np.max(np.abs(traj.output("body_displacement"))) > 0.02
    assert np.max(np.abs(traj.output("pitch"))) < 1e-12
    assert np.max(np.abs(traj.output("pitch_rate"))) < 1e-12


def test_dynamic_index_one_splits_into_two_quarter_cars():
    model = half_car.build()
    v = model.param_dict({"front_tire_damping": 80.0, "rear_tire_damping": 60.0})
    a, b = v["front_axle_distance"], v["rear_axle_distance"]
    m = v["sprung_mass"]
    v["pitch_inertia"] = m * a * b
    t_end, dt = 3.0, 1e-3
    half = Simulation(model, BUMP, t_end, dt, compile=False).run(v)
    delay = (a + b) / BUMP.speed
    qc = quarter_car.build()
    for axle, share, road in (("front", b / (a + b), BUMP),
                              ("rear", a / (a + b), roads.make("bump", height=0.05, length=2.0,
                                                               speed=10.0, start=0.2 + delay))):
        params = {"sprung_mass": m * share, "unsprung_mass": v[f"{axle}_unsprung_mass"],
                  "spring_stiffness": v[f"{axle}_spring_stiffness"], "damping": v[f"{axle}_damping"],
                  "tire_stiffness": v[f"{axle}_tire_stiffness"], "tire_damping": v[f"{axle}_tire_damping"]}
        quarter = Simulation(qc, road, t_end, dt, compile=False).run(params)
        for mine, theirs in ((f"body_displacement_{axle}", "body_displacement"),
                             (f"wheel_displacement_{axle}", "wheel_displacement"),
                             (f"suspension_travel_{axle}", "suspension_travel"),
                             (f"tire_force_{axle}", "tire_force")):
            ref = quarter.output(theirs)
            np.testing.assert_allclose(half.output(mine), ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)),
                                       err_msg=mine)


def test_rear_wheel_sees_the_delayed_road():
    model = half_car.build()
    t = np.linspace(0.0, 1.0, 2001)
    W = model.excitation_samples(BUMP, t, model.param_dict())
    delay = 2.1 / 10.0
    np.testing.assert_array_equal(W[0], BUMP.value(t))
    np.testing.assert_allclose(W[2], BUMP.value(t - delay), atol=1e-15)
    np.testing.assert_allclose(W[3], BUMP.rate(t - delay), atol=1e-13)
    assert W[2][t < 0.2 + delay - 1e-9].max() == 0.0


def test_static_wheel_loads_from_equilibrium():
    model = half_car.build()
    v = model.param_dict(VALUES)
    rng = np.random.default_rng(1)
    y = np.array(model.h(rng.normal(size=8), rng.normal(size=2), rng.normal(size=4),
                         model.param_vector(VALUES))).ravel()
    out = dict(zip(model.output_names, y))
    L = v["front_axle_distance"] + v["rear_axle_distance"]
    for axle, lever in (("front", v["rear_axle_distance"]), ("rear", v["front_axle_distance"])):
        static = out[f"tire_force_{axle}"] / out[f"dynamic_tire_load_ratio_{axle}"]
        expected = (v["sprung_mass"] * lever / L + v[f"{axle}_unsprung_mass"]) * GRAVITY
        np.testing.assert_allclose(static, expected, rtol=1e-12)


def energy_model(model: Model) -> Model:
    """The model with two more states: road work and dissipated energy (J)."""
    stored, dissipated, road, actuator = model.energy(model.x, model.u, model.w, model.p)
    work = ca.SX.sym("x.work", 2)
    x = ca.vertcat(model.x, work)
    return Model(model.kind + "_energy", model.states + ("road_work", "dissipated"), model.inputs,
                 model.disturbances, model.params, x, model.u, model.w, model.p,
                 ca.vertcat(model.rhs, road, dissipated), {"stored": stored}, {}, model.excitation_samples)


def test_energy_balance_over_a_bump():
    """Road work = dissipated energy + change of stored energy, to the RK4 error (it falls as dt^4)."""
    model = half_car.build()
    aug = energy_model(model)
    residuals = []
    for dt in (2e-3, 1e-3):
        traj = Simulation(aug, BUMP, 2.0, dt, compile=False).run(VALUES)
        stored = traj.output("stored")
        work, lost = traj.state("road_work"), traj.state("dissipated")
        balance = work - lost - (stored - stored[0])
        residuals.append(np.max(np.abs(balance)) / np.max(work))
        assert np.max(work) > 10.0 and lost[-1] > 0.5 * work[-1]
    assert residuals[1] < 1e-7
    assert residuals[0] / residuals[1] > 10.0  # fourth order: ≈ 16

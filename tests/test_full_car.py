"""Full car with seat: modes against textbook matrices, symmetry, the half-car limit, statics."""

import numpy as np
import pytest
from test_half_car import energy_model, textbook_modes

from susopt.excitation import roads
from susopt.models import full_car, half_car
from susopt.models.base import GRAVITY
from susopt.sim.simulation import Simulation

VALUES = {"front_tire_damping": 120.0, "rear_tire_damping": 90.0, "rear_track": 1.7,
          "seat_x": 0.4, "seat_y": -0.3, "roll_inertia": 1320.0}
BUMP = roads.make("bump", height=0.05, length=2.0, speed=10.0, start=0.2)


def textbook_matrices(v, seat=True):
    """M, C, K typed from the textbook: q = (z, θ, φ, z_fl, z_fr, z_rl, z_rr[, z_seat]);
    a spring k between coordinates with influence vector g stores ½ k (gᵀq)² and adds k g gᵀ."""
    a, b = v["front_axle_distance"], v["rear_axle_distance"]
    tf, tr = v["front_track"] / 2, v["rear_track"] / 2
    n = 8 if seat else 7
    masses = [v["sprung_mass"], v["pitch_inertia"], v["roll_inertia"], v["front_unsprung_mass"],
              v["front_unsprung_mass"], v["rear_unsprung_mass"], v["rear_unsprung_mass"]]
    M = np.diag(masses + ([v["seat_mass"]] if seat else []))
    # body point at (x, y) moves z − x θ + y φ
    corners = [(a, tf, "front", 3), (a, -tf, "front", 4), (-b, tr, "rear", 5), (-b, -tr, "rear", 6)]
    K, C = np.zeros((n, n)), np.zeros((n, n))
    for x, y, axle, j in corners:
        g = np.zeros(n)
        g[:3] = [1.0, -x, y]
        g[j] = -1.0  # suspension travel = body point − wheel
        K += v[f"{axle}_spring_stiffness"] * np.outer(g, g)
        C += v[f"{axle}_damping"] * np.outer(g, g)
        K[j, j] += v[f"{axle}_tire_stiffness"]
        C[j, j] += v[f"{axle}_tire_damping"]
    if seat:
        g = np.zeros(n)
        g[:3] = [-1.0, v["seat_x"], -v["seat_y"]]
        g[7] = 1.0
        K += v["seat_stiffness"] * np.outer(g, g)
        C += v["seat_damping"] * np.outer(g, g)
    return M, C, K


@pytest.mark.parametrize("values", [{}, VALUES], ids=["defaults", "varied"])
def test_modes_match_textbook_eigenvalues(values):
    model = full_car.build()
    modes = model.modes(values)
    ref = textbook_modes(*textbook_matrices(model.param_dict(values)))
    assert len(modes) == len(ref) == 8 and all(m.oscillatory for m in modes)
    np.testing.assert_allclose([m.frequency_hz for m in modes], [r[0] for r in ref], rtol=1e-9)
    np.testing.assert_allclose([m.damping_ratio for m in modes], [r[1] for r in ref], rtol=1e-9)


def test_modes_without_seat():
    model = full_car.build(seat=False)
    assert "seat_mass" not in model.param_names and "seat_acceleration" not in model.outputs
    ref = textbook_modes(*textbook_matrices(model.param_dict(), seat=False))
    np.testing.assert_allclose([m.frequency_hz for m in model.modes()], [r[0] for r in ref], rtol=1e-9)


def test_identical_tracks_and_centred_seat_give_zero_roll():
    values = dict(VALUES, seat_y=0.0)
    traj = Simulation(full_car.build(), BUMP, 2.5, 1e-3, compile=False).run(values)
    assert np.max(np.abs(traj.output("pitch"))) > 1e-3
    assert np.max(np.abs(traj.output("roll"))) < 1e-12
    assert np.max(np.abs(traj.output("roll_rate"))) < 1e-12
    np.testing.assert_allclose(traj.output("suspension_travel_front_left"),
                               traj.output("suspension_travel_front_right"), rtol=0, atol=1e-14)


def test_off_centre_seat_or_independent_tracks_roll():
    car = full_car.build()
    traj = Simulation(car, BUMP, 2.0, 1e-3, compile=False).run(VALUES)
    assert np.max(np.abs(traj.output("roll"))) > 1e-5
    road = roads.make("iso8608", road_class="C", seed=3, speed=15.0, tracks_mode="independent")
    traj = Simulation(car, road, 2.0, 1e-3, compile=False).run({"seat_y": 0.0})
    assert np.max(np.abs(traj.output("roll"))) > 1e-3
    assert np.max(np.abs(traj.W[0] - traj.W[2])) > 1e-3  # left and right roads differ


def test_without_seat_on_identical_tracks_it_is_the_half_car():
    full = full_car.build(seat=False)
    v = full.param_dict({"front_tire_damping": 75.0, "rear_tire_damping": 40.0})
    half_values = {k: v[k] for k in ("sprung_mass", "pitch_inertia", "front_axle_distance",
                                     "rear_axle_distance")}
    for axle in ("front", "rear"):
        for key in ("unsprung_mass", "spring_stiffness", "damping", "tire_stiffness", "tire_damping"):
            half_values[f"{axle}_{key}"] = 2 * v[f"{axle}_{key}"]
    t_end, dt = 3.0, 1e-3
    rng = np.random.default_rng(2)
    n = int(round(t_end / dt))
    forces_axle = rng.normal(scale=200.0, size=(2, n))
    forces_corner = np.repeat(forces_axle / 2, 2, axis=0)  # fl, fr = front/2; rl, rr = rear/2
    a = Simulation(full, BUMP, t_end, dt, compile=False).run(v, forces=forces_corner)
    b = Simulation(half_car.build(), BUMP, t_end, dt, compile=False).run(half_values, forces=forces_axle)
    pairs = [("body_displacement", "body_displacement"), ("pitch", "pitch"),
             ("body_acceleration", "body_acceleration")]
    for axle in ("front", "rear"):
        for side in ("left", "right"):
            c = f"{axle}_{side}"
            pairs += [(f"wheel_displacement_{c}", f"wheel_displacement_{axle}"),
                      (f"suspension_travel_{c}", f"suspension_travel_{axle}"),
                      (f"tire_load_ratio_{c}", f"tire_load_ratio_{axle}")]
    for mine, theirs in pairs:
        ref = b.output(theirs)
        np.testing.assert_allclose(a.output(mine), ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)), err_msg=mine)
    np.testing.assert_allclose(a.output("tire_force_front_left") + a.output("tire_force_front_right"),
                               b.output("tire_force_front"), rtol=0,
                               atol=1e-9 * np.max(np.abs(b.output("tire_force_front"))))
    assert np.max(np.abs(a.output("roll"))) < 1e-12


def test_static_wheel_loads_balance_the_weight():
    model = full_car.build()
    v = model.param_dict(VALUES)
    rng = np.random.default_rng(4)
    y = np.array(model.h(rng.normal(size=16), rng.normal(size=4), rng.normal(size=8),
                         model.param_vector(VALUES))).ravel()
    out = dict(zip(model.output_names, y))
    corners = {"front_left": (v["front_axle_distance"], v["front_track"] / 2, "front"),
               "front_right": (v["front_axle_distance"], -v["front_track"] / 2, "front"),
               "rear_left": (-v["rear_axle_distance"], v["rear_track"] / 2, "rear"),
               "rear_right": (-v["rear_axle_distance"], -v["rear_track"] / 2, "rear")}
    load = {c: out[f"tire_force_{c}"] / out[f"dynamic_tire_load_ratio_{c}"] for c in corners}
    # the springs carry body and seat: forces, pitch and roll moments about the centre of gravity
    spring = {c: load[c] - v[f"{corners[c][2]}_unsprung_mass"] * GRAVITY for c in corners}
    seat_weight = v["seat_mass"] * GRAVITY
    np.testing.assert_allclose(sum(spring.values()), (v["sprung_mass"] * GRAVITY + seat_weight), rtol=1e-12)
    np.testing.assert_allclose(sum(spring[c] * corners[c][0] for c in corners), seat_weight * v["seat_x"],
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(sum(spring[c] * corners[c][1] for c in corners), seat_weight * v["seat_y"],
                               rtol=1e-9, atol=1e-9)
    assert all(l > 0 for l in load.values())


def test_energy_balance_on_a_random_road():
    """Work in = dissipated + stored change, to the RK4 error (fourth order in dt)."""
    aug = energy_model(full_car.build())
    road = roads.make("iso8608", road_class="D", seed=5, speed=20.0, tracks_mode="independent")
    residual = []
    for dt in (1e-3, 5e-4):
        traj = Simulation(aug, road, 1.5, dt, compile=False).run(VALUES)
        stored = traj.output("stored")
        work, lost = traj.state("road_work"), traj.state("dissipated")
        residual.append(np.max(np.abs(work - lost - (stored - stored[0]))) / np.max(np.abs(work)))
    assert residual[1] < 1e-6 and residual[0] / residual[1] > 10.0
